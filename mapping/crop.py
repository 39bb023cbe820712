"""Egocentric crop: a square window of the global maps around the camera, camera heading up.

Crop cell (row, col): row 0 is the farthest ahead, columns grow to the camera's right; the camera
sits at the crop's centre, continuous (size/2, size/2) (the centre of cell (62, 62) for 125).
Nearest neighbour, so bitmask channels keep their bits; cells outside the global map read 0.
"""

import math
from collections.abc import Sequence

import cv2
import numpy as np

from mapping.geometry import DEFAULT_MAP
from mapping.grid import GridSpec

CROP_CELLS = DEFAULT_MAP.crop_cells
"""Side of the egocentric crop (125 x 0.08 m = 10 m, mapping.geometry)."""


def crop_affine(pose: Sequence[float], grid: GridSpec, size: int) -> np.ndarray:
    """2x3 matrix taking crop pixel (x=col, y=row) to the global map pixel (cv2 coordinates)."""
    x_m, y_m, yaw = (float(v) for v in pose)
    cam_row, cam_col = grid.world_to_cell_float(x_m, y_m)
    s, c = math.sin(yaw), math.cos(yaw)
    h = size / 2.0 - 0.5  # crop pixel coordinate of the camera
    # ahead = h - y cells, right = x - h cells; east = ahead*c + right*s, north = ahead*s - right*c.
    return np.array([[s, -c, float(cam_col) - 0.5 + c * h - s * h],
                     [c, s, float(cam_row) - 0.5 - s * h - c * h]], dtype=np.float64)


def egocentric_crop(maps: np.ndarray, grid: GridSpec, pose: Sequence[float], size: int = CROP_CELLS,
                    out: np.ndarray | None = None) -> np.ndarray:
    """(C, size, size) uint8 crop of the (C, rows, cols) global maps around pose = (x_m, y_m, camera_yaw_rad)."""
    if maps.ndim != 3 or maps.shape[1:] != grid.shape or maps.dtype != np.uint8:
        raise ValueError(f"maps: {maps.dtype} {maps.shape}, expected uint8 (C, {grid.rows}, {grid.cols})")
    if out is None:
        out = np.empty((maps.shape[0], size, size), dtype=np.uint8)
    m = crop_affine(pose, grid, size)
    for ch in range(maps.shape[0]):
        cv2.warpAffine(maps[ch], m, (size, size), dst=out[ch], flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out
