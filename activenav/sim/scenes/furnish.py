"""Room types and furniture of the multi-room houses (activenav.sim.scenes.house).

Room types (`label_rooms`): the living-area pieces are the living room and, next to it, a kitchen
and a dining room; when the living area has no second piece, a room beside it becomes the
kitchen. Of the other rooms the smallest are bathrooms (one per `rooms_per_bathroom`, at least
one; a bathroom under `closet_max_m2` is a closet instead), and the rest are bedrooms, some of
them studies.

Furniture (`furnish_room`): each type has a list of pieces with a probability each (`_CONTENTS`),
placed in list order with a few tries each. A wall piece stands flush against one wall, with its
`along` side on it, either in a corner or at least `gap_m` from the corner; a free piece stands
at least `gap_m` from the walls. Any two pieces keep `gap_m` apart and stay out of the keep-out
zone in front of every door and opening, so no piece makes a pocket the body cannot reach or
blocks a door. A dining table comes with chairs on its long sides (one piece for the gap rule).
Heights follow real furniture: wardrobes, shelves and fridges stand above the camera (0.88 m) and
hide what is behind them; beds, tables and sofas do not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activenav.sim.scene import Box, door_keepout
from activenav.sim.scenes.house_layout import Room, shared_edge


@dataclass(frozen=True)
class FurnitureConfig:
    gap_m: float = 0.5
    """Least clear gap between two pieces, and between a piece and a wall it does not touch."""
    door_clear_m: float = 0.9
    """No furniture within this distance of a door or opening, on either side of it."""
    min_passage_m: float = 0.9
    """A wall piece leaves at least this much of the room's depth free in front of it."""
    door_side_clear_m: float = 0.15
    """The keep-out zone of a door also reaches this far past each of its edges, along the wall."""
    corner_probability: float = 0.5
    """Chance that a wall piece is tried in a corner (else anywhere gap_m from the corners)."""
    flush_m: float = 0.02
    """Gap between a wall piece and the wall face it stands against."""
    tries: int = 12
    """Placements tried per piece."""
    rooms_per_bathroom: int = 4
    """One bathroom per this many rooms off the living area (rounded, at least one)."""
    kitchen_min_m2: float = 7.5
    """Least area of a room that becomes the kitchen."""
    closet_max_m2: float = 4.0
    """A bathroom-sized room smaller than this is a closet."""
    study_probability: float = 0.2
    """Chance that a bedroom-sized room is a study."""


# name: (along range m, out range m, height m, placement 'wall' | 'free' | 'dining')
_PIECES = {
    "bed": ((0.9, 1.8), (1.9, 2.1), 0.55, "wall"),
    "nightstand": ((0.4, 0.5), (0.35, 0.45), 0.55, "wall"),
    "wardrobe": ((1.0, 2.0), (0.55, 0.65), 2.0, "wall"),
    "desk": ((1.0, 1.5), (0.55, 0.7), 0.75, "wall"),
    "armchair": ((0.75, 0.9), (0.75, 0.9), 0.85, "free"),
    "sofa": ((1.8, 2.6), (0.85, 0.95), 0.85, "wall"),
    "coffee_table": ((0.9, 1.3), (0.5, 0.7), 0.45, "free"),
    "tv_unit": ((1.2, 1.8), (0.4, 0.5), 0.6, "wall"),
    "bookshelf": ((0.8, 1.6), (0.3, 0.4), 1.9, "wall"),
    "dining_table": ((1.2, 1.8), (0.8, 1.0), 0.75, "dining"),
    "counter": ((1.8, 3.4), (0.6, 0.65), 0.9, "wall"),
    "fridge": ((0.65, 0.8), (0.65, 0.75), 1.8, "wall"),
    "island": ((1.2, 2.0), (0.8, 1.0), 0.9, "free"),
    "bathtub": ((1.6, 1.75), (0.7, 0.8), 0.55, "wall"),
    "toilet": ((0.38, 0.45), (0.6, 0.7), 0.4, "wall"),
    "sink": ((0.5, 0.7), (0.4, 0.5), 0.85, "wall"),
    "shelf": ((0.6, 1.2), (0.4, 0.5), 1.9, "wall"),
    "console": ((0.8, 1.2), (0.3, 0.35), 0.8, "wall"),
}
"""Piece catalogue; `along` is the side against the wall (a bed's headboard side)."""

