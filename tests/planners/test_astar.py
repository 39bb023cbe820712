"""A* against an independent Dijkstra, typed errors, plan_to_any, distance field."""

import heapq
import math

import numpy as np
import pytest

from planners.astar import AStarConfig, AStarPlanner, path_cost
from planners.costmap import CostmapConfig, build_costmap
from planners.errors import GoalOccupied, NoPathFound, StartOccupied

PLAIN = CostmapConfig(robot_radius_m=0.0, inflation_radius_m=0.0, proximity_weight=0.0, margin_m=0.0)


def reference_dijkstra(passable: np.ndarray, weights: np.ndarray, start) -> np.ndarray:
    """Textbook Dijkstra over the 8-connected grid: straight 1, diagonal sqrt(2), times the weight
    of the cell entered, no diagonal past an impassable orthogonal neighbour."""
    rows, cols = passable.shape
    dist = np.full((rows, cols), math.inf)
    dist[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nr, nc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= nr < rows and 0 <= nc < cols) or not passable[nr, nc]:
                    continue
                if dr and dc and not (passable[r + dr, c] and passable[r, c + dc]):
                    continue
                nd = d + math.hypot(dr, dc) * weights[nr, nc]
                if nd < dist[nr, nc]:
                    dist[nr, nc] = nd
                    heapq.heappush(heap, (nd, (nr, nc)))
    return dist


def check_path(path, passable):
    steps = np.abs(np.diff(path, axis=0))
    assert steps.max() <= 1 and (steps.sum(axis=1) >= 1).all()
    assert passable[path[:, 0], path[:, 1]].all()
    for (r, c), (dr, dc) in zip(path[:-1], np.diff(path, axis=0)):
        if dr and dc:
            assert passable[r + dr, c] and passable[r, c + dc], "diagonal cut a corner"


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("seed", range(6))
def test_astar_matches_dijkstra_on_random_maps(seed, compiled):
    rng = np.random.default_rng(seed)
    occ = rng.random((40, 50)) < (0.3 if seed % 2 == 0 else 0.03)
    config = PLAIN if seed % 2 == 0 else CostmapConfig(margin_m=0.0)  # odd seeds: inflated, weighted
    cm = build_costmap(occ, None, 0.08, config)
    passable = np.isfinite(cm.weights)
    planner = AStarPlanner(AStarConfig(escape_radius_m=0.0), compiled=compiled)
    free = np.argwhere(passable)
    checked = 0
    for _ in range(8):
        s, g = (tuple(x) for x in free[rng.integers(len(free), size=2)])
        ref = reference_dijkstra(passable, cm.weights.astype(np.float64), s)
        if not np.isfinite(ref[g]):
            with pytest.raises(NoPathFound):
                planner.plan(s, g, cm)
            continue
        path = planner.plan(s, g, cm)
        assert tuple(path[0]) == s and tuple(path[-1]) == g
        check_path(path, passable)
        assert path_cost(path, cm) == pytest.approx(ref[g], abs=1e-6)
        field = planner.distance_field(s, cm)
        np.testing.assert_allclose(field.cost, ref, atol=1e-6)
        checked += 1
    assert checked >= 3


def test_path_length_by_hand():
    occ = np.zeros((5, 7), dtype=bool)
    occ[0:4, 3] = True  # wall with a gap at the bottom row
    cm = build_costmap(occ, None, 0.08, PLAIN)
    path = AStarPlanner().plan((0, 0), (0, 6), cm)
    # By hand: (0,0) -> (4,2) is 2 diagonals + 2 straight; (4,2) -> (4,3) -> (4,4) straight (the
    # diagonals into and out of the gap would cut the wall's corner (3,3)); (4,4) -> (0,6) is
    # 2 diagonals + 2 straight: 4*sqrt(2) + 6.
    assert path_cost(path, cm) == pytest.approx(4 * math.sqrt(2) + 6)


def test_typed_errors():
    occ = np.zeros((10, 10), dtype=bool)
    occ[:, 5] = True
    occ[2, 2] = True
    cm = build_costmap(occ, None, 0.08, PLAIN)
    planner = AStarPlanner()
    with pytest.raises(StartOccupied):
        planner.plan((2, 2), (0, 0), cm)
    with pytest.raises(StartOccupied):
        planner.plan((20, 0), (0, 0), cm)
    with pytest.raises(GoalOccupied):
        planner.plan((0, 0), (2, 2), cm)
    with pytest.raises(NoPathFound):
        planner.plan((0, 0), (0, 9), cm)
    with pytest.raises(GoalOccupied):
        planner.plan_to_any((0, 0), occ, cm)


def test_unknown_free_or_blocked():
    obstacle = np.zeros((12, 12), dtype=bool)
    explored = np.zeros((12, 12), dtype=bool)
    explored[:, :4] = True
    explored[:, 8:] = True
    base = dict(robot_radius_m=0.0, inflation_radius_m=0.0, proximity_weight=0.0, margin_m=0.0)
    planner = AStarPlanner()
    optimistic = build_costmap(obstacle, explored, 0.08, CostmapConfig(unknown_is_free=True, **base))
    assert len(planner.plan((5, 0), (5, 11), optimistic)) == 12
    blocked = build_costmap(obstacle, explored, 0.08, CostmapConfig(unknown_is_free=False, **base))
    with pytest.raises(NoPathFound):
        planner.plan((5, 0), (5, 11), blocked)


def test_plan_to_any_reaches_nearest_goal():
    occ = np.zeros((20, 20), dtype=bool)
    cm = build_costmap(occ, None, 0.08, PLAIN)
    goals = np.zeros((20, 20), dtype=bool)
    goals[10, 18] = goals[2, 4] = goals[19, 0] = True
    path = AStarPlanner().plan_to_any((5, 5), goals, cm)
    assert tuple(path[-1]) == (2, 4)
    path = AStarPlanner().plan_to_cells((5, 5), [[10, 18], [19, 0]], cm)
    assert tuple(path[-1]) == (10, 18)  # 13 cols (5 diag + 8) vs 14 rows: cost 8+5*sqrt2 < 9+5*sqrt2


def test_escape_from_inscribed_start():
    occ = np.zeros((15, 15), dtype=bool)
    occ[:, 7] = True
    cm = build_costmap(occ, None, 0.08, CostmapConfig(proximity_weight=0.0, margin_m=0.0))
    start = (7, 6)  # next to the wall: inscribed
    assert cm.cost[start] == 253
    path = AStarPlanner().plan(start, (7, 0), cm)
    assert tuple(path[-1]) == (7, 0)
    with pytest.raises(StartOccupied):
        AStarPlanner(AStarConfig(escape_radius_m=0.0)).plan(start, (7, 0), cm)
