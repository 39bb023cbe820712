"""Costmap: an obstacle grid turned into per-cell traversal costs, cropped to the region that matters.

Cost values follow nav2's `nav2_costmap_2d/cost_values.hpp`: FREE_SPACE 0, graded costs 1..252 near
obstacles, INSCRIBED 253 (the body centred here would touch an obstacle), LETHAL 254 (an obstacle
cell), NO_INFORMATION 255 (unexplored). Whether NO_INFORMATION may be crossed is a property of
the costmap (`unknown_is_free`): True for optimistic exploration planning, False on a finished map.

Only the bounding box of the known cells (plus a margin, plus any cells the caller asks to keep)
is built and searched, so a planning call costs what the explored area costs, not the 3000x3000
global map. On a map where every cell is known (the oracle's true map: obstacles all around the
floor) that box is the whole map, so such a caller names the box that matters itself (`bounds`).
`Costmap.offset` maps crop cells back to the full map: full = crop + offset.
"""

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from mapping.geometry import cells_of

FREE_SPACE = 0
"""Traversable, farther than the inflation radius from any obstacle."""
MAX_NON_OBSTACLE = 252
"""Highest graded proximity cost (just outside the inscribed radius)."""
INSCRIBED = 253
"""The robot disc centred in this cell would overlap an obstacle cell: impassable."""
LETHAL = 254
"""An obstacle cell (mapped, or marked by a collision): impassable."""
NO_INFORMATION = 255
"""Unexplored: passable only when the costmap was built with `unknown_is_free`."""


@dataclass(frozen=True)
class CostmapConfig:
    robot_radius_m: float = 0.1
    """Body radius (Habitat cylinder). A cell is INSCRIBED when its centre lies within
    robot_radius_m + resolution/2 of an obstacle cell centre (the disc may touch that cell)."""
    inflation_radius_m: float = 0.3
    """Cells closer than this to an obstacle get a graded cost (nav2 inflation layer)."""
    cost_scaling_per_m: float = 10.0
    """nav2 cost_scaling_factor: cost = 252 * exp(-k * (d - inscribed_radius))."""
    proximity_weight: float = 1.0
    """Step weight added at cost 252 (weight = 1 + proximity_weight * cost / 252); 0 gives plain
    shortest paths."""
    unknown_is_free: bool = True
    """Unexplored cells are crossable (optimistic exploration) or blocked (known map only)."""
    unknown_weight: float = 1.0
    """When `unknown_is_free`: the step weight of an unexplored cell is multiplied by this. 1 treats
    unseen space as free space; above 1 a path prefers space the camera has seen, and crosses
    unseen cells only where that saves enough length (the costs stay >= 1, so A*'s distance
    heuristic stays admissible). Path costs are then no longer lengths in cells: a caller that
    thresholds a cost as a distance (a recovery radius, FBE's utility radius) reaches less far
    through unseen space."""
    margin_m: float = 1.6
    """Margin added around the known bounding box so paths may skirt its edge and enter unknown space."""

    def __post_init__(self):
        if not (np.isfinite(self.unknown_weight) and self.unknown_weight >= 1.0):
            raise ValueError(f"unknown_weight must be a finite number >= 1, got {self.unknown_weight}")


@dataclass
class Costmap:
    """A cropped costmap. `cost` is uint8 with the constants above; `weights` is the float32 step
    weight of entering each cell (>= 1, inf where impassable)."""

    cost: np.ndarray
    weights: np.ndarray
    offset: tuple[int, int]
    """(row, col) of crop cell (0, 0) in the full map."""
    full_shape: tuple[int, int]
    unknown_is_free: bool
    resolution_m: float
    """Side of one cell (settings in metres become cells with it: `mapping.geometry.cells_of`)."""

    @property
    def shape(self) -> tuple[int, int]:
        return self.cost.shape

    def to_local(self, cells) -> np.ndarray:
        """Full-map (row, col) cell(s) -> crop cell(s) (int64, may fall outside the crop)."""
        return np.asarray(cells, dtype=np.int64) - np.asarray(self.offset, dtype=np.int64)

    def to_full(self, cells) -> np.ndarray:
        """Crop cell(s) -> full-map cell(s)."""
        return np.asarray(cells, dtype=np.int64) + np.asarray(self.offset, dtype=np.int64)

    def contains(self, cells) -> np.ndarray:
        """Whether full-map cell(s) lie inside the crop."""
        local = self.to_local(cells)
        return (
            (local[..., 0] >= 0)
            & (local[..., 0] < self.shape[0])
            & (local[..., 1] >= 0)
            & (local[..., 1] < self.shape[1])
        )

    def passable(self, cells) -> np.ndarray:
        """Whether full-map cell(s) can be entered (inside the crop and finite weight)."""
        local = self.to_local(cells)
        rows, cols = local[..., 0], local[..., 1]
        inside = (rows >= 0) & (rows < self.shape[0]) & (cols >= 0) & (cols < self.shape[1])
        return inside & np.isfinite(self.weights[np.where(inside, rows, 0), np.where(inside, cols, 0)])

    def crop(self, full_array: np.ndarray) -> np.ndarray:
        """The part of a full-map-shaped array covered by this costmap (a view)."""
        r0, c0 = self.offset
        return full_array[r0 : r0 + self.shape[0], c0 : c0 + self.shape[1]]


