"""Ground-truth navigability of a scene: an occupancy raster, inflated by the agent radius,
restricted to the building's interior, with geodesic distances and shortest paths.

Grid convention (this module only): cell (row, col) covers world
x in [origin_x_m + col * res, origin_x_m + (col + 1) * res) and
y in [origin_y_m + row * res, origin_y_m + (row + 1) * res).
So the row index grows with +y (north) and the column index with +x (east); row 0 is the SOUTH
edge. (This is the opposite of an image, whose row 0 is the top.)

Navigable cell: its centre lies farther than the agent radius from every wall/fixture footprint,
it is inside the building (the scene's interior mask, if any), and its 8-connected navigable
component does not touch the grid border (the grid is padded around the scene bounds, so a
component reaching the border is the outside of the building).

Geodesic distance: shortest 8-connected path through navigable cells, step cost res (straight)
or res*sqrt(2) (diagonal), computed with skimage.graph.MCP_Geometric. A diagonal step between two
navigable cells is allowed even when both orthogonal neighbours are blocked; inflation by the agent
radius keeps such corners away from real walls.
"""

import logging
import math
from collections import OrderedDict
from dataclasses import dataclass, field

import cv2
import numpy as np

from activenav.sim.scene import Box, Scene

log = logging.getLogger(__name__)

INTERIOR_MASK_KEY = "interior_mask"
"""Scene.meta key of an optional InteriorMask (set by the LIFULL and ROS-map loaders)."""

_SUBPIXEL_BITS = 4
"""Fixed-point fraction bits used when handing polygon corners to cv2.fillPoly."""

_FIELD_CACHE_SIZE = 32
"""Distance fields kept per NavGrid (float32, one per source cell)."""

_EIGHT = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


@dataclass(frozen=True)
class InteriorMask:
    """Where the inside of the building is, as a raster (same row convention as NavGrid)."""

    resolution_m: float
    """Cell size."""
    origin_x_m: float
    """World x of the lower-left corner of cell (0, 0) (before the rotation by yaw_rad)."""
    origin_y_m: float
    """World y of the lower-left corner of cell (0, 0)."""
    mask: np.ndarray = field(compare=False)
    """bool [rows, cols]; True inside. Row grows with +y of the mask frame."""
    yaw_rad: float = 0.0
    """Rotation of the mask frame about its origin (ROS map origin yaw)."""

    def contains(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Vectorised lookup; points outside the raster are outside the building."""
        dx, dy = np.asarray(x_m) - self.origin_x_m, np.asarray(y_m) - self.origin_y_m
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        u, v = c * dx + s * dy, -s * dx + c * dy
        col = np.floor(u / self.resolution_m).astype(np.int64)
        row = np.floor(v / self.resolution_m).astype(np.int64)
        rows, cols = self.mask.shape
        ok = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        out = np.zeros(np.shape(u), dtype=bool)
        out[ok] = self.mask[row[ok], col[ok]]
        return out


def box_corners(box: Box) -> np.ndarray:
    """(4, 2) world xy corners of a box's footprint, counter-clockwise."""
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) * (box.half_x_m, box.half_y_m)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + (box.cx_m, box.cy_m)


def rasterize_boxes(
    boxes, resolution_m: float, origin_x_m: float, origin_y_m: float, rows: int, cols: int
) -> np.ndarray:
    """bool [rows, cols], True where a cell centre is inside (or the cell is crossed by the outline
    of) one of the boxes' footprints. Thin boxes always mark at least their outline cells."""
    img = np.zeros((rows, cols), dtype=np.uint8)
    polys = []
    for box in boxes:
        corners = box_corners(box)
        # Pixel coordinate u of a cell centre is its column: x = origin + (u + 0.5) * res.
        uv = np.stack(
            [(corners[:, 0] - origin_x_m) / resolution_m - 0.5, (corners[:, 1] - origin_y_m) / resolution_m - 0.5],
            axis=1,
        )
        polys.append(np.round(uv * (1 << _SUBPIXEL_BITS)).astype(np.int32))
    if polys:
        cv2.fillPoly(img, polys, 1, lineType=cv2.LINE_8, shift=_SUBPIXEL_BITS)
    return img.astype(bool)


