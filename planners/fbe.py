"""Mapping + frontier-based exploration (FBE) as a `NavigationPolicy`.

Each step: bring the map layers up to date in the window the last registration touched
(`planners.layers.MapLayers`); if the current goal category has been seen in the goal bitmask
map, navigate to the passable cells within `goal_reach_m` of it and answer STOP (FOUND) there;
otherwise follow a frontier target, re-selected when reached, when its cell stops being a
frontier, when navigation to it fails (the target is then black-listed), and every
`reselect_every_steps`. With no frontier left, the target is a random free cell (official code).

Target selection (`Selection`): OFFICIAL (the default) is the official rule (nearest component
centroid, Euclidean, farther than sqrt(30) cells). UTILITY maximises size / (path length + 1 m)
over the components within `utility_radius_m` of path length (a bounded Dijkstra), and falls
back to the nearest frontier by path (one A* to every frontier cell) when none lies that close:
reachable by construction, and it prefers long frontiers (doorways) to slivers. It is not the
default because it did not explore more where measured: benchmarks/bench_planners.py
(test_fbe_step_time), 500 steps from unexplored in a 20 m, 16-room office, seeds 0..2, explored
173.8 / 111.4 / 183.8 m^2 (utility) vs 145.2 / 172.1 / 182.2 m^2 (official); its seed-1 run
keeps choosing targets the body fails to reach.

Pose: (x_m, y_m, yaw_rad) of the body, converted to cells with the mapper's `GridSpec`, given to
the constructor or to `reset(grid)` (an auto-centred Mapper knows its grid after its first update).
"""

import logging
from dataclasses import dataclass, field
from enum import Enum
from functools import lru_cache
from typing import Sequence

import cv2
import numpy as np

from mapping.cells import EXPLORED, GOAL, OBSTACLE
from mapping.geometry import cells_of
from mapping.grid import GridSpec
from planners.astar import AStarPlanner
from planners.costmap import Costmap, known_bbox
from planners.errors import GoalOccupied, NoPathFound, StartOccupied
from planners.follower import NavCode
from planners.frontiers import (Frontier, FrontierTarget, random_free_cell, select_by_utility,
                                select_official)
from planners.layers import MapLayers
from planners.navigator import GoalNavigator, NavigatorConfig
from planners.policy import NavigationPolicy, PathPlanner, PlanOverlay
from planners.window import Box, grow, union

log = logging.getLogger(__name__)


@lru_cache(maxsize=4)
def _disc(radius_cells: float) -> np.ndarray:
    """uint8 (2p+1, 2p+1), p = ceil(radius): 1 on the cells within `radius_cells` of the centre (read-only)."""
    pad = int(np.ceil(radius_cells))
    disc = (np.hypot(*np.mgrid[-pad : pad + 1, -pad : pad + 1]) <= radius_cells).astype(np.uint8)
    disc.flags.writeable = False
    return disc


class Selection(Enum):
    """Frontier target rule."""

    OFFICIAL = "official"
    """Nearest centroid (Euclidean) farther than sqrt(30) cells (the official FBE code)."""
    UTILITY = "utility"
    """Size / (path length + offset) within a path radius, else the nearest frontier by path."""


@dataclass(frozen=True)
class ExplorerConfig:
    selection: Selection = Selection.OFFICIAL
    """Frontier target rule (see the module docstring for why OFFICIAL is the default)."""
    min_frontier_m: float = 0.4
    """Frontier components of fewer cells than this length covers are ignored (map noise; 5 cells)."""
    reselect_every_steps: int = 20
    """Frontiers are detected and a target chosen again at least this often."""
    utility_radius_m: float = 6.0
    """Path length bounding the Dijkstra of the UTILITY rule (its cost grows with this squared)."""
    utility_offset_m: float = 1.0
    """Added to the path length in the utility size / (d + offset)."""
    min_target_distance_m: float = 0.5
    """UTILITY ignores frontier cells closer than this by path (the agent is already there)."""
    target_reached_m: float = 0.4
    """A frontier target this close (Euclidean) counts as reached."""
    goal_reach_m: float = 1.0
    """Goal navigation heads for passable cells within this distance of a seen goal cell (a
    margin under MultiON's 1.5 m success radius) and answers STOP on reaching one."""
    blacklist_radius_m: float = 0.4
    """Frontier cells this close to a target that navigation failed to reach are not chosen again."""
    min_progress_m: float = 0.5
    """A target followed for reselect_every_steps steps without the agent getting this much
    closer to it (Euclidean) is black-listed (a route the map shows but the body cannot take)."""
    update_radius_m: float = 5.6
    """Without an explicit window, the maps are taken to have changed within this distance of the
    body (a 4.88 m local map anchored at the camera reaches 5.44 m from it at any camera yaw)."""
    max_selection_attempts: int = 3
    """Targets tried in one step before giving up for that step (a turn)."""
    navigator: NavigatorConfig = field(default_factory=lambda: NavigatorConfig(replan_every_steps=10))
    """Costmap, A*, follower and recovery; paths are kept up to 10 steps while valid."""


