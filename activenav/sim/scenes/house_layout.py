"""Multi-room houses of Matterport3D scale ("house:<seed>"): a corridor spine with rooms on both
sides, a living area at one end, doors chosen on the room adjacency graph, furniture by room type.

Layout (`draw_layout`), on a rectangular footprint W x H (W >= H) of 80-400 m^2 (HouseConfig.area_m2):
- a corridor runs along the long axis, splitting the footprint into a south and a north band;
- a hub region across the full depth at the west end is cut, along y, into the living room (the
  piece the corridor opens into) and its neighbours (kitchen, dining);
- the corridor either meets the east wall or ends at an east region cut along y like the hub;
- each band is cut, along x, into room slices; a slice of a deep band is split into a front
  room (on the corridor) and a back room; a long band gets a branch corridor across it.
Room sizes scale with the footprint (HouseConfig.scale_area_m2), so a large house has larger
rooms, not only more of them. A layout whose room count (corridors not counted) falls outside
HouseConfig.rooms is drawn again from the same generator.

Doors (`connect_rooms`): rooms that share a wall long enough for the narrowest door and its
margins are adjacent. The
living room and every corridor are connected from the start (the corridors open into each other
and into the living room with no wall); then each unconnected room adjacent to a connected one
gets a door to it, corridors preferred, then the living room, then any room: every room is
reachable, and most doors open onto a corridor as in real houses. Living-area pieces open into
each other (a wide opening); other adjacent pairs get an extra door with `loop_door_probability`.

Walls (`wall_boxes`): every room edge is a wall line; the lines are merged and the openings cut out,
wall ends away from an opening stick out by half the thickness so corners close. The exterior
has no door (the house is closed, as the LIFULL loader closes entrances).

Why this shape: the binary-space-partition houses of `procedural.py` (many small rooms, one
door per split wall, a corridor joined to two rooms, 0-2 low pieces of furniture per room) are
unlike real houses, where a corridor runs past many doors and rooms are cluttered with pieces
that hide what is behind them; on them four fixed cameras gained little SPL over one.
docs/scenes.md has the measurements, factor by factor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from activenav.sim.scene import Box

EPS_M = 1e-6
"""Tolerance when comparing coordinates (all are rounded to the centimetre)."""


@dataclass(frozen=True)
class HouseConfig:
    area_m2: tuple[float, float] = (80.0, 400.0)
    """Footprint area, drawn log-uniformly in this range."""
    aspect: tuple[float, float] = (1.1, 1.8)
    """Long side / short side of the footprint."""
    min_short_side_m: float = 7.6
    """Least footprint depth (two bands of rooms and a corridor); caps the aspect of small houses."""
    corridor_width_m: tuple[float, float] = (1.2, 1.6)
    """Clear width of a corridor."""
    corridor_position: tuple[float, float] = (0.3, 0.7)
    """Where the corridor lies across the depth left once both bands have their least depth."""
    room_width_m: tuple[float, float] = (2.5, 3.8)
    """Width of a room slice along the corridor, before scaling with the footprint."""
    scale_area_m2: float = 80.0
    """Room lengths scale by (area / this) ** scale_exponent: a large house has larger rooms, as
    real ones do, not only more of them."""
    scale_exponent: float = 0.25
    """See scale_area_m2."""
    min_room_side_m: float = 2.4
    """No room is narrower than this."""
    hub_fraction: tuple[float, float] = (0.22, 0.35)
    """Length of the living-area region along the long side, as a fraction of it."""
    hub_depth_m: tuple[float, float] = (3.5, 5.5)
    """Depth (along y) of one living-area piece, before scaling."""
    mouth_clear_m: float = 1.0
    """The living room reaches at least this far beyond both sides of the corridor's mouth (and
    at most half a living-area piece)."""
    east_region_probability: float = 0.5
    """Chance that the corridor ends at a region of rooms across the east end."""
    band_split_depth_m: float = 6.0
    """Bands deeper than this (scaled, at most by band_split_scale_cap) split their slices into
    front and back rooms."""
    band_split_scale_cap: float = 1.2
    """Largest scale applied to band_split_depth_m (the deepest bands of large houses split)."""
    front_room_extra_m: float = 0.4
    """A front room is at least min_room_side_m plus this deep (it carries the corridor door)."""
    back_room_probability: float = 0.8
    """Chance that a slice of a deep band is split into front and back rooms."""
    branch_min_length_m: float = 14.0
    """A band at least this long and deep enough for back rooms gets a branch corridor across it."""
    door_width_m: tuple[float, float] = (0.8, 1.0)
    """Clear width of a door."""
    open_width_m: tuple[float, float] = (1.6, 2.6)
    """Clear width of an opening between living-area pieces."""
    door_margin_m: float = 0.15
    """Least distance from a door edge to the end of its shared wall (besides half the thickness)."""
    loop_door_probability: float = 0.2
    """Chance of an extra door between two adjacent rooms already connected otherwise."""
    rooms: tuple[int, int] = (6, 15)
    """Accepted number of rooms (corridors not counted), inclusive."""
    max_layout_tries: int = 100
    """Layouts drawn before giving up (a ValueError; never seen over the tested seeds)."""


@dataclass
class Room:
    """An axis-aligned room of the layout (wall centre lines)."""

    x0: float
    y0: float
    x1: float
    y1: float
    kind: str = "room"
    """'corridor', 'living', 'hub' (another living-area piece) or 'room'."""
    label: str = ""
    """Room type for furnishing (bedroom, kitchen, bathroom, ...), set after the doors."""
    openings: list = field(default_factory=list)
    """Doors and openings on this room's boundary, as _Opening."""

    @property
    def area_m2(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)


