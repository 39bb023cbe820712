"""Path following: a path of cells to a discrete navigation action, with collision bookkeeping
(the collision marks are stored around the marked cells only: `CollisionMarks`).

Pose convention: the agent position is a continuous (row, col) in the map's cell frame
(`GridSpec.world_to_cell_float`), its heading `yaw_rad` is the world yaw (CCW from +x = east).
Since rows grow south, heading yaw points along (d_row, d_col) = (-sin yaw, cos yaw).
"""

from collections import deque
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from mapping.grid import wrap_angle
from planners.window import Box, GrowingWindow, grow, intersect


class NavCode(IntEnum):
    """Navigation action codes, equal to MultiON's (and activenav.sim.actions.NavAction)."""

    STOP = 0
    """FOUND in MultiON: the agent declares the current goal reached."""
    FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3


@dataclass(frozen=True)
class FollowerConfig:
    step_m: float = 0.25
    """Distance of one FORWARD."""
    turn_deg: float = 30.0
    """Body rotation of one TURN_LEFT / TURN_RIGHT."""
    lookahead_m: float = 0.5
    """Steer toward the path point this far along the path past the point nearest the agent."""
    heading_tolerance_deg: float = 15.0
    """FORWARD when the target bearing is within this of the heading, else turn toward it."""
    robot_radius_m: float = 0.1
    """Body radius; collision marks start just past the body's front."""
    mark_depth_m: float = 0.12
    """Depth of the strip marked blocked in front of the body after a failed FORWARD."""
    mark_half_width_m: float = 0.1
    """Half width of that strip (the body's radius: what the body hit lies in front of it)."""
    min_move_fraction: float = 0.5
    """A FORWARD that moved less than this fraction of step_m counts as blocked."""
    failures_before_recovery: int = 3
    """Consecutive blocked FORWARDs (or planning failures) that trigger a recovery."""
    recovery_turn_steps: int = 3
    """Turns (of turn_deg) away from the obstacle at the start of a recovery (90 degrees)."""
    recovery_radius_m: float = 1.5
    """A recovery then heads to a random free cell within this distance."""
    recovery_max_steps: int = 20
    """Steps spent heading to the recovery cell before normal navigation resumes."""
    loop_window_steps: int = 40
    """Loop detector: over this many steps without reaching the goal ..."""
    loop_min_displacement_m: float = 0.5
    """... the agent must have moved at least this far from where the window began."""
    max_consecutive_turns: int = 12
    """More turns than this in a row (a full circle) count as spinning and trigger a recovery."""


def bearing_rad(pos_rc, target_rc) -> float:
    """World yaw of the direction from pos to target (both (row, col) cells)."""
    d_row = float(target_rc[0]) - float(pos_rc[0])
    d_col = float(target_rc[1]) - float(pos_rc[1])
    return float(np.arctan2(-d_row, d_col))


def path_arc(path: np.ndarray, pos_rc) -> tuple[np.ndarray, np.ndarray]:
    """(centres, arc): the cell centres (path cell + 0.5) of the path from its point nearest
    `pos_rc` on, and the arc length in cells from that point to each of them."""
    centres = np.asarray(path, dtype=np.float64).reshape(-1, 2) + 0.5
    nearest = int(np.argmin(np.linalg.norm(centres - np.asarray(pos_rc, dtype=np.float64), axis=1)))
    centres = centres[nearest:]
    return centres, np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centres, axis=0), axis=1))])


def lookahead_point(path: np.ndarray, pos_rc, lookahead_cells: float) -> np.ndarray:
    """The path point `lookahead_cells` of arc length past the path point nearest `pos_rc`
    (cell centres: path cell + 0.5); the last point when the path ends sooner."""
    centres, arc = path_arc(path, pos_rc)
    return centres[min(int(np.searchsorted(arc, lookahead_cells)), len(centres) - 1)]


