"""The reward paid versus the look-ahead rule (`RewardConfig.versus_rule`), checked against its
definition with two plain envs on the same seed and the same actions up to step k: at step k one
leaves the rule and one keeps it. The versus-rule env's area, heading and goal terms at step k
are their differences; turn, collision and progress are the plain env's; rendering and measuring
the rule's view changes nothing the episode goes on with."""

import math

import numpy as np
import pytest

from activenav.camera.reward import RewardConfig
from activenav.learn.camera_env import CameraTrainingEnv, TrainEnvConfig
from activenav.sim.actions import NavAction
from activenav.task.multion import TaskConfig

REWARD = dict(heading_weight=2.0, turn_weight=0.5, goal_weight=10.0, collision_weight=5.0, progress_weight=5.0)


def make(versus_rule: bool) -> CameraTrainingEnv:
    return CameraTrainingEnv(["procedural:1", "procedural:2"], config=TrainEnvConfig(
        task=TaskConfig(max_steps=80), action_frame="lookahead",
        reward=RewardConfig(**REWARD, versus_rule=versus_rule)))


def pattern(step: int) -> int:
    """LEFT / RIGHT of the rule in turn: the actions before (and at) the departure."""
    return 1 if step % 2 == 0 else 2


# (seed, k): departures whose view sees less / more of the goals than the rule's, and two early ones
CASES = ((3, 31), (5, 64), (3, 4), (5, 12))


def test_versus_rule_pays_the_difference_to_the_rules_view():
    left, kept, versus = make(False), make(False), make(True)
    rule_yaws = []
    render = versus._rule_view
    versus._rule_view = lambda pose, yaw: rule_yaws.append(yaw) or render(pose, yaw)
    try:
        goals, turns, other_view = set(), 0, 0
        for seed, k in CASES:
            for env in (left, kept, versus):
                env.reset(seed)
            for step in range(k):
                a, b, c = left.step(pattern(step)), kept.step(pattern(step)), versus.step(pattern(step))
                assert a[1] == b[1] and c[0]["crop"].tobytes() == a[0]["crop"].tobytes()
            turns += left.agent.decision.nav != NavAction.FORWARD
            a, b, c = left.step(pattern(k))[1], kept.step(0)[1], versus.step(pattern(k))[1]
            apart = abs(math.remainder(left.task.world.pose.camera_yaw_rad - kept.task.world.pose.camera_yaw_rad,
                                       2 * math.pi))
            if apart > 0.1:  # the rule's view is the one the plain env that kept the rule got
                other_view += 1
                assert apart == pytest.approx(math.radians(30))
                assert math.remainder(rule_yaws[-1] - kept.task.world.pose.camera_yaw_rad,
                                      2 * math.pi) == pytest.approx(0.0, abs=1e-9)
            for term in ("area", "heading", "goal"):
                assert c[term] == pytest.approx(a[term] - b[term], abs=1e-9)
            for term in ("turn", "collision", "progress"):
                assert c[term] == a[term]
            assert c["turn"] == -0.5
            goals.add(c["goal"])
            # the episode goes on as the plain env's: same pose, maps and next observation
            assert versus.task.world.pose == left.task.world.pose
            assert np.array_equal(versus.mapper.maps, left.mapper.maps)
            assert versus.step(0)[0]["crop"].tobytes() == left.step(0)[0]["crop"].tobytes()
        assert other_view >= 3 and turns >= 1 and {-10.0, 10.0} <= goals
    finally:
        for env in (left, kept, versus):
            env.close()


def test_keeping_the_rule_earns_nothing_beyond_it():
    plain, versus = make(False), make(True)
    try:
        plain.reset(4), versus.reset(4)
        plain_area_m2 = 0.0
        for _ in range(30):
            a, c = plain.step(0)[1], versus.step(0)[1]
            assert (c["area"], c["heading"], c["goal"]) == (0.0, 0.0, 0.0)
            assert {t: c[t] for t in ("turn", "collision", "progress")} == \
                {t: a[t] for t in ("turn", "collision", "progress")}
            plain_area_m2 += a["area"]
        assert plain_area_m2 > 1.0  # what the plain reward pays the rule's views
    finally:
        plain.close(), versus.close()


def test_versus_rule_needs_the_lookahead_frame_no_guard_and_no_path_area():
    from activenav.agent import StackConfig
    from activenav.camera.guard import GuardConfig

    with pytest.raises(ValueError, match="lookahead action frame"):
        CameraTrainingEnv(["procedural:1"], config=TrainEnvConfig(reward=RewardConfig(versus_rule=True)))
    with pytest.raises(ValueError, match="guard"):
        CameraTrainingEnv(["procedural:1"], config=TrainEnvConfig(
            action_frame="lookahead", stack=StackConfig(guard=GuardConfig()), reward=RewardConfig(versus_rule=True)))
    with pytest.raises(ValueError, match="path_area_weight"):
        RewardConfig(versus_rule=True, path_area_weight=1.0)
