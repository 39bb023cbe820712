"""Dataset files: habitat frame mapping, round trip, atomic writes, one-line schema errors."""

import copy
import dataclasses
import gzip
import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from activenav.errors import EpisodeFormatError
from activenav.task.dataset import episode_to_dict, load_dataset, save_dataset
from activenav.task.episodes import Episode, generate_episodes

EP = Episode(
    episode_id="0",
    scene_id="procedural:7",
    start_xy_m=(1.25, -2.5),
    start_yaw_rad=math.pi / 2,
    goals=(("red", 3.0, 4.0), ("cyan", -1.0, 0.5)),
    geodesic_distances_m=(7.5, 5.25),
)


def test_habitat_frame_mapping():
    d = episode_to_dict(EP)
    assert d["start_position"] == [1.25, 0.0, 2.5]  # [x, 0, -y]
    assert d["goals"][1] == {"object_category": "cyan", "position": [-1.0, 0.0, -0.5]}
    assert d["info"] == {"geodesic_distance": 12.75, "geodesic_distances": [7.5, 5.25]}
    for yaw in (0.0, 0.3, math.pi / 2, -2.0, math.pi):
        q = episode_to_dict(Episode("0", "procedural:7", (0, 0), yaw, EP.goals, (1.0, 1.0)))[
            "start_rotation"
        ]
        # Independent check: the quaternion turns our forward (+x, habitat +x) into the habitat
        # direction [cos, 0, -sin], which is our (cos yaw, sin yaw).
        hx, hy, hz = Rotation.from_quat(q).apply([1.0, 0.0, 0.0])  # scipy order: x, y, z, w
        assert (hx, hy, -hz) == pytest.approx((math.cos(yaw), 0.0, math.sin(yaw)), abs=1e-12)


def test_round_trip_and_deterministic_bytes(tmp_path, hand_grid):
    grid = hand_grid([(0, 100, 0, 100)], (100, 100))
    episodes = generate_episodes("procedural:9", grid, 6, 3, np.random.default_rng(1))
    episodes.append(dataclasses.replace(EP, episode_id="6b"))
    path = tmp_path / "ds.json.gz"
    save_dataset(path, episodes)
    loaded = load_dataset(path)
    assert len(loaded) == len(episodes)
    for a, b in zip(loaded, episodes):
        assert (a.episode_id, a.scene_id, a.goals, a.geodesic_distances_m, a.start_xy_m) == (
            b.episode_id, b.scene_id, b.goals, b.geodesic_distances_m, b.start_xy_m)
        assert a.start_yaw_rad == pytest.approx(b.start_yaw_rad, abs=1e-12)
    first = path.read_bytes()
    save_dataset(path, episodes)  # overwrite in place
    assert path.read_bytes() == first
    assert [p.name for p in tmp_path.iterdir()] == ["ds.json.gz"]  # no temp file left


def test_failed_write_leaves_old_file(tmp_path):
    path = tmp_path / "ds.json.gz"
    save_dataset(path, [EP])
    before = path.read_bytes()
    bad = Episode("1", "procedural:7", (0.0, 0.0), 0.0, EP.goals, (object(), 1.0))
    with pytest.raises(TypeError):
        save_dataset(path, [EP, bad])
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["ds.json.gz"]


def _write(path, document):
    with gzip.open(path, "wt", encoding="utf-8") as f:
        json.dump(document, f)


def _doc(n=4):
    return {"episodes": [dict(episode_to_dict(EP), episode_id=str(i)) for i in range(n)]}


def _mutate(fn):
    doc = _doc()
    fn(doc["episodes"][3])
    return doc