def known_bbox(*known: np.ndarray | None, include=None) -> tuple[int, int, int, int] | None:
    """Inclusive (r0, c0, r1, c1) bounding box of the True cells of the `known` arrays (None
    skipped) and of the (row, col) cells in `include`; None when all are empty. Scans rows
    first, then only the occupied row band, and builds no full-size temporary."""
    boxes = []
    for a in known:
        if a is None:
            continue
        rows = np.flatnonzero(a.any(axis=1))
        if rows.size:
            cols = np.flatnonzero(a[rows[0] : rows[-1] + 1].any(axis=0))
            boxes.append((int(rows[0]), int(cols[0]), int(rows[-1]), int(cols[-1])))
    if include is not None:
        pts = np.asarray(include, dtype=np.int64).reshape(-1, 2)
        if pts.size:
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            boxes.append((int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])))
    if len(boxes) <= 1:
        return boxes[0] if boxes else None
    return min(b[0] for b in boxes), min(b[1] for b in boxes), max(b[2] for b in boxes), max(b[3] for b in boxes)


def build_costmap(
    obstacle: np.ndarray,
    explored: np.ndarray | None,
    resolution_m: float,
    config: CostmapConfig = CostmapConfig(),
    collision: np.ndarray | None = None,
    include=None,
    bounds: tuple[int, int, int, int] | None = None,
) -> Costmap:
    """Costmap of the known region of a map.

    obstacle: bool (H, W), True where occupied. explored: bool (H, W), True where observed (free
    or occupied); None means everything is known (a ground-truth map). collision: optional bool
    (H, W) of cells found blocked by bumping into them, merged as obstacles. include: (row, col)
    cells (e.g. start and goal) that must lie inside the crop.

    bounds: optional (r0, c0, r1, c1) box (exclusive ends) that the crop is clipped to and outside
    which no map is read: for a caller that knows every cell outside it, and the two rows and
    columns inside its edge, are obstacles (the oracle's true map around the floor). The costs
    inside it are then the whole map's: a step of the 5x5 chamfer mask spans at most two cells,
    so the obstacle ring lies between every inside cell and every obstacle outside.
    """
    full_shape = obstacle.shape
    a0, b0, a1, b1 = bounds if bounds is not None else (0, 0, *full_shape)
    if explored is None:
        box = (a0, b0, a1 - 1, b1 - 1)
    else:
        window = [None if a is None else a[a0:a1, b0:b1] for a in (explored, obstacle, collision)]
        inside = None if include is None else np.asarray(include, dtype=np.int64).reshape(-1, 2) - (a0, b0)
        box = known_bbox(*window, include=inside)
        box = None if box is None else (box[0] + a0, box[1] + b0, box[2] + a0, box[3] + b0)
    if box is None:
        box = (full_shape[0] // 2, full_shape[1] // 2) * 2
    m = cells_of(config.margin_m, resolution_m)
    r0, c0 = max(box[0] - m, a0), max(box[1] - m, b0)
    r1, c1 = min(box[2] + m + 1, a1), min(box[3] + m + 1, b1)
    occ = obstacle[r0:r1, c0:c1].astype(bool)
    if collision is not None:
        occ = occ | collision[r0:r1, c0:c1]
    unknown = None if explored is None else ~(explored[r0:r1, c0:c1] | occ)
    cost, weights = cost_layers(occ, unknown, resolution_m, config)
    return Costmap(cost, weights, (r0, c0), full_shape, config.unknown_is_free, resolution_m)


def cost_layers(occ: np.ndarray, unknown: np.ndarray | None, resolution_m: float,
                config: CostmapConfig) -> tuple[np.ndarray, np.ndarray]:
    """(cost uint8, weights float32) of a region from its obstacle cells `occ` and unexplored
    cells `unknown` (None: all known): `obstacle_costs`, then `mark_unknown`."""
    return mark_unknown(obstacle_costs(occ, resolution_m, config), unknown, config)


def obstacle_costs(occ: np.ndarray, resolution_m: float, config: CostmapConfig) -> np.ndarray:
    """uint8 costs of a region from its obstacle cells `occ` alone (FREE_SPACE..MAX_NON_OBSTACLE,
    INSCRIBED, LETHAL; no NO_INFORMATION). Only obstacles inside the region count, so a caller
    that updates a window of a larger map passes the window grown by `inflation_pad_cells(...)`
    and keeps the inner part (distances below the inflation radius come out the same)."""
    # Distance (cells) from each cell centre to the nearest obstacle cell centre; the 5x5 chamfer
    # mask is within 2% of Euclidean and ~2x faster than cv2's exact transform on these crops.
    cost = np.zeros(occ.shape, dtype=np.uint8)
    if not occ.any():
        return cost
    dist = cv2.distanceTransform((~occ).view(np.uint8), cv2.DIST_L2, 5)
    inscribed = (config.robot_radius_m + 0.5 * resolution_m) / resolution_m
    inflation = config.inflation_radius_m / resolution_m
    near = (dist < inflation) & (dist >= inscribed)
    graded = MAX_NON_OBSTACLE * np.exp(-config.cost_scaling_per_m * resolution_m * (dist[near] - inscribed))
    cost[near] = np.clip(np.rint(graded), FREE_SPACE, MAX_NON_OBSTACLE).astype(np.uint8)
    cost[dist < inscribed] = INSCRIBED
    cost[occ] = LETHAL
    return cost


def mark_unknown(graded: np.ndarray, unknown: np.ndarray | None,
                 config: CostmapConfig) -> tuple[np.ndarray, np.ndarray]:
    """(cost, weights) from `obstacle_costs` and the unexplored cells `unknown` (None: all known):
    the step weight of a cell is 1 + proximity_weight * cost / 252 of its obstacle cost (so an
    unexplored cell near an obstacle keeps its proximity weight), inf from INSCRIBED up; on
    unexplored cells inf unless `unknown_is_free`, else times `unknown_weight`; unexplored cells
    below INSCRIBED read NO_INFORMATION. Elementwise: any window of a region gives that window of the region's."""
    weights = _weight_table(config.proximity_weight)[graded]
    if unknown is None:
        return graded.copy(), weights
    cost = np.where(unknown & (graded < INSCRIBED), np.uint8(NO_INFORMATION), graded)
    if not config.unknown_is_free:
        weights[unknown] = np.inf
    elif config.unknown_weight != 1.0:
        weights[unknown] *= np.float32(config.unknown_weight)
    return cost, weights


@lru_cache(maxsize=8)
def _weight_table(proximity_weight: float) -> np.ndarray:
    """float32 step weight of each uint8 cost (read-only)."""
    table = (1.0 + (proximity_weight / MAX_NON_OBSTACLE) * np.arange(256, dtype=np.uint8)).astype(np.float32)
    table[INSCRIBED:] = np.inf
    table.flags.writeable = False
    return table


def inflation_pad_cells(resolution_m: float, config: CostmapConfig) -> int:
    """Cells around a changed window whose costs may change with it (and the extra ring of
    source cells their distances need): the inflation radius, rounded up, plus two. The
    chamfer distance of a cell to an obstacle is realised by a path inside their bounding box,
    so obstacles farther than this cannot change a cost below the inflation radius."""
    return int(np.ceil(max(config.inflation_radius_m, config.robot_radius_m + resolution_m) / resolution_m)) + 2


def passability_costmap(occ: np.ndarray, resolution_m: float, config: CostmapConfig, offset=(0, 0),
                        full_shape=None) -> Costmap:
    """`build_costmap` of a window that is its own known region, for plain shortest paths:
    with proximity_weight 0 and unknown cells free, the weights are 1 on passable cells and inf
    on the others, and a cell is impassable when its distance to an obstacle cell is below the
    inscribed radius. That set is the dilation of `occ` by the cells whose chamfer distance
    from a single obstacle is below the inscribed radius (the chamfer distance to a set is the
    minimum over its cells of a translation-invariant metric), computed by the same
    cv2.distanceTransform on a small image: the same costmap without the full distance
    transform. The costs are LETHAL, INSCRIBED or FREE_SPACE (no unknown marks: with unknown
    cells free at weight 1 they change no search)."""
    if config.proximity_weight != 0 or not config.unknown_is_free or config.unknown_weight != 1.0:
        raise ValueError("passability_costmap needs proximity_weight 0, unknown_is_free and unknown_weight 1")
    inscribed = (config.robot_radius_m + 0.5 * resolution_m) / resolution_m
    cost = np.where(occ, np.uint8(LETHAL), np.uint8(FREE_SPACE))
    blocked = cv2.dilate(occ.view(np.uint8), _inscribed_element(inscribed)) != 0
    cost[blocked & ~occ] = INSCRIBED
    weights = np.where(blocked, np.float32(np.inf), np.float32(1.0))
    return Costmap(cost, weights, tuple(offset), tuple(full_shape) if full_shape is not None else occ.shape, True,
                   resolution_m)


def _inscribed_element(inscribed_cells: float) -> np.ndarray:
    """uint8 structuring element: offsets whose cv2 chamfer (5x5 mask) distance is below the radius."""
    half = int(np.ceil(inscribed_cells)) + 1
    image = np.ones((2 * half + 1, 2 * half + 1), np.uint8)
    image[half, half] = 0
    return (cv2.distanceTransform(image, cv2.DIST_L2, 5) < inscribed_cells).astype(np.uint8)
