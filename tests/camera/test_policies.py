import math

import numpy as np
import pytest

from activenav.camera import MultiFixedCameraPolicy, make_camera_policy
from activenav.camera.base import (
    CameraObservation,
    FixedCameraPolicy,
    HeuristicCameraPolicy,
    LookaheadCameraPolicy,
    NaiveCameraPolicy,
    RandomCameraPolicy,
    pan_steps,
    wrap_angle,
)
from activenav.errors import InputError
from activenav.registry import CAMERAS, PLANNERS
from activenav.sim.actions import CameraAction, NavAction

PAN = math.radians(30)
CROP = np.zeros((3, 125, 125), np.uint8)


def obs(nav=NavAction.FORWARD, body=0.0, cam=0.0, angle=0.0):
    return CameraObservation(CROP, angle, 0, nav, body, cam)


def test_wrap_angle():
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-0.25) == -0.25


def test_fixed_turns_with_body():
    p = FixedCameraPolicy()
    assert p.act(obs(NavAction.TURN_LEFT)) == CameraAction.LEFT
    assert p.act(obs(NavAction.TURN_RIGHT)) == CameraAction.RIGHT
    assert p.act(obs(NavAction.FORWARD)) == CameraAction.NONE
    assert p.act(obs(NavAction.FOUND)) == CameraAction.NONE
    # a robot whose pan step is not its body turn: the pan that keeps the offset nearest
    from activenav.robot import RobotConfig
    from activenav.sim.config import AgentConfig, CameraConfig

    # a robot whose pan step (45 deg) is not its body turn (15 deg): over twelve left turns the
    # offset stays within half a pan step of where it started instead of drifting by 15 deg a turn
    coarse = FixedCameraPolicy(RobotConfig(body=AgentConfig(turn_deg=15.0), camera=CameraConfig(pan_deg=45.0)))
    body, cam = 0.0, 0.0
    for _ in range(12):
        action = coarse.act(obs(NavAction.TURN_LEFT, body=body, cam=cam))
        body, cam = body + math.radians(15.0), cam + pan_steps(action) * math.radians(45.0)
        assert abs(wrap_angle(cam - body)) <= math.radians(22.5) + 1e-9
    assert abs(cam - body) < 1e-9  # every third turn the camera catches up: 3 x 15 = 45
    # an offset it did not lead to (the guard turned the camera) is the one it holds from then on
    # (held at +45 deg, a left turn leaves it at +30: NONE; heading back to 0 would pan RIGHT)
    assert coarse.act(obs(NavAction.TURN_LEFT, body=body, cam=body + math.pi / 4)) == CameraAction.NONE


def run_naive(navs, policy=None):
    """Simulate body and camera yaw (world frame) under the naive policy; return offsets in pan steps."""
    p = policy or NaiveCameraPolicy()
    p.reset()
    body = cam = 0.3  # arbitrary start heading
    offsets = []
    for nav in navs:
        a = p.act(obs(nav, body, cam))
        body += {NavAction.TURN_LEFT: PAN, NavAction.TURN_RIGHT: -PAN}.get(nav, 0.0)
        cam += {CameraAction.LEFT: PAN, CameraAction.RIGHT: -PAN}.get(a, 0.0)
        offsets.append(round(wrap_angle(cam - body) / PAN))
    return offsets


def test_naive_swing_while_walking_straight():
    assert NaiveCameraPolicy().schedule == (1, 2, 1, 0, -1, -2, -1, 0)
    assert run_naive([NavAction.FORWARD] * 10) == [1, 2, 1, 0, -1, -2, -1, 0, 1, 2]


def test_naive_swing_is_relative_to_body():
    # Body turns where the target is reachable (camera turn = target change + body turn in
    # {-1, 0, 1} pan steps):
    # the offsets follow the schedule exactly.
    navs = [NavAction.TURN_RIGHT, NavAction.FORWARD, NavAction.TURN_LEFT, NavAction.TURN_LEFT,
            NavAction.FORWARD, NavAction.TURN_LEFT, NavAction.TURN_RIGHT, NavAction.TURN_RIGHT]
    assert run_naive(navs) == [1, 2, 1, 0, -1, -2, -1, 0]
    # Body left while the target goes left needs a 60 deg camera turn: the camera lags.
    # step0: target +1, camera LEFT only keeps up with the body: offset 0; step1: target +2, body
    # left again: offset 0 again; step2: target +1 walking straight: reached.
    assert run_naive([NavAction.TURN_LEFT, NavAction.TURN_LEFT, NavAction.FORWARD]) == [0, 0, 1]


def test_naive_reset_restarts_schedule():
    p = NaiveCameraPolicy(amplitude_steps=1)
    assert p.schedule == (1, 0, -1, 0)
    run_naive([NavAction.FORWARD] * 3, p)
    assert run_naive([NavAction.FORWARD] * 2, p) == [1, 0]