@dataclass(frozen=True)
class Opening:
    """A gap in the wall line at x = pos (vertical) or y = pos, spanning [lo, hi] along it."""

    vertical: bool
    pos: float
    lo: float
    hi: float
    kind: str
    """'door', 'open' (a wide opening) or 'none' (no wall at all: corridor ends)."""


def _r(v: float) -> float:
    return round(float(v), 2)


def _widths(rng: np.random.Generator, length: float, lo: float, hi: float, min_side: float) -> list[float]:
    """Cut `length` into pieces drawn from [lo, hi]; a remainder under min_side joins the last piece."""
    out: list[float] = []
    left = length
    while left > hi:
        w = float(rng.uniform(lo, hi))
        if left - w < min_side:
            break
        out.append(w)
        left -= w
    out.append(left)
    return out


def _cut(rng, a: float, b: float, lo: float, hi: float, min_side: float) -> list[float]:
    """Cut positions (edges included) of [a, b]."""
    edges = [a]
    for w in _widths(rng, b - a, lo, hi, min_side):
        edges.append(_r(edges[-1] + w))
    edges[-1] = b
    return edges


def draw_layout(rng: np.random.Generator, cfg: HouseConfig) -> tuple[float, float, list[Room]]:
    """One draw of the footprint and its rooms (module docstring)."""
    area = math.exp(rng.uniform(math.log(cfg.area_m2[0]), math.log(cfg.area_m2[1])))
    aspect = min(float(rng.uniform(*cfg.aspect)), area / cfg.min_short_side_m**2)
    depth = _r(math.sqrt(area / aspect))
    width = _r(area / depth)
    scale = max(1.0, area / cfg.scale_area_m2) ** cfg.scale_exponent
    side = cfg.min_room_side_m
    wl, wh = cfg.room_width_m[0] * scale, cfg.room_width_m[1] * scale
    wc = _r(rng.uniform(*cfg.corridor_width_m))
    c0 = _r(side + rng.uniform(*cfg.corridor_position) * (depth - wc - 2 * side))  # corridor y in [c0, c1]
    c1 = _r(c0 + wc)
    rooms: list[Room] = []
    hub_x = _r(width * rng.uniform(*cfg.hub_fraction))
    east_x = width
    if rng.random() < cfg.east_region_probability and width - hub_x > 2 * wl + side:
        east_x = _r(width - rng.uniform(side, wh))
    dl, dh = cfg.hub_depth_m[0] * scale, cfg.hub_depth_m[1] * scale
    y_lo = _r(c0 - rng.uniform(cfg.mouth_clear_m, dh / 2))  # the living room around the corridor's mouth
    y_hi = _r(c1 + rng.uniform(cfg.mouth_clear_m, dh / 2))
    y_lo = 0.0 if y_lo < side else y_lo
    y_hi = depth if depth - y_hi < side else y_hi
    rooms.append(Room(0.0, y_lo, hub_x, y_hi, "living"))
    for a, b in ((0.0, y_lo), (y_hi, depth)):
        if b - a > EPS_M:
            edges = _cut(rng, a, b, dl, dh, side)
            rooms += [Room(0.0, y0, hub_x, y1, "hub") for y0, y1 in zip(edges[:-1], edges[1:])]
    if east_x < width:  # rooms across the east end, none cut inside the corridor's end
        edges = [e for e in _cut(rng, 0.0, depth, wl, wh, side) if e in (0.0, depth) or not c0 <= e <= c1]
        rooms += [Room(east_x, y0, width, y1) for y0, y1 in zip(edges[:-1], edges[1:])]
    rooms.append(Room(hub_x, c0, east_x, c1, "corridor"))
    for y_front, y_back in ((c0, 0.0), (c1, depth)):
        band_depth = abs(y_front - y_back)
        deep = band_depth > cfg.band_split_depth_m * min(scale, cfg.band_split_scale_cap)
        edges = _cut(rng, hub_x, east_x, wl, wh, side)
        branch = -1
        if deep and east_x - hub_x >= cfg.branch_min_length_m and len(edges) > 3:
            branch = int(rng.integers(1, len(edges) - 2))
        for k, (x0, x1) in enumerate(zip(edges[:-1], edges[1:])):
            lo, hi = min(y_front, y_back), max(y_front, y_back)
            if k == branch:  # a corridor of width wc across the band, then the rest of the slice
                xb = _r(x0 + wc) if x1 - x0 - wc >= side else x1
                rooms.append(Room(x0, lo, xb, hi, "corridor"))
                if xb < x1:
                    _band_slice(rng, cfg, rooms, xb, x1, y_front, y_back, deep, side)
                continue
            _band_slice(rng, cfg, rooms, x0, x1, y_front, y_back, deep, side)
    return width, depth, rooms


