"""LIFULL HOME'S vector floor plans (DESIGN.md section 5) as Scenes.

Each line: `x1 y1 x2 y2 category d1 d2` (tabs or spaces; d1/d2 may be missing) in image pixels.

- Scale: none is given, so a plan is scaled until its median door segment is DOOR_LENGTH_M
  (plans without a door use DEFAULT_PX_PER_M). Image y grows downward:
  world x = px_x * scale, world y = -px_y * scale (north up).
- Walls are centre-line segments given WorldConfig.wall_thickness_m; original wall ends are
  extended by half the thickness so corners close.
- Doors are openings: a door parallel to a wall and within DOOR_SNAP_M of its line cuts its
  projected interval out of that wall; a door spanning a gap between walls leaves the gap open.
- Exterior: with every door closed (drawn as a wall) and wall gaps narrower than about
  2 * SEAL_M sealed, the free space connected to the raster border is the outside. A door with the
  inside on one side and the outside on the other (the entrance, a door to an open balcony) is NOT
  cut and is closed with a wall box, so the agent can neither walk nor see out; a door drawn with
  the outside on both sides is dropped. The rest is the interior, stored as an
  InteriorMask under Scene.meta["interior_mask"]; NavGrid keeps only cells inside it.
- Fixture categories become boxes of FIXTURE_HEIGHTS_M; room labels, `entrance` and `point` rows
  are not obstacles (room labels are recorded in meta["rooms"]).
"""

import logging
import math
import re
from pathlib import Path

import numpy as np

from activenav.errors import SceneFormatError
from activenav.sim.config import WorldConfig
from activenav.sim.navgrid import INTERIOR_MASK_KEY, InteriorMask, rasterize_boxes
from activenav.sim.scene import Box, Scene, check_extent

log = logging.getLogger(__name__)

DOOR_LENGTH_M = 0.8
"""Median door length a plan is scaled to."""
DEFAULT_PX_PER_M = 49.0 / 0.8
"""Scale of a plan without doors (the data set's median door is ~49 px)."""
DOOR_SNAP_M = 0.12
"""A door this close to a wall's line (and parallel to it) is cut out of that wall."""
DOOR_PARALLEL_SIN = math.sin(math.radians(10.0))
"""Door and wall count as parallel below this angle."""
SEAL_M = 0.1
"""Walls are dilated by this when finding the outside, sealing small drawing gaps."""
DOOR_PROBE_FRACTIONS = (0.25, 0.5, 0.75)
"""Points along a door from which its two sides are probed for the outside."""
DOOR_PROBE_DEPTHS_M = (0.25, 0.4)
"""Distances off the door line of those probes."""
MASK_RESOLUTION_M = 0.05
"""Cell size of the interior mask."""

FIXTURE_HEIGHTS_M: dict[str, float] = {
    "bathtub": 0.55,
    "toilet": 0.4,
    "washing_basin": 0.85,
    "cooking_counter": 0.9,
    "stairs": 1.0,
    "special": 1.0,
    "PS": 2.5,
}
"""Obstacle categories and the height of their box (PS = pipe shaft, full height)."""
ROOM_LABELS = frozenset(
    {"bedroom", "kitchen", "living_room", "corridor", "closet", "bathroom", "restroom", "balcony",
     "washing_room", "entrance"}
)
"""Label boxes inside a room: not obstacles."""
IGNORED = frozenset({"point"})
"""Annotation rows that are neither walls, doors, fixtures nor labels."""



_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
"""A plan coordinate: a plain decimal number (no digit separators, nan or inf)."""

def _parse(path: Path) -> list[tuple[int, float, float, float, float, str]]:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise SceneFormatError(path, f"cannot read plan ({err.__class__.__name__})") from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), 1):
        fields = line.split()
        if not fields:
            continue
        if not 5 <= len(fields) <= 7:
            raise SceneFormatError(path, f"line {lineno}: expected 'x1 y1 x2 y2 category [d1 d2]', got {len(fields)} fields")
        try:
            if not all(_NUMBER.fullmatch(v) for v in fields[:4]):
                raise ValueError  # float() would also take "3_90" (as 390), "nan", "infinity"
            x1, y1, x2, y2 = (float(v) for v in fields[:4])
        except ValueError:
            raise SceneFormatError(path, f"line {lineno}: a coordinate (fields 1-4) is not a number") from None  # no file content echoed
        if not all(math.isfinite(v) for v in (x1, y1, x2, y2)):
            raise SceneFormatError(path, f"line {lineno}: non-finite coordinate")
        rows.append((lineno, x1, y1, x2, y2, fields[4]))
    return rows


