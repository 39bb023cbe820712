"""Seeded procedural houses: a rectangle split recursively (binary space partition) into rooms
and corridors, one door per split wall, furniture against walls or free-standing, never blocking
a door.

Connectivity: every split wall gets one door; later splits never put a wall end inside an
existing door (plus a margin), so each door joins exactly one sub-room on either side and the
split tree keeps the whole interior connected. Furniture is checked against the ground-truth
NavGrid after placement: pieces are dropped (last placed first) until the interior is a single
navigable component.
"""

import logging
from dataclasses import dataclass

import numpy as np

from activenav.sim.config import WorldConfig
from activenav.sim.navgrid import build_navgrid
from activenav.sim.scene import Box, Scene, door_keepout

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ProceduralConfig:
    min_size_m: float = 6.0
    """Smallest footprint side when the size is drawn from the seed."""
    max_size_m: float = 20.0
    """Largest footprint side when the size is drawn from the seed."""
    min_room_side_m: float = 2.4
    """No room is narrower than this."""
    room_area_m2: tuple[float, float] = (9.0, 22.0)
    """A rectangle is split further while its area exceeds a target drawn from this range."""
    door_width_m: tuple[float, float] = (0.8, 1.0)
    """Clear width of a door opening."""
    door_margin_m: float = 0.25
    """Keep-out around a door, along its wall, for the end of a later wall."""
    corridor_width_m: float = 1.3
    """Width of a corridor strip."""
    corridor_min_side_m: float = 9.0
    """Rectangles whose long side reaches this may get a corridor across their middle."""
    corridor_probability: float = 0.5
    """Chance of a corridor in such a rectangle."""
    door_clear_depth_m: float = 0.9
    """No furniture within this distance of a door, on either side of its wall."""
    furniture_gap_m: float = 0.7
    """Minimum free gap between two pieces of furniture, and around free-standing tables."""
    max_furniture_per_room: int = 2
    """Upper bound on pieces per room (the count is drawn 0..this)."""


# (name, length range, depth range, height, against a wall)
_FURNITURE = (
    ("bed", (1.9, 2.1), (0.9, 1.6), 0.5, True),
    ("counter", (1.2, 2.4), (0.55, 0.65), 0.9, True),
    ("table", (0.8, 1.6), (0.6, 1.0), 0.75, False),
    ("cabinet", (0.6, 1.2), (0.4, 0.6), 1.0, True),
)


@dataclass
class _Room:
    x0: float
    y0: float
    x1: float
    y1: float
    corridor: bool = False


@dataclass(frozen=True)
class _Door:
    vertical: bool  # wall along y (at x = pos) if True, along x (at y = pos) otherwise
    pos: float
    lo: float
    hi: float