_CONTENTS = {
    "bedroom": (("bed", 1.0), ("nightstand", 0.7), ("nightstand", 0.4), ("wardrobe", 0.8), ("desk", 0.3),
                ("armchair", 0.2)),
    "study": (("desk", 1.0), ("bookshelf", 0.8), ("bookshelf", 0.4), ("armchair", 0.4)),
    "living": (("sofa", 1.0), ("coffee_table", 0.8), ("tv_unit", 0.8), ("armchair", 0.7), ("armchair", 0.3),
               ("bookshelf", 0.6), ("dining_table", 0.4)),
    "kitchen": (("counter", 1.0), ("counter", 0.6), ("fridge", 0.9), ("island", 0.3), ("dining_table", 0.4)),
    "dining": (("dining_table", 1.0), ("shelf", 0.5), ("armchair", 0.3)),
    "bathroom": (("toilet", 1.0), ("sink", 1.0), ("bathtub", 0.6)),
    "closet": (("shelf", 0.8),),
    "corridor": (("console", 0.3),),
}
"""Room type -> (piece, probability) in placement order."""

CHAIR_M = (0.45, 0.45, 0.9)
"""Side, depth and height of a dining chair (drawn beside the table's long sides)."""


def label_rooms(rooms: list[Room], rng: np.random.Generator, cfg: FurnitureConfig = FurnitureConfig()) -> None:
    """Set Room.label for every room (module docstring)."""
    living = [r for r in rooms if r.kind == "living"]
    hub_pieces = [r for r in rooms if r.kind == "hub"]
    for k, r in enumerate(hub_pieces):
        r.label = "kitchen" if k == 0 else "dining"
    for r in living:
        r.label = "living"
    others = [r for r in rooms if r.kind == "room"]
    if not hub_pieces:
        beside = [r for r in others if any(shared_edge(r, h) for h in living) and r.area_m2 >= cfg.kitchen_min_m2]
        if beside:
            beside[int(rng.integers(len(beside)))].label = "kitchen"
    rest = sorted((r for r in others if not r.label), key=lambda r: r.area_m2)
    baths = max(1, round(len(others) / cfg.rooms_per_bathroom))
    for k, r in enumerate(rest):
        if k < baths:
            r.label = "closet" if r.area_m2 < cfg.closet_max_m2 else "bathroom"
        else:
            r.label = "study" if rng.random() < cfg.study_probability else "bedroom"
    for r in rooms:
        if r.kind == "corridor":
            r.label = "corridor"


def _zones(room: Room, clear_m: float, m: float) -> list[tuple[float, float, float, float]]:
    """Keep-out rectangles (xmin, ymin, xmax, ymax) in front of the room's doors and openings,
    reaching clear_m off the wall and m past the door edges."""
    return [door_keepout(o.vertical, o.pos, o.lo, o.hi, clear_m, m) for o in room.openings]


def _overlap(a, b, gap: float) -> bool:
    return a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap


