"""The camera-training environment as a Gymnasium env (`activenav/CameraTraining-v0`).

The same environment PPO trains EXPO on (activenav.learn.camera_env: full stack, FBE drives, the
learner picks the camera action), with Gymnasium's API, so that other learners (SB3, cleanrl, RLlib)
and Gymnasium's vector envs can use it:

- observation: Dict(crop (C, S, S) uint8 map crop, heuristic_bin Discrete(36), nav_action Discrete(4));
- action: Discrete(3), CameraAction (NONE, LEFT, RIGHT);
- reward: the float sum of the reward terms; `info["reward_terms"]` holds each weighted term
  (area, heading, turn, goal, collision, progress) of the step;
- terminated when the task ends (all goals found, the step budget, or a planning failure:
  `info["nav_failure"]`); never truncated by the env itself (the task's budget ends episodes);
  `info` at the end also holds explored_m2, success, progress, spl and steps.

`reset(seed=None)` without a seed draws the next episode seed from the env's own generator (seeded
by the first seed given), as Gymnasium envs do.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from activenav.camera.heuristic import NUM_BINS
from activenav.learn.camera_env import CameraTrainingEnv, TrainEnvConfig
from activenav.sim.actions import CameraAction, NavAction
from activenav.sim.scenes import HouseSceneIds
from mapping.cells import NUM_CHANNELS
from mapping.crop import CROP_CELLS

ENV_ID = "activenav/CameraTraining-v0"
DEFAULT_HOUSES = 200
"""Scenes of the registered env when none are given: the first houses of the benchmark's train split."""


class CameraTrainingGymEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, scene_ids=None, config: TrainEnvConfig = TrainEnvConfig()):
        ids = tuple(scene_ids) if scene_ids is not None else tuple(HouseSceneIds("train")[:DEFAULT_HOUSES])
        self.env = CameraTrainingEnv(ids, config=config)
        size = config.crop_size if config.crop_size is not None else CROP_CELLS
        self.observation_space = spaces.Dict({
            "crop": spaces.Box(0, 255, (NUM_CHANNELS, size, size), np.uint8),
            "heuristic_bin": spaces.Discrete(NUM_BINS),
            "nav_action": spaces.Discrete(len(NavAction)),
        })
        self.action_space = spaces.Discrete(len(CameraAction))
        self._seeds: np.random.Generator | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None or self._seeds is None:
            self._seeds = np.random.default_rng(seed)
        obs = self.env.reset(int(self._seeds.integers(0, 2**31)))
        return self._obs(obs), {}

    def step(self, action):
        obs, terms, done, info = self.env.step(int(action))
        info = dict(info, reward_terms=dict(terms))
        return self._obs(obs), float(sum(terms.values())), bool(done), False, info

    @staticmethod
    def _obs(obs: dict) -> dict:
        return {"crop": obs["crop"], "heuristic_bin": int(obs["heuristic_bin"]), "nav_action": int(obs["nav_action"])}

    def close(self) -> None:
        self.env.close()
