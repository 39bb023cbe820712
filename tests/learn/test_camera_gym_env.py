"""activenav/CameraTraining-v0: the camera-training env with Gymnasium's API, the same episodes
and rewards as the env PPO trains on."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from activenav.camera.reward import RewardConfig
from activenav.learn.camera_env import CameraTrainingEnv, TrainEnvConfig
from activenav.learn.camera_gym_env import ENV_ID, CameraTrainingGymEnv
from activenav.task.multion import TaskConfig
import activenav  # noqa: F401  (registers the env ids)

SCENES = ("procedural:1", "procedural:2")
CONFIG = TrainEnvConfig(task=TaskConfig(max_steps=30), reward=RewardConfig(goal_weight=5.0, collision_weight=1.0))


@pytest.fixture
def env():
    e = CameraTrainingGymEnv(SCENES, CONFIG)
    yield e
    e.close()


def test_check_env_passes(env):
    check_env(env, skip_render_check=True)


def test_reward_is_the_sum_of_the_terms_of_the_training_env(env):
    """The same seed gives the training env's episode: each step's float reward is the sum of the
    terms the PPO env returns, and the terms themselves are in info."""
    obs, _ = env.reset(seed=4)
    seed = int(np.random.default_rng(4).integers(0, 2**31))
    inner = CameraTrainingEnv(SCENES, config=CONFIG)
    try:
        ref = inner.reset(seed)
        assert np.array_equal(obs["crop"], ref["crop"]) and obs["nav_action"] == int(ref["nav_action"])
        done, t = False, 0
        while not done:
            action = (0, 1, 2, 2)[t % 4]
            obs, reward, terminated, truncated, info = env.step(action)
            ref, terms, done, ref_info = inner.step(action)
            assert reward == pytest.approx(sum(terms.values())) and info["reward_terms"] == terms
            assert terminated == done and not truncated and np.array_equal(obs["crop"], ref["crop"])
            t += 1
        assert {"success", "spl", "explored_m2"} <= set(info) and t > 0
    finally:
        inner.close()


def test_registered_and_vectorised():
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID, scene_ids=SCENES, config=CONFIG)] * 2)
    try:
        obs, _ = envs.reset(seed=1)
        assert obs["crop"].shape == (2, 3, 50, 50)
        obs, reward, terminated, truncated, info = envs.step(np.array([1, 2]))
        assert reward.shape == (2,) and reward.dtype == np.float64
    finally:
        envs.close()
