"""Registration R(M^l, M^g, q): a local map placed into the global map by the camera pose, max-pooled.

The specification (`register_reference`, the supplement's wording): paste the local map at the
centre of a blank global-size map, warp it with cv2.warpAffine (nearest neighbour) by the pose,
aggregate it into the global map (max; bitwise OR for bitmask channels). The global map is
axis-aligned with the world and centred on the first pose (GridSpec), so the pose change q since
the first step is the camera's world pose relative to the map centre.

`register` gives the identical result touching only the window the local map can land in.
Identity holds by construction, whatever arithmetic cv2 uses inside: the affine matrix is
quantised so that its linear part is a multiple of 2^-9 and its offset an odd multiple of 2^-10
(cells). Every source coordinate cv2 computes is then exact in float32, float64 and cv2's own
10-bit fixed point, and never a tie (never k + 1/2), so nearest-neighbour rounding has one answer,
floor(v + 1/2). `register` runs cv2.warpAffine on the window only, with the same matrix
shifted by whole pixels: still exact and tie-free, so each window pixel reads the same local
cell. (Exact in float32 while every partial sum stays below 2^24 / 2^10 = 16384 cells: map
sides up to ~5000 cells.) The cost is a rotation error below 1e-3 rad and a sub-millimetre
shift: far below a cell.

`RegistrationPlan.reads` states the window warp cell by cell (the same cv2 call on an image of
local cell indices): which local cell each window cell copies. `mapping.projection` uses it to
write each point into the local cell that lands on the global cell holding the point (grid-aligned
projection); once computed, apply_registration can gather every channel through it.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache

import cv2
import numpy as np

from mapping.cells import Reduce
from mapping.grid import GridSpec

LINEAR_STEPS = 512
"""The linear part of the affine matrix is quantised to multiples of 1 / LINEAR_STEPS."""
FIXED_ONE = 2 * LINEAR_STEPS
"""Fixed-point scale of source coordinates (offsets are odd multiples of 1 / FIXED_ONE)."""
WINDOW_MARGIN_CELLS = 1
"""Cells added around the local map's transformed bounding box (covers rounding)."""


def paste_offset(grid: GridSpec, size: int) -> tuple[int, int]:
    """(row, col) of local cell (0, 0) when the local map is pasted at the centre of the global map."""
    return (grid.rows - size) // 2, (grid.cols - size) // 2


def pose_affine(pose: Sequence[float], grid: GridSpec, size: int) -> np.ndarray:
    """Quantised 2x3 matrix taking global pixel (x=col, y=row) to the pasted local map's pixel.

    pose = (x_m, y_m, yaw_rad) of the camera. Coordinates are cv2's: pixel i has its centre at i.
    The local map's camera anchor (continuous (size, size/2), heading up) lands on the camera's
    global position, its up direction on the camera heading.
    """
    s, c, tx, ty, _, _ = _affine_terms(pose, grid, size)
    return np.array([[s, c, tx], [-c, s, ty]], dtype=np.float64)


def _affine_terms(pose: Sequence[float], grid: GridSpec, size: int) -> tuple[float, ...]:
    """(s, c, tx, ty) of pose_affine's matrix [[s, c, tx], [-c, s, ty]], and the camera's continuous
    global (row, col)."""
    x_m, y_m, yaw = (float(v) for v in pose)
    if not (math.isfinite(x_m) and math.isfinite(y_m) and math.isfinite(yaw)):
        raise ValueError(f"pose {tuple(pose)}: not finite")
    cam_row, cam_col = grid.point_to_cell_float(x_m, y_m)
    xc, yc = cam_col - 0.5, cam_row - 0.5
    r_off, c_off = paste_offset(grid, size)
    s = round(math.sin(yaw) * LINEAR_STEPS) / LINEAR_STEPS
    c = round(math.cos(yaw) * LINEAR_STEPS) / LINEAR_STEPS
    tx = size / 2.0 + c_off - 0.5 - s * xc - c * yc
    ty = size + r_off - 0.5 + c * xc - s * yc
    return s, c, _odd_fixed(tx), _odd_fixed(ty), cam_row, cam_col


