"""The end-to-end navigation env: MultiON's reward checked by hand in an empty room, the
observation against the rendered images, the forced sweep, and determinism (what exact resume
relies on)."""

import math

import numpy as np
import pytest

from activenav.endtoend.observation import camera_offset_bin
from activenav.learn.nav_env import TERMS, NavEnvConfig, NavTrainingEnv
from activenav.sim.actions import NavAction
from activenav.task.episodes import Episode
from activenav.task.multion import TaskConfig


def env_on(room: str, episode: Episode | None = None, **config) -> NavTrainingEnv:
    env = NavTrainingEnv([room], NavEnvConfig(**config))
    if episode is not None:  # the drawer still draws (and loads the world); the episode is ours
        draw = env._drawer.draw
        env._drawer.draw = lambda rng: (draw(rng), episode)[1]
    return env


def test_reward_by_hand_in_an_empty_room(room):
    """Start at (2, 3) facing -y; the sweep turns body and camera left 3 x 30 deg to face +x. Goal 1
    (red) is 2 m ahead on the axis: two FORWARD steps of 0.25 m get it to 1.5 m (found); goal 2
    (blue) at (4, 5) is then the reference."""
    episode = Episode("t", room, (2.0, 3.0), -math.pi / 2, (("red", 4.0, 3.0), ("blue", 4.0, 5.0)), (2.0, 2.0))
    env = env_on(room, episode, num_goals=2)
    obs = env.reset(0)
    task = env.task
    assert task.steps == 3 and math.degrees(task.world.pose.yaw_rad) == pytest.approx(0.0, abs=1e-9)
    assert int(obs["prev_action"]) == int(NavAction.TURN_LEFT)  # the sweep's action, in the fixed space
    assert int(obs["goal"]) == 0 and obs["goal_mask"].sum() > 0  # red, straight ahead
    rewards = []
    for action in (1, 1):
        obs, terms, done, info = env.step(action)
        rewards.append(terms)
    assert [t["progress"] for t in rewards] == pytest.approx([0.25, 0.25], abs=1e-6)
    assert [t["goal"] for t in rewards] == [0.0, 3.0] and all(t["slack"] == -0.01 for t in rewards)
    assert task.goals_found == 1 and int(obs["goal"]) == 2 and not done
    to_blue_m = task.distance_to_goal_m()
    assert to_blue_m > 2.0
    obs, terms, _, _ = env.step(1)  # the next goal's distance is the reference now
    assert terms["progress"] == pytest.approx(to_blue_m - task.distance_to_goal_m(), abs=1e-6)
    assert 0.0 < terms["progress"] < 0.25 and terms["goal"] == 0.0
    for action in (0, 2):  # FOUND does nothing; a turn in place makes no progress
        pose = task.world.pose
        obs, terms, _, _ = env.step(action)
        assert terms == {"progress": pytest.approx(0.0, abs=1e-9), "goal": 0.0, "slack": -0.01, "area": 0.0}
        assert int(obs["prev_action"]) == action
    assert task.world.pose.yaw_rad == pytest.approx(pose.yaw_rad + math.radians(30))
    assert task.world.pose.camera_yaw_rad == pytest.approx(task.world.pose.yaw_rad)  # fixed to the body
    assert tuple(terms) == TERMS


