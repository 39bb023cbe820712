"""ROS map_server occupancy maps (yaml + PGM/PNG) as Scenes.

Cells: occupancy p = (255 - v) / 255 (negate 0) or v / 255 (negate 1); p > occupied_thresh is
occupied, p < free_thresh is free, anything else unknown. Image row 0 is the top of the map:
cell (row, col) has its centre at x = origin_x + (col + 0.5) * res,
y = origin_y + (H - 1 - row + 0.5) * res (then rotated by the origin yaw about the origin).

Cleaning (SLAM maps have lidar streaks of "free" reaching into unknown space, and speckle):
1. unknown (not occupied) holes inside free space smaller than RosMapConfig.max_hole_m2 become free (missed
   returns on a room floor);
2. the free mask is opened with a square of half-width opening_radius_m, erasing streaks (any
   direction) narrower than about twice that (doors, ~0.8 m, survive). A square rather than a
   disk keeps the corners of rectangular rooms; a disk would round them off;
3. free components smaller than min_component_m2 are dropped.
Walls: every cell outside the kept free space that is 8-adjacent to it (occupied cells, the
unknown boundary, the stubs of erased streaks), so the free space is closed on all sides and the
agent can neither walk nor see into unknown space. Occupied cells not touching the kept free space
(the inside of thick walls, returns scattered in unknown space) are hidden behind that ring and
dropped, which keeps the box count down (willow: about 3.2k boxes; benchmarks/bench_scenes.py
reports the figure). Runs of wall cells along a row are merged,
then identical runs in consecutive rows, into boxes of full wall height. The kept free space is
the scene's InteriorMask (Scene.meta["interior_mask"]): unknown courtyards enclosed by walls are
not navigable.
"""

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from activenav.errors import SceneFormatError
from activenav.sim.config import WorldConfig
from activenav.sim.navgrid import INTERIOR_MASK_KEY, InteriorMask
from activenav.sim.scene import MAX_EXTENT_M, Box, Scene

log = logging.getLogger(__name__)

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class RosMapConfig:
    max_hole_m2: float = 0.1
    """Unknown blobs fully inside free space up to this area are treated as free."""
    opening_radius_m: float = 0.2
    """Half-width of the square the free mask is opened with (erases lidar streaks)."""
    min_component_m2: float = 4.0
    """Free components smaller than this after opening are dropped."""


def _number(path: Path, meta: dict, key: str) -> float:
    value = meta[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SceneFormatError(path, f"key '{key}' must be a number, got {value!r}")
    return float(value)


def _read_yaml(path: Path) -> dict:
    try:
        meta = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError) as err:
        raise SceneFormatError(path, f"cannot read map yaml ({err.__class__.__name__})") from None
    except yaml.YAMLError as err:
        line = getattr(getattr(err, "problem_mark", None), "line", None)
        where = f" at line {line + 1}" if line is not None else ""
        raise SceneFormatError(path, f"invalid yaml{where}") from None
    if not isinstance(meta, dict):
        raise SceneFormatError(path, "map yaml must be a mapping")
    for key in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"):
        if key not in meta:
            raise SceneFormatError(path, f"missing key '{key}'")
    if not isinstance(meta["image"], str) or not meta["image"]:
        raise SceneFormatError(path, f"key 'image' must be a file name, got {meta['image']!r}")
    origin = meta["origin"]
    if not isinstance(origin, list) or len(origin) != 3 or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in origin
    ):
        raise SceneFormatError(path, f"key 'origin' must be [x, y, yaw], got {origin!r}")
    if meta["negate"] not in (0, 1) or isinstance(meta["negate"], (bool, float)):
        raise SceneFormatError(path, f"key 'negate' must be 0 or 1, got {meta['negate']!r}")
    res = _number(path, meta, "resolution")
    occ, free = _number(path, meta, "occupied_thresh"), _number(path, meta, "free_thresh")
    if not MIN_RESOLUTION_M <= res <= MAX_RESOLUTION_M:
        raise SceneFormatError(path, f"key 'resolution' must be in [{MIN_RESOLUTION_M}, {MAX_RESOLUTION_M}] m per "
                                     f"pixel, got {res}")
    if not 0.0 <= free <= occ <= 1.0:
        raise SceneFormatError(path, f"need 0 <= free_thresh <= occupied_thresh <= 1, got {free}, {occ}")
    return {"image": meta["image"], "resolution": res, "origin": [float(v) for v in origin],
            "negate": int(meta["negate"]), "occupied_thresh": occ, "free_thresh": free}


MIN_RESOLUTION_M = 0.005
"""Finest map resolution accepted (map_server maps are 0.01-0.1 m per pixel)."""
MAX_RESOLUTION_M = 1.0
"""Coarsest: a pixel larger than a metre cannot show a door."""
MAX_IMAGE_PIXELS = 64_000_000
"""Largest image decoded (8000 x 8000 px; willow is 540 x 587): bounds the memory of a load."""


