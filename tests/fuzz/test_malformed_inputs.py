"""Fuzzing the file inputs: whatever bytes a plan, map, dataset or checkpoint holds, loading it
either works or raises the one-line InputError the CLI prints (never another exception, never a
hang: each example is small, so a hang would show as the test's own timeout)."""

import gzip
import json
import shutil

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from activenav.camera import SHIPPED_EXPO_CHECKPOINT
from activenav.camera.expo_policy import load_expo_inference
from activenav.errors import InputError
from activenav.sim.scenes.lifull import load_lifull
from activenav.sim.scenes.rosmap import load_rosmap
from activenav.task.dataset import load_dataset

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

CATEGORIES = st.sampled_from(["wall", "door", "toilet", "bedroom", "point", "kitchen", "xyz", ""])
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-10**9, 10**9).map(str),
                    st.sampled_from(["3_90", "1e400", "-0", "0x1f", "abc", "", "1.5.2", "nan", "inf"]))
PLAN_LINE = st.lists(st.one_of(NUMBERS, CATEGORIES), min_size=0, max_size=9).map("\t".join)


def one_line(err: InputError) -> bool:
    return "\n" not in str(err) and str(err).strip() != ""


@FUZZ
@given(lines=st.lists(PLAN_LINE, min_size=0, max_size=12))
def test_any_lifull_plan_loads_or_is_one_line(tmp_path, lines):
    path = tmp_path / "plan.txt"
    path.write_text("0\t0\t100\t0\twall\t1\t1\n" + "\n".join(lines) + "\n")
    try:
        load_lifull(path)
    except InputError as err:
        assert one_line(err) and str(path) in str(err)


YAML_VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6), st.booleans(),
                        st.text(max_size=8), st.none(), st.lists(st.floats(allow_nan=False), max_size=4))


@FUZZ
@given(values=st.fixed_dictionaries({k: YAML_VALUES for k in ("resolution", "negate", "occupied_thresh",
                                                              "free_thresh", "origin")}),
       drop=st.sets(st.sampled_from(["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"])),
       pixels=st.integers(1, 40))
def test_any_ros_map_yaml_loads_or_is_one_line(tmp_path, values, drop, pixels):
    import cv2

    img = np.full((pixels, pixels), 254, np.uint8)
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    cv2.imwrite(str(tmp_path / "m.pgm"), img)
    meta = {"image": "m.pgm", **values}
    for key in drop:
        meta.pop(key, None)
    path = tmp_path / "m.yaml"
    path.write_text(json.dumps(meta))  # JSON is YAML
    try:
        load_rosmap(path)
    except InputError as err:
        assert one_line(err) and str(path) in str(err)


JSON_LEAF = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                      st.text(max_size=10))
JSON = st.recursive(JSON_LEAF, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                     st.dictionaries(st.text(max_size=12), inner, max_size=4)),
                    max_leaves=20)
GOOD_EPISODE = {"episode_id": "0", "scene_id": "procedural:1", "start_position": [0.0, 0.0, 0.0],
                "start_rotation": [0.0, 0.0, 0.0, 1.0],
                "goals": [{"object_category": "red", "position": [1.0, 0.0, 2.0]}],
                "info": {"geodesic_distance": 2.5, "geodesic_distances": [2.5]}}


@FUZZ
@given(key=st.sampled_from(sorted(GOOD_EPISODE)), value=JSON, whole=st.booleans())
def test_any_dataset_loads_or_is_one_line(tmp_path, key, value, whole):
    document = value if whole else {"episodes": [dict(GOOD_EPISODE, **{key: value})]}
    path = tmp_path / "d.json.gz"
    path.write_bytes(gzip.compress(json.dumps(document).encode()))
    try:
        load_dataset(path)
    except InputError as err:
        assert one_line(err) and str(path) in str(err)


@FUZZ
@given(cut=st.integers(0, 10**6), flips=st.lists(st.integers(0, 10**6), max_size=8))
def test_any_damaged_expo_checkpoint_loads_or_is_one_line(tmp_path, cut, flips):
    data = bytearray(SHIPPED_EXPO_CHECKPOINT.read_bytes())
    for i in flips:
        data[i % len(data)] ^= 0xFF
    path = tmp_path / "expo.pt"
    path.write_bytes(bytes(data[: max(1, len(data) - cut)]))
    try:
        load_expo_inference(path)
    except InputError as err:
        assert one_line(err) and str(path) in str(err)


def test_the_unmutated_inputs_load(tmp_path):
    """The fuzzed inputs start from files that load: a mutation, not the base, makes them fail."""
    path = tmp_path / "d.json.gz"
    path.write_bytes(gzip.compress(json.dumps({"episodes": [GOOD_EPISODE]}).encode()))
    assert load_dataset(path)[0].goals == (("red", 1.0, -2.0),)
    shutil.copy(SHIPPED_EXPO_CHECKPOINT, tmp_path / "expo.pt")
    assert load_expo_inference(tmp_path / "expo.pt") is not None
    (tmp_path / "plan.txt").write_text("0\t0\t100\t0\twall\t1\t1\n0\t100\t100\t100\twall\t1\t1\n"
                                       "0\t0\t0\t100\twall\t1\t1\n100\t0\t100\t100\twall\t1\t1\n")
    assert load_lifull(tmp_path / "plan.txt").walls