CASES = [
    (lambda e: e["goals"][1].update(position=[1.0, 0.0]), "episode 3: goals[1].position must be 3 numbers"),
    (lambda e: e["goals"][1].update(position=[1.0, "0", 2.0]), "episode 3: goals[1].position must be 3 numbers"),
    (lambda e: e["goals"][0].update(position=[1.0, True, 2.0]), "goals[0].position must be 3 numbers"),
    (lambda e: e["goals"][0].update(object_category="purple"), "goals[0].object_category 'purple' is not one of"),
    (lambda e: e["goals"][0].pop("object_category"), "goals[0] is missing key 'object_category'"),
    (lambda e: e["goals"][1].update(object_category="red"), "distinct object_category"),
    (lambda e: e.pop("scene_id"), "episode 3: episode is missing key 'scene_id'"),
    (lambda e: e.update(scene_id=7), "scene_id must be a non-empty string"),
    (lambda e: e.update(scene_id="mp3d/x.glb"), "scene_id 'mp3d/x.glb' must start with one of"),
    (lambda e: e.update(episode_id="0"), "episode_id '0' is used twice"),
    (lambda e: e.update(start_position=[0.0, 0.5, 0.0]), "start_position height (habitat y) must be 0.0"),
    (lambda e: e.update(start_position=[0.0, 0.0, float("nan")]), "start_position must be 3 numbers"),
    (lambda e: e.update(start_rotation=[0.0, 0.0, 1.0]), "start_rotation must be 4 numbers"),
    (lambda e: e.update(start_rotation=[0.0, 0.5, 0.0, 0.5]), "start_rotation must be a unit quaternion"),
    (lambda e: e.update(start_rotation=[0.6, 0.0, 0.0, 0.8]), "about the vertical (habitat +y) axis only"),
    (lambda e: e.update(goals=[]), "goals must be a list of 1 to 8 goals"),
    (lambda e: e.update(goals={"a": 1}), "goals must be a list of 1 to 8 goals"),
    (lambda e: e.update(goals=[3, 4]), "goals[0] must be an object"),
    (lambda e: e.pop("info"), "episode is missing key 'info'"),
    (lambda e: e.update(info=[]), "info must be an object"),
    (lambda e: e["info"].update(geodesic_distance="far"), "info.geodesic_distance must be a finite number"),
    (lambda e: e["info"].update(geodesic_distance=99.0), "is not the sum of info.geodesic_distances"),
    (lambda e: e["info"].update(geodesic_distances=[12.75]), "info.geodesic_distances must be 2 numbers"),
    (lambda e: e["info"].update(geodesic_distances=[13.75, -1.0]), "must all be > 0"),
]


@pytest.mark.parametrize("mutation, message", CASES)
def test_malformed_episode_field(tmp_path, mutation, message):
    path = tmp_path / "bad.json.gz"
    _write(path, _mutate(mutation))
    with pytest.raises(EpisodeFormatError) as err:
        load_dataset(path)
    text = str(err.value)
    assert text.startswith(f"{path}: episode 3: ") and message in text and "\n" not in text


@pytest.mark.parametrize(
    "content, message",
    [
        (b"plain text, not gzip", "not a valid gzip file"),
        (gzip.compress(b"{not json"), "not valid JSON"),
        (gzip.compress(b"\xff\xfe\x00"), "not UTF-8"),
        (gzip.compress(b"[1, 2]"), "top level must be an object with an 'episodes' list"),
        (gzip.compress(b'{"episodes": []}'), "'episodes' must be a non-empty list"),
        (gzip.compress(b'{"episodes": [5]}'), "episode 0: must be an object"),
        (gzip.compress(b"")[:10], "not a valid gzip file"),
    ],
)
def test_malformed_file(tmp_path, content, message):
    path = tmp_path / "bad.json.gz"
    path.write_bytes(content)
    with pytest.raises(EpisodeFormatError) as err:
        load_dataset(path)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(EpisodeFormatError, match="no such file"):
        load_dataset(tmp_path / "absent.json.gz")
    with pytest.raises(EpisodeFormatError, match="directory"):
        load_dataset(tmp_path)


def test_extra_habitat_keys_are_ignored(tmp_path):
    doc = copy.deepcopy(_doc(1))
    doc["episodes"][0]["shortest_paths"] = None
    doc["episodes"][0]["goals"][0]["radius"] = 0.15
    doc["episodes"][0]["info"]["difficulty"] = "easy"
    path = tmp_path / "extra.json.gz"
    _write(path, doc)
    assert load_dataset(path)[0].goals == EP.goals


def test_a_gzip_bomb_is_refused_after_a_bounded_read(tmp_path, monkeypatch):
    from activenav.task import dataset

    monkeypatch.setattr(dataset, "MAX_DATASET_BYTES", 10_000)
    path = tmp_path / "bomb.json.gz"
    path.write_bytes(gzip.compress(b"[" + b" " * 1_000_000 + b"]"))  # 1 MB of JSON from 1 kB of gzip
    with pytest.raises(EpisodeFormatError, match="bomb.json.gz: decompresses to more than"):
        load_dataset(path)