def _odd_fixed(v: float) -> float:
    """v moved to the nearest odd multiple of 1 / FIXED_ONE below it plus half a step (|error| <= 1/FIXED_ONE)."""
    return (2 * math.floor(v * LINEAR_STEPS) + 1) / FIXED_ONE


def _reduces(reduce: Sequence[Reduce] | None, channels: int) -> tuple[Reduce, ...]:
    out = tuple(reduce) if reduce is not None else (Reduce.MAX,) * channels
    if len(out) != channels:
        raise ValueError(f"reduce: {len(out)} entries for {channels} channels")
    return out


def _check(local: np.ndarray, global_: np.ndarray, grid: GridSpec) -> None:
    if local.ndim != 3 or local.shape[1] != local.shape[2] or local.dtype != np.uint8:
        raise ValueError(f"local map: {local.dtype} {local.shape}, expected uint8 (C, n, n)")
    if global_.shape != (local.shape[0], *grid.shape) or global_.dtype != np.uint8:
        raise ValueError(f"global map: {global_.dtype} {global_.shape}, expected uint8 {(local.shape[0], *grid.shape)}")


def combine(dst: np.ndarray, src: np.ndarray, how: Reduce) -> None:
    """dst <- max(dst, src) or dst | src, in place (dst may be a window view of a bigger map)."""
    if how is Reduce.MAX:
        np.maximum(dst, src, out=dst)
    else:
        np.bitwise_or(dst, src, out=dst)