class _LayeredNavigator(GoalNavigator):
    """A GoalNavigator whose costmaps are views of `MapLayers` (kept current by the explorer)
    instead of being rebuilt from the maps on every call."""

    def __init__(self, layers: MapLayers, resolution_m: float, rng: np.random.Generator, config: NavigatorConfig,
                 planner: PathPlanner):
        self.layers = layers
        super().__init__(layers.shape, resolution_m, rng, config, planner=planner)

    def costmap(self, obstacle, explored, include, static: bool) -> Costmap:
        if self.monitor.collision_changed:
            self.layers.update_collision(self.monitor.collision_map)
            self.monitor.collision_changed = False
        return self.layers.costmap(include)


class FrontierExplorer(NavigationPolicy):
    """Mapping + FBE navigation policy (`planners.policy.NavigationPolicy`, plus `reset(grid)`).

    act(maps, pose, goal, window=None): maps uint8 (C, rows, cols) in the `mapping.cells` layout,
    pose (x_m, y_m, yaw_rad) of the body, goal the current goal category; window the (rows,
    cols) slices of the map that changed since the previous call (`Mapper.last_window`, or the
    union of the windows of several registrations); None assumes changes within
    `update_radius_m` of the body (of this pose and the previous one). The first call after
    a reset scans the whole known region once.
    """

    def __init__(self, rng: np.random.Generator, config: ExplorerConfig = ExplorerConfig(),
                 grid: GridSpec | None = None, planner: PathPlanner | None = None):
        """`planner`: the path planner of frontier selection and navigation
        (`planners.policy.PathPlanner`); None = A* with config.navigator.astar."""
        self.rng = rng
        self.config = config
        self.planner = planner if planner is not None else AStarPlanner(config.navigator.astar)
        self.grid: GridSpec | None = None
        self.layers: MapLayers | None = None
        self.navigator: _LayeredNavigator | None = None
        self.reset(grid)

    def reset(self, grid: GridSpec | None = None, rng: np.random.Generator | None = None) -> None:
        """A new episode; `grid` (when given) is the mapper's geometry, `rng` a new generator."""
        if rng is not None:
            self.rng = rng
        if grid is not None and (self.grid is None or grid.shape != self.grid.shape
                                 or grid.resolution_m != self.grid.resolution_m):
            self.layers = MapLayers(grid.shape, grid.resolution_m, self.config.navigator.costmap)
            self.navigator = _LayeredNavigator(self.layers, grid.resolution_m, self.rng, self.config.navigator,
                                               self.planner)
        self.grid = grid if grid is not None else self.grid
        self.frontiers: list[Frontier] = []
        """The usable frontiers of the last target selection (for display)."""
        if self.layers is not None:
            self.layers.reset()
            self.navigator.rng = self.rng
            self.navigator.reset()
        self.target: FrontierTarget | None = None
        """The current exploration target (None while navigating to the goal or before the first)."""
        self.goal_mode = False
        """Whether the last action headed for seen goal cells."""
        self._target_age = 0
        self._target_start_m = 0.0
        self._blacklist = np.zeros((0, 2), dtype=np.int64)
        self._scanned = False
        self._pose_box: Box | None = None

    def act(self, maps: np.ndarray, pose: Sequence[float], goal: int, window: tuple[slice, slice] | None = None) -> int:
        if self.grid is None:
            raise ValueError("FrontierExplorer: no grid yet (pass the mapper's GridSpec to reset)")
        if maps.shape[1:] != self.grid.shape:
            raise ValueError(f"maps shape {maps.shape} does not match the grid {self.grid.shape}")
        x_m, y_m, yaw_rad = (float(v) for v in pose)
        pos = np.array(self.grid.world_to_cell_float(x_m, y_m), dtype=np.float64)
        cell = np.floor(pos).astype(np.int64)
        obstacle, explored = maps[OBSTACLE], maps[EXPLORED]
        self.layers.update(obstacle, explored, maps[GOAL], self._changed_box(maps, cell, window))

        goal_cells = self._goal_targets(goal)
        if goal_cells is not None:
            try:
                action = self.navigator.act(obstacle, explored, pos, yaw_rad, goal_cells)
                self.goal_mode, self.target = True, None
                return int(action)
            except (GoalOccupied, NoPathFound) as err:  # seen but not reachable (yet): keep exploring
                log.debug("goal %d seen but not reachable: %s", goal, err)
        self.goal_mode = False
        return int(self._explore(obstacle, explored, pos, cell, yaw_rad))

    def observe_result(self, collided: bool, moved_m: float) -> None:
        self.navigator.observe_result(collided, moved_m)

    @property
    def path(self) -> np.ndarray | None:
        """The path being followed (full-map cells), None when none is (`GoalNavigator.path`)."""
        return None if self.navigator is None else self.navigator.path

    def overlay(self) -> PlanOverlay:
        """The path, the frontiers of the last selection and the frontier target."""
        frontiers = self.frontiers
        return PlanOverlay(path=self.path, frontier_cells=tuple(f.cells for f in frontiers),
                           frontier_centroids=np.stack([f.centroid for f in frontiers]) if frontiers else None,
                           target_cell=None if self.target is None else self.target.cell)

    def _changed_box(self, maps: np.ndarray, cell: np.ndarray, window) -> Box:
        r = cells_of(self.config.update_radius_m, self.grid.resolution_m)
        pose_box = (int(cell[0]) - r, int(cell[1]) - r, int(cell[0]) + r + 1, int(cell[1]) + r + 1)
        previous, self._pose_box = self._pose_box, pose_box
        if not self._scanned:
            self._scanned = True
            known = known_bbox(maps[EXPLORED], maps[OBSTACLE])
            if known is not None:
                return grow(union(pose_box, (known[0], known[1], known[2] + 1, known[3] + 1)), 0, self.grid.shape)
        if window is not None:
            rows, cols = window
            return rows.start, cols.start, rows.stop, cols.stop
        return grow(union(previous, pose_box), 0, self.grid.shape)

    def _goal_targets(self, goal: int) -> np.ndarray | None:
        """Passable cells within goal_reach_m of the cells where goal `goal` was seen; None if none."""
        seen = self.layers.goal_mask(goal)
        if seen is None:
            return None
        mask, origin = seen
        disc = _disc(self.config.goal_reach_m / self.grid.resolution_m)
        pad = disc.shape[0] // 2
        near = cv2.dilate(np.pad(mask, pad).view(np.uint8), disc)
        cells = np.argwhere(near) + (np.asarray(origin) - pad)
        cells = cells[self.grid.contains(cells[:, 0], cells[:, 1])]
        cells = cells[self.layers.costmap(cells).passable(cells)]
        return cells if len(cells) else None

    def _explore(self, obstacle, explored, pos: np.ndarray, cell: np.ndarray, yaw_rad: float) -> NavCode:
        for _ in range(self.config.max_selection_attempts):
            if self._needs_target(pos):
                try:
                    self.target, self._target_age = self._select(cell, explored), 0
                except NoPathFound:  # no frontier and no known free cell: look around instead
                    self.target = None
                    break
                self._target_start_m = self._distance_m(pos)
            try:
                action = self.navigator.act(obstacle, explored, pos, yaw_rad, self.target.cell[None])
            except (GoalOccupied, NoPathFound) as err:
                log.debug("target %s unreachable (%s): black-listed", tuple(self.target.cell), err)
                self._blacklist = np.vstack([self._blacklist, self.target.cell[None]])
                self.target = None
                continue
            if action == NavCode.STOP:  # standing on the target cell
                self.target = None
                continue
            self._target_age += 1
            return action
        log.debug("no reachable target at %s this step: turning", tuple(cell))
        self.navigator.drop_path()
        self.navigator.monitor.record_action(NavCode.TURN_LEFT, pos, yaw_rad)
        return NavCode.TURN_LEFT

    def _distance_m(self, pos: np.ndarray) -> float:
        return float(np.linalg.norm(self.target.cell + 0.5 - pos)) * self.grid.resolution_m

    def _needs_target(self, pos: np.ndarray) -> bool:
        t = self.target
        if t is None:
            return True
        if self._target_age >= self.config.reselect_every_steps:
            if self._target_start_m - self._distance_m(pos) < self.config.min_progress_m:
                log.debug("no progress toward %s: black-listed", tuple(t.cell))
                self._blacklist = np.vstack([self._blacklist, t.cell[None]])
            return True
        if self._distance_m(pos) <= self.config.target_reached_m:
            return True
        return t.frontier is not None and not self.layers.is_frontier(t.cell)

    def _usable(self, frontiers: list[Frontier], cm: Costmap) -> list[Frontier]:
        """Frontiers restricted to their passable, not black-listed cells (centroid and size kept)."""
        radius = self.config.blacklist_radius_m / self.grid.resolution_m
        out = []
        for f in frontiers:
            keep = cm.passable(f.cells)
            if len(self._blacklist):
                d = np.linalg.norm(f.cells[:, None, :] - self._blacklist[None, :, :], axis=2)
                keep &= d.min(axis=1) > radius
            if keep.any():
                out.append(Frontier(f.cells[keep], f.centroid, f.size))
        return out

    def _select(self, cell: np.ndarray, explored: np.ndarray) -> FrontierTarget:
        cm = self.layers.costmap(cell[None])
        free = np.isfinite(cm.weights) & (cm.crop(explored) != 0)
        frontiers = self._usable(self.layers.frontiers(cells_of(self.config.min_frontier_m, self.grid.resolution_m)), cm)
        self.frontiers = frontiers
        if self.config.selection is Selection.UTILITY:
            try:
                return self._select_utility(frontiers, cell, cm, free)
            except StartOccupied:  # wedged in an obstacle cell: no path search from here
                log.debug("start %s occupied: official rule this time", tuple(cell))
        return select_official(frontiers, cell, free, self.rng, cm.offset)

    def _select_utility(self, frontiers: list[Frontier], cell: np.ndarray, cm: Costmap, free: np.ndarray) -> FrontierTarget:
        res = self.grid.resolution_m
        c = self.config
        field_ = self.planner.distance_field(cell, cm, max_cost=c.utility_radius_m / res)
        nearest_m = [float(field_.at(f.cells).min()) * res for f in frontiers]
        near = [f for f, d in zip(frontiers, nearest_m) if c.min_target_distance_m < d < np.inf]
        if near:
            return select_by_utility(near, field_, res, free, self.rng, c.min_target_distance_m, c.utility_offset_m,
                                     cm.offset)
        far = [f for f, d in zip(frontiers, nearest_m) if d == np.inf]
        if far:
            try:
                path = self.planner.plan_to_cells(cell, np.vstack([f.cells for f in far]), cm)
                end = path[-1]
                owner = next(f for f in far if np.any(np.all(f.cells == end, axis=1)))
                return FrontierTarget(end, owner)
            except (GoalOccupied, NoPathFound):
                pass
        return random_free_cell(free, self.rng, cm.offset)


class InnerExplorerPolicy(NavigationPolicy):
    """Base of the navigation policies that run a `FrontierExplorer` (`self.explorer`) on a map of
    their own (the OccAnt variants): collisions, the path and the overlay are that explorer's."""

    explorer: FrontierExplorer

    def observe_result(self, collided: bool, moved_m: float) -> None:
        self.explorer.observe_result(collided, moved_m)

    @property
    def path(self) -> np.ndarray | None:
        return self.explorer.path

    def overlay(self) -> PlanOverlay:
        return self.explorer.overlay()