def path_neighbourhood(path: np.ndarray, pos_rc, ahead_cells: float, radius_cells: float,
                       shape: tuple[int, int]) -> tuple[tuple[slice, slice], np.ndarray] | None:
    """The cells within `radius_cells` of the path's next `ahead_cells` of arc length past its
    point nearest `pos_rc` (distances between cell centres): ((rows, cols) slices of a map of
    `shape`, bool mask of that window). None for a path of no cells."""
    if not len(path):
        return None
    centres, arc = path_arc(path, pos_rc)
    ahead = centres[arc <= ahead_cells + 1e-9]
    lo = np.maximum(np.floor(ahead.min(axis=0) - radius_cells), 0).astype(int)
    hi = np.minimum(np.ceil(ahead.max(axis=0) + radius_cells) + 1, shape).astype(int)
    rows = np.arange(lo[0], hi[0]) + 0.5
    cols = np.arange(lo[1], hi[1]) + 0.5
    d2 = ((rows[:, None, None] - ahead[None, None, :, 0]) ** 2
          + (cols[None, :, None] - ahead[None, None, :, 1]) ** 2).min(axis=2)
    return (slice(lo[0], hi[0]), slice(lo[1], hi[1])), d2 <= radius_cells ** 2


def steer(path: np.ndarray, pos_rc, yaw_rad: float, resolution_m: float, config: FollowerConfig) -> NavCode:
    """FORWARD if the lookahead point lies within ±heading_tolerance of the heading, else the
    turn toward it."""
    target = lookahead_point(path, pos_rc, config.lookahead_m / resolution_m)
    error = wrap_angle(bearing_rad(pos_rc, target) - yaw_rad)
    if abs(error) <= np.deg2rad(config.heading_tolerance_deg):
        return NavCode.FORWARD
    return NavCode.TURN_LEFT if error > 0 else NavCode.TURN_RIGHT


def front_cells(pos_rc, yaw_rad: float, resolution_m: float, config: FollowerConfig) -> np.ndarray:
    """(K, 2) cells of the strip just in front of the body (where a blocked FORWARD hit)."""
    forward = np.array([-np.sin(yaw_rad), np.cos(yaw_rad)])
    left = np.array([-np.cos(yaw_rad), -np.sin(yaw_rad)])
    half = 0.5 * resolution_m
    depths = np.arange(config.robot_radius_m + half, config.robot_radius_m + config.mark_depth_m + 1e-9, half)
    widths = np.arange(-config.mark_half_width_m, config.mark_half_width_m + 1e-9, half)
    d, w = np.meshgrid(depths, widths, indexing="ij")
    pts = np.asarray(pos_rc, dtype=np.float64) + (d.reshape(-1, 1) * forward + w.reshape(-1, 1) * left) / resolution_m
    return np.unique(np.floor(pts).astype(np.int64), axis=0)


COLLISION_SLACK_CELLS = 32
"""Cells added on each side when the stored part of a collision map grows."""


class CollisionMarks:
    """The cells found blocked by bumping into them, on a map of `shape`: a bool map stored only
    around the marks (`planners.window.GrowingWindow`; 9 MB for the 3000x3000 global map
    otherwise). It reads like a bool array, as the costmap builders take their collision map:
    `marks[rows, cols]` with slices is a copy of that window, `marks[r, c]` one cell."""

    def __init__(self, shape: tuple[int, int]):
        self.shape = tuple(shape)
        self._store = GrowingWindow(self.shape, {"marks": (bool, False)}, COLLISION_SLACK_CELLS)

    def mark(self, rows: np.ndarray, cols: np.ndarray) -> None:
        """Set the cells (int arrays of rows and columns; those outside the map are ignored)."""
        ok = (rows >= 0) & (rows < self.shape[0]) & (cols >= 0) & (cols < self.shape[1])
        rows, cols = rows[ok], cols[ok]
        if rows.size == 0:
            return
        self._store.ensure((int(rows.min()), int(cols.min()), int(rows.max()) + 1, int(cols.max()) + 1))
        r0, c0 = self._store.box[:2]
        self._store.layers["marks"][rows - r0, cols - c0] = True

    def clear(self, box: Box | None = None) -> bool:
        """Unset the cells of `box` (every cell when None); whether any of them was set."""
        if self._store.box is None:
            return False
        if box is None:
            was_set = self.any()
            self._store.clear()
            return was_set
        common = intersect(grow(box, 0, self.shape), self._store.box)
        if common is None:
            return False
        window = self._store.layers["marks"][self._store.local(common)]
        if not window.any():
            return False
        window[...] = False
        return True

    @property
    def nbytes(self) -> int:
        """Bytes of the stored part of the map."""
        return self._store.nbytes

    def any(self) -> bool:
        return bool(self._store.layers["marks"].any())

    def count(self) -> int:
        return int(np.count_nonzero(self._store.layers["marks"]))

    def __getitem__(self, key) -> np.ndarray | bool:
        rows, cols = key
        if isinstance(rows, slice) and isinstance(cols, slice):
            (r0, r1, dr), (c0, c1, dc) = rows.indices(self.shape[0]), cols.indices(self.shape[1])
            if dr != 1 or dc != 1:
                raise IndexError("collision marks are read in windows of step 1")
            return self._store.read("marks", (r0, c0, r1, c1))
        r, c = int(rows), int(cols)
        return bool(self._store.read("marks", (r, c, r + 1, c + 1))[0, 0])


