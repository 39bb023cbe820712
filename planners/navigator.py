"""Goal navigator: costmap + A* + path following + recovery, one discrete action per call.

`GoalNavigator.act(obstacle, explored, pos_rc, yaw_rad, goal_cells)` replans on the current maps
(merged with the collision map) every step, or every `replan_every_steps` while the last path
stays valid, steers along the path, and when the motion monitor
says the agent is stuck (blocked FORWARDs, spinning, no displacement over a window) runs a
recovery: turn away (recovery_turn_steps turns in a random direction), then head to a random free
cell within recovery_radius_m for at most recovery_max_steps. GoalOccupied / NoPathFound
propagate to the caller (an exploration policy then picks another target); StartOccupied (the
agent's cell reads as an obstacle) triggers a recovery instead.
"""

import logging
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from planners.astar import AStarConfig, AStarPlanner
from planners.costmap import Costmap, CostmapConfig, build_costmap
from planners.errors import NoPathFound, StartOccupied
from planners.follower import FollowerConfig, MotionMonitor, NavCode, steer
from planners.policy import PathPlanner

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class NavigatorConfig:
    costmap: CostmapConfig = field(default_factory=CostmapConfig)
    """How maps become costs (inflation, unknown handling, crop margin)."""
    astar: AStarConfig = field(default_factory=AStarConfig)
    """Planner options."""
    follower: FollowerConfig = field(default_factory=FollowerConfig)
    """Kinematics, steering, collision marking, recovery and loop detection."""
    replan_every_steps: int = 1
    """Keep following the last path for up to this many steps while it stays valid (same
    target, every cell ahead still passable, agent near it); 1 replans every step."""
    max_path_deviation_m: float = 0.3
    """A kept path is dropped when the agent is farther than this from its nearest cell."""


