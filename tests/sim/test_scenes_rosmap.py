"""ROS map_server loader on synthetic maps: thresholds, y flip, streak cleaning, run merging, errors."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from activenav.errors import SceneFormatError
from activenav.sim.navgrid import build_navgrid, rasterize_obstacles
from activenav.sim.scenes.rosmap import merge_runs, load_rosmap

UNKNOWN, FREE, OCC = 205, 254, 0
RES = 0.1
YAML = "image: {image}\nresolution: 0.1\norigin: [-2.0, 1.0, 0.0]\nnegate: {negate}\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


def room_image():
    """80 x 60 px: a 30 x 20 px free room with a wall ring in the TOP rows, plus a 1 px free
    streak from its east wall into unknown space."""
    img = np.full((60, 80), UNKNOWN, np.uint8)
    img[5:27, 10:42] = OCC
    img[6:26, 11:41] = FREE
    img[15, 41:75] = FREE  # lidar streak through a gap in the east wall
    return img


def write_map(tmp_path, img, negate=0, name="map", text=None):
    cv2.imwrite(str(tmp_path / f"{name}.pgm"), 255 - img if negate else img)
    yaml_path = tmp_path / f"{name}.yaml"
    yaml_path.write_text(text if text is not None else YAML.format(image=f"{name}.pgm", negate=negate))
    return yaml_path


def world_of(row, col, h=60):
    return -2.0 + (col + 0.5) * RES, 1.0 + (h - 1 - row + 0.5) * RES


def test_room_is_navigable_streak_and_unknown_are_not(tmp_path):
    scene = load_rosmap(write_map(tmp_path, room_image()))
    grid = build_navgrid(scene)
    assert grid.component_labels().max() == 1
    assert grid.is_navigable(*world_of(16, 25))  # room centre (top of the image = north)
    assert not grid.is_navigable(*world_of(15, 60))  # on the streak
    assert not grid.is_navigable(*world_of(45, 25))  # unknown, south of the room
    area = grid.navigable.sum() * grid.resolution_m**2
    assert 0.6 * 3.0 * 2.0 < area < 3.0 * 2.0
    # The wall ring closes the gap the streak went through.
    occ = rasterize_obstacles(scene, 0.05, grid.origin_x_m, grid.origin_y_m, *grid.shape)
    r, c = grid.cell_of(*world_of(15, 41))
    assert occ[r, c]
    assert scene.bounds_m == pytest.approx((-2.0, 1.0, -2.0 + 8.0, 1.0 + 6.0))


def test_negate_gives_the_same_walls(tmp_path):
    a = load_rosmap(write_map(tmp_path, room_image(), negate=0, name="a"))
    b = load_rosmap(write_map(tmp_path, room_image(), negate=1, name="b"))
    assert a.walls == b.walls and len(a.walls) > 0


def test_wall_ring_is_merged_into_few_boxes(tmp_path):
    img = np.full((50, 50), UNKNOWN, np.uint8)
    img[10:40, 10:40] = FREE
    scene = load_rosmap(write_map(tmp_path, img))
    # Ring around a 30 x 30 free square: top run, bottom run, left and right columns.
    assert len(scene.walls) == 4
    total = sum(4 * b.half_x_m * b.half_y_m for b in scene.walls)
    assert total == pytest.approx((32 * 32 - 30 * 30) * RES * RES)


@settings(max_examples=60, deadline=None)
@given(arrays(bool, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_merge_runs_covers_exactly_once(cells):
    cover = np.zeros(cells.shape, int)
    for r0, c0, r1, c1 in merge_runs(cells):
        cover[r0 : r1 + 1, c0 : c1 + 1] += 1
    assert np.array_equal(cover, cells.astype(int))


def check_error(yaml_path, fragment):
    with pytest.raises(SceneFormatError) as info:
        load_rosmap(yaml_path)
    msg = str(info.value)
    assert str(yaml_path) in msg and fragment in msg and "\n" not in msg


def test_missing_key(tmp_path):
    text = YAML.format(image="m.pgm", negate=0).replace("free_thresh: 0.196\n", "")
    check_error(write_map(tmp_path, room_image(), name="m", text=text), "missing key 'free_thresh'")


def test_bad_types(tmp_path):
    text = YAML.format(image="m.pgm", negate=0).replace("resolution: 0.1", "resolution: fine")
    check_error(write_map(tmp_path, room_image(), name="m", text=text), "'resolution' must be a number")
    text = YAML.format(image="m.pgm", negate=0).replace("[-2.0, 1.0, 0.0]", "[1, 2]")
    check_error(write_map(tmp_path, room_image(), name="m", text=text), "'origin'")
    text = YAML.format(image="m.pgm", negate=0).replace("negate: 0", "negate: 3")
    check_error(write_map(tmp_path, room_image(), name="m", text=text), "'negate'")


def test_missing_and_unreadable_image(tmp_path):
    yaml_path = tmp_path / "m.yaml"
    yaml_path.write_text(YAML.format(image="absent.pgm", negate=0))
    check_error(yaml_path, "not found")
    (tmp_path / "junk.pgm").write_bytes(b"this is not an image")
    yaml_path.write_text(YAML.format(image="junk.pgm", negate=0))
    check_error(yaml_path, "cannot decode")


def test_no_free_space(tmp_path):
    check_error(write_map(tmp_path, np.full((30, 30), UNKNOWN, np.uint8)), "no free space")


def test_invalid_yaml(tmp_path):
    yaml_path = tmp_path / "m.yaml"
    yaml_path.write_text("image: [unclosed\n")
    check_error(yaml_path, "invalid yaml")


@pytest.mark.parametrize("resolution, message", [("0.000001", "'resolution' must be in [0.005, 1.0]"),
                                                  ("1000000.0", "'resolution' must be in [0.005, 1.0]")])
def test_resolution_out_of_range(tmp_path, resolution, message):
    text = YAML.format(image="m.pgm", negate=0).replace("resolution: 0.1", f"resolution: {resolution}")
    check_error(write_map(tmp_path, room_image(), name="m", text=text), message)


def test_a_map_larger_than_the_agent_map_is_refused_before_decoding(tmp_path):
    # 2600 px at 0.1 m = 260 m wide: refused from the header (no pixel decoded)
    text = YAML.format(image="big.pgm", negate=0)
    (tmp_path / "big.pgm").write_bytes(b"P5\n2600 10\n255\n" + bytes(2600 * 10))
    (tmp_path / "big.yaml").write_text(text)
    check_error(tmp_path / "big.yaml", "spans 260 x 1 m; at most 240 m a side")
    (tmp_path / "huge.pgm").write_bytes(b"P5\n9000 9000\n255\n")  # header only: 81 M pixels announced
    (tmp_path / "huge.yaml").write_text(YAML.format(image="huge.pgm", negate=0).replace("0.1", "0.01"))
    check_error(tmp_path / "huge.yaml", "9000 x 9000 px; at most 64000000 pixels")


def test_negate_must_be_an_integer_not_a_boolean(tmp_path):
    text = YAML.format(image="m.pgm", negate="true")
    check_error(write_map(tmp_path, room_image(), name="m", text=text), "'negate' must be 0 or 1")
