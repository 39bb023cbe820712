"""Multi-room houses (house:<seed>): sizes, rooms, one connected interior, open doors, fixed splits."""

from pathlib import Path

import numpy as np
import pytest

from activenav.errors import InputError, SceneFormatError
from activenav.sim.config import WorldConfig
from activenav.sim.navgrid import build_navgrid
from activenav.sim.scenes import (HouseSceneIds, generate_house, generate_multiroom_house, house_split, load_scene,
                                  scene_ids_from_path)
from activenav.sim.scenes.house import HOUSE_SPLITS
from activenav.suite import EpisodeSuite, SuiteSpec
from activenav.task.episodes import generate_episodes

SEEDS = [*range(0, 40), *range(800_000, 800_040), *range(900_000, 900_040)]
"""120 houses, 40 from each split."""


def as_tuple(scene):
    return scene.scene_id, scene.walls, scene.fixtures, scene.bounds_m


@pytest.fixture(scope="module")
def houses():
    return {seed: generate_multiroom_house(seed) for seed in SEEDS}


def test_same_seed_same_house_other_seed_other_house():
    a, b = generate_multiroom_house(800_123), generate_multiroom_house(800_123)
    assert as_tuple(a) == as_tuple(b) and a.meta == b.meta
    assert generate_multiroom_house(800_124).walls != a.walls


def test_not_the_procedural_house_of_the_same_number():
    house, procedural = generate_multiroom_house(5), generate_house(5)
    assert house.scene_id == "house:5" != procedural.scene_id
    assert house.walls != procedural.walls
    assert house.meta["footprint_m"] != procedural.meta["footprint_m"]


def test_area_rooms_doors_and_furniture_ranges(houses):
    areas, rooms = [], []
    for seed, scene in houses.items():
        m = scene.meta
        width, depth = m["footprint_m"]
        assert m["area_m2"] == pytest.approx(width * depth, abs=0.01)
        assert 80.0 <= m["area_m2"] <= 400.0
        assert 6 <= m["rooms"] <= 15 and len(m["room_labels"]) == m["rooms"]
        assert m["corridors"] >= 1
        # Every room but the living room (open to the corridor) needs a door or an opening.
        assert m["doors"] + m["openings"] >= m["rooms"] - 1
        assert len(scene.fixtures) == len(m["furniture"]) >= 5
        assert m["split"] == house_split(seed)
        areas.append(m["area_m2"])
        rooms.append(m["rooms"])
    # The ranges are used, not only respected: small and large houses, few and many rooms.
    assert min(areas) < 110 and max(areas) > 330
    assert min(rooms) == 6 and max(rooms) >= 13
    assert np.corrcoef(areas, rooms)[0, 1] > 0.6  # larger houses have more rooms


def test_rooms_tile_the_footprint(houses):
    for scene in list(houses.values())[::6]:
        width, depth = scene.meta["footprint_m"]
        rects = scene.meta["room_rects"]
        assert sum((x1 - x0) * (y1 - y0) for _, x0, y0, x1, y1 in rects) == pytest.approx(width * depth, abs=0.05)
        short_sides = [min(x1 - x0, y1 - y0) for label, x0, y0, x1, y1 in rects if label != "corridor"]
        assert min(short_sides) >= 2.4 - 1e-6


def test_one_connected_navigable_component(houses):
    for scene in list(houses.values())[::3]:
        grid = build_navgrid(scene)
        assert grid.component_labels().max() == 1
        navigable_m2 = grid.navigable.sum() * grid.resolution_m**2
        assert 0.45 * scene.meta["area_m2"] < navigable_m2 < scene.meta["area_m2"]


def test_doors_are_open_and_lead_through_the_wall(houses):
    # Every point of the 1 m segment across each door's centre, perpendicular to its wall, is
    # navigable for the body: the door is open and nothing stands in front of it on either side.
    checked = 0
    for scene in list(houses.values())[::4]:
        grid = build_navgrid(scene)
        for kind, vertical, pos, lo, hi in scene.meta["door_spans"]:
            assert hi - lo >= 0.8 - 1e-6
            mid = (lo + hi) / 2
            a, b = ((pos - 0.5, mid), (pos + 0.5, mid)) if vertical else ((mid, pos - 0.5), (mid, pos + 0.5))
            for f in np.linspace(0.0, 1.0, 41):
                point = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
                assert grid.is_navigable(*point), (scene.scene_id, kind, pos, lo, hi, point)
            checked += 1
    assert checked > 150


def test_walls_and_furniture_dimensions(houses):
    heights = set()
    for scene in houses.values():
        xmin, ymin, xmax, ymax = scene.bounds_m
        assert all(b.height_m == WorldConfig().wall_height_m for b in scene.walls)
        assert all(min(b.half_x_m, b.half_y_m) == pytest.approx(0.05) for b in scene.walls)
        assert all(b.half_x_m > 0.03 and b.half_y_m > 0.03 for b in scene.walls)  # no stubs
        for b in scene.fixtures:
            assert xmin < b.cx_m - b.half_x_m and b.cx_m + b.half_x_m < xmax
            assert ymin < b.cy_m - b.half_y_m and b.cy_m + b.half_y_m < ymax
        heights |= {b.height_m for b in scene.fixtures}
    camera_m = 0.88
    assert min(heights) < 0.5 and max(heights) > 1.5  # low pieces the camera sees over, tall ones it does not
    assert any(h < camera_m for h in heights) and any(h > camera_m for h in heights)


def test_splits_are_disjoint_fixed_and_cover_the_seeds():
    seeds = [set(r) for r in HOUSE_SPLITS.values()]
    assert sum(len(s) for s in seeds) == len(set().union(*seeds)) == 1_000_000
    assert (house_split(0), house_split(799_999), house_split(800_000), house_split(899_999),
            house_split(900_000), house_split(999_999)) == ("train", "train", "val", "val", "test", "test")
    for bad in (-1, 1_000_000):
        with pytest.raises(ValueError):
            house_split(bad)
    val = HouseSceneIds("val")
    assert (len(val), val[0], val[-1], val[2:4]) == (100_000, "house:800000", "house:899999",
                                                     ["house:800002", "house:800003"])
    with pytest.raises(ValueError):
        HouseSceneIds("dev")


def test_scene_ids_and_suite():
    assert as_tuple(load_scene("house:800001")) == as_tuple(generate_multiroom_house(800_001))
    for bad in ("house:x", "house:-1", "house:1000000", "house:1.5"):
        with pytest.raises(SceneFormatError):
            load_scene(bad)
    ids = scene_ids_from_path(Path("house:test"))
    assert isinstance(ids, HouseSceneIds) and ids.split == "test"
    with pytest.raises(SceneFormatError):
        scene_ids_from_path(Path("house:dev"))
    suite = EpisodeSuite(SuiteSpec(scenes=Path("house:val"), num_goals=3), size=3)
    assert [suite.scene_id_for(i) for i in range(3)] == ["house:800000", "house:800001", "house:800002"]
    assert suite.episode(1).scene_id == "house:800001"
    assert EpisodeSuite(SuiteSpec(scenes=Path("house:val"), split="val")).scene_id_for(0) == "house:800000"
    with pytest.raises(InputError):
        EpisodeSuite(SuiteSpec(scenes=Path("house:val"), split="test"))


def test_hosts_3on_episodes(houses):
    for i, scene in enumerate(list(houses.values())[::10]):
        grid = build_navgrid(scene)
        (episode,) = generate_episodes(scene.scene_id, grid, 1, 3, np.random.default_rng(i))
        assert all(2.0 <= leg <= 20.0 for leg in episode.geodesic_distances_m)