def register_reference(local: np.ndarray, global_: np.ndarray, pose: Sequence[float], grid: GridSpec,
                       reduce: Sequence[Reduce] | None = None) -> np.ndarray:
    """The specification: a new global map = global_ aggregated with the full-size warped local map.

    local (C, n, n) uint8, global_ (C, rows, cols) uint8, reduce: per channel (default all MAX).
    """
    _check(local, global_, grid)
    n = local.shape[1]
    if grid.rows < n or grid.cols < n:
        raise ValueError(f"grid {grid.shape} smaller than the local map ({n})")
    r_off, c_off = paste_offset(grid, n)
    m = pose_affine(pose, grid, n)
    out = global_.copy()
    for ch, how in enumerate(_reduces(reduce, local.shape[0])):
        blank = np.zeros(grid.shape, dtype=np.uint8)
        blank[r_off:r_off + n, c_off:c_off + n] = local[ch]
        warped = cv2.warpAffine(blank, m, (grid.cols, grid.rows), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        combine(out[ch], warped, how)
    return out


@dataclass(frozen=True)
class RegistrationPlan:
    """Where one local map of a given size lands in the global map for one pose."""

    rows: slice
    """Global rows of the window (empty when the local map falls outside the map)."""
    cols: slice
    """Global columns of the window."""
    affine: np.ndarray
    """2x3 matrix: window pixel -> local map pixel (cv2 coordinates; off the map reads 0)."""
    size: int
    """Side of the local map."""
    camera_rc: tuple[float, float] = (0.0, 0.0)
    """The camera in continuous window coordinates (row, col): cell (r, c) spans [r, r+1) x [c, c+1)."""
    heading: tuple[float, float] = (1.0, 0.0)
    """(cos, sin) of the camera yaw, unquantised: the geometry the warp approximates."""

    @property
    def empty(self) -> bool:
        return self.rows.stop <= self.rows.start or self.cols.stop <= self.cols.start

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the window."""
        return (max(0, self.rows.stop - self.rows.start), max(0, self.cols.stop - self.cols.start))

    @cached_property
    def reads(self) -> np.ndarray:
        """(rows, cols) intp over the window: the flat local index (row * size + col) of the local
        cell the warp copies into each window cell, size * size where it copies the blank.

        cv2.warpAffine of an image of cell indices: nearest neighbour samples the same positions
        whatever the pixel type.
        """
        n = self.size
        if n * n >= 1 << 16:
            raise ValueError(f"local map side {n} > 255: cell indices must fit uint16")
        h, w = self.shape
        if self.empty:
            return np.zeros((h, w), dtype=np.intp)
        reads = cv2.warpAffine(_cell_indices(n), self.affine, (w, h), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=n * n)
        return reads.astype(np.intp)


def plan_registration(pose: Sequence[float], grid: GridSpec, size: int) -> RegistrationPlan:
    """The window of the global map a size x size local map can reach at this pose, and its warp.

    The window's warp is the global warp shifted by whole pixels, so it stays exact and tie-free:
    every window pixel reads the same local cell as in register_reference; cv2's constant border (0)
    stands for the blank map around the pasted local map.
    """
    s, c, tx, ty, cam_row, cam_col = _affine_terms(pose, grid, size)
    r_off, c_off = paste_offset(grid, size)
    # Local map corners -> global pixels through the inverse of [[s, c], [-c, s]].
    det = s * s + c * c
    xs, ys = [], []
    for u in (c_off - 0.5 - tx, c_off + size - 0.5 - tx):
        for v in (r_off - 0.5 - ty, r_off + size - 0.5 - ty):
            xs.append((s * u - c * v) / det)
            ys.append((c * u + s * v) / det)
    c0 = max(0, math.floor(min(xs)) - WINDOW_MARGIN_CELLS)
    c1 = max(c0, min(grid.cols, math.ceil(max(xs)) + WINDOW_MARGIN_CELLS + 1))
    r0 = max(0, math.floor(min(ys)) - WINDOW_MARGIN_CELLS)
    r1 = max(r0, min(grid.rows, math.ceil(max(ys)) + WINDOW_MARGIN_CELLS + 1))
    window = np.array([[s, c, tx + s * c0 + c * r0 - c_off],
                       [-c, s, ty - c * c0 + s * r0 - r_off]], dtype=np.float64)
    yaw = float(pose[2])
    return RegistrationPlan(slice(r0, r1), slice(c0, c1), window, size, (cam_row - r0, cam_col - c0),
                            (math.cos(yaw), math.sin(yaw)))


@lru_cache(maxsize=4)
def _cell_indices(size: int) -> np.ndarray:
    """(size, size) uint16 image whose cell (r, c) holds its flat index r * size + c (read-only)."""
    out = np.arange(size * size, dtype=np.uint16).reshape(size, size)
    out.flags.writeable = False
    return out


def apply_registration(plan: RegistrationPlan, local: np.ndarray, global_: np.ndarray,
                       reduce: Sequence[Reduce] | None = None, channels: Sequence[int] | None = None,
                       reads: np.ndarray | None = None) -> None:
    """Aggregate local (C, n, n) into global_ in place through a plan.

    channels: the global channels receiving local's channels (default 0..C-1); reduce: per local channel.
    reads: plan.reads where already computed (Mapper.update has it from the projection): one gather of
    every channel through it instead of one cv2.warpAffine per channel (the same reads).
    """
    n = plan.size
    if local.ndim != 3 or local.shape[1:] != (n, n) or local.dtype != np.uint8:
        raise ValueError(f"local map: {local.dtype} {local.shape}, expected uint8 (C, {n}, {n})")
    k = local.shape[0]
    targets = tuple(channels) if channels is not None else tuple(range(k))
    if len(targets) != k:
        raise ValueError(f"channels: {len(targets)} entries for {k} local channels")
    if plan.empty:
        return
    h, w = plan.shape
    if reads is not None:
        if reads.shape != (h, w):
            raise ValueError(f"reads: shape {reads.shape}, expected the window's {(h, w)}")
        padded = np.zeros((k, n * n + 1), dtype=np.uint8)   # index n * n: the blank around the local map
        padded[:, :n * n] = local.reshape(k, n * n)
        gathered = np.take(padded, reads, axis=1)
    warped = np.empty((h, w), dtype=np.uint8)
    for i, (ch, how) in enumerate(zip(targets, _reduces(reduce, k))):
        if reads is None:
            cv2.warpAffine(local[i], plan.affine, (w, h), dst=warped, flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        combine(global_[ch, plan.rows, plan.cols], warped if reads is None else gathered[i], how)


def register(local: np.ndarray, global_: np.ndarray, pose: Sequence[float], grid: GridSpec,
             reduce: Sequence[Reduce] | None = None) -> RegistrationPlan:
    """In place, the same global map as register_reference; touches only the plan's window (returned)."""
    _check(local, global_, grid)
    plan = plan_registration(pose, grid, local.shape[1])
    apply_registration(plan, local, global_, reduce)
    return plan