def rasterize_obstacles(
    scene: Scene, resolution_m: float, origin_x_m: float, origin_y_m: float, rows: int, cols: int
) -> np.ndarray:
    """bool [rows, cols] (row grows with +y), True where a wall or fixture footprint covers the cell
    (no inflation)."""
    return rasterize_boxes(scene.walls + scene.fixtures, resolution_m, origin_x_m, origin_y_m, rows, cols)


@dataclass
class NavGrid:
    """Navigable cells of a scene and geodesic queries on them (see the module docstring for the
    row/col convention: row grows with +y, col with +x, row 0 at origin_y_m)."""

    resolution_m: float
    """Cell size (build_navgrid's default is 0.05 m)."""
    origin_x_m: float
    """World x of the lower-left corner of cell (0, 0)."""
    origin_y_m: float
    """World y of the lower-left corner of cell (0, 0)."""
    navigable: np.ndarray
    """bool [rows, cols]; row grows with +y, col with +x."""
    snap_radius_m: float = 0.3
    """A query point in a non-navigable cell is moved to the nearest navigable cell if one lies within
    this distance (the physical agent may stand closer to a wall than the inflated grid allows);
    farther than this, the point is unreachable."""
    _labels: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)
    _nearest: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)
    _fields: OrderedDict = field(default_factory=OrderedDict, init=False, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.navigable.shape

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, col) of the cell containing a world point (may lie outside the grid)."""
        return (
            int(math.floor((y_m - self.origin_y_m) / self.resolution_m)),
            int(math.floor((x_m - self.origin_x_m) / self.resolution_m)),
        )

    def center_of(self, row: int, col: int) -> tuple[float, float]:
        """World (x, y) of a cell's centre."""
        return (
            self.origin_x_m + (col + 0.5) * self.resolution_m,
            self.origin_y_m + (row + 0.5) * self.resolution_m,
        )

    def _inside(self, row: int, col: int) -> bool:
        rows, cols = self.navigable.shape
        return 0 <= row < rows and 0 <= col < cols

    def is_navigable(self, x_m: float, y_m: float) -> bool:
        row, col = self.cell_of(x_m, y_m)
        return self._inside(row, col) and bool(self.navigable[row, col])

    def component_labels(self) -> np.ndarray:
        """int32 [rows, cols]: 8-connected component label of each navigable cell, 0 elsewhere."""
        if self._labels is None:
            from scipy import ndimage  # imported on use: an input error must not wait for scipy (cli)

            labels, _ = ndimage.label(self.navigable, structure=np.ones((3, 3), dtype=bool))
            self._labels = labels.astype(np.int32)
        return self._labels

    def snap_cell(self, x_m: float, y_m: float) -> tuple[int, int] | None:
        """The navigable cell a query point stands for (its own, or the nearest within
        snap_radius_m), or None."""
        row, col = self.cell_of(x_m, y_m)
        if self._inside(row, col) and self.navigable[row, col]:
            return row, col
        if not self.navigable.any():
            return None
        if self._nearest is None:
            from scipy import ndimage

            _, self._nearest = ndimage.distance_transform_edt(~self.navigable, return_indices=True)
        rows, cols = self.navigable.shape
        rc, cc = min(max(row, 0), rows - 1), min(max(col, 0), cols - 1)
        nr, nc = int(self._nearest[0, rc, cc]), int(self._nearest[1, rc, cc])
        cx, cy = self.center_of(nr, nc)
        if math.hypot(cx - x_m, cy - y_m) > self.snap_radius_m + self.resolution_m:
            return None
        return nr, nc

    def _field_from_cell(self, cell: tuple[int, int]) -> np.ndarray:
        cached = self._fields.get(cell)
        if cached is not None:
            self._fields.move_to_end(cell)
            return cached
        from skimage.graph import MCP_Geometric

        costs = np.where(self.navigable, 1.0, np.inf)
        mcp = MCP_Geometric(costs, fully_connected=True)
        cum, _ = mcp.find_costs([cell])
        dist = (cum * self.resolution_m).astype(np.float32)
        dist[~self.navigable] = np.inf
        dist.setflags(write=False)
        self._fields[cell] = dist
        if len(self._fields) > _FIELD_CACHE_SIZE:
            self._fields.popitem(last=False)
        return dist

    def distance_field_m(self, x_m: float, y_m: float) -> np.ndarray:
        """float32 [rows, cols] read-only: geodesic distance (m) from the (snapped) point to every
        cell centre; inf where unreachable (all inf if the point cannot be snapped). LRU-cached
        per source cell."""
        cell = self.snap_cell(x_m, y_m)
        if cell is None:
            return np.full(self.navigable.shape, np.inf, dtype=np.float32)
        return self._field_from_cell(cell)

    def geodesic_distance_m(self, a_xy, b_xy) -> float:
        """Geodesic distance between the cells of two points; inf if unreachable. Computed from
        b (so many queries toward one goal share one cached field)."""
        a = self.snap_cell(*a_xy)
        if a is None:
            return math.inf
        return float(self.distance_field_m(*b_xy)[a])

    def shortest_path(self, a_xy, b_xy) -> np.ndarray:
        """(N, 2) world xy of cell centres from a's cell to b's cell (N >= 1), following steepest
        descent of the cached distance field from b. Raises ValueError if unreachable."""
        a = self.snap_cell(*a_xy)
        dist = self.distance_field_m(*b_xy)
        if a is None or not math.isfinite(float(dist[a])):
            raise ValueError(f"no navigable path from {tuple(a_xy)} to {tuple(b_xy)}")
        rows, cols = dist.shape
        path = [a]
        row, col = a
        while dist[row, col] > 0.0:
            best, best_rc = math.inf, None
            for dr, dc in _EIGHT:
                r, c = row + dr, col + dc
                if 0 <= r < rows and 0 <= c < cols:
                    v = float(dist[r, c]) + self.resolution_m * math.hypot(dr, dc)
                    if v < best:
                        best, best_rc = v, (r, c)
            row, col = best_rc
            path.append(best_rc)
        return np.array([self.center_of(r, c) for r, c in path], dtype=float)