def _image_size(yaml_path: Path, image_path: Path) -> tuple[int, int]:
    """(width, height) in pixels from the image header, without decoding the pixels."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(image_path) as im:
            return im.size
    except Image.DecompressionBombError:
        raise SceneFormatError(yaml_path, f"image '{image_path}' has more than {MAX_IMAGE_PIXELS} pixels") from None
    except (OSError, UnidentifiedImageError):
        raise SceneFormatError(yaml_path, f"cannot decode image '{image_path}'") from None


def _read_image(yaml_path: Path, image_path: Path, resolution_m: float) -> np.ndarray:
    if not image_path.is_file():
        raise SceneFormatError(yaml_path, f"image file '{image_path}' not found")
    width, height = _image_size(yaml_path, image_path)
    if width * height > MAX_IMAGE_PIXELS:
        raise SceneFormatError(yaml_path, f"image '{image_path}' is {width} x {height} px; at most "
                                          f"{MAX_IMAGE_PIXELS} pixels are decoded")
    if max(width, height) * resolution_m > MAX_EXTENT_M:
        raise SceneFormatError(yaml_path, f"image {width} x {height} px at {resolution_m} m per pixel spans "
                                          f"{width * resolution_m:.0f} x {height * resolution_m:.0f} m; at most "
                                          f"{MAX_EXTENT_M:.0f} m a side (the agent's map) is supported")
    img = cv2.imread(str(image_path), cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise SceneFormatError(yaml_path, f"cannot decode image '{image_path}'")
    if img.dtype == np.uint16:
        img = img / 257.0
    if img.ndim == 3:
        img = img[:, :, :3].mean(axis=2)  # colour (and alpha) images: mean of the colour channels
    return img.astype(np.float64)


def classify(meta: dict, img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(occupied, free) bool masks in image layout (row 0 at the top)."""
    p = img / 255.0 if meta["negate"] else (255.0 - img) / 255.0
    return p > meta["occupied_thresh"], p < meta["free_thresh"]


def clean_free(occupied: np.ndarray, free: np.ndarray, res: float, cfg: RosMapConfig) -> np.ndarray:
    """Free mask after hole filling, streak opening and small-component removal (module doc)."""
    from scipy import ndimage  # on use: input errors need no scipy (activenav.app.cli)

    holes = ~free & ~occupied
    labels, n = ndimage.label(holes)
    if n:
        sizes = np.bincount(labels.ravel())
        border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        small = sizes * res * res <= cfg.max_hole_m2
        small[border] = False
        small[0] = False
        free = free | small[labels]
    r = int(round(cfg.opening_radius_m / res))
    if r > 0:
        free = ndimage.binary_opening(free, structure=np.ones((2 * r + 1, 2 * r + 1), dtype=bool))
    labels, n = ndimage.label(free, structure=_EIGHT)
    if n:
        keep = np.bincount(labels.ravel()) * res * res >= cfg.min_component_m2
        keep[0] = False
        free = keep[labels]
    return free


def merge_runs(cells: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover True cells with rectangles (row0, col0, row1, col1), inclusive: runs along each row,
    then a run extended down while the next row holds the identical run."""
    rects: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}  # (col0, col1) -> first row
    for row in range(cells.shape[0] + 1):
        runs = set()
        if row < cells.shape[0]:
            line = np.concatenate([[False], cells[row], [False]]).astype(np.int8)
            d = np.diff(line)
            runs = set(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()))
        for run in list(open_runs):
            if run not in runs:
                rects.append((open_runs.pop(run), run[0], row - 1, run[1]))
        for run in runs:
            open_runs.setdefault(run, row)
    return rects


def load_rosmap(yaml_path: str | Path, world: WorldConfig = WorldConfig(), cfg: RosMapConfig = RosMapConfig(),
                scene_id: str | None = None) -> Scene:
    """Load a map_server map as wall boxes around its cleaned free space (see the module doc)."""
    from scipy import ndimage  # on use: input errors need no scipy (activenav.app.cli)

    yaml_path = Path(yaml_path)
    meta = _read_yaml(yaml_path)
    image_path = Path(meta["image"])
    if not image_path.is_absolute():
        image_path = yaml_path.parent / image_path
    img = _read_image(yaml_path, image_path, meta["resolution"])
    res = meta["resolution"]
    ox, oy, yaw = meta["origin"]
    occupied, free = classify(meta, img)
    kept = clean_free(occupied, free, res, cfg)
    if not kept.any():
        raise SceneFormatError(yaml_path, "no free space (after removing streaks and specks)")
    walls_mask = ndimage.binary_dilation(kept, structure=_EIGHT) & ~kept
    h = img.shape[0]
    c, s = math.cos(yaw), math.sin(yaw)
    boxes = []
    for r0, c0, r1, c1 in merge_runs(walls_mask):
        # Local map-frame centre (before yaw); image row r spans y in [(h-1-r)*res, (h-r)*res).
        lx, ly = (c0 + c1 + 1) / 2 * res, (h - (r0 + r1 + 1) / 2) * res
        boxes.append(Box(ox + c * lx - s * ly, oy + s * lx + c * ly, (c1 - c0 + 1) * res / 2,
                         (r1 - r0 + 1) * res / 2, world.wall_height_m, yaw))
    corners = np.array([[0, 0], [img.shape[1], 0], [0, h], [img.shape[1], h]], dtype=float) * res
    world_corners = corners @ np.array([[c, s], [-s, c]]) + (ox, oy)
    bounds = (float(world_corners[:, 0].min()), float(world_corners[:, 1].min()),
              float(world_corners[:, 0].max()), float(world_corners[:, 1].max()))
    log.info("%s: %d boundary cells merged into %d wall boxes", yaml_path, int(walls_mask.sum()), len(boxes))
    scene_meta = {
        "source": "rosmap",
        "path": str(yaml_path),
        "image": str(image_path),
        "resolution_m": res,
        "free_m2_raw": float(free.sum() * res * res),
        "free_m2": float(kept.sum() * res * res),
        "wall_cells": int(walls_mask.sum()),
        INTERIOR_MASK_KEY: InteriorMask(res, ox, oy, kept[::-1].copy(), yaw),
    }
    return Scene(scene_id or f"rosmap:{yaml_path}", tuple(boxes), (), bounds, scene_meta)
