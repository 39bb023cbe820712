"""Depth frame -> camera-frame points -> egocentric local map (obstacle, explored, goal).

Camera frame: forward along the optical axis, left, up; the camera sits `height_m` above a flat
floor. Pixel (v, u) spans [u, u+1) x [v, v+1) of a pinhole image with square pixels and looks
through its centre, so the point seen at planar depth z is
z * (1, -(u + 0.5 - cx) / f, -(v + 0.5 - cy) / f)  before the pitch rotation
(f = (W/2) / tan(hfov/2); principal point (cx, cy), by default the image centre (W/2, H/2)).

Local map (`LocalMapSpec`): size x size cells of the global resolution, heading up (row 0 is the
farthest row ahead). The camera sits at the middle of the bottom edge: continuous coordinates
(row, col) = (size, size / 2), where cell (r, c) spans [r, r+1) x [c, c+1). A point `forward_m`
ahead and `left_m` to the left lies at  row = size - forward / res,  col = size / 2 - left / res;
points outside [0, size) in either axis (behind the camera, past 4.88 m, too far sideways) are
dropped.

Grid alignment (`Projector(..., plan=...)`, what `Mapper` does): registration copies local cells
into global cells by a nearest-neighbour warp, so a point rounded into a local cell would be
rounded a second time into a global cell, up to a cell away from the one holding it (and max-pool
over frames keeps every such slip: walls grow a cell thicker on the side they are seen from).
Given the registration plan of the frame, the projector instead places each point in the global
window by the camera pose, takes the global cell that holds it, and writes the local cell the warp
copies into that cell (`RegistrationPlan.reads`); the explored polygon is rasterised in global
cells and pulled back the same way. Each point is then quantised once, to its own global cell.
Exact when the camera faces a compass direction (the warp is a bijection); at other headings the
warp copies some local cells into two neighbouring global cells (about 13% at 30 degrees), and
both receive what either holds. A point in the outer half cell of the local map is dropped when
the centre of its global cell falls outside the local map (no local cell reaches that cell). The
local map is then only meaningful through that plan.

Channels (values in mapping.cells):
A pixel has a return when min_depth_m < depth < max_depth_m. A pixel at or below min_depth_m is
too near: the sensor clips nearer surfaces up to min_depth_m, so where it saw is unknown (placing
it at min_depth_m would put a wall the agent stands against behind that wall): it is ignored.

- obstacle: pixels with a return whose point lies between
  obstacle_min_height_m and obstacle_max_height_m above the floor and that are not goal pixels
  (goal cylinders never block the agent);
- explored: the floor seen, rasterised as the polygon camera -> per image column the farthest
  point of that column (ground projection), so the floor between the camera and what it sees is
  included. A no-return pixel (depth >= max_depth_m, or not finite) looking DOWN counts as free
  up to max_depth_m (the floor it would hit lies beyond the clip); one looking up (over a wall
  top: the simulator has no ceiling) says nothing, else rooms behind walls would read explored.
  Obstacle and goal cells are explored too. (Floor hidden behind a low obstacle under a farther
  visible point of the same column is counted as seen: a known approximation.)
- goal: bit k where a pixel of goal category k (semantic value k + 1) with a return lands, at
  any height.
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from mapping.cells import MARKED, NUM_CHANNELS, NUM_GOAL_CATEGORIES
from mapping.geometry import DEFAULT_MAP
from mapping.registration import RegistrationPlan

POLY_SHIFT = 4
"""Fractional bits of the explored polygon's vertices given to cv2.fillPoly."""