def test_the_area_term_pays_what_each_step_newly_explores(room):
    """area_weight 0.5 in the empty 8 x 6 m room: FOUND changes no view and pays exactly 0; panning
    the camera left toward the unseen +y half pays; nothing is ever negative, and the sweep's area
    plus every step's area is the episode's explored area (each frame paid once, the sweep's not)."""
    env = env_on(room, camera="joint", area_weight=0.5)
    env.reset(0)
    after_sweep_m2 = env._mapper.explored_area_m2
    assert 0.0 < after_sweep_m2 < 8 * 6
    paid = []
    for action in (0, 2, 2, 2, 0, 1, 7, 7, 4, 1):  # FOUND; forward + camera left x3; ...; body left
        _, terms, _, _ = env.step(action)
        paid.append(terms["area"] / 0.5)
    assert paid[0] == 0.0 and paid[4] == 0.0  # FOUND: the same frame again
    assert paid[1] > 0.5 and sum(paid[1:4]) > 3.0  # the camera turns 30, 60, 90 deg left into unseen floor
    assert min(paid) >= 0.0
    assert after_sweep_m2 + sum(paid) == pytest.approx(env._mapper.explored_area_m2, abs=1e-9)
    assert env._mapper.explored_area_m2 < 8.5 * 6.5  # the room and its walls, at most


def test_observation_is_the_rendered_views(room):
    env = env_on(room, views=("front", "left", "right", "back"))
    obs = env.reset(3)
    world = env.task.world
    pose = world.pose
    assert obs["depth"].shape == obs["goal_mask"].shape == (4, 64, 64)
    assert obs["depth"].dtype == obs["goal_mask"].dtype == np.uint8
    goal = int(obs["goal"])
    for i, offset in enumerate((0.0, math.pi / 2, -math.pi / 2, math.pi)):
        view = world.observe_view(pose.yaw_rad + offset, rgb=False)
        np.testing.assert_allclose(obs["depth"][i] / 255.0 * 5.0, view.depth, atol=5.0 / 255 / 2 + 1e-6)
        np.testing.assert_array_equal(obs["goal_mask"][i], (view.semantic == goal + 1).astype(np.uint8))
    assert env.task.steps == 3
    assert obs["goal_mask"].any()  # the goal is in one of the four views: the mask check above saw it


def test_same_seed_and_actions_give_the_same_episode(room):
    a, b = env_on(room, num_goals=1), env_on(room, num_goals=1)
    actions = np.random.default_rng(5).integers(0, 4, 60)
    for env in (a, b):
        env.record = [env.reset(11)]
        for action in actions:
            obs, terms, done, info = env.step(int(action))
            env.record.append((obs, terms, done))
            if done:
                break
    assert len(a.record) == len(b.record)
    np.testing.assert_array_equal(a.record[0]["depth"], b.record[0]["depth"])
    for (oa, ta, da), (ob, tb, db) in zip(a.record[1:], b.record[1:]):
        assert ta == tb and da == db
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key])


def test_joint_actions_move_the_camera_apart_from_the_body(room):
    env = env_on(room, camera="joint")
    obs = env.reset(0)
    assert int(obs["prev_action"]) == 5
    assert int(obs["camera_offset"]) == 0  # the sweep turned both together
    before = env.task.world.pose
    obs, _, _, _ = env.step(4)  # body left, camera none: the camera keeps its world heading
    after = env.task.world.pose
    assert after.yaw_rad == pytest.approx(before.yaw_rad + math.radians(30))
    assert after.camera_yaw_rad == pytest.approx(before.camera_yaw_rad)
    assert int(obs["camera_offset"]) == 11  # 30 deg right of the body: -1 pan step, mod 12
    for _ in range(2):
        obs, _, _, _ = env.step(2)  # forward, camera left
    assert int(obs["camera_offset"]) == 1
    assert "camera_offset" not in env_on(room).reset(0)  # the fixed camera has no offset input


