import math

import pytest

from activenav.camera.reward import RewardConfig, camera_moved_relative_to_body, camera_reward

D30 = math.radians(30)


def test_turning_toward_the_heuristic_point():
    # 0.64 m^2 newly explored (100 cells of 0.08 m), theta 60 -> 30 deg, camera turned alone.
    t = camera_reward(3.0, 3.64, math.radians(60), math.radians(30), camera_moved=True)
    assert t.area == pytest.approx(0.64)
    assert t.heading == pytest.approx(10 * math.pi / 6)  # 10 * 0.5236
    assert t.turn == -1.0
    assert t.total == pytest.approx(0.64 + 5.235988 - 1.0, abs=1e-6)
    assert t.as_dict() == {"area": t.area, "heading": t.heading, "turn": -1.0, "goal": 0.0, "collision": 0.0,
                           "progress": 0.0, "path_area": 0.0}


def test_turning_away_and_sign_symmetry():
    t = camera_reward(1.0, 1.0, math.radians(-10), math.radians(-40), camera_moved=False)
    assert t.area == 0.0 and t.turn == 0.0
    assert t.heading == pytest.approx(-10 * math.radians(30))
    # |theta| is taken after wrapping: 350 deg is -10 deg.
    t2 = camera_reward(1.0, 1.0, math.radians(350), math.radians(-40), camera_moved=False)
    assert t2.heading == pytest.approx(t.heading)


def test_weights():
    t = camera_reward(0.0, 0.5, 0.2, 0.1, True, RewardConfig(heading_weight=2.0, turn_weight=0.25))
    assert (t.area, t.heading, t.turn) == pytest.approx((0.5, 0.2, -0.25))


def test_camera_moved_relative_to_body():
    # Fixed camera: body and camera both turn left -> no move.
    assert not camera_moved_relative_to_body(0.0, 0.0, D30, D30)
    # Camera left while walking straight -> move.
    assert camera_moved_relative_to_body(0.0, 0.0, 0.0, D30)
    # Body turns right, camera stays -> the offset changed: a move.
    assert camera_moved_relative_to_body(0.0, 0.0, -D30, 0.0)
    # Offsets across the +-pi seam.
    assert not camera_moved_relative_to_body(math.pi - 0.1, -math.pi + 0.1, -math.pi + 0.2, -math.pi + 0.4)


def test_progress_term_is_weighted_metres():
    t = camera_reward(0.0, 0.0, 0.0, 0.0, camera_moved=False, config=RewardConfig(progress_weight=2.0), progress_m=0.25)
    assert t.progress == 0.5 and t.total == 0.5
    assert camera_reward(0.0, 0.0, 0.0, 0.0, False, RewardConfig(progress_weight=2.0), progress_m=-0.1).progress == -0.2
    assert camera_reward(0.0, 0.0, 0.0, 0.0, False, progress_m=0.25).progress == 0.0  # off by default (paper)


def test_path_area_term_is_weighted_square_metres():
    t = camera_reward(0.0, 1.0, 0.0, 0.0, False, RewardConfig(path_area_weight=2.0), path_area_m2=0.3)
    assert t.path_area == pytest.approx(0.6) and t.total == pytest.approx(1.0 + 0.6)
    assert camera_reward(0.0, 1.0, 0.0, 0.0, False, path_area_m2=0.3).path_area == 0.0  # the paper's weights



def test_path_settings_must_be_positive():
    for bad in (dict(path_ahead_m=0.0), dict(path_radius_m=-1.0), dict(path_radius_m=float("nan"))):
        with pytest.raises(ValueError, match="path_"):
            RewardConfig(**bad)


def test_every_reward_term_is_logged_and_labelled():
    from dataclasses import fields

    from activenav.camera.reward import RewardTerms
    from activenav.app.plot_training import TERM_LABELS
    from activenav.learn.ppo import TERMS

    names = [f.name for f in fields(RewardTerms)]
    assert list(TERMS) == names == list(camera_reward(0.0, 1.0, 0.0, 0.0, False).as_dict())
    assert set(TERM_LABELS) == {*names, "total"}
    t = camera_reward(0.0, 1.0, 0.3, 0.1, True, RewardConfig(goal_weight=1, collision_weight=1, progress_weight=1,
                                                             path_area_weight=1), 2, True, 0.5, 0.25)
    assert t.total == pytest.approx(1.0 + 10 * 0.2 - 1.0 + 2 - 1 + 0.5 + 0.25)