def test_random_is_seeded():
    a = RandomCameraPolicy(np.random.default_rng(3))
    b = RandomCameraPolicy(np.random.default_rng(3))
    seq_a = [a.act(obs()) for _ in range(60)]
    assert seq_a == [b.act(obs()) for _ in range(60)]
    assert set(seq_a) == set(CameraAction)


def test_lookahead_aims_at_the_path_ahead_within_its_limit():
    p = LookaheadCameraPolicy(max_offset_deg=60)

    def look(nav, path_deg, offset_deg=0.0):
        o = CameraObservation(CROP, 0.0, 0, nav, 0.0, math.radians(offset_deg), math.radians(path_deg))
        return p.act(o)

    # walking on, the path bends 50 deg left ahead: one pan step toward it (offset 0 -> 30)
    assert look(NavAction.FORWARD, 50) == CameraAction.LEFT
    # already at 60 deg and the path 100 deg left: the limit holds the camera where it is
    assert look(NavAction.FORWARD, 40, offset_deg=60) == CameraAction.NONE
    # the body turns left 30 deg toward a path straight ahead of the camera: after the turn the
    # point is 30 deg right of the body and so is the camera if it stays (NONE)
    assert look(NavAction.TURN_LEFT, 0) == CameraAction.NONE
    # camera 30 deg right of the body, the path 20 deg right of the camera (50 deg right of the
    # body): one more step right (-60 is 10 deg from it, -30 is 20)
    assert look(NavAction.FORWARD, -20, offset_deg=-30) == CameraAction.RIGHT
    # no path (recovery, look-around): back toward the body heading, from an offset of 30 deg: a
    # left body turn takes it there by itself (NONE), a right one leaves it 30 deg off after RIGHT
    for nav in NavAction:
        o = CameraObservation(CROP, 0.0, 0, nav, 0.0, math.radians(30), None)
        assert p.act(o) == (CameraAction.NONE if nav == NavAction.TURN_LEFT else CameraAction.RIGHT)
    # the defaults are val's choice (docs/results.md): 1 m ahead, 30 deg
    default = LookaheadCameraPolicy()
    assert (default.aim_ahead_m, default.max_offset_deg) == (1.0, 30.0)
    for bad in ({"ahead_m": 0.0}, {"ahead_m": float("nan")}, {"max_offset_deg": 200}):
        with pytest.raises(ValueError):
            LookaheadCameraPolicy(**bad)


def test_heuristic_threshold():
    p = HeuristicCameraPolicy()
    assert p.act(obs(angle=math.radians(16))) == CameraAction.LEFT
    assert p.act(obs(angle=math.radians(14))) == CameraAction.NONE
    assert p.act(obs(angle=math.radians(-14))) == CameraAction.NONE
    assert p.act(obs(angle=math.radians(-16))) == CameraAction.RIGHT
    assert p.act(obs(angle=math.pi)) == CameraAction.LEFT
    # Body turns do not change a world-fixed target seen in the camera frame.
    assert p.act(obs(NavAction.TURN_RIGHT, angle=math.radians(40))) == CameraAction.LEFT


def test_factory():
    assert isinstance(make_camera_policy("fixed"), FixedCameraPolicy)
    assert isinstance(make_camera_policy("naive", amplitude_steps=1), NaiveCameraPolicy)
    assert isinstance(make_camera_policy("random", rng=np.random.default_rng(0)), RandomCameraPolicy)
    mf = make_camera_policy("multi-fixed")
    assert isinstance(mf, MultiFixedCameraPolicy)
    assert mf.extra_views_rad == (0.0, math.pi / 2, math.pi, -math.pi / 2)
    assert FixedCameraPolicy().extra_views_rad == ()
    assert set(CAMERAS) == {"fixed", "naive", "random", "heuristic", "lookahead", "multi-fixed", "expo", "expo-sample"}
    from activenav.app import cli

    from activenav.registry import END_TO_END_AGENTS, END_TO_END_CAMERAS

    # the CLI offers the registry: the modular stack's planners and cameras, then the end-to-end ones
    assert cli.PLANNERS == (*PLANNERS, *END_TO_END_AGENTS)
    assert cli.CAMERAS == (*CAMERAS, "joint", "separated") and set(END_TO_END_CAMERAS) <= set(cli.CAMERAS)
    with pytest.raises(InputError, match="unknown camera policy 'sideways'"):
        make_camera_policy("sideways")


def test_every_policy_is_built_from_the_same_context():
    """Callers offer the rng and the checkpoint to every policy; each takes what it needs."""
    for name in CAMERAS:
        policy = make_camera_policy(name, rng=np.random.default_rng(0), checkpoint=None)
        assert policy.reset() is None
    with pytest.raises(TypeError):  # other keywords are still checked
        make_camera_policy("fixed", amplitude_steps=2)


def test_every_registered_planner_builds_its_factory():
    """Each planner of the registry resolves to a factory that builds a NavigationPolicy."""
    from activenav.navigation import nav_policy_factory

    for name in PLANNERS:
        assert callable(nav_policy_factory(name))
    with pytest.raises(InputError, match="unknown planner 'dijkstra'"):
        nav_policy_factory("dijkstra")