def test_random_pans_move_the_fixed_camera_one_step_and_it_comes_back(room):
    """random_pan 1: every FORWARD pans the camera one step (the offset observed changes by one
    bin each step; `actions.returning_camera` with a turn); random_pan 0.2: the camera is mostly on the body and
    never far off it (each pan is undone one step at a time); the same seed, the same pans."""
    env = env_on(room, num_goals=1, random_pan=1.0)
    obs = env.reset(1)
    assert int(obs["camera_offset"]) == 0
    for _ in range(40):
        before = int(obs["camera_offset"])
        obs, _, done, _ = env.step(1)  # FORWARD
        assert (int(obs["camera_offset"]) - before) % 12 in (1, 11)
        assert int(obs["camera_offset"]) == camera_offset_bin(env.task.world.pose, 12)
        if done:
            break
    runs = []
    for _ in range(2):
        env = env_on(room, num_goals=1, random_pan=0.2)
        offsets = [int(env.reset(3)["camera_offset"])]
        rng = np.random.default_rng(0)
        for _ in range(150):
            obs, _, done, _ = env.step(int(rng.integers(1, 4)))
            offsets.append(int(obs["camera_offset"]))
            if done:
                break
        runs.append(offsets)
    signed = [o - 12 if o > 6 else o for o in runs[0]]
    assert runs[0] == runs[1] and 0.5 < signed.count(0) / len(signed) < 0.95 and max(map(abs, signed)) <= 3


def test_the_map_agent_observes_its_pose_from_the_first_frame(room):
    env = env_on(room, pose=True)
    obs = env.reset(2)
    start_x_m, start_y_m = env.task.episode.start_xy_m  # the sweep turned in place: still there
    world = env.task.world
    pose = world.pose
    np.testing.assert_allclose(obs["pose"], [0.0, 0.0, pose.yaw_rad, pose.camera_yaw_rad], atol=1e-6)
    assert obs["pose"].dtype == np.float32
    for _ in range(3):
        obs, _, _, _ = env.step(1)  # forward
    pose = world.pose
    moved = [pose.x_m - start_x_m, pose.y_m - start_y_m]
    assert np.hypot(*moved) > 0.2  # it walked
    np.testing.assert_allclose(obs["pose"], [*moved, pose.yaw_rad, pose.camera_yaw_rad], atol=1e-5)
    assert "pose" not in env_on(room).reset(2)  # the no-map agent takes no pose


def test_camera_offset_bins_by_hand():
    from activenav.endtoend.observation import camera_offset_bin
    from activenav.sim.world import AgentPose

    for yaw_deg, cam_deg, expected in ((0, 30, 1), (0, -30, 11), (0, 180, 6), (90, -90, 6), (-170, 170, 11),
                                       (10, 24, 0), (10, 26, 1)):
        pose = AgentPose(0.0, 0.0, math.radians(yaw_deg), math.radians(cam_deg))
        assert camera_offset_bin(pose, 12) == expected, (yaw_deg, cam_deg)
    from activenav.endtoend.observation import offset_steps

    for offset_deg, expected in ((30, 1), (-30, -1), (-150, -5), (180, 6), (-180, 6), (200, -5)):
        assert offset_steps(math.radians(offset_deg), 12) == expected, offset_deg


def test_the_episode_ends_at_the_budget_with_its_statistics(room):
    env = env_on(room, num_goals=1, task=TaskConfig(max_steps=10))
    env.reset(2)  # the sweep took 3 of the 10 steps
    dones = []
    for _ in range(7):
        _, _, done, info = env.step(0)  # FOUND: the body stays where it is
        dones.append(done)
    assert dones == [False] * 6 + [True]
    assert info == {"success": 0.0, "spl": 0.0, "progress": 0.0, "goals_found": 0.0, "steps": 10}


@pytest.mark.parametrize("config,message", [({"camera": "world"}, "camera"), ({"views": ("left",)}, "front first"),
                                            ({"views": ("front", "front")}, "distinct"),
                                            ({"task": TaskConfig(max_steps=3)}, "the forced sweep alone"),
                                            ({"camera": "joint", "random_pan": 0.1}, "fixed action space only"),
                                            ({"random_pan": 1.5}, "a probability"),
                                            ({"area_weight": -0.1}, "a finite weight"),
                                            ({"area_weight": math.inf}, "a finite weight")])
def test_bad_configs_are_refused(room, config, message):
    with pytest.raises(ValueError, match=message):
        NavTrainingEnv([room], NavEnvConfig(**config))
