"""LIFULL plan loader on hand-made plans: door cutting, exterior doors, scale, y flip, errors."""

import math

import numpy as np
import pytest

from activenav.errors import SceneFormatError
from activenav.sim.navgrid import build_navgrid
from activenav.sim.scenes.lifull import load_lifull

# Two rooms of 98 x 98 px side by side (outer walls x 0..200, y 0..100; middle wall x = 100).
# The door on the middle wall is drawn 1 px off it, y 40..89 (49 px = 0.8 m after scaling).
TWO_ROOMS = [
    "0\t0\t200\t0\twall\t1\t1",
    "0\t100\t200\t100\twall\t1\t1",
    "0\t0\t0\t100\twall\t1\t1",
    "200\t0\t200\t100\twall\t1\t1",
    "100\t0\t100\t100\twall\t1\t1",
    "101\t40\t101\t89\tdoor\t1\t2",
    "10\t5\t30\t25\ttoilet\t1\t1",
    "40\t40\t60\t60\tbedroom\t1\t1",
    "50\t50\t50\t50\tpoint\t2\t1",
]
SCALE = 0.8 / 49


def write(tmp_path, lines, name="plan.txt"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def px(x, y):
    return x * SCALE, -y * SCALE


def test_door_connects_rooms_and_walls_block_elsewhere(tmp_path):
    scene = load_lifull(write(tmp_path, TWO_ROOMS))
    assert scene.scene_id == "lifull:plan"
    assert scene.meta["px_per_m"] == pytest.approx(49 / 0.8)
    assert scene.meta["doors_cut"] == 1 and scene.meta["doors_closed"] == 0
    grid = build_navgrid(scene)
    assert grid.component_labels().max() == 1
    a, b = px(50, 20), px(150, 20)
    d = grid.geodesic_distance_m(a, b)
    # Through the door (y 40..89 px): at least down to the door's top at y = 40 px and back.
    via_door = math.dist(a, px(100, 40 + 6)) + math.dist(px(100, 40 + 6), b)
    assert via_door * 0.98 < d < via_door * 1.15
    path = grid.shortest_path(a, b)
    crossing = path[np.abs(path[:, 0] - 100 * SCALE) < 0.05]
    assert len(crossing) and (-crossing[:, 1] / SCALE > 40).all() and (-crossing[:, 1] / SCALE < 89).all()


def test_without_the_door_rooms_are_separate(tmp_path):
    scene = load_lifull(write(tmp_path, [l for l in TWO_ROOMS if "door" not in l]))
    grid = build_navgrid(scene)
    assert grid.component_labels().max() == 2
    assert math.isinf(grid.geodesic_distance_m(px(50, 20), px(150, 20)))


def test_door_over_a_gap_stays_open(tmp_path):
    lines = [l for l in TWO_ROOMS if not l.startswith("100\t0\t100")]
    lines += ["100\t0\t100\t40\twall\t1\t1", "100\t89\t100\t100\twall\t1\t1"]
    grid = build_navgrid(load_lifull(write(tmp_path, lines)))
    assert grid.component_labels().max() == 1


def test_exterior_door_is_closed_and_outside_not_navigable(tmp_path):
    lines = TWO_ROOMS + ["20\t100\t69\t100\tdoor\t1\t1"]  # entrance in the south outer wall
    scene = load_lifull(write(tmp_path, lines))
    assert scene.meta["doors_closed"] == 1 and scene.meta["doors_cut"] == 1
    grid = build_navgrid(scene)
    assert grid.component_labels().max() == 1
    assert not grid.is_navigable(*px(45, 130))  # 30 px outside the entrance
    assert grid.is_navigable(*px(45, 80))


def test_y_axis_flipped_north_up_and_fixtures(tmp_path):
    scene = load_lifull(write(tmp_path, TWO_ROOMS))
    (toilet,) = scene.fixtures
    assert (toilet.cx_m, toilet.cy_m) == pytest.approx(px(20, 15))
    assert toilet.height_m == pytest.approx(0.4)
    assert toilet.half_x_m == pytest.approx(10 * SCALE)
    # Top of the image (pixel y 0) is the north: largest world y.
    assert scene.bounds_m[3] == pytest.approx(0.0 + 0.1)
    assert scene.bounds_m[1] == pytest.approx(-100 * SCALE - 0.1)
    assert scene.meta["rooms"] == (("bedroom", pytest.approx(px(50, 50)[0]), pytest.approx(px(50, 50)[1])),)


def test_seven_field_rows_without_trailing_values_parse(tmp_path):
    load_lifull(write(tmp_path, TWO_ROOMS + ["10\t70\t30\t90\tspecial\t1"]))


@pytest.mark.parametrize(
    "bad, where",
    [("10\t20\t30\twall", "line 10"), ("10\tabc\t30\t40\twall\t1\t1", "line 10"),
     ("1 2 3 4 wall 1 1 9", "line 10")],
)
def test_bad_line_names_file_and_line(tmp_path, bad, where):
    path = write(tmp_path, TWO_ROOMS + [bad])
    with pytest.raises(SceneFormatError) as info:
        load_lifull(path)
    msg = str(info.value)
    assert str(path) in msg and where in msg and "\n" not in msg


def test_no_walls_is_an_error(tmp_path):
    path = write(tmp_path, ["101\t40\t101\t89\tdoor\t1\t2", "10\t5\t30\t25\ttoilet\t1\t1"])
    with pytest.raises(SceneFormatError, match="no wall"):
        load_lifull(path)


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(SceneFormatError, match="cannot read"):
        load_lifull(tmp_path / "nope.txt")


@pytest.mark.parametrize("far", ["1e7", "1e300", "inf"])
def test_a_plan_with_a_far_away_wall_is_refused_before_rasterising(tmp_path, far):
    path = write(tmp_path, TWO_ROOMS + [f"0\t0\t{far}\t0\twall\t1\t1"])
    with pytest.raises(SceneFormatError, match=r"plan.txt: (spans .* at most 240 m a side|line 10: a coordinate .* is not a number)"):
        load_lifull(path)


@pytest.mark.parametrize("token", ["3_90", "nan", "infinity", "0x10"])
def test_coordinates_are_plain_numbers(tmp_path, token):
    path = write(tmp_path, TWO_ROOMS + [f"0\t0\t{token}\t0\twall\t1\t1"])
    with pytest.raises(SceneFormatError, match="line 10: a coordinate .* is not a number"):
        load_lifull(path)