class _House:
    def __init__(self, rng: np.random.Generator, width_m: float, depth_m: float, cfg: ProceduralConfig, wall_t: float):
        self.rng, self.cfg, self.t = rng, cfg, wall_t
        self.segments: list[tuple[bool, float, float, float]] = []  # (vertical, pos, lo, hi)
        self.doors: list[_Door] = []
        self.rooms: list[_Room] = []
        for vertical, pos, lo, hi in ((False, 0.0, 0, width_m), (False, depth_m, 0, width_m),
                                      (True, 0.0, 0, depth_m), (True, width_m, 0, depth_m)):
            self.segments.append((vertical, pos, lo - wall_t / 2, hi + wall_t / 2))
        self._split(_Room(0.0, 0.0, width_m, depth_m))

    def _blocked(self, vertical: bool, s: float, room: _Room) -> bool:
        """Would a wall at s (x if vertical) end inside a door on the room's boundary?"""
        m = self.cfg.door_margin_m + self.t / 2
        ends = (room.y0, room.y1) if vertical else (room.x0, room.x1)
        for d in self.doors:
            if d.vertical != vertical and any(abs(d.pos - e) < 1e-9 for e in ends) and d.lo - m < s < d.hi + m:
                return True
        return False

    def _pick(self, vertical: bool, lo: float, hi: float, room: _Room) -> float | None:
        if hi <= lo:
            return None
        for _ in range(20):
            s = round(float(self.rng.uniform(lo, hi)), 2)
            if not self._blocked(vertical, s, room):
                return s
        return None

    def _wall_with_door(self, vertical: bool, pos: float, lo: float, hi: float) -> None:
        w = float(self.rng.uniform(*self.cfg.door_width_m))
        m = self.t + 0.1
        centre = float(self.rng.uniform(lo + m + w / 2, hi - m - w / 2))
        door = _Door(vertical, pos, centre - w / 2, centre + w / 2)
        self.doors.append(door)
        self.segments += [(vertical, pos, lo, door.lo), (vertical, pos, door.hi, hi)]

    def _split(self, room: _Room) -> None:
        cfg = self.cfg
        w, h = room.x1 - room.x0, room.y1 - room.y0
        vertical = w >= h  # split across the longer side
        lo, hi = (room.x0, room.x1) if vertical else (room.y0, room.y1)
        span = hi - lo
        target = float(self.rng.uniform(*cfg.room_area_m2))
        if w * h <= target or span < 2 * cfg.min_room_side_m:
            self.rooms.append(room)
            return
        cw = cfg.corridor_width_m
        if span >= cfg.corridor_min_side_m and self.rng.random() < cfg.corridor_probability:
            s = self._pick(vertical, lo + cfg.min_room_side_m, hi - cfg.min_room_side_m - cw, room)
            if s is not None and not self._blocked(vertical, s + cw, room):
                self._cut(room, vertical, s)
                self._cut(room, vertical, s + cw)
                a, c, b = self._children(room, vertical, (s, s + cw))
                c.corridor = True
                self.rooms.append(c)
                self._split(a)
                self._split(b)
                return
        s = self._pick(vertical, lo + cfg.min_room_side_m, hi - cfg.min_room_side_m, room)
        if s is None:
            self.rooms.append(room)
            return
        self._cut(room, vertical, s)
        a, b = self._children(room, vertical, (s,))
        self._split(a)
        self._split(b)

    def _cut(self, room: _Room, vertical: bool, s: float) -> None:
        self._wall_with_door(vertical, s, *((room.y0, room.y1) if vertical else (room.x0, room.x1)))

    @staticmethod
    def _children(room: _Room, vertical: bool, cuts: tuple[float, ...]) -> list[_Room]:
        lo, hi = (room.x0, room.x1) if vertical else (room.y0, room.y1)
        edges = (lo, *cuts, hi)
        if vertical:
            return [_Room(a, room.y0, b, room.y1) for a, b in zip(edges[:-1], edges[1:])]
        return [_Room(room.x0, a, room.x1, b) for a, b in zip(edges[:-1], edges[1:])]

    def wall_boxes(self, height_m: float) -> list[Box]:
        out = []
        for vertical, pos, lo, hi in self.segments:
            if hi - lo <= 1e-6:
                continue
            half_len, mid = (hi - lo) / 2, (hi + lo) / 2
            if vertical:
                out.append(Box(pos, mid, self.t / 2, half_len, height_m))
            else:
                out.append(Box(mid, pos, half_len, self.t / 2, height_m))
        return out

    def door_zones(self) -> list[tuple[float, float, float, float]]:
        """Axis-aligned keep-out rectangles (xmin, ymin, xmax, ymax) around every door."""
        return [door_keepout(door.vertical, door.pos, door.lo, door.hi, self.cfg.door_clear_depth_m, 0.15)
                for door in self.doors]

    def furnish(self, room: _Room) -> list[tuple[str, Box]]:
        cfg, rng, t = self.cfg, self.rng, self.t
        ix0, iy0, ix1, iy1 = room.x0 + t / 2, room.y0 + t / 2, room.x1 - t / 2, room.y1 - t / 2
        zones = self.door_zones()
        placed: list[tuple[float, float, float, float]] = []
        out = []
        for _ in range(int(rng.integers(0, cfg.max_furniture_per_room + 1))):
            name, length_r, depth_r, height, on_wall = _FURNITURE[int(rng.integers(len(_FURNITURE)))]
            length, depth = float(rng.uniform(*length_r)), float(rng.uniform(*depth_r))
            if on_wall:
                side = int(rng.integers(4))
                along = side < 2  # against the south/north wall: long side along x
                lx, ly = (length, depth) if along else (depth, length)
                if lx > (ix1 - ix0) - 0.2 or ly > (iy1 - iy0) - 0.2:
                    continue
                eps = 0.02
                if along:
                    x = float(rng.uniform(ix0 + 0.1, ix1 - 0.1 - lx))
                    y = iy0 + eps if side == 0 else iy1 - eps - ly
                else:
                    y = float(rng.uniform(iy0 + 0.1, iy1 - 0.1 - ly))
                    x = ix0 + eps if side == 2 else ix1 - eps - lx
                rect = (x, y, x + lx, y + ly)
                if min(ix1 - ix0 - lx, iy1 - iy0 - ly) < cfg.furniture_gap_m + 0.3:
                    continue  # would leave too narrow a passage across the room
            else:
                g = cfg.furniture_gap_m
                if length + 2 * g > ix1 - ix0 or depth + 2 * g > iy1 - iy0:
                    continue
                x = float(rng.uniform(ix0 + g, ix1 - g - length))
                y = float(rng.uniform(iy0 + g, iy1 - g - depth))
                rect = (x, y, x + length, y + depth)
            if any(_overlap(rect, z, 0.0) for z in zones) or any(_overlap(rect, p, cfg.furniture_gap_m) for p in placed):
                continue
            placed.append(rect)
            x0, y0, x1, y1 = rect
            out.append((name, Box((x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2, height)))
        return out


def _overlap(a, b, gap: float) -> bool:
    return a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap


def generate_house(
    seed: int,
    size_m: float | None = None,
    world: WorldConfig = WorldConfig(),
    cfg: ProceduralConfig = ProceduralConfig(),
) -> Scene:
    """A house on the footprint [0, W] x [0, H] (wall centre lines; walls stick out by half their
    thickness). size_m gives a square size_m x size_m footprint; None draws W and H from the seed
    in [cfg.min_size_m, cfg.max_size_m]. Same arguments, same scene."""
    if size_m is not None and not 4.0 <= size_m <= 60.0:
        raise ValueError(f"procedural house size must be in [4, 60] m, got {size_m}")
    rng = np.random.default_rng(seed)
    if size_m is None:
        width = round(float(rng.uniform(cfg.min_size_m, cfg.max_size_m)), 1)
        depth = round(float(np.clip(width * rng.uniform(0.7, 1.3), cfg.min_size_m, cfg.max_size_m)), 1)
        scene_id = f"procedural:{seed}"
    else:
        width = depth = float(size_m)
        scene_id = f"procedural:{seed}:{size_m:g}"
    t = world.wall_thickness_m
    house = _House(rng, width, depth, cfg, t)
    walls = tuple(house.wall_boxes(world.wall_height_m))
    furniture = [item for room in house.rooms if not room.corridor for item in house.furnish(room)]
    bounds = (-t / 2, -t / 2, width + t / 2, depth + t / 2)
    meta = {"source": "procedural", "seed": seed, "footprint_m": (width, depth), "rooms": len(house.rooms)}
    while True:
        scene = Scene(scene_id, walls, tuple(b for _, b in furniture), bounds, dict(meta))
        labels = build_navgrid(scene).component_labels()
        if labels.max() <= 1 or not furniture:
            break
        log.debug("%s: furniture splits the interior; dropping a %s", scene_id, furniture[-1][0])
        furniture.pop()
    scene.meta["furniture"] = tuple(name for name, _ in furniture)
    return scene
