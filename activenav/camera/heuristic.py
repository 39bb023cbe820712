"""The heuristic direction (DESIGN.md section 4, after the EXPO paper and its official code).

Candidates: `num_points` (8) points 45 deg apart on a circle of `radius_m` (2.4 m, 30 cells)
around the agent; candidate k lies at world heading camera_yaw + k * 45 deg (index 0 straight
ahead of the camera, indices growing counter-clockwise). Each candidate's world point is turned
into a cell with the map's GridSpec (the one world <-> cell conversion).

A candidate is valid when
1. its cell lies inside the map and is unexplored, and
2. A* from the agent's cell, treating unknown cells as free, reaches it with a path shorter than
   `max_path_factor` * radius (1.2 * 2.4 m = 2.88 m).

Among valid candidates the one angularly nearest the camera heading wins; candidates at the same
angular distance (k and 8 - k) are broken toward the LEFT one (counter-clockwise, k < 4), so the
preference order is 0, 1, 7, 2, 6, 3, 5, 4. Candidates are tested in that order and the first
valid one is taken, so A* runs only until a valid point is found.

No valid candidate: the direction is the body heading after this step's nav action.

The direction is returned as an angle in the camera frame wrapped to (-pi, pi] and as one of 36
bins of 10 deg, bin b centred on b * 10 deg: b = floor(angle_deg / 10 + 1/2) mod 36, i.e. bin b
holds [10b - 5, 10b + 5) deg (bin 0 straight ahead, 9 left, 18 behind, 27 right); an angle within
1e-9 of a bin edge counts as lying on the edge, so it goes to the counter-clockwise bin.

Reachability is delegated to a `path_length_m(start_cell, goal_cell) -> float` callable that
returns the A* path length in metres or `math.inf` when there is no path; `astar_path_length`
builds it from the planners' A* on a costmap built with unknown cells free (the costmap must
cover the candidates: build it with `include=candidate_cells(...)`). The length is the metric
length of the path A* returns (its cost also weighs proximity to obstacles). The agent uses
`WindowPathLength`, the same answers from bounded searches on a window around it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mapping.grid import wrap_angle
from activenav.sim.actions import NavAction
from mapping.grid import GridSpec
from planners.astar import AStarPlanner
from planners.costmap import Costmap, CostmapConfig, passability_costmap
from planners.errors import PlanningError

Cell = tuple[int, int]
PathLengthFn = Callable[[Cell, Cell], float]

NUM_BINS = 36
"""Number of heading bins fed to the EXPO network (10 deg each)."""


@dataclass(frozen=True)
class HeuristicConfig:
    num_points: int = 8
    """Candidate points on the circle, evenly spaced, index 0 at the camera heading."""
    radius_m: float = 2.4
    """Circle radius (30 cells at 0.08 m)."""
    max_path_factor: float = 1.2
    """A candidate is reachable when its A* path is shorter than this times the radius."""


@dataclass(frozen=True)
class HeuristicDirection:
    angle_rad: float
    """Direction in the camera frame, (-pi, pi], positive = left of the camera axis."""
    bin: int
    """36-bin index of angle_rad (module docstring)."""
    index: int
    """Index of the chosen candidate (0..num_points-1), or -1 for the body-heading fallback."""
    world_yaw_rad: float
    """The same direction as a world heading (camera_yaw + angle), wrapped to (-pi, pi]."""
    point_xy_m: tuple[float, float] | None
    """World point of the chosen candidate (cell centre); None for the fallback."""


def angle_to_bin(angle_rad: float, num_bins: int = NUM_BINS) -> int:
    """Bin index of an angle: bin b is centred on b * 360/num_bins deg, edges go counter-clockwise."""
    width_rad = 2.0 * math.pi / num_bins
    return int(math.floor(angle_rad / width_rad + 0.5 + 1e-9)) % num_bins


def preference_order(num_points: int) -> list[int]:
    """Candidate indices by angular distance from index 0, ties broken toward the left (CCW)."""
    return sorted(range(num_points), key=lambda k: (min(k, num_points - k), k > num_points / 2))


def nav_turn_rad(nav_action: NavAction, turn_deg: float) -> float:
    """Body rotation of a nav action (CCW positive)."""
    if nav_action == NavAction.TURN_LEFT:
        return math.radians(turn_deg)
    if nav_action == NavAction.TURN_RIGHT:
        return -math.radians(turn_deg)
    return 0.0


def candidate_cells(
    spec: GridSpec, agent_xy_m: tuple[float, float], camera_yaw_rad: float, config: HeuristicConfig = HeuristicConfig()
) -> np.ndarray:
    """(num_points, 2) cells of the candidates, in index order (may lie outside the map)."""
    radius_m = config.radius_m
    headings = camera_yaw_rad + np.arange(config.num_points) * (2.0 * math.pi / config.num_points)
    rows, cols = spec.world_to_cell(agent_xy_m[0] + radius_m * np.cos(headings), agent_xy_m[1] + radius_m * np.sin(headings))
    return np.stack([rows, cols], axis=1)


def astar_path_length(planner: AStarPlanner, costmap: Costmap, resolution_m: float) -> PathLengthFn:
    """PathLengthFn from the planners' A* on `costmap` (built with unknown_is_free=True)."""

    def length(start: Cell, goal: Cell) -> float:
        try:
            path = planner.plan(start, goal, costmap)
        except PlanningError:
            return math.inf
        return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))) * resolution_m

    return length