class MotionMonitor:
    """Bookkeeping of what the last actions achieved: blocked FORWARDs (marked into a collision
    map), a loop detector (no displacement over a window) and a spin detector (turns in a row).
    `stuck` tells the navigator to start a recovery."""

    def __init__(self, map_shape: tuple[int, int], resolution_m: float, config: FollowerConfig):
        self.config = config
        self.resolution_m = resolution_m
        self.collision_map = CollisionMarks(map_shape)
        """Cells found blocked by bumping into them; merge into the costmap as obstacles."""
        self.reset()

    def reset(self) -> None:
        self.collision_map.clear()
        self.failures = 0
        self.turns_in_row = 0
        self.positions: deque = deque(maxlen=self.config.loop_window_steps + 1)
        self.collision_changed = False
        self._last: tuple[NavCode, np.ndarray, float] | None = None

    def record_action(self, action: NavCode, pos_rc, yaw_rad: float) -> None:
        """Call with each action sent, before the simulator executes it."""
        self._last = (NavCode(action), np.asarray(pos_rc, dtype=np.float64), float(yaw_rad))
        self.positions.append(self._last[1])
        self.turns_in_row = self.turns_in_row + 1 if action in (NavCode.TURN_LEFT, NavCode.TURN_RIGHT) else 0

    def observe_result(self, collided: bool, moved_m: float) -> None:
        """What the last action did: a FORWARD that collided or moved too little marks the
        cells in front of the body as blocked and counts a failure."""
        if self._last is None or self._last[0] != NavCode.FORWARD:
            return
        if collided or moved_m < self.config.min_move_fraction * self.config.step_m:
            _, pos, yaw = self._last
            pos = pos + moved_m / self.resolution_m * np.array([-np.sin(yaw), np.cos(yaw)])
            cells = front_cells(pos, yaw, self.resolution_m, self.config)
            self.collision_map.mark(cells[:, 0], cells[:, 1])
            self.collision_changed = True
            self.failures += 1
        else:
            self.failures = 0

    def clear_footprint(self, pos_rc) -> None:
        """The body stands at pos_rc, so the cells under it are not blocked: unmark them."""
        radius = self.config.robot_radius_m / self.resolution_m
        lo = np.floor(np.asarray(pos_rc) - radius).astype(np.int64)
        hi = np.floor(np.asarray(pos_rc) + radius).astype(np.int64) + 1
        lo = np.maximum(lo, 0)
        if self.collision_map.clear((int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1]))):
            self.collision_changed = True

    def clear_collisions(self) -> None:
        """Forget every collision mark."""
        self.collision_map.clear()
        self.collision_changed = True

    def note_planning_failure(self) -> None:
        self.failures += 1

    @property
    def looping(self) -> bool:
        """The window is full and the agent stayed within loop_min_displacement_m of its start."""
        if len(self.positions) <= self.config.loop_window_steps:
            return False
        pts = np.array(self.positions)
        spread_m = np.max(np.linalg.norm(pts - pts[0], axis=1)) * self.resolution_m
        return bool(spread_m < self.config.loop_min_displacement_m)

    @property
    def stuck(self) -> bool:
        return (
            self.failures >= self.config.failures_before_recovery
            or self.turns_in_row > self.config.max_consecutive_turns
            or self.looping
        )

    def clear_stuck(self) -> None:
        """Forget the evidence once a recovery starts (the collision map is kept)."""
        self.failures = 0
        self.turns_in_row = 0
        self.positions.clear()