class GoalNavigator:
    """Drives toward the nearest of a set of goal cells. Call `observe_result` after each step."""

    def __init__(self, map_shape, resolution_m: float, rng: np.random.Generator,
                 config: NavigatorConfig = NavigatorConfig(), bounds: tuple[int, int, int, int] | None = None,
                 planner: PathPlanner | None = None):
        """`planner`: the path planner (`planners.policy.PathPlanner`); None = A* with config.astar."""
        self.config = config
        self.resolution_m = resolution_m
        self.rng = rng
        self.bounds = bounds
        """`build_costmap`'s bounds: a box outside which (and on a two-cell ring inside its edge)
        every cell is an obstacle; costmaps are built and searched inside it only. None: the map."""
        self.planner = planner if planner is not None else AStarPlanner(config.astar)
        self.monitor = MotionMonitor(tuple(map_shape), resolution_m, config.follower)
        self.reset()

    def reset(self) -> None:
        self.monitor.reset()
        self.path: np.ndarray | None = None
        """The path being followed (full-map cells); None before the first plan and while no path
        is followed (recovery turns, `drop_path`)."""
        self._recovery_turns: deque = deque()
        self._recovery_goal: np.ndarray | None = None
        self._recovery_left = 0
        self._static_costmap: Costmap | None = None
        self._path_target: np.ndarray | None = None
        self._path_age = 0

    def costmap(self, obstacle: np.ndarray, explored: np.ndarray | None, include, static: bool) -> Costmap:
        """Costmap of the maps merged with the collision map; reused while `static` maps and the
        collision map are unchanged."""
        if static and self._static_costmap is not None and not self.monitor.collision_changed:
            return self._static_costmap
        cm = build_costmap(obstacle, explored, self.resolution_m, self.config.costmap,
                           collision=self.monitor.collision_map, include=include, bounds=self.bounds)
        self.monitor.collision_changed = False
        self._static_costmap = cm if static else None
        return cm

    def act(self, obstacle: np.ndarray, explored: np.ndarray | None, pos_rc, yaw_rad: float,
            goal_cells: np.ndarray, static: bool = False) -> NavCode:
        """Next action toward the nearest reachable of `goal_cells` ((K, 2) full-map cells); STOP
        once the agent's cell is one of them.

        obstacle / explored as in `build_costmap` (explored None: a complete map); `static`
        promises the maps do not change between calls (the oracle's ground truth)."""
        pos = np.asarray(pos_rc, dtype=np.float64)
        cell = np.floor(pos).astype(np.int64)
        if self._recovery_turns:
            return self._send(self._recovery_turns.popleft(), pos, yaw_rad)
        goal_cells = np.asarray(goal_cells, dtype=np.int64).reshape(-1, 2)
        if self._recovery_goal is None and np.any(np.all(goal_cells == cell, axis=1)):
            return self._send(NavCode.STOP, pos, yaw_rad)
        self.monitor.clear_footprint(pos)
        if self.monitor.stuck:
            return self._start_recovery(obstacle, explored, pos, yaw_rad, static)
        target = goal_cells
        if self._recovery_goal is not None:
            self._recovery_left -= 1
            if self._recovery_left <= 0 or np.array_equal(cell, self._recovery_goal):
                self._recovery_goal = None
            else:
                target = self._recovery_goal[None]
        cm = self.costmap(obstacle, explored, np.vstack([cell[None], target]), static)
        if self._path_still_valid(target, cm, pos):
            self._path_age += 1
            return self._send(steer(self.path, pos, yaw_rad, self.resolution_m, self.config.follower), pos, yaw_rad)
        self._path_target, self._path_age = None, 0
        try:
            self.path = self.planner.plan_to_cells(cell, target, cm)
        except StartOccupied:
            self.monitor.note_planning_failure()
            return self._start_recovery(obstacle, explored, pos, yaw_rad, static)
        except NoPathFound:
            if not self.monitor.collision_map.any():
                raise
            # Collision marks (a bump's guess of where the obstacle is) may wall off the only
            # route: forget them and plan on the maps alone.
            log.debug("no path with %d collision cells: clearing them", self.monitor.collision_map.count())
            self.monitor.clear_collisions()
            cm = self.costmap(obstacle, explored, np.vstack([cell[None], target]), static)
            self.path = self.planner.plan_to_cells(cell, target, cm)
        if len(self.path) < 2:  # already on the target cell
            return self._send(NavCode.STOP, pos, yaw_rad)
        self._path_target, self._path_age = target.copy(), 1
        return self._send(steer(self.path, pos, yaw_rad, self.resolution_m, self.config.follower), pos, yaw_rad)

    def _path_still_valid(self, target: np.ndarray, cm: Costmap, pos: np.ndarray) -> bool:
        """Whether the last path may be followed again instead of replanning."""
        if (self._path_target is None or self._path_age >= self.config.replan_every_steps
                or not np.array_equal(target, self._path_target)):
            return False
        d = np.linalg.norm(self.path + 0.5 - pos, axis=1)
        nearest = int(np.argmin(d))
        if d[nearest] * self.resolution_m > self.config.max_path_deviation_m or nearest == len(self.path) - 1:
            return False
        return bool(cm.passable(self.path[nearest + 1 :]).all())

    def drop_path(self) -> None:
        """No path is followed now (the caller acts on its own); the next `act` plans afresh."""
        self.path, self._path_target, self._path_age = None, None, 0

    def observe_result(self, collided: bool, moved_m: float) -> None:
        """What the last action did (from the simulator)."""
        self.monitor.observe_result(collided, moved_m)

    def _send(self, action: NavCode, pos: np.ndarray, yaw_rad: float) -> NavCode:
        self.monitor.record_action(action, pos, yaw_rad)
        return action

    def _start_recovery(self, obstacle, explored, pos: np.ndarray, yaw_rad: float, static: bool) -> NavCode:
        fc = self.config.follower
        turn = NavCode.TURN_LEFT if self.rng.random() < 0.5 else NavCode.TURN_RIGHT
        self._recovery_turns = deque([turn] * fc.recovery_turn_steps)
        self.monitor.clear_stuck()
        self.drop_path()
        cell = np.floor(pos).astype(np.int64)
        cm = self.costmap(obstacle, explored, cell[None], static)
        radius = fc.recovery_radius_m / self.resolution_m
        field_ = self._distance_field(cell, cm)
        candidates = np.argwhere(np.isfinite(field_.cost) & (field_.cost <= radius) & (field_.cost >= 0.5 * radius))
        self._recovery_goal = None
        if len(candidates):
            self._recovery_goal = cm.to_full(candidates[self.rng.integers(len(candidates))])
            self._recovery_left = fc.recovery_max_steps
        log.debug("recovery at %s: turning %s, then to %s", tuple(cell), turn.name, self._recovery_goal)
        return self._send(self._recovery_turns.popleft(), pos, yaw_rad)

    def _distance_field(self, cell, cm: Costmap):
        try:
            return self.planner.distance_field(cell, cm)
        except StartOccupied:  # wedged in an obstacle cell: search from the nearest passable cell
            free = np.argwhere(np.isfinite(cm.weights))
            if len(free) == 0:
                raise
            nearest = free[np.argmin(np.linalg.norm(free - cm.to_local(cell), axis=1))]
            return self.planner.distance_field(cm.to_full(nearest), cm)
