"""OccAnt with ground-truth anticipation: Mapping + FBE on a map that also holds the true
occupancy grown out from what the camera has seen.

The EXPO paper's OccAnt rows use the official OccupancyAnticipation code's "grown" ground-truth
anticipation (its `expose_type grown`, `grow_projected_map`): each frame's depth projection is
completed with the true local map by region growing — free space grows through true free cells,
walls are taken where they border the grown free space — so the planner knows the layout just
beyond what depth saw, as a perfect anticipation model would. Here the growth is done on the
global map, from every seen cell, with two radii:

- free space: true free cells whose 8-connected path through true free cells from a seen free
  cell is at most `free_growth_m` long (Chebyshev steps, as the official square kernels grow);
- walls: true occupied cells within `wall_m` (Chebyshev) of a seen or grown free cell.

The planning map is the depth map plus the grown walls (obstacle = seen or grown occupied);
explored stays what the camera saw, and so do goals. Marking the grown free space explored too
closed the frontiers of rooms the camera had not looked into, so FBE skipped them and the goals
in them (40 procedural 3-ON episodes, fixed camera: SPL 52.4 vs FBE's 62.3, paired difference
-9.9 [-21.5, +1.7]); the learned OccAnt planner drops its predicted free space for the same
reason (planners.occant_nav.ANTICIPATED_CHANNELS). The caller's depth map stays
untouched (explored-area metrics measure what was seen). After each step only the window the
registrations changed, grown by the free radius, is recomputed, from the seen cells within twice
that radius: a cell farther from every changed cell cannot gain or lose a growth path.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from mapping.cells import EXPLORED, GOAL, MARKED, OBSTACLE
from mapping.grid import GridSpec
from planners.fbe import ExplorerConfig, FrontierExplorer, InnerExplorerPolicy
from planners.policy import PathPlanner
from planners.window import Box, grow, union

_SQUARE = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class GrowthConfig:
    free_growth_m: float = 1.8
    """Longest growth path through true free cells from a seen free cell (official code: two
    passes of two edge dilations of 3 iterations of a 7x7 kernel at 5 cm cells, about 1.8 m)."""
    wall_m: float = 0.16
    """True occupied cells this close (Chebyshev) to seen or grown free space count as seen walls."""


def grow_ground_truth(seen_free: np.ndarray, true_free: np.ndarray, free_cells: int,
                      wall_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """(grown free, grown occupied) bool windows from the seen free cells and the true free cells
    of the same window (module docstring): free_cells growth steps through true free cells,
    then the true occupied cells within wall_cells of the result."""
    free = (seen_free & true_free).view(np.uint8)
    allowed = true_free.view(np.uint8)
    for _ in range(free_cells):
        grown = cv2.dilate(free, _SQUARE) & allowed
        if np.array_equal(grown, free):
            break
        free = grown
    near = cv2.dilate(free | seen_free.view(np.uint8), _SQUARE, iterations=wall_cells) if wall_cells else free
    return free.astype(bool), (near != 0) & ~true_free


class OccAntGTExplorer(InnerExplorerPolicy):
    """A `NavigationPolicy`: FBE on the depth map completed by grown ground truth.

    occupied: bool (rows, cols) on `grid`, True where the body cannot stand (walls, furniture,
    outside the building; `activenav.ground_truth.occupancy_on_grid`)."""

    def __init__(self, occupied: np.ndarray, rng: np.random.Generator, grid: GridSpec,
                 config: ExplorerConfig = ExplorerConfig(), growth: GrowthConfig = GrowthConfig(),
                 planner: PathPlanner | None = None):
        if occupied.shape != grid.shape:
            raise ValueError(f"occupied shape {occupied.shape} != grid shape {grid.shape}")
        self.true_free = ~occupied.astype(bool)
        self.grid = grid
        self.free_cells = int(round(growth.free_growth_m / grid.resolution_m))
        self.wall_cells = int(round(growth.wall_m / grid.resolution_m))
        self.explorer = FrontierExplorer(rng, config, grid, planner)
        self.maps = np.zeros((3, *grid.shape), dtype=np.uint8)
        """The planning maps (depth map plus grown ground truth), for display."""
        self._dirty: Box | None = None

    def reset(self) -> None:
        if self._dirty is not None:
            rows, cols = slice(self._dirty[0], self._dirty[2]), slice(self._dirty[1], self._dirty[3])
            self.maps[:, rows, cols] = 0
        self._dirty = None
        self.explorer.reset()

    def _update(self, maps: np.ndarray, window: tuple[slice, slice] | None) -> Box:
        """Recompute the planning maps around the changed window; returns the box rewritten."""
        if window is None:  # unknown change: the whole known region
            seen_any = (maps[EXPLORED] != 0) | (maps[OBSTACLE] != 0)
            rows = np.flatnonzero(seen_any.any(axis=1))
            cols = np.flatnonzero(seen_any.any(axis=0))
            if not len(rows):
                return (0, 0, 0, 0)
            changed = (int(rows[0]), int(cols[0]), int(rows[-1]) + 1, int(cols[-1]) + 1)
        else:
            changed = (window[0].start, window[1].start, window[0].stop, window[1].stop)
        reach = self.free_cells + self.wall_cells + 1
        inner = grow(changed, reach, self.grid.shape)
        source = grow(changed, 2 * reach, self.grid.shape)
        rs, cs = slice(source[0], source[2]), slice(source[1], source[3])
        obstacle, explored = maps[OBSTACLE, rs, cs] != 0, maps[EXPLORED, rs, cs] != 0
        seen = obstacle | explored
        grown_free, grown_occ = grow_ground_truth(explored & ~obstacle, self.true_free[rs, cs],
                                                  self.free_cells, self.wall_cells)
        keep = (slice(inner[0] - source[0], inner[2] - source[0]), slice(inner[1] - source[1], inner[3] - source[1]))
        ri, ci = slice(inner[0], inner[2]), slice(inner[1], inner[3])
        self.maps[OBSTACLE, ri, ci] = np.where((obstacle | grown_occ)[keep], MARKED, 0)
        self.maps[EXPLORED, ri, ci] = np.where((seen | grown_occ)[keep], MARKED, 0)
        self.maps[GOAL, ri, ci] = maps[GOAL, ri, ci]
        self._dirty = union(self._dirty, inner)
        return inner

    def act(self, maps: np.ndarray, pose: Sequence[float], goal: int,
            window: tuple[slice, slice] | None = None) -> int:
        """Next action on the caller's depth maps completed by grown ground truth."""
        box = self._update(maps, window)
        return self.explorer.act(self.maps, pose, goal, (slice(box[0], box[2]), slice(box[1], box[3])))