def _band_slice(rng, cfg: HouseConfig, rooms: list[Room], x0: float, x1: float, y_front: float,
                y_back: float, deep: bool, side: float) -> None:
    """One slice of a band: a room, or a front room on the corridor and a back room behind it."""
    lo, hi = min(y_front, y_back), max(y_front, y_back)
    if deep and rng.random() < cfg.back_room_probability:
        front = float(rng.uniform(side + cfg.front_room_extra_m, hi - lo - side))
        cut = _r(y_front + front if y_back > y_front else y_front - front)
        rooms += [Room(x0, lo, x1, cut), Room(x0, cut, x1, hi)]
        return
    rooms.append(Room(x0, lo, x1, hi))


def shared_edge(a: Room, b: Room) -> tuple[bool, float, float, float] | None:
    """(vertical, pos, lo, hi) of the wall two rooms share, or None when they only touch at a corner."""
    for vertical, (a0, a1, b0, b1, s0, s1, t0, t1) in (
        (True, (a.x0, a.x1, b.x0, b.x1, a.y0, a.y1, b.y0, b.y1)),
        (False, (a.y0, a.y1, b.y0, b.y1, a.x0, a.x1, b.x0, b.x1)),
    ):
        for pos_a, pos_b in ((a1, b0), (a0, b1)):
            if abs(pos_a - pos_b) < EPS_M:
                lo, hi = max(s0, t0), min(s1, t1)
                if hi - lo > EPS_M:
                    return vertical, pos_a, lo, hi
    return None


def _open(a: Room, b: Room, edge, kind: str, width: float, rng, margin: float) -> None:
    """Cut an opening of `width` (the whole edge when kind is 'none'; at most the edge less the
    margins) into the wall a and b share."""
    vertical, pos, lo, hi = edge
    if kind == "none":
        opening = Opening(vertical, pos, lo, hi, kind)
    else:
        width = min(width, hi - lo - 2 * margin)  # a door narrower than drawn, on a short wall
        first = lo + margin + width / 2
        centre = float(rng.uniform(first, max(first, hi - margin - width / 2)))
        opening = Opening(vertical, pos, _r(centre - width / 2), _r(centre + width / 2), kind)
    a.openings.append(opening)
    b.openings.append(opening)