class WindowPathLength:
    """PathLengthFn factory, exact for paths shorter than `max_path_m`, searching only a window
    around the start; one instance per episode (`reset` between episodes).

    A path shorter than L cells never leaves the square of half-side L around its start, so a
    search on that window (plus the inflation radius, so costs at its edge see the obstacles
    beyond) answers "shorter than max_path_m?" exactly, at a cost independent of the explored
    area. With proximity_weight 0 (the default here) every passable step costs its length, and
    with unknown cells free passability depends on the obstacles alone
    (`planners.costmap.passability_costmap`, built on the first query of a step; none when every
    candidate is already explored). Each candidate then costs one A* bounded at `max_path_m`:
    it expands only cells with g + h within the bound, a thin region around the straight line to
    a nearby candidate, and candidates are queried in preference order until one is valid (a
    Dijkstra field of the whole bound, one per step, cost ~0.5 ms against ~0.06 ms per bounded
    A*; any exact search gives the same answers: lengths near the bound are sums of steps of 1
    and sqrt(2) that differ from it by far more than their rounding).

    The costmap is kept while the start cell and the window's obstacle cells stay the same (about
    a third of the steps of FBE + EXPO episodes: a turn in place whose frame showed no new
    obstacle near the agent).
    """

    def __init__(self, planner: AStarPlanner, resolution_m: float, max_path_m: float,
                 costmap_config: CostmapConfig = CostmapConfig(unknown_is_free=True, proximity_weight=0.0)):
        self.planner = planner
        self.resolution_m = resolution_m
        self.max_cells = max_path_m / resolution_m
        self.half = int(math.ceil(self.max_cells)) + int(math.ceil(costmap_config.inflation_radius_m / resolution_m)) + 1
        self.costmap_config = costmap_config
        self.reset()

    def reset(self) -> None:
        self._last: tuple | None = None
        """(start cell, obstacle window, costmap) of the last step that built one."""

    def __call__(self, obstacle: np.ndarray, start_cell: Cell) -> PathLengthFn:
        r, c = start_cell
        r0, c0 = max(r - self.half, 0), max(c - self.half, 0)
        rows, cols = slice(r0, r + self.half + 1), slice(c0, c + self.half + 1)
        state: dict = {}

        def costmap(start: Cell) -> Costmap:
            occ = obstacle[rows, cols] > 0
            last = self._last
            if last is not None and last[0] == tuple(start) and np.array_equal(last[1], occ):
                return last[2]
            cm = passability_costmap(occ, self.resolution_m, self.costmap_config)
            self._last = (tuple(start), occ, cm)
            return cm

        def length(start: Cell, goal: Cell) -> float:
            if "cm" not in state:
                state["cm"] = costmap(start)
            try:
                cost = self.planner.path_cost((start[0] - r0, start[1] - c0), (goal[0] - r0, goal[1] - c0),
                                              state["cm"], max_cost=self.max_cells)
            except PlanningError:
                return math.inf
            return cost * self.resolution_m

        return length