@dataclass(frozen=True)
class SensorSpec:
    width_px: int = 128
    """Depth image width."""
    height_px: int = 128
    """Depth image height."""
    hfov_deg: float = 79.0
    """Horizontal field of view (square pixels: the vertical one follows from the aspect)."""
    height_m: float = 0.88
    """Camera height above the floor."""
    pitch_rad: float = 0.0
    """Camera tilt, positive looking up."""
    min_depth_m: float = 0.5
    """Depth values are clipped up to this by the sensor (still valid returns)."""
    max_depth_m: float = 5.0
    """Depth at or beyond this means no return: never an obstacle, free floor up to it."""
    principal_x_px: float | None = None
    """Column of the principal point, pixel u spanning [u, u+1) (None: width_px / 2). A renderer
    that samples pixel u at its left edge u instead of its centre has width_px / 2 + 0.5."""
    principal_y_px: float | None = None
    """Row of the principal point, pixel v spanning [v, v+1) (None: height_px / 2)."""

    @property
    def principal_px(self) -> tuple[float, float]:
        """(cx, cy) of the principal point, defaults filled in."""
        cx = self.width_px / 2.0 if self.principal_x_px is None else float(self.principal_x_px)
        cy = self.height_px / 2.0 if self.principal_y_px is None else float(self.principal_y_px)
        return cx, cy


@dataclass(frozen=True)
class LocalMapSpec:
    size_cells: int = DEFAULT_MAP.local_cells
    """Side of the square local map (61 x 0.08 m = 4.88 m ahead of the camera, mapping.geometry)."""
    resolution_m: float = DEFAULT_MAP.resolution_m
    """Cell side; must equal the global map's."""
    obstacle_min_height_m: float = 0.2
    """Points above the floor by more than this are obstacles (below: floor, noise)."""
    obstacle_max_height_m: float = 1.5
    """Points higher than this (the body height) cannot block the agent."""