def _wall_rect(rng, inner, along: float, out: float, cfg: FurnitureConfig):
    """A rectangle flush against a random wall of `inner`, or None when the piece does not fit."""
    gap, passage, eps = cfg.gap_m, cfg.min_passage_m, cfg.flush_m
    x0, y0, x1, y1 = inner
    side = int(rng.integers(4))
    horizontal = side < 2  # against the south (0) or north (1) wall: `along` runs along x
    length, room_depth = (x1 - x0, y1 - y0) if horizontal else (y1 - y0, x1 - x0)
    if along > length or out > room_depth - passage:
        return None
    if rng.random() < cfg.corner_probability:
        start = eps if rng.random() < 0.5 else length - eps - along  # either corner
    elif length - along - 2 * gap > 0:
        start = float(rng.uniform(gap, length - gap - along))
    else:
        return None
    if horizontal:
        y = y0 + eps if side == 0 else y1 - eps - out
        return (x0 + start, y, x0 + start + along, y + out)
    x = x0 + eps if side == 2 else x1 - eps - out
    return (x, y0 + start, x + out, y0 + start + along)


def _free_rect(rng, inner, a: float, b: float, gap: float):
    x0, y0, x1, y1 = inner
    if rng.random() < 0.5:  # either orientation
        a, b = b, a
    if a + 2 * gap > x1 - x0 or b + 2 * gap > y1 - y0:
        return None
    x = float(rng.uniform(x0 + gap, x1 - gap - a))
    y = float(rng.uniform(y0 + gap, y1 - gap - b))
    return (x, y, x + a, y + b)


def _dining(rect, table_along_m: float, height: float) -> list[tuple[str, Box]]:
    """The table of `rect` (chairs included in it) and its chairs on the long sides (the table's
    long side is table_along_m, along x or y)."""
    x0, y0, x1, y1 = rect
    side, depth, chair_h = CHAIR_M
    horizontal = abs((x1 - x0) - table_along_m) < 1e-9
    tx0, ty0, tx1, ty1 = (x0, y0 + depth, x1, y1 - depth) if horizontal else (x0 + depth, y0, x1 - depth, y1)
    out = [("dining_table", _box((tx0, ty0, tx1, ty1), height))]
    length = (tx1 - tx0) if horizontal else (ty1 - ty0)
    count = max(1, int(length // (side + 0.15)))
    for k in range(count):
        c = (k + 0.5) * length / count
        for lo_side in (True, False):
            if horizontal:
                cy0 = y0 if lo_side else ty1
                out.append(("chair", _box((tx0 + c - side / 2, cy0, tx0 + c + side / 2, cy0 + depth), chair_h)))
            else:
                cx0 = x0 if lo_side else tx1
                out.append(("chair", _box((cx0, ty0 + c - side / 2, cx0 + depth, ty0 + c + side / 2), chair_h)))
    return out


def _box(rect, height: float) -> Box:
    x0, y0, x1, y1 = rect
    return Box((x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2, height)


def furnish_room(room: Room, rng: np.random.Generator, wall_t: float,
                 cfg: FurnitureConfig = FurnitureConfig()) -> list[list[tuple[str, Box]]]:
    """Furniture of one room as groups of named boxes (a dining table and its chairs are one
    group), in placement order (module docstring)."""
    inner = (room.x0 + wall_t / 2, room.y0 + wall_t / 2, room.x1 - wall_t / 2, room.y1 - wall_t / 2)
    zones = _zones(room, cfg.door_clear_m, cfg.door_side_clear_m)
    placed: list[tuple[float, float, float, float]] = []
    groups = []
    for name, probability in _CONTENTS.get(room.label, ()):
        if rng.random() >= probability:
            continue
        along_r, out_r, height, where = _PIECES[name]
        along, out = float(rng.uniform(*along_r)), float(rng.uniform(*out_r))
        if where == "dining":
            out += 2 * CHAIR_M[1]
        for _ in range(cfg.tries):
            if where == "wall":
                rect = _wall_rect(rng, inner, along, out, cfg)
            else:
                rect = _free_rect(rng, inner, along, out, cfg.gap_m)
            if rect is None or any(_overlap(rect, z, 0.0) for z in zones):
                continue
            if any(_overlap(rect, p, cfg.gap_m) for p in placed):
                continue
            placed.append(rect)
            groups.append(_dining(rect, along, height) if where == "dining" else [(name, _box(rect, height))])
            break
    return groups
