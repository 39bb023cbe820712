"""Look-ahead guard: the body does not walk where the camera is not looking.

With a camera that pans independently of the body, the navigation policy may choose FORWARD
while the camera looks to the side or behind. The planners treat unexplored cells as free
(optimistic exploration), so such a step drives the body into space nobody has seen: that is
where the single-camera policies that look away collide (docs/results.md, "Why EXPO loses").

The guard coordinates the two decisions of a step (the paper's argument that the planner and
the camera must cooperate): when the nav action is FORWARD, the cells the body sweeps over the
next `look_ahead_m` are not all explored, and the camera would end the step more than
`max_offset_deg` from the body heading, the camera action is replaced by the one that brings
it back toward the heading. Otherwise the camera policy's action stands. The fixed and
multi-fixed policies keep offset 0 and are never overridden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from activenav.camera.base import CameraObservation, offset_tracking_action, pan_steps
from activenav.sim.actions import CameraAction, NavAction
from mapping.grid import GridSpec, wrap_angle


@dataclass(frozen=True)
class GuardConfig:
    look_ahead_m: float = 0.5
    """Length of the swept corridor ahead of the body that must be explored (two FORWARD steps)."""
    half_width_m: float = 0.1
    """Half width of that corridor (the body radius)."""
    max_offset_deg: float = 30.0
    """Camera-to-body offsets up to this still keep the corridor in view (hfov 79 deg)."""


def corridor_cells(grid: GridSpec, x_m: float, y_m: float, yaw_rad: float, config: GuardConfig) -> np.ndarray:
    """(K, 2) unique (row, col) cells of the corridor ahead of the body at (x_m, y_m, yaw_rad),
    sampled every half cell (cells off the map dropped)."""
    step = 0.5 * grid.resolution_m
    along = np.arange(step, config.look_ahead_m + 1e-9, step)
    across = np.arange(-config.half_width_m, config.half_width_m + 1e-9, step)
    a, c = np.meshgrid(along, across, indexing="ij")
    cos, sin = math.cos(yaw_rad), math.sin(yaw_rad)
    xs = x_m + a * cos - c * sin
    ys = y_m + a * sin + c * cos
    rows, cols = grid.world_to_cell(xs.ravel(), ys.ravel())
    inside = grid.contains(rows, cols)
    return np.unique(np.stack([rows[inside], cols[inside]], axis=1), axis=0)


class LookAheadGuard:
    """Overrides the camera action of a blind FORWARD step (module docstring)."""

    def __init__(self, config: GuardConfig, pan_deg: float, turn_deg: float):
        self.config = config
        self._pan_rad = math.radians(pan_deg)
        self._turn_rad = math.radians(turn_deg)
        self._max_offset_rad = math.radians(config.max_offset_deg)

    def blind(self, explored: np.ndarray, grid: GridSpec, pose_xy_yaw) -> bool:
        """Whether some cell of the corridor ahead is unexplored."""
        cells = corridor_cells(grid, *pose_xy_yaw, self.config)
        return bool(len(cells)) and not bool(explored[cells[:, 0], cells[:, 1]].all())

    def apply(self, action: CameraAction, obs: CameraObservation, explored: np.ndarray, grid: GridSpec,
              pose_xy_yaw) -> CameraAction:
        """`action`, or the action back toward the body heading when the step would be blind."""
        if obs.nav_action != NavAction.FORWARD:
            return action
        offset_after = wrap_angle(obs.camera_offset_rad + pan_steps(action) * self._pan_rad)  # FORWARD: the body keeps its yaw
        if abs(offset_after) <= self._max_offset_rad + 1e-9:
            return action
        if not self.blind(explored, grid, pose_xy_yaw):
            return action
        return offset_tracking_action(obs, 0.0, self._pan_rad, self._turn_rad)