class Projector:
    """Projects depth frames of one sensor into local maps; per-pixel rays are precomputed once."""

    def __init__(self, sensor: SensorSpec = SensorSpec(), local: LocalMapSpec = LocalMapSpec()):
        self.sensor, self.local = sensor, local
        h, w = sensor.height_px, sensor.width_px
        f = (w / 2.0) / math.tan(math.radians(sensor.hfov_deg) / 2.0)
        cx, cy = sensor.principal_px
        left = -(np.arange(w, dtype=np.float64) + 0.5 - cx) / f
        up = -(np.arange(h, dtype=np.float64) + 0.5 - cy) / f
        cp, sp = math.cos(sensor.pitch_rad), math.sin(sensor.pitch_rad)
        fwd = np.broadcast_to(cp - up[:, None] * sp, (h, w))
        upw = np.broadcast_to(sp + up[:, None] * cp, (h, w))
        res = local.resolution_m
        # Per metre of depth: forward and left in cells (ground projection of the point).
        fwd_cells = fwd / res
        left_cells = np.broadcast_to(left / res, (h, w))
        self._fwd_cells = np.ascontiguousarray(fwd_cells, dtype=np.float32)
        self._left_cells = np.ascontiguousarray(left_cells, dtype=np.float32)
        # Forward cells per metre of depth when the same for every pixel (pitch 0), else None.
        uniform = bool((self._fwd_cells == self._fwd_cells.flat[0]).all())
        self._fwd_uniform = float(self._fwd_cells.flat[0]) if uniform else None
        # A pixel's point lands in the local map (0 < forward < n cells, |left| < n/2 cells) with a
        # return iff its depth lies in an open interval; for an obstacle the height band narrows it.
        n = local.size_cells
        inside = ((fwd_cells, 0.0, n), (left_cells, -n / 2.0, n / 2.0))
        band = (upw, local.obstacle_min_height_m - sensor.height_m, local.obstacle_max_height_m - sensor.height_m)
        self._goal_lo, self._goal_hi = _depth_interval(inside, sensor.min_depth_m, sensor.max_depth_m)
        self._obstacle_lo, self._obstacle_hi = _depth_interval((*inside, band), sensor.min_depth_m,
                                                               sensor.max_depth_m)
        self._cols = np.arange(w)
        # Explored reach of a no-return pixel: the clip if it looks down, nothing if it looks up.
        self._no_return_reach = np.where(upw < 0, sensor.max_depth_m, 0.0).astype(np.float32)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Shape of the local map: (NUM_CHANNELS, size, size)."""
        n = self.local.size_cells
        return (NUM_CHANNELS, n, n)

    def _check(self, depth: np.ndarray, semantic: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """The depth as float32 and whether the semantic mask shows any goal."""
        want = (self.sensor.height_px, self.sensor.width_px)
        if depth.shape != want:
            raise ValueError(f"depth: shape {depth.shape}, expected {want}")
        if semantic is None:
            return np.asarray(depth, dtype=np.float32), False
        if semantic.shape != want or semantic.dtype != np.uint8:
            raise ValueError(f"semantic: {semantic.dtype} {semantic.shape}, expected uint8 {want}")
        top = int(semantic.max())
        if top > NUM_GOAL_CATEGORIES:
            raise ValueError(f"semantic: value {top} > {NUM_GOAL_CATEGORIES} (0 = no goal, k+1 = goal k)")
        return np.asarray(depth, dtype=np.float32), top > 0

    def __call__(self, depth: np.ndarray, semantic: np.ndarray | None = None, out: np.ndarray | None = None,
                 plan: RegistrationPlan | None = None) -> np.ndarray:
        """Local map (NUM_CHANNELS, size, size) uint8 of one frame; written into `out` if given.

        depth: float HxW planar depth in metres; semantic: uint8 HxW (0 none, k+1 goal k) or None.
        plan: the registration the map is made for (grid alignment, module docstring; a plan that
        misses the global map gives an empty map); None: a plain egocentric map.
        """
        depth, has_goal = self._check(depth, semantic)
        n, w = self.local.size_cells, self.sensor.width_px
        if out is None:
            out = np.empty(self.shape, dtype=np.uint8)
        elif out.shape != self.shape or out.dtype != np.uint8 or not out.flags.c_contiguous:
            raise ValueError(f"out: {out.dtype} {out.shape}, expected C-contiguous uint8 {self.shape}")
        if plan is not None and plan.empty:
            out.fill(0)
            return out
        reads = None if plan is None else plan.reads
        # Flat channels with one spare cell at index n * n, where what copies the blank is written.
        flat = np.zeros((NUM_CHANNELS, n * n + 1), dtype=np.uint8)
        obstacle_flat, explored_flat, goal_flat = flat

        obstacle = (depth < self._obstacle_hi) & (depth > self._obstacle_lo)
        if has_goal:
            obstacle &= semantic == 0
        if self._fwd_uniform is not None:
            # Pitch 0: a pixel at the depth of the obstacle pixel above it sees the same ground point
            # (a vertical surface fills a column at one depth): leave it out, the result is the same.
            repeat = depth[1:] == depth[:-1]
            repeat &= obstacle[:-1]
            obstacle[1:] &= ~repeat
        obstacle_flat[self._cells(depth, obstacle, plan, reads)] = MARKED

        # Explored: polygon camera -> farthest ground point of each column.
        ranged = depth.copy()
        np.copyto(ranged, self._no_return_reach, where=~(depth < self.sensor.max_depth_m))  # NaN: no return
        np.copyto(ranged, 0.0, where=depth <= self.sensor.min_depth_m)                      # too near
        if self._fwd_uniform is not None:  # pitch 0: each column sees along one ground ray
            reach = ranged.max(axis=0)
            tip_fwd, tip_left = reach * self._fwd_uniform, reach * self._left_cells[0]
        else:
            fwd = ranged * self._fwd_cells
            far = np.argmax(fwd, axis=0)
            tip_fwd = fwd[far, self._cols]
            tip_left = ranged[far, self._cols] * self._left_cells[0]
        # Vertices in cv2 pixel coordinates (x = col, y = row; pixel i has its centre at i) of the
        # raster: the local map, or the window.
        scale = 1 << POLY_SHIFT
        poly = np.empty((w + 1, 2), dtype=np.int32)
        if plan is None:
            cam_x, cam_y = n / 2.0 - 0.5, n - 0.5
            poly[1:, 0] = np.rint((cam_x - tip_left) * scale)
            poly[1:, 1] = np.rint((cam_y - tip_fwd) * scale)
        else:
            (cam_row, cam_col), (c, s) = plan.camera_rc, plan.heading
            cam_x, cam_y = cam_col - 0.5, cam_row - 0.5
            poly[1:, 0] = np.rint((cam_x + (tip_fwd * c - tip_left * s)) * scale)
            poly[1:, 1] = np.rint((cam_y - (tip_fwd * s + tip_left * c)) * scale)
        poly[0] = (round(cam_x * scale), round(cam_y * scale))
        if plan is None:
            cv2.fillPoly(explored_flat[:n * n].reshape(n, n), [poly], MARKED, lineType=cv2.LINE_8, shift=POLY_SHIFT)
        else:  # rasterised in global cells, pulled back through the warp's reads
            window = np.zeros(reads.shape, dtype=np.uint8)
            cv2.fillPoly(window, [poly], MARKED, lineType=cv2.LINE_8, shift=POLY_SHIFT)
            explored_flat[reads[window != 0]] = MARKED
        np.maximum(explored_flat, obstacle_flat, out=explored_flat)

        if has_goal:
            goal = (semantic > 0) & (depth < self._goal_hi) & (depth > self._goal_lo)
            goal_cells = self._cells(depth, goal, plan, reads)
            bits = np.left_shift(np.uint8(1), semantic[goal] - 1)
            np.bitwise_or.at(goal_flat, goal_cells, bits)
            explored_flat[goal_cells] = MARKED
        out.reshape(NUM_CHANNELS, n * n)[...] = flat[:, :n * n]
        return out

    def _cells(self, depth: np.ndarray, pixels: np.ndarray, plan: RegistrationPlan | None,
               reads: np.ndarray | None) -> np.ndarray:
        """Flat local-map cells (intp) of the points seen by the pixels of a boolean mask (inside the
        map). With a plan, the cells the warp copies into the global cells holding the points (its
        `reads`; n * n, the blank, for a point whose global cell lies outside the window)."""
        n = self.local.size_cells
        z = depth[pixels]
        fwd = z * (self._fwd_uniform if self._fwd_uniform is not None else self._fwd_cells[pixels])
        left = z * self._left_cells[pixels]
        if plan is None:
            row = (n - fwd).astype(np.intp)
            col = (n / 2.0 - left).astype(np.intp)
            # Truncation is floor here (values > -1); clip the right edge against float32 rounding.
            np.minimum(col, n - 1, out=col)
            row *= n
            row += col
            return row
        (cam_row, cam_col), (c, s) = plan.camera_rc, plan.heading
        h, w = reads.shape
        row = np.floor(cam_row - (fwd * s + left * c)).astype(np.intp)   # window cell of the point
        col = np.floor(cam_col + (fwd * c - left * s)).astype(np.intp)
        inside = (row.view(np.uintp) < h) & (col.view(np.uintp) < w)     # negatives wrap to large
        row *= w
        row += col
        return np.where(inside, np.take(reads, row, mode="clip"), n * n)


def _depth_interval(constraints, min_depth_m: float, max_depth_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel (lo, hi): depth z is a return (min < z < max) satisfying every  lower < z * coef < upper
    iff lo < z < hi."""
    coef0 = constraints[0][0]
    lo = np.full(coef0.shape, float(min_depth_m))
    hi = np.full(coef0.shape, float(max_depth_m))
    with np.errstate(divide="ignore", invalid="ignore"):
        for coef, lower, upper in constraints:
            a, b = lower / coef, upper / coef
            lo = np.where(coef > 0, np.maximum(lo, a), np.where(coef < 0, np.maximum(lo, b), lo))
            hi = np.where(coef > 0, np.minimum(hi, b), np.where(coef < 0, np.minimum(hi, a), hi))
            hi = np.where((coef == 0) & ~((lower < 0) & (upper > 0)), 0.0, hi)  # never satisfied
    return lo.astype(np.float32), hi.astype(np.float32)


def project(depth: np.ndarray, semantic: np.ndarray | None = None, sensor: SensorSpec = SensorSpec(),
            local: LocalMapSpec = LocalMapSpec()) -> np.ndarray:
    """One-off projection (builds a Projector); use a Projector to project many frames."""
    return Projector(sensor, local)(depth, semantic)
