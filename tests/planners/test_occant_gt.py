"""Ground-truth anticipation: growth limits checked on hand-made rooms, incremental updates equal
a recomputation from scratch, and the planning map never loses what depth saw."""

import numpy as np

from mapping.cells import EXPLORED, GOAL, MARKED, OBSTACLE
from mapping.grid import GridSpec
from planners.occant_gt import GrowthConfig, OccAntGTExplorer, grow_ground_truth


def two_rooms():
    """True free cells of a 30 x 40 window: two rooms split by a wall at column 20 with a one-cell
    gap at row 5 (a door), walls around."""
    free = np.zeros((30, 40), bool)
    free[1:29, 1:20] = True
    free[1:29, 21:39] = True
    free[5, 20] = True
    return free


def test_free_space_grows_through_free_cells_only_and_stops_at_the_radius():
    true_free = two_rooms()
    seen = np.zeros_like(true_free)
    seen[20, 10] = True  # one seen floor cell in the left room
    grown, walls = grow_ground_truth(seen, true_free, free_cells=6, wall_cells=1)
    rows, cols = np.nonzero(grown)
    assert np.abs(rows - 20).max() == 6 and np.abs(cols - 10).max() == 6  # Chebyshev radius 6
    assert grown.sum() == 13 * 13 and not grown[:, 20:].any()  # the wall stops it
    far = np.zeros_like(true_free)
    far[5, 17] = True  # near the door: growth passes it into the right room
    grown, walls = grow_ground_truth(far, true_free, free_cells=6, wall_cells=1)
    assert grown[5, 23] and not grown[20, 23]
    assert walls[4, 20] and walls[6, 20]  # the door jambs, next to grown free cells
    assert not (walls & true_free).any() and not walls[20, 20]  # only walls near grown space


def test_incremental_updates_equal_a_recomputation_and_keep_what_depth_saw():
    grid = GridSpec(rows=200, cols=200)
    occupied = np.ones(grid.shape, bool)
    occupied[50:150, 50:150] = False
    occupied[50:150, 100] = True  # a wall with a door
    occupied[95:100, 100] = False
    maps = np.zeros((3, *grid.shape), np.uint8)
    incremental = OccAntGTExplorer(occupied, np.random.default_rng(0), grid)
    rng = np.random.default_rng(1)
    for step in range(12):  # seen patches appear one window at a time
        r, c = rng.integers(55, 140, 2)
        window = (slice(r - 4, r + 5), slice(c - 4, c + 5))
        maps[EXPLORED][window] = MARKED
        maps[OBSTACLE][window] = np.where(occupied[window], MARKED, 0)
        maps[GOAL, r, c] = 4 if step == 3 else 0
        incremental._update(maps, window)
    scratch = OccAntGTExplorer(occupied, np.random.default_rng(0), grid)
    scratch._update(maps, None)
    assert np.array_equal(incremental.maps, scratch.maps)
    for ch in (OBSTACLE, EXPLORED, GOAL):
        assert ((incremental.maps[ch] != 0) >= (maps[ch] != 0)).all()  # depth's cells are all kept
    assert incremental.maps[OBSTACLE].sum() > maps[OBSTACLE].sum()  # and grown walls added
    grown_explored = (incremental.maps[EXPLORED] != 0) & (maps[EXPLORED] == 0)
    assert np.array_equal(grown_explored, (incremental.maps[OBSTACLE] != 0) & (maps[EXPLORED] == 0))
    incremental.reset()
    assert not incremental.maps.any()


def test_radii_are_converted_with_the_grid_resolution():
    grid = GridSpec(rows=10, cols=10)
    gt = OccAntGTExplorer(np.zeros(grid.shape, bool), np.random.default_rng(0), grid,
                          growth=GrowthConfig(free_growth_m=0.8, wall_m=0.16))
    assert (gt.free_cells, gt.wall_cells) == (10, 2)