def build_navgrid(scene: Scene, agent_radius_m: float = 0.1, resolution_m: float = 0.05) -> NavGrid:
    """Rasterise a scene's walls and fixtures, keep cells whose centre is farther than the agent
    radius from every footprint, inside the scene's interior mask (if any) and not connected to the
    grid border."""
    xmin, ymin, xmax, ymax = scene.bounds_m
    boxes = scene.walls + scene.fixtures
    if (xmax <= xmin or ymax <= ymin) and boxes:  # bounds left at their default: use the boxes
        corners = np.concatenate([box_corners(b) for b in boxes])
        xmin, ymin = corners.min(axis=0)
        xmax, ymax = corners.max(axis=0)
    pad_m = 3 * resolution_m + agent_radius_m
    origin_x, origin_y = xmin - pad_m, ymin - pad_m
    cols = int(math.ceil((xmax - xmin + 2 * pad_m) / resolution_m))
    rows = int(math.ceil((ymax - ymin + 2 * pad_m) / resolution_m))
    occupied = rasterize_obstacles(scene, resolution_m, origin_x, origin_y, rows, cols)
    # Distance from a free cell centre to the nearest occupied cell centre, minus half a cell for
    # the distance from that centre to the footprint's edge.
    from scipy import ndimage

    clearance_m = ndimage.distance_transform_edt(~occupied) * resolution_m - 0.5 * resolution_m
    navigable = clearance_m > agent_radius_m
    interior = scene.meta.get(INTERIOR_MASK_KEY)
    if interior is not None:
        xs = origin_x + (np.arange(cols) + 0.5) * resolution_m
        ys = origin_y + (np.arange(rows) + 0.5) * resolution_m
        gx, gy = np.meshgrid(xs, ys)
        navigable &= interior.contains(gx, gy)
    labels, _ = ndimage.label(navigable, structure=np.ones((3, 3), dtype=bool))
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    navigable &= ~np.isin(labels, border[border > 0])
    log.debug("navgrid %s: %dx%d cells, %d navigable", scene.scene_id, rows, cols, int(navigable.sum()))
    return NavGrid(resolution_m, origin_x, origin_y, navigable)