def connect_rooms(rng: np.random.Generator, cfg: HouseConfig, rooms: list[Room], wall_t: float) -> bool:
    """Doors and openings so every room is reachable (module docstring); False if one cannot be."""
    margin = cfg.door_margin_m + wall_t / 2
    span = cfg.door_width_m[0] + 2 * margin
    n = len(rooms)
    edges = {(i, j): e for i in range(n) for j in range(i + 1, n) if (e := shared_edge(rooms[i], rooms[j]))}
    adjacent = {k: e for k, e in edges.items() if e[3] - e[2] >= span}
    joined: set[tuple[int, int]] = set()
    hubs = {i for i, r in enumerate(rooms) if r.kind in ("corridor", "living")}
    for (i, j), e in edges.items():  # corridors open into each other and into the living room
        if i in hubs and j in hubs and "corridor" in (rooms[i].kind, rooms[j].kind):
            _open(rooms[i], rooms[j], e, "none", 0.0, rng, margin)
            joined.add((i, j))
    connected = set(hubs)
    rank = {"corridor": 0, "living": 1, "hub": 2, "room": 3}
    while len(connected) < n:
        frontier = [(i, j) for (i, j) in adjacent if (i in connected) != (j in connected)]
        if not frontier:
            return False
        outside = sorted({i if i not in connected else j for i, j in frontier})
        new = outside[int(rng.integers(len(outside)))]
        options = [k for k in frontier if new in k]
        best = min(rank[rooms[k[0] if k[1] == new else k[1]].kind] for k in options)
        options = [k for k in options if rank[rooms[k[0] if k[1] == new else k[1]].kind] == best]
        i, j = options[int(rng.integers(len(options)))]
        living_area = {rooms[i].kind, rooms[j].kind} <= {"living", "hub"}
        width = float(rng.uniform(*(cfg.open_width_m if living_area else cfg.door_width_m)))
        _open(rooms[i], rooms[j], adjacent[(i, j)], "open" if living_area else "door", width, rng, margin)
        joined.add((i, j))
        connected.add(new)
    for (i, j), e in adjacent.items():
        kinds = {rooms[i].kind, rooms[j].kind}
        if (i, j) not in joined and "corridor" not in kinds and rng.random() < cfg.loop_door_probability:
            _open(rooms[i], rooms[j], e, "door", float(rng.uniform(*cfg.door_width_m)), rng, margin)
    return True


def wall_boxes(rooms: list[Room], wall_t: float, height_m: float) -> list[Box]:
    """Wall boxes: room edges merged per line, openings cut out (module docstring)."""
    lines: dict[tuple[bool, float], list[tuple[float, float]]] = {}
    cuts: dict[tuple[bool, float], set[tuple[float, float]]] = {}
    for r in rooms:
        for vertical, pos, lo, hi in ((True, r.x0, r.y0, r.y1), (True, r.x1, r.y0, r.y1),
                                      (False, r.y0, r.x0, r.x1), (False, r.y1, r.x0, r.x1)):
            lines.setdefault((vertical, _r(pos)), []).append((lo, hi))
        for o in r.openings:
            cuts.setdefault((o.vertical, _r(o.pos)), set()).add((o.lo, o.hi))
    boxes = []
    for (vertical, pos), spans in lines.items():
        merged: list[list[float]] = []
        for lo, hi in sorted(spans):
            if merged and lo <= merged[-1][1] + EPS_M:
                merged[-1][1] = max(merged[-1][1], hi)
            else:
                merged.append([lo, hi])
        holes = sorted(cuts.get((vertical, pos), ()))
        for lo, hi in merged:
            pieces, start, start_cut = [], lo, False
            for h0, h1 in holes:
                if h1 <= lo + EPS_M or h0 >= hi - EPS_M:
                    continue
                pieces.append((start, max(start, h0), start_cut, True))
                start, start_cut = h1, True
            pieces.append((start, hi, start_cut, False))
            for a, b, cut_a, cut_b in pieces:
                if b - a <= EPS_M:  # nothing left between two openings, or an opening up to the end
                    continue
                a, b = a - (0 if cut_a else wall_t / 2), b + (0 if cut_b else wall_t / 2)
                half, mid = (b - a) / 2, (a + b) / 2
                boxes.append(Box(pos, mid, wall_t / 2, half, height_m) if vertical
                             else Box(mid, pos, half, wall_t / 2, height_m))
    return boxes
