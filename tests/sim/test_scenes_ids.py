"""Scene ids, the --scenes path expansion, the shared-data locator and the LIFULL split."""

import cv2
import numpy as np
import pytest

from activenav.errors import SceneFormatError
from activenav.sim.scenes import lifull_split, load_scene, scene_ids_from_path, shared_root

PLAN = "0\t0\t100\t0\twall\n0\t80\t100\t80\twall\n0\t0\t0\t80\twall\n100\t0\t100\t80\twall\n"
YAML = "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


def make_data(tmp_path):
    (tmp_path / "abc.txt").write_text(PLAN)
    img = np.full((50, 50), 205, np.uint8)
    img[10:40, 10:40] = 254
    cv2.imwrite(str(tmp_path / "m.pgm"), img)
    (tmp_path / "m.yaml").write_text(YAML)
    (tmp_path / "notes.md").write_text("ignored")


def test_procedural_ids():
    assert load_scene("procedural:5").scene_id == "procedural:5"
    assert load_scene("procedural:5:8").meta["footprint_m"] == (8.0, 8.0)


@pytest.mark.parametrize("bad", ["procedural:x", "procedural:1:2:3", "procedural:1:2", "nothing", "lifull:", "foo:bar"])
def test_bad_ids(bad):
    with pytest.raises(SceneFormatError) as info:
        load_scene(bad)
    assert str(info.value).startswith(bad)


def test_every_registered_scheme_loads_its_ids(tmp_path):
    """The registry's schemes are what load_scene reads: each one's loader builds a scene with the
    id it was given, and a scheme outside it is refused with the list."""
    from activenav.registry import SCENE_SCHEMES

    make_data(tmp_path)
    ids = {"procedural": "procedural:5", "house": "house:3", "lifull": f"lifull:{tmp_path / 'abc.txt'}",
           "rosmap": f"rosmap:{tmp_path / 'm.yaml'}"}
    assert set(SCENE_SCHEMES) == set(ids)
    for scheme, scene_id in ids.items():
        assert load_scene(scene_id).scene_id == scene_id, scheme
    with pytest.raises(SceneFormatError, match=r"unknown scene scheme 'foo' \(procedural, house, lifull, rosmap\)"):
        load_scene("foo:bar")


def test_lifull_and_rosmap_ids(tmp_path):
    make_data(tmp_path)
    scene = load_scene("lifull:abc", scenes_root=tmp_path)
    assert scene.scene_id == "lifull:abc" and scene.meta["path"] == str(tmp_path / "abc.txt")
    with pytest.raises(SceneFormatError, match="not found"):
        load_scene("lifull:zzz", scenes_root=tmp_path)
    assert load_scene(f"rosmap:{tmp_path / 'm.yaml'}").meta["source"] == "rosmap"
    with pytest.raises(SceneFormatError, match="not found"):
        load_scene(f"rosmap:{tmp_path / 'absent.yaml'}")


def test_scene_ids_from_path_roundtrip(tmp_path):
    make_data(tmp_path)
    ids = scene_ids_from_path(tmp_path)
    assert ids == [f"lifull:{(tmp_path / 'abc.txt').resolve()}", f"rosmap:{(tmp_path / 'm.yaml').resolve()}"]
    assert [load_scene(i).scene_id for i in ids] == ids
    assert scene_ids_from_path(tmp_path / "m.yaml") == ids[1:]
    with pytest.raises(SceneFormatError):
        scene_ids_from_path(tmp_path / "absent")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SceneFormatError, match="no LIFULL"):
        scene_ids_from_path(empty)


def test_shared_root_env(tmp_path, monkeypatch):
    monkeypatch.setenv("ACTIVENAV_SHARED", str(tmp_path))
    assert shared_root() == tmp_path
    monkeypatch.setenv("ACTIVENAV_SHARED", str(tmp_path / "absent"))
    assert shared_root() is None


def test_lifull_split_fixed_and_proportioned():
    stems = [f"{i:028x}" for i in range(2000)]
    splits = [lifull_split(s) for s in stems]
    assert splits == [lifull_split(s) for s in stems]
    frac = {k: splits.count(k) / len(splits) for k in ("train", "val", "test")}
    assert frac["train"] == pytest.approx(0.8, abs=0.03)
    assert frac["val"] == pytest.approx(0.1, abs=0.02) and frac["test"] == pytest.approx(0.1, abs=0.02)
    # Pinned values (sha256(stem)[:8] mod 10 = 9, 2, 9): the split must never change.
    pinned = ("0024ff88ae076e8e803549f8b2b5", "00515dc676c9a835d48c9ea47a6e", "0104e944563214b1b99008840ac5")
    assert [lifull_split(s) for s in pinned] == ["test", "train", "test"]
