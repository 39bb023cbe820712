"""passability_costmap must give the searches exactly what build_costmap gives them."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.astar import AStarPlanner
from planners.costmap import INSCRIBED, LETHAL, CostmapConfig, build_costmap, passability_costmap

CONFIG = CostmapConfig(unknown_is_free=True, proximity_weight=0.0)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), density=st.floats(0.0, 0.3), radius_m=st.sampled_from([0.1, 0.17, 0.25]))
def test_same_weights_and_blocking_as_build_costmap(seed, density, radius_m):
    rng = np.random.default_rng(seed)
    occ = rng.random((40, 47)) < density
    explored = occ | (rng.random(occ.shape) < 0.5)
    config = CostmapConfig(robot_radius_m=radius_m, unknown_is_free=True, proximity_weight=0.0)
    corners = [[0, 0], [occ.shape[0] - 1, occ.shape[1] - 1]]
    ref = build_costmap(occ, explored, 0.08, config, include=corners)
    fast = passability_costmap(occ, 0.08, config)
    assert ref.offset == fast.offset == (0, 0) and ref.shape == fast.shape
    assert np.array_equal(ref.weights, fast.weights)
    assert np.array_equal(ref.cost == LETHAL, fast.cost == LETHAL)
    assert np.array_equal(ref.cost == INSCRIBED, fast.cost == INSCRIBED)


def test_a_hand_checked_wall():
    occ = np.zeros((9, 9), bool)
    occ[4, 4] = True
    cm = passability_costmap(occ, 0.08, CONFIG)  # inscribed radius 1.75 cells: the 3x3 block
    assert np.isinf(cm.weights).sum() == 9 and np.isinf(cm.weights[3:6, 3:6]).all()
    field = AStarPlanner().distance_field((4, 0), cm)
    # Around the block by row 2: two diagonals up to (2, 2), four steps along row 2 to (2, 6),
    # two diagonals down to (4, 8); a diagonal may not cut a blocked corner.
    assert field.at((4, 8)) == pytest.approx(4 + 4 * np.sqrt(2))


def test_refuses_a_weighted_config():
    with pytest.raises(ValueError):
        passability_costmap(np.zeros((3, 3), bool), 0.08, CostmapConfig())
