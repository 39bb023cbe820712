"""The reward paid versus the look-ahead rule (`RewardConfig.versus_rule`), checked against its
definition with two plain envs on the same seed: one that left the rule at step k and one that
kept it. The versus-rule env's area, heading and goal terms at step k are their differences; on
every step that keeps the rule they are 0; turn, collision and progress are the plain env's."""

import math

import pytest

from activenav.camera.reward import RewardConfig
from activenav.learn.camera_env import CameraTrainingEnv, TrainEnvConfig
from activenav.task.multion import TaskConfig

REWARD = dict(heading_weight=2.0, turn_weight=0.5, goal_weight=10.0, collision_weight=5.0, progress_weight=5.0)


def make(versus_rule: bool) -> CameraTrainingEnv:
    return CameraTrainingEnv(["procedural:1", "procedural:2"], config=TrainEnvConfig(
        task=TaskConfig(max_steps=80), action_frame="lookahead",
        reward=RewardConfig(**REWARD, versus_rule=versus_rule)))


@pytest.mark.parametrize("leave", [1, 2])  # LEFT / RIGHT of the rule
def test_versus_rule_pays_the_difference_to_the_rules_view(leave):
    left, kept, versus = make(False), make(False), make(True)
    try:
        checked = 0
        for seed, k in ((3, 4), (5, 12), (7, 20)):
            for env in (left, kept, versus):
                env.reset(seed)
            for step in range(k + 1):
                action = leave if step == k else 0
                a = left.step(action)[1]
                b = kept.step(0)[1]
                c = versus.step(action)[1]
                if step < k:  # the rule's own view: nothing beyond what the rule gets
                    assert a == b
                    assert (c["area"], c["heading"], c["goal"]) == (0.0, 0.0, 0.0)
                    assert {t: c[t] for t in ("turn", "collision", "progress")} == \
                        {t: a[t] for t in ("turn", "collision", "progress")}
            # one pan step apart, or the same view where the rule's offset is as far as one step goes
            apart = abs(math.remainder(left.task.world.pose.camera_yaw_rad - kept.task.world.pose.camera_yaw_rad,
                                       2 * math.pi))
            assert apart == pytest.approx(math.radians(30)) or apart == pytest.approx(0.0, abs=1e-9)
            for term in ("area", "heading", "goal"):
                assert c[term] == pytest.approx(a[term] - b[term], abs=1e-9)
            for term in ("turn", "collision", "progress"):
                assert c[term] == a[term]
            assert c["turn"] == -0.5
            checked += apart > 0.1 and a["area"] != b["area"]
        assert checked  # at least one departure saw another view and area than the rule's
    finally:
        for env in (left, kept, versus):
            env.close()


def test_versus_rule_needs_the_lookahead_frame_and_no_path_area():
    with pytest.raises(ValueError, match="lookahead action frame"):
        CameraTrainingEnv(["procedural:1"], config=TrainEnvConfig(reward=RewardConfig(versus_rule=True)))
    with pytest.raises(ValueError, match="path_area_weight"):
        RewardConfig(versus_rule=True, path_area_weight=1.0)
