"""Grid geometry: the one place that converts between world metres and map cells.

Cell convention (used by every map in `mapping` and `planners`):
- a map is an array indexed [row, col];
- columns grow with world +x (east), rows grow with world -y (south), so a map drawn as an
  image has north up;
- `centre_xy_m` is the world point at the shared corner of cells (H//2 - 1, W//2 - 1) and
  (H//2, W//2); the cell holding a world point p is
  col = floor((p.x - centre.x) / res) + W//2, row = floor((centre.y - p.y) / res) + H//2.
"""

import math
from dataclasses import dataclass

import numpy as np

from mapping.geometry import DEFAULT_MAP


def wrap_angle(angle_rad: float) -> float:
    """Angle wrapped to (-pi, pi] (the one angle convention of mapping, planners and activenav)."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)  # in [-pi, pi]
    return math.pi if wrapped <= -math.pi else wrapped


@dataclass(frozen=True)
class GridSpec:
    resolution_m: float = DEFAULT_MAP.resolution_m
    """Side of one square cell."""
    rows: int = DEFAULT_MAP.global_cells
    """Number of rows (map height)."""
    cols: int = DEFAULT_MAP.global_cells
    """Number of columns (map width)."""
    centre_x_m: float = 0.0
    """World x of the map centre (the agent's start position for a global map)."""
    centre_y_m: float = 0.0
    """World y of the map centre."""

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    def world_to_cell(self, x_m, y_m):
        """World point(s) -> integer (row, col) of the containing cell (may lie outside the map)."""
        col = np.floor((np.asarray(x_m) - self.centre_x_m) / self.resolution_m).astype(np.int64)
        row = np.floor((self.centre_y_m - np.asarray(y_m)) / self.resolution_m).astype(np.int64)
        return row + self.rows // 2, col + self.cols // 2

    def world_to_cell_float(self, x_m, y_m):
        """World point(s) -> continuous (row, col), where cell (r, c) spans [r, r+1) x [c, c+1)."""
        col = (np.asarray(x_m, dtype=np.float64) - self.centre_x_m) / self.resolution_m
        row = (self.centre_y_m - np.asarray(y_m, dtype=np.float64)) / self.resolution_m
        return row + self.rows // 2, col + self.cols // 2

    def cell_to_world(self, row, col):
        """Integer (row, col) -> world (x, y) of the cell centre."""
        x = (np.asarray(col, dtype=np.float64) - self.cols // 2 + 0.5) * self.resolution_m + self.centre_x_m
        y = self.centre_y_m - (np.asarray(row, dtype=np.float64) - self.rows // 2 + 0.5) * self.resolution_m
        return x, y

    def contains(self, row, col):
        """Whether (row, col) index a cell of the map."""
        row, col = np.asarray(row), np.asarray(col)
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)

    def point_to_cell_float(self, x_m: float, y_m: float) -> tuple[float, float]:
        """One world point -> continuous (row, col) as Python floats (world_to_cell_float without numpy overhead)."""
        return ((self.centre_y_m - y_m) / self.resolution_m + self.rows // 2,
                (x_m - self.centre_x_m) / self.resolution_m + self.cols // 2)
