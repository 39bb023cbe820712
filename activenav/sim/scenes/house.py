"""The multi-room house benchmark: seeded houses of Matterport3D scale and their fixed splits.

Scene id "house:<seed>" (load_scene) is `generate_multiroom_house(seed)`: 80-400 m^2, 6-15 rooms,
corridors, doors and furniture (layout in activenav.sim.scenes.house_layout, furniture in
activenav.sim.scenes.furnish). It shares nothing with "procedural:<seed>" (another generator, and
another random stream: the generator is seeded with (HOUSE_STREAM, seed)).

Splits, fixed forever (`house_split`): seeds 0-799999 train, 800000-899999 val, 900000-999999
test. "house:<split>" as --scenes stands for that split's houses in seed order
(`HouseSceneIds`): episode N of a generated suite lies in the split's N-th house.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from activenav.sim.config import WorldConfig
from activenav.sim.navgrid import build_navgrid
from activenav.sim.scene import Scene
from activenav.sim.scenes.furnish import FurnitureConfig, furnish_room, label_rooms
from activenav.sim.scenes.house_layout import HouseConfig, connect_rooms, draw_layout, wall_boxes

log = logging.getLogger(__name__)

HOUSE_STREAM = 0x4855_5345
"""First word of the generator's seed sequence ("HUSE"), so house:<n> never draws the numbers
procedural:<n> draws."""

HOUSE_SPLITS: dict[str, range] = {
    "train": range(0, 800_000),
    "val": range(800_000, 900_000),
    "test": range(900_000, 1_000_000),
}
"""Seeds of each split (disjoint, together 0..999999)."""


def house_split(seed: int) -> str:
    """'train', 'val' or 'test' of a house seed; ValueError outside 0..999999."""
    for split, seeds in HOUSE_SPLITS.items():
        if seed in seeds:
            return split
    raise ValueError(f"house seed must be in 0..999999, got {seed}")


class HouseSceneIds(Sequence):
    """The scene ids "house:<seed>" of one split, in seed order, without listing them all."""

    def __init__(self, split: str):
        if split not in HOUSE_SPLITS:
            raise ValueError(f"house split must be one of {', '.join(HOUSE_SPLITS)}, got '{split}'")
        self.split = split
        self._seeds = HOUSE_SPLITS[split]

    def __len__(self) -> int:
        return len(self._seeds)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [f"house:{s}" for s in self._seeds[index]]
        return f"house:{self._seeds[index]}"


def _draw_layout(rng: np.random.Generator, cfg: HouseConfig, wall_t: float):
    for _ in range(cfg.max_layout_tries):
        width, depth, rooms = draw_layout(rng, cfg)
        count = sum(r.kind != "corridor" for r in rooms)
        if cfg.rooms[0] <= count <= cfg.rooms[1] and connect_rooms(rng, cfg, rooms, wall_t):
            return width, depth, rooms
    raise ValueError(f"no house layout with {cfg.rooms[0]}-{cfg.rooms[1]} rooms in {cfg.max_layout_tries} draws")


def generate_multiroom_house(
    seed: int,
    world: WorldConfig = WorldConfig(),
    cfg: HouseConfig = HouseConfig(),
    furniture: FurnitureConfig = FurnitureConfig(),
) -> Scene:
    """The house of `seed` on the footprint [0, W] x [0, H] (wall centre lines). Same arguments,
    same scene. Furniture groups are dropped, last placed first, until the navigable interior is
    one connected component (placement keeps pieces apart, so this is rare).

    meta: source, seed, split, footprint_m (W, H), area_m2 (W * H), rooms (count, corridors not
    counted), corridors, room_labels, room_rects ((label, x0, y0, x1, y1) of every room and corridor,
    wall centre lines), doors, openings (wide living-area openings), door_spans ((kind, vertical,
    pos, lo, hi) of each: a gap in the wall line x = pos (vertical) or y = pos over [lo, hi]),
    furniture."""
    rng = np.random.default_rng([HOUSE_STREAM, seed])
    t = world.wall_thickness_m
    width, depth, rooms = _draw_layout(rng, cfg, t)
    label_rooms(rooms, rng, furniture)
    walls = tuple(wall_boxes(rooms, t, world.wall_height_m))
    groups = [g for r in rooms for g in furnish_room(r, rng, t, furniture)]
    openings = {o for r in rooms for o in r.openings}
    scene_id = f"house:{seed}"
    meta = {
        "source": "house", "seed": seed, "split": house_split(seed), "footprint_m": (width, depth),
        "area_m2": round(width * depth, 2), "rooms": sum(r.kind != "corridor" for r in rooms),
        "corridors": sum(r.kind == "corridor" for r in rooms),
        "room_labels": tuple(r.label for r in rooms if r.kind != "corridor"),
        "room_rects": tuple((r.label, r.x0, r.y0, r.x1, r.y1) for r in rooms),
        "doors": sum(o.kind == "door" for o in openings), "openings": sum(o.kind == "open" for o in openings),
        "door_spans": tuple(sorted((o.kind, o.vertical, o.pos, o.lo, o.hi) for o in openings if o.kind != "none")),
    }
    bounds = (-t / 2, -t / 2, width + t / 2, depth + t / 2)
    while True:
        boxes = tuple(b for g in groups for _, b in g)
        scene = Scene(scene_id, walls, boxes, bounds, dict(meta))
        if not groups or build_navgrid(scene).component_labels().max() <= 1:
            break
        log.debug("%s: furniture splits the interior; dropping a %s", scene_id, groups[-1][0][0])
        groups.pop()
    scene.meta["furniture"] = tuple(name for g in groups for name, _ in g)
    return scene
