"""The interface a navigation policy (oracle, FBE, OccAnt-style) offers the agent loop."""

from typing import Protocol, Sequence, runtime_checkable

import numpy as np


@runtime_checkable
class NavigationPolicy(Protocol):
    """One navigation action per step.

    maps: the mapper's global maps, uint8 (C, rows, cols) in the `mapping.cells` layout
    (obstacle, explored, goal bitmask); a ground-truth policy may ignore them.
    pose: (x_m, y_m, yaw_rad) of the body in the world frame.
    goal: the category index (0..7) of the goal to find now.
    window: the (rows, cols) slices of `maps` that changed since the previous call
    (`mapping.Mapper.take_changed_window`), or None when unknown; a policy that keeps layers
    derived from the maps (FBE) updates only that window, others ignore it.
    Returns a `planners.follower.NavCode` value (plain int codes of MultiON's actions).
    """

    def reset(self) -> None:
        """Forget per-episode state (paths, collision map, recovery)."""

    def act(self, maps: np.ndarray, pose: Sequence[float], goal: int,
            window: tuple[slice, slice] | None = None) -> int:
        """The navigation action for this step."""

    def observe_result(self, collided: bool, moved_m: float) -> None:
        """What the previous action did in the simulator (collision flag, distance moved)."""