def heuristic_direction(
    explored: np.ndarray,
    spec: GridSpec,
    agent_xy_m: tuple[float, float],
    camera_yaw_rad: float,
    body_yaw_after_rad: float,
    path_length_m: PathLengthFn,
    config: HeuristicConfig = HeuristicConfig(),
) -> HeuristicDirection:
    """The heuristic direction for an agent at `agent_xy_m` whose camera points at `camera_yaw_rad`.

    `explored` is the global explored map (nonzero = explored) laid out by `spec`;
    `body_yaw_after_rad` is the body heading after this step's nav action (the fallback);
    `path_length_m` answers reachability (module docstring).
    """
    start = tuple(int(v) for v in spec.world_to_cell(*agent_xy_m))
    max_path_m = config.max_path_factor * config.radius_m
    step_rad = 2.0 * math.pi / config.num_points
    cells = candidate_cells(spec, agent_xy_m, camera_yaw_rad, config)
    for k in preference_order(config.num_points):
        row, col = int(cells[k, 0]), int(cells[k, 1])
        if not spec.contains(row, col) or explored[row, col]:
            continue
        if path_length_m(start, (row, col)) < max_path_m:
            angle = wrap_angle(k * step_rad)
            cx, cy = spec.cell_to_world(row, col)
            world = wrap_angle(camera_yaw_rad + k * step_rad)
            return HeuristicDirection(angle, angle_to_bin(angle), k, world, (float(cx), float(cy)))
    angle = wrap_angle(body_yaw_after_rad - camera_yaw_rad)
    return HeuristicDirection(angle, angle_to_bin(angle), -1, wrap_angle(body_yaw_after_rad), None)


class MapHeuristic:
    """The heuristic direction on a mapper's maps (`mapping.mapper.Mapper`: explored, obstacle,
    grid), reachability answered by `WindowPathLength`; one instance per episode (`reset` between
    episodes). What the modular agent and the joint end-to-end agent's camera inputs compute."""

    def __init__(self, resolution_m: float, config: HeuristicConfig = HeuristicConfig()):
        self.config = config
        self._path_length = WindowPathLength(AStarPlanner(), resolution_m, config.max_path_factor * config.radius_m)

    def reset(self) -> None:
        self._path_length.reset()

    def __call__(self, mapper, xy_m: tuple[float, float], camera_yaw_rad: float,
                 body_yaw_after_rad: float) -> HeuristicDirection:
        """The direction for the agent at `xy_m` with its camera at `camera_yaw_rad`, on the
        mapper's maps now; `body_yaw_after_rad`: the fallback (`heuristic_direction`)."""
        grid = mapper.grid
        start = tuple(int(v) for v in grid.world_to_cell(*xy_m))
        return heuristic_direction(mapper.explored, grid, xy_m, camera_yaw_rad, body_yaw_after_rad,
                                   self._path_length(mapper.obstacle, start), self.config)


def angle_in_camera_frame(
    direction: HeuristicDirection, agent_xy_m: tuple[float, float], camera_yaw_rad: float, body_yaw_rad: float
) -> float:
    """Angle between a camera heading and a direction chosen earlier, seen from a new pose.

    For a candidate point: the bearing of the (world-fixed) point from the agent minus the camera
    yaw. For the fallback: the body heading minus the camera yaw (the fallback follows the body).
    Used for the reward's heading term (theta after the step).
    """
    if direction.point_xy_m is None:
        return wrap_angle(body_yaw_rad - camera_yaw_rad)
    dx = direction.point_xy_m[0] - agent_xy_m[0]
    dy = direction.point_xy_m[1] - agent_xy_m[1]
    return wrap_angle(math.atan2(dy, dx) - camera_yaw_rad)