def _segment_box(p: np.ndarray, q: np.ndarray, thickness: float, height: float, ext0: float, ext1: float) -> Box:
    d = q - p
    length = float(np.hypot(*d))
    u = d / length if length > 0 else np.array([1.0, 0.0])
    a, b = p - u * ext0, q + u * ext1
    c = (a + b) / 2
    return Box(float(c[0]), float(c[1]), (length + ext0 + ext1) / 2, thickness / 2, height, math.atan2(u[1], u[0]))


def _cut_intervals(wall: np.ndarray, doors: list[np.ndarray], snap: float) -> list[tuple[float, float]]:
    """Intervals [t0, t1] (in wall length units from wall[0]) that the doors cut out of a wall."""
    p, q = wall
    length = float(np.hypot(*(q - p)))
    if length == 0:
        return []
    u = (q - p) / length
    n = np.array([-u[1], u[0]])
    cuts = []
    for a, b in doors:
        dl = float(np.hypot(*(b - a)))
        if dl == 0 or abs(float(u[0] * (b - a)[1] - u[1] * (b - a)[0])) / dl > DOOR_PARALLEL_SIN:
            continue
        if max(abs(float((a - p) @ n)), abs(float((b - p) @ n))) > snap:
            continue
        t0, t1 = sorted((float((a - p) @ u), float((b - p) @ u)))
        t0, t1 = max(t0, 0.0), min(t1, length)
        if t1 > t0:
            cuts.append((t0, t1))
    return sorted(cuts)


def _wall_pieces(wall: np.ndarray, cuts, thickness, height) -> list[Box]:
    p, q = wall
    length = float(np.hypot(*(q - p)))
    if length == 0:
        return [_segment_box(p, q, thickness, height, thickness / 2, thickness / 2)]
    u = (q - p) / length
    pieces, start = [], 0.0
    for t0, t1 in cuts:
        if t0 > start:
            pieces.append((start, t0))
        start = max(start, t1)
    if start < length:
        pieces.append((start, length))
    out = []
    for s0, s1 in pieces:
        ext0 = thickness / 2 if s0 == 0.0 else 0.0
        ext1 = thickness / 2 if s1 == length else 0.0
        if s1 - s0 + ext0 + ext1 > 1e-4:
            out.append(_segment_box(p + u * s0, p + u * s1, thickness, height, ext0, ext1))
    return out


def _exterior(walls: list[Box], doors: list[Box], bounds, res: float) -> tuple[np.ndarray, float, float]:
    """Outside-of-the-building raster with all doors closed; returns (mask, origin_x, origin_y)."""
    from scipy import ndimage  # on use: input errors need no scipy (activenav.app.cli)

    xmin, ymin, xmax, ymax = bounds
    pad = 4 * res + SEAL_M
    ox, oy = xmin - pad, ymin - pad
    cols, rows = int(math.ceil((xmax - xmin + 2 * pad) / res)), int(math.ceil((ymax - ymin + 2 * pad) / res))
    closed = rasterize_boxes(walls + doors, res, ox, oy, rows, cols)
    closed = ndimage.binary_dilation(closed, iterations=max(1, int(round(SEAL_M / res))))
    labels, _ = ndimage.label(~closed)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    return np.isin(labels, border[border > 0]), ox, oy


def _door_sides_inside(door: np.ndarray, mask: InteriorMask) -> tuple[bool, bool]:
    """Is each side of a door inside the building (probed off its 1/4, 1/2, 3/4 points)?"""
    a, b = door
    length = float(np.hypot(*(b - a)))
    if length == 0:
        return False, False
    n = np.array([-(b - a)[1], (b - a)[0]]) / length
    along = a + np.outer(DOOR_PROBE_FRACTIONS, b - a)
    sides = []
    for sign in (-1, 1):
        probes = np.concatenate([along + sign * d * n for d in DOOR_PROBE_DEPTHS_M])
        sides.append(bool(mask.contains(probes[:, 0], probes[:, 1]).all()))
    return sides[0], sides[1]


