"""The ground-truth oracle: shortest paths on the true occupancy grid to the true goal positions,
followed with the same A*, follower and recovery as the map-based policies."""

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from mapping.grid import GridSpec
from planners.costmap import CostmapConfig, build_costmap
from planners.navigator import GoalNavigator, NavigatorConfig
from planners.policy import NavigationPolicy, PathPlanner


FLOOR_RING_CELLS = 2
"""Cells of the obstacle ring kept around the floor's box: the reach of one 5x5 chamfer step of
the costmap's distance transform (planners.costmap)."""


@dataclass(frozen=True)
class OracleConfig:
    reach_m: float = 1.0
    """Goal cells: passable cells within this Euclidean distance of a goal centre (a margin under
    MultiON's 1.5 m geodesic success radius)."""
    navigator: NavigatorConfig = field(
        default_factory=lambda: NavigatorConfig(costmap=CostmapConfig(unknown_is_free=False), replan_every_steps=50)
    )
    """Costmap / planner / follower settings; the true map has no unknown cells and does not change,
    so a path stays good until the agent strays from it (replanning every step cost ~30 ms)."""


class OracleAgent(NavigationPolicy):
    """Implements `NavigationPolicy` on ground truth.

    occupancy: bool (rows, cols), True where the body cannot stand (walls, furniture, goal
    cylinders, outside the floor) in the `spec` geometry (kept, not copied). goals_xy_m: world
    (x, y) of each goal, keyed by the `goal` argument of `act` (the goal category, as for every
    NavigationPolicy).

    Costmaps and searches span only the floor's bounding box grown by FLOOR_RING_CELLS (every
    cell outside the floor's box is occupied, so that ring is an obstacle ring and the costs
    and paths inside are those of the whole map: `build_costmap`'s bounds), not the 3000x3000
    map: a plan costs what the floor costs."""

    def __init__(self, occupancy: np.ndarray, spec: GridSpec, goals_xy_m: Mapping[int, Sequence[float]], rng: np.random.Generator,
                 config: OracleConfig = OracleConfig(), planner: PathPlanner | None = None):
        if occupancy.shape != spec.shape:
            raise ValueError(f"occupancy shape {occupancy.shape} != grid shape {spec.shape}")
        self.occupancy = np.asarray(occupancy, dtype=bool)
        self.spec = spec
        self.config = config
        self.bounds = floor_bounds(self.occupancy)
        """(r0, c0, r1, c1), exclusive ends: the floor's box plus the obstacle ring."""
        self.navigator = GoalNavigator(spec.shape, spec.resolution_m, rng, config.navigator, bounds=self.bounds,
                                       planner=planner)
        costmap = build_costmap(self.occupancy, None, spec.resolution_m, config.navigator.costmap, bounds=self.bounds)
        self.goal_cells = {key: self._cells_near(costmap, np.asarray(xy, dtype=np.float64))
                           for key, xy in goals_xy_m.items()}

    def _cells_near(self, costmap, xy) -> np.ndarray:
        """Passable cells within `reach_m` of the goal along a path (not through a wall): a cost
        field from the passable cell nearest the goal centre, bounded to reach_m (a path's cost is
        at least its length, so every kept cell is within reach_m of that cell by path)."""
        gr, gc = self.spec.world_to_cell_float(xy[0], xy[1])
        radius = self.config.reach_m / self.spec.resolution_m
        r0, c0 = int(np.floor(gr - radius)), int(np.floor(gc - radius))
        rows, cols = np.mgrid[r0 : int(np.ceil(gr + radius)) + 1, c0 : int(np.ceil(gc + radius)) + 1]
        dist = np.hypot(rows + 0.5 - gr, cols + 0.5 - gc)
        near = dist <= radius
        cells = np.stack([rows[near], cols[near]], axis=1)
        dist = dist[near]
        keep = self.spec.contains(cells[:, 0], cells[:, 1])
        keep[keep] = costmap.passable(cells[keep])
        if not keep.any():
            raise ValueError(f"goal at ({xy[0]:.2f}, {xy[1]:.2f}) has no passable cell within {self.config.reach_m} m")
        cells, dist = cells[keep], dist[keep]
        seed = cells[int(np.argmin(dist))]
        field = self.navigator.planner.distance_field(seed, costmap, max_cost=radius)
        return cells[np.isfinite(field.at(cells))]

    def reset(self) -> None:
        self.navigator.reset()

    def act(self, maps, pose: Sequence[float], goal: int, window=None) -> int:
        """Next action toward goal `goal`; STOP (FOUND) once within reach of it. `maps` and
        `window` are unused."""
        x_m, y_m, yaw_rad = pose
        pos = np.array(self.spec.world_to_cell_float(x_m, y_m))
        return int(self.navigator.act(self.occupancy, None, pos, yaw_rad, self.goal_cells[goal], static=True))

    def observe_result(self, collided: bool, moved_m: float) -> None:
        self.navigator.observe_result(collided, moved_m)

    @property
    def path(self) -> np.ndarray | None:
        """The path being followed (full-map cells), None when none is (`GoalNavigator.path`)."""
        return self.navigator.path


def floor_bounds(occupancy: np.ndarray) -> tuple[int, int, int, int]:
    """(r0, c0, r1, c1), exclusive ends: the bounding box of the free cells of `occupancy` grown by
    FLOOR_RING_CELLS, clipped to the map (the whole map when nothing is free)."""
    rows = np.flatnonzero(~occupancy.all(axis=1))
    if rows.size == 0:
        return 0, 0, *occupancy.shape
    cols = np.flatnonzero(~occupancy[rows[0] : rows[-1] + 1].all(axis=0))
    g = FLOOR_RING_CELLS
    return (max(int(rows[0]) - g, 0), max(int(cols[0]) - g, 0),
            min(int(rows[-1]) + g + 1, occupancy.shape[0]), min(int(cols[-1]) + g + 1, occupancy.shape[1]))
