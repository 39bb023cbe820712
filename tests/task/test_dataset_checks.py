"""Dataset episodes are checked against their scene before they run: a start or goal off the
floor is a one-line error naming the file, and stored leg lengths that disagree with the scene
are replaced by the scene's (SPL's d)."""

import dataclasses

import pytest

from activenav.errors import EpisodeFormatError
from activenav.suite import EpisodeSuite, SuiteSpec
from activenav.task.dataset import save_dataset


@pytest.fixture(scope="module")
def generated():
    return EpisodeSuite(SuiteSpec(num_goals=2)).episode(0)  # procedural:0, legs from its NavGrid


def suite_of(tmp_path, episode) -> EpisodeSuite:
    path = tmp_path / "d.json.gz"
    save_dataset(path, [episode])
    return EpisodeSuite(SuiteSpec(dataset=path))


def test_a_faithful_episode_is_kept_as_stored(tmp_path, generated):
    assert suite_of(tmp_path, generated).episode(0) == generated


def test_a_start_outside_the_building_is_refused(tmp_path, generated):
    bad = dataclasses.replace(generated, start_xy_m=(500.0, 500.0))
    with pytest.raises(EpisodeFormatError, match=r"d.json.gz: episode 0: start \(500.00, 500.00\) is not on the navigable"):
        suite_of(tmp_path, bad).episode(0)


def test_a_goal_off_the_floor_is_refused(tmp_path, generated):
    category, _, _ = generated.goals[1]
    bad = dataclasses.replace(generated, goals=(generated.goals[0], (category, -400.0, 3.0)))
    with pytest.raises(EpisodeFormatError, match="episode 0: goal 2 .* is off the navigable floor"):
        suite_of(tmp_path, bad).episode(0)


def test_wrong_stored_geodesics_are_replaced_by_the_scene_s(tmp_path, generated):
    wrong = dataclasses.replace(generated, geodesic_distances_m=tuple(3 * v for v in generated.geodesic_distances_m))
    fixed = suite_of(tmp_path, wrong).episode(0)
    assert fixed.geodesic_distances_m == pytest.approx(generated.geodesic_distances_m)
    assert fixed.goals == generated.goals and fixed.start_xy_m == generated.start_xy_m


@pytest.mark.parametrize("scene_id, message", [
    ("lifull:/etc/passwd", "a LIFULL plan is named by its stem"),
    ("lifull:../secret.txt", "a LIFULL plan is named by its stem"),
    ("rosmap:../../etc/passwd", "relative path without '..'"),
    ("rosmap:/etc/hosts.yaml", "relative path without '..'"),
])
def test_a_dataset_cannot_name_files_outside_the_scene_roots(tmp_path, generated, scene_id, message):
    with pytest.raises(EpisodeFormatError, match=f"d.json.gz: episode 0: scene id .*{message}"):
        suite_of(tmp_path, dataclasses.replace(generated, scene_id=scene_id)).episode(0)
