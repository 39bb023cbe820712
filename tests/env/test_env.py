"""The Gymnasium contract of activenav/MultiON-v0."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import activenav  # noqa: F401  (registers the env id)
from activenav.env import ENV_ID, MultiONEnv


@pytest.fixture
def env():
    e = MultiONEnv(num_goals=2, max_steps=20)
    yield e
    e.close()


def test_check_env_passes(env):
    check_env(env, skip_render_check=True)


def test_registered_id_makes_the_env():
    e = gym.make(ENV_ID, num_goals=1, max_steps=5)
    obs, info = e.reset(seed=3)
    assert obs["depth"].shape == (128, 128, 1) and obs["semantic"].shape == (128, 128, 1)
    assert info["goals_found"] == 0 and e.spec.max_episode_steps == 500
    e.close()


def test_time_limit_of_make_is_the_env_budget():
    e = gym.make(ENV_ID, num_goals=3, max_episode_steps=7)
    e.reset(seed=1)
    for step in range(1, 8):
        _, _, term, trunc, info = e.step(np.array([0, 0]))  # FOUND: stand still
    assert trunc and not term and step == 7
    assert info["is_success"] is False and info["episode_id"] == "0"
    e.reset()
    e.step(np.array([0, 0]))
    assert e.unwrapped._task.episode.episode_id == "1"  # ids count the episodes drawn
    e.close()


def test_render_modes_and_on_demand_rgb():
    with pytest.raises(ValueError, match="render_mode 'human' is not supported"):
        MultiONEnv(render_mode="human")
    e = MultiONEnv(num_goals=1, max_steps=5, render_rgb=False, render_mode="rgb_array")
    try:
        obs, _ = e.reset(seed=2)
        assert not obs["rgb"].any()  # no RGB per step ...
        frame = e.render()  # ... but render() draws one
        assert frame.shape == (128, 128, 3) and frame.any()
        assert e.metadata["render_fps"] > 0
    finally:
        e.close()


def test_same_seed_same_episode_and_trajectory(env):
    actions = [(1, 0), (2, 1), (1, 2), (3, 0), (1, 1)] * 3

    def rollout():
        obs, info = env.reset(seed=11)
        poses, rewards = [obs["pose"].copy()], []
        for a in actions:
            obs, r, term, trunc, info = env.step(np.array(a))
            poses.append(obs["pose"].copy())
            rewards.append(r)
            if term or trunc:
                break
        return info["episode_id"], info["scene_id"], np.array(poses), rewards

    first, second = rollout(), rollout()
    assert first[:2] == second[:2]
    np.testing.assert_array_equal(first[2], second[2])
    assert first[3] == second[3]


def test_truncates_at_budget_and_reward_tracks_geodesic_progress(env):
    obs, info = env.reset(seed=5)
    start_distance = env._task.distance_to_goal_m()
    total = 0.0
    for _ in range(20):
        obs, r, term, trunc, info = env.step(np.array([0, 0]))  # FOUND: stand still
        total += r
        if term or trunc:
            break
    assert trunc and not term
    # standing still: no progress, only the step penalty (no goal within 1.5 m at a 2 m+ leg)
    assert total == pytest.approx(-0.01 * 20)
    assert env._task.distance_to_goal_m() == pytest.approx(start_distance)
    assert info["success"] == 0.0 and info["progress"] == 0.0


def test_make_vec_steps_several_envs():
    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", num_goals=1)
    try:
        obs, _ = vec.reset(seed=0)
        assert obs["depth"].shape == (2, 128, 128, 1)
        obs, reward, term, trunc, info = vec.step(np.array([[1, 0], [2, 1]]))
        assert reward.shape == (2,) and info["is_success"].dtype == bool
        assert not np.array_equal(obs["pose"][0], obs["pose"][1])  # two episodes, two houses
    finally:
        vec.close()


def test_stable_baselines3_checks_and_trains_the_env():
    """SB3's own check_env passes without a warning (depth_uint8: the uint8 images its CNN
    extractors take), and its PPO trains a few steps on the Dict observation with MultiInputPolicy,
    each image through a CNN (not flattened), at 2 cm depth steps."""
    import warnings

    sb3 = pytest.importorskip("stable_baselines3", reason="stable-baselines3 (the test extra) is not installed")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = MultiONEnv(num_goals=1, max_steps=30, depth_uint8=True, render_rgb=False)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            sb3_check_env(env, warn=True)
        obs, _ = env.reset(seed=0)
        assert obs["depth"].dtype == np.uint8 and obs["depth"].max() <= 255
        metres = env._task.world.observe_view(env._task.world.pose.camera_yaw_rad).depth  # the same frame in metres
        assert np.abs(obs["depth"][..., 0] / 255.0 * 5.0 - metres).max() <= 5.0 / 255.0 / 2 + 1e-6
        model = sb3.PPO("MultiInputPolicy", env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu")
        extractors = model.policy.features_extractor.extractors
        assert {k for k, v in extractors.items() if type(v).__name__ == "NatureCNN"} == {"rgb", "depth", "semantic"}
        model.learn(64)
        assert model.num_timesteps == 64
    finally:
        env.close()