def load_lifull(path: str | Path, world: WorldConfig = WorldConfig(), scene_id: str | None = None) -> Scene:
    """Parse a LIFULL plan into a Scene with doors cut, exterior doors closed and an interior
    mask (see the module docstring)."""
    path = Path(path)
    rows = _parse(path)
    walls_px = [np.array([[x1, y1], [x2, y2]]) for _, x1, y1, x2, y2, c in rows if c == "wall"]
    doors_px = [np.array([[x1, y1], [x2, y2]]) for _, x1, y1, x2, y2, c in rows if c == "door"]
    if not walls_px:
        raise SceneFormatError(path, "plan has no wall segments")
    door_lengths = [float(np.hypot(*(d[1] - d[0]))) for d in doors_px]
    door_lengths = [v for v in door_lengths if v > 0]
    if door_lengths:
        scale = DOOR_LENGTH_M / float(np.median(door_lengths))
    else:
        scale = 1.0 / DEFAULT_PX_PER_M
        log.warning("%s: no doors, using the default scale %.1f px/m", path, DEFAULT_PX_PER_M)
    flip = np.array([scale, -scale])
    walls = [w * flip for w in walls_px]
    doors = [d * flip for d in doors_px]
    t, h = world.wall_thickness_m, world.wall_height_m

    fixtures, rooms, unknown = [], [], set()
    for lineno, x1, y1, x2, y2, cat in rows:
        if cat in ("wall", "door") or cat in IGNORED:
            continue
        (ax, ay), (bx, by) = np.array([x1, y1]) * flip, np.array([x2, y2]) * flip
        cx, cy, hx, hy = (ax + bx) / 2, (ay + by) / 2, abs(bx - ax) / 2, abs(by - ay) / 2
        if cat in FIXTURE_HEIGHTS_M:
            if hx > 0 and hy > 0:
                fixtures.append(Box(float(cx), float(cy), float(hx), float(hy), FIXTURE_HEIGHTS_M[cat]))
        elif cat in ROOM_LABELS:
            rooms.append((cat, float(cx), float(cy)))
        else:
            unknown.add(cat)
    if unknown:
        log.warning("%s: ignoring unknown categories %s", path, sorted(unknown))

    all_pts = np.concatenate(walls + doors + [np.array([[b.cx_m - b.half_x_m, b.cy_m - b.half_y_m],
                                                        [b.cx_m + b.half_x_m, b.cy_m + b.half_y_m]]) for b in fixtures])
    margin = t
    bounds = (float(all_pts[:, 0].min() - margin), float(all_pts[:, 1].min() - margin),
              float(all_pts[:, 0].max() + margin), float(all_pts[:, 1].max() + margin))
    check_extent(path, bounds)

    whole_walls = [_segment_box(p, q, t, h, t / 2, t / 2) for p, q in walls]
    door_boxes = [_segment_box(p, q, t, h, 0.0, 0.0) for p, q in doors]
    outside, ox, oy = _exterior(whole_walls, door_boxes, bounds, MASK_RESOLUTION_M)
    interior = ~outside
    if not interior.any():
        raise SceneFormatError(path, "walls do not enclose any interior")
    mask = InteriorMask(MASK_RESOLUTION_M, ox, oy, interior)
    inner_doors, closed_doors, outer_doors = [], [], 0
    for seg in doors:
        sides = _door_sides_inside(seg, mask)
        if all(sides):
            inner_doors.append(seg)
        elif any(sides):
            closed_doors.append(seg)
        else:
            outer_doors += 1

    wall_boxes = []
    for w in walls:
        wall_boxes += _wall_pieces(w, _cut_intervals(w, inner_doors, DOOR_SNAP_M), t, h)
    wall_boxes += [_segment_box(p, q, t, h, t / 2, t / 2) for p, q in closed_doors]

    meta = {
        "source": "lifull",
        "path": str(path),
        "px_per_m": 1.0 / scale,
        "doors_cut": len(inner_doors),
        "doors_closed": len(closed_doors),
        "doors_outside": outer_doors,
        "rooms": tuple(rooms),
        INTERIOR_MASK_KEY: mask,
    }
    return Scene(scene_id or f"lifull:{path.stem}", tuple(wall_boxes), tuple(fixtures), bounds, meta)
