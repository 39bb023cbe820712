"""The interfaces of `planners`: the navigation policy (oracle, FBE, OccAnt-style) the agent loop
calls (with the overlay the viewer draws), and the path planner those policies are built on (injected by constructor, as nav2 loads
its planner plugins; `planners.astar.AStarPlanner` is the one implementation)."""

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, Sequence, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from planners.astar import DistanceField
    from planners.costmap import Costmap


@runtime_checkable
class PathPlanner(Protocol):
    """Global planner over a `planners.costmap.Costmap`; cells are full-map (row, col).

    Paths are (N, 2) int arrays, start and goal included. Failures raise the typed errors of
    `planners.errors`: StartOccupied, GoalOccupied, NoPathFound.
    """

    def plan(self, start_cell, goal_cell, costmap: "Costmap") -> np.ndarray:
        """Cheapest path to one goal cell."""

    def plan_to_any(self, start_cell, goal_mask: np.ndarray, costmap: "Costmap") -> np.ndarray:
        """Cheapest path to the nearest passable cell of a full-map bool mask."""

    def plan_to_cells(self, start_cell, goal_cells, costmap: "Costmap") -> np.ndarray:
        """Cheapest path to the nearest passable cell of a (K, 2) cell set."""

    def distance_field(self, start_cell, costmap: "Costmap", max_cost: float = np.inf) -> "DistanceField":
        """Path cost from the start to every cell of the costmap (exact up to max_cost)."""

    def path_cost(self, start_cell, goal_cell, costmap: "Costmap", max_cost: float = np.inf) -> float:
        """Cost of the cheapest path, inf when there is none within max_cost."""


@dataclass(frozen=True)
class PlanOverlay:
    """What a navigation policy shows of its plan (the viewer draws it); full-map (row, col) cells."""

    path: np.ndarray | None = None
    """(K, 2) cells of the path being followed."""
    frontier_cells: tuple[np.ndarray, ...] = ()
    """(n_i, 2) cells of each frontier the policy sees."""
    frontier_centroids: np.ndarray | None = None
    """(len(frontier_cells), 2) continuous centroid of each frontier."""
    target_cell: np.ndarray | None = None
    """(2,) the cell the policy is heading for (FBE's frontier target), None when it has none."""


class NavigationPolicy(ABC):
    """One navigation action per step; oracle, FBE and the OccAnt variants derive from it.

    maps: the mapper's global maps, uint8 (C, rows, cols) in the `mapping.cells` layout
    (obstacle, explored, goal bitmask); a ground-truth policy may ignore them.
    pose: (x_m, y_m, yaw_rad) of the body in the world frame.
    goal: the category index (0..7) of the goal to find now.
    window: the (rows, cols) slices of `maps` that changed since the previous call
    (`mapping.Mapper.take_changed_window`), or None when unknown; a policy that keeps layers
    derived from the maps (FBE) updates only that window, others ignore it.
    Returns a `planners.follower.NavCode` value (plain int codes of MultiON's actions).
    """

    @abstractmethod
    def reset(self) -> None:
        """Forget per-episode state (paths, collision map, recovery)."""

    @abstractmethod
    def act(self, maps: np.ndarray, pose: Sequence[float], goal: int,
            window: tuple[slice, slice] | None = None) -> int:
        """The navigation action for this step."""

    @abstractmethod
    def observe_result(self, collided: bool, moved_m: float) -> None:
        """What the previous action did in the simulator (collision flag, distance moved)."""

    @property
    @abstractmethod
    def path(self) -> np.ndarray | None:
        """The (K, 2) full-map cells of the path being followed, None before the first plan."""

    def observe_frame(self, depth: np.ndarray, semantic: np.ndarray | None, camera_pose: Sequence[float]) -> None:
        """Each depth frame (metres) and its camera pose (x_m, y_m, yaw_rad), for a policy that
        keeps a map of its own (the learned OccAnt); the others ignore it."""

    def overlay(self) -> PlanOverlay:
        """What the viewer shows of the plan (here: the path)."""
        return PlanOverlay(path=self.path)
