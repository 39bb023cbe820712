import math

import pytest

import numpy as np

from activenav.camera.reward import RewardConfig, camera_moved_relative_to_body, camera_reward, path_neighbourhood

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


def test_path_neighbourhood_of_a_straight_path_by_hand():
    # Path along row 10, cols 0..20; the body at (10.5, 4.5), nearest path cell (10, 4). The next
    # 5 cells of arc length: cells (10, 4) .. (10, 9). Radius 2 cells around their centres: a
    # stadium of rows 8..12; row 10 spans cols 2..11, rows 9 / 11 cols 3..10 (sqrt(1 + dc^2) <= 2
    # for dc <= 1), rows 8 / 12 cols 4..9 (exactly 2 above a centre).
    path = np.stack([np.full(21, 10), np.arange(21)], axis=1)
    window, mask = path_neighbourhood(path, (10.5, 4.5), 5.0, 2.0, (40, 40))
    full = np.zeros((40, 40), bool)
    full[window] = mask
    assert set(map(tuple, np.argwhere(full[10]))) == {(c,) for c in range(2, 12)}
    assert np.array_equal(np.flatnonzero(full[9]), np.arange(3, 11)) and np.array_equal(full[9], full[11])
    assert np.array_equal(np.flatnonzero(full[8]), np.arange(4, 10)) and np.array_equal(full[8], full[12])
    assert full.sum() == 10 + 2 * 8 + 2 * 6
    assert path_neighbourhood(np.zeros((0, 2)), (1.0, 1.0), 5.0, 2.0, (40, 40)) is None
    # clipped at the map's edge
    window, mask = path_neighbourhood(path, (10.5, 0.5), 2.0, 2.0, (40, 40))
    assert window[1].start == 0 and mask.shape == (window[0].stop - window[0].start, window[1].stop - window[1].start)
