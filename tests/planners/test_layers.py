"""MapLayers against from-scratch builds under random edits (cells added and removed, collisions,
windows at the map edge, a stored window that has to grow), and the growing stores under it."""

import numpy as np
import pytest

from mapping.cells import MARKED
from planners.costmap import CostmapConfig, build_costmap
from planners.follower import CollisionMarks
from planners.frontiers import detect_frontiers
from planners.layers import MapLayers
from planners.window import GrowingWindow, grow

RES = 0.08


def random_edit(rng, obstacle, explored, centre):
    """Set or clear random cells of both maps inside a random box near `centre` (it may cross
    the map edge); returns the box."""
    h, w = rng.integers(1, 45, size=2)
    r0, c0 = centre + rng.integers(-30, 10, size=2)
    box = (int(r0), int(c0), int(r0 + h), int(c0 + w))
    rows, cols = slice(max(box[0], 0), max(box[2], 0)), slice(max(box[1], 0), max(box[3], 0))
    for layer, density in ((explored, rng.uniform(0.2, 1.0)), (obstacle, rng.uniform(0.0, 0.3))):
        region = layer[rows, cols]
        hit = rng.random(region.shape) < density
        region[hit] = 0 if rng.random() < 0.25 else MARKED  # a quarter of the edits remove cells
    return box


@pytest.mark.parametrize("seed,config", [(0, CostmapConfig(margin_m=0.8)), (1, CostmapConfig()),
                                         (2, CostmapConfig(unknown_is_free=False, inflation_radius_m=0.45)),
                                         (3, CostmapConfig(unknown_weight=2.5))])
def test_layers_equal_from_scratch_builds_under_random_edits(seed, config):
    rng = np.random.default_rng(seed)
    shape = (400, 420)
    obstacle, explored = np.zeros(shape, np.uint8), np.zeros(shape, np.uint8)
    collision = np.zeros(shape, bool)
    layers = MapLayers(shape, RES, config)
    windows = set()
    centre = np.array([200, 150])  # a walk that ends up crossing the map's edge
    for step in range(80):
        centre = np.clip(centre + rng.integers(-10, 14, size=2) * [1, 3], 0, shape)
        box = random_edit(rng, obstacle, explored, centre)
        layers.update(obstacle, explored, None, box)
        if step % 5 == 4 and layers.known is not None:  # collisions where the agent is: in the known box
            r0, c0, r1, c1 = grow(layers.known, layers.margin_cells, shape)
            r, c = rng.integers(r0, r1 - 3), rng.integers(c0, c1 - 3)
            collision[r : r + 3, c : c + 3] = rng.random() < 0.7
            layers.update_collision(collision)
        if layers.known is None:
            continue
        windows.add(layers._store.box)
        # Cleared cells keep their place in the layers' known box: ask build_costmap for that crop.
        k = layers.known
        ref = build_costmap(obstacle != 0, explored != 0, RES, config, collision=collision,
                            include=[(k[0], k[1]), (k[2] - 1, k[3] - 1)])
        got = layers.costmap()
        assert got.offset == ref.offset and got.shape == ref.shape
        np.testing.assert_array_equal(got.cost, ref.cost)
        np.testing.assert_array_equal(got.weights, ref.weights)
        want = detect_frontiers(explored != 0, obstacle != 0, min_size=2)
        have = layers.frontiers(min_size=2)
        assert [f.size for f in have] == [f.size for f in want]
        for a, b in zip(have, want):
            np.testing.assert_array_equal(a.cells, b.cells)
        frontier_cells = np.vstack([f.cells for f in want]) if want else np.zeros((0, 2), int)
        assert all(layers.is_frontier(cell) for cell in frontier_cells[:20])
    assert len(windows) >= 3, "the stored window should have grown several times"


def test_growing_window_keeps_what_it_stored():
    store = GrowingWindow((100, 120), {"a": (np.uint8, 7), "b": (np.float32, np.inf)}, slack=5)
    assert store.read("a", (0, 0, 2, 3)).tolist() == [[7] * 3] * 2
    store.ensure((50, 60, 52, 62))
    store.layers["a"][store.local((50, 60, 52, 62))] = 1
    store.ensure((0, 0, 3, 3))  # grows to the top-left corner
    assert store.box == (0, 0, 57, 67)  # (45, 55, 57, 67) moved to the corner (and the slack, clipped)
    assert (store.read("a", (49, 59, 53, 63)) == np.pad(np.ones((2, 2), np.uint8), 1, constant_values=7)).all()
    assert np.isinf(store.read("b", (90, 110, 100, 125))).all() and store.read("b", (90, 110, 100, 125)).shape == (10, 15)


def test_collision_marks_read_like_a_bool_map():
    rng = np.random.default_rng(0)
    shape = (300, 280)
    marks, mirror = CollisionMarks(shape), np.zeros(shape, bool)
    assert not marks.any() and marks[5, 5] is False
    for _ in range(40):
        rows, cols = rng.integers(-5, 305, size=6), rng.integers(-5, 285, size=6)
        marks.mark(rows, cols)
        ok = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
        mirror[rows[ok], cols[ok]] = True
        r, c = rng.integers(-3, 300, size=2)
        box = (int(max(r, 0)), int(max(c, 0)), int(r + 8), int(c + 8))
        assert marks.clear(box) == bool(mirror[box[0] : box[2], box[1] : box[3]].any())
        mirror[box[0] : box[2], box[1] : box[3]] = False
        r0, c0 = rng.integers(0, 250, size=2)
        np.testing.assert_array_equal(marks[r0 : r0 + 60, c0:], mirror[r0 : r0 + 60, c0:])
        assert marks.count() == mirror.sum() and marks.any() == mirror.any()
    assert marks[int(np.argwhere(mirror)[0][0]), int(np.argwhere(mirror)[0][1])] is True
    assert marks.clear() and not marks.any() and marks.count() == 0
