"""Gymnasium environment of the MultiON task with a pannable camera (`activenav/MultiON-v0`)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from activenav.episode_loop import WorldCache
from activenav.sim.actions import CameraAction, NavAction
from activenav.sim.config import GOAL_COLOURS, AgentConfig, CameraConfig
from activenav.suite import PROCEDURAL_HOUSES, EpisodeSuite, SuiteSpec
from activenav.task.episodes import Episode, generate_episodes
from activenav.task.multion import MultiONTask, TaskConfig

ENV_ID = "activenav/MultiON-v0"
NO_BUDGET_STEPS = 2**62
"""The task's step budget when the env has none of its own (max_steps=None: a TimeLimit wrapper ends episodes)."""
POSE_LIMIT_M = 10_000.0
"""Bound of the pose's x/y in the observation space (any real scene lies well inside)."""


class MultiONEnv(gym.Env):
    """Find m coloured cylinders in order in an unknown house, moving the body and the camera.

    ## Description
    The agent (a 0.1 m-radius cylinder with an RGB-D camera 0.88 m high, HFOV 79 deg) must reach
    the goals of an m-ON episode in order. A goal counts as found automatically (oracle FOUND) when
    its geodesic distance is <= 1.5 m. The camera has its own heading in the world frame.

    ## Action Space
    `MultiDiscrete([4, 3])`: (navigation, camera). Navigation: 0 FOUND (no motion), 1 FORWARD
    0.25 m, 2 TURN_LEFT 30 deg, 3 TURN_RIGHT 30 deg. Camera: 0 NONE, 1 LEFT 30 deg, 2 RIGHT 30 deg,
    applied to the camera's world heading in the same step (a camera that should turn with the body
    must be sent the same turn).

    ## Observation Space
    `Dict`: "rgb" uint8 (H, W, 3); "depth" float32 (H, W, 1) metres in [0.5, 5.0] (5.0 = no return),
    or with depth_uint8 uint8 (H, W, 1) = round(255 x metres / 5.0) (2 cm steps: the dtype SB3's
    CNN extractors and its check_env ask of an image); "semantic" uint8 (H, W, 1), 0 = no goal,
    k + 1 = goal category k (space bounds [0, 255], as an image's; images with a channel axis, so
    CNN feature extractors such as SB3's take them as images); "pose" float32 (4,) = body x_m,
    y_m, yaw_rad, camera yaw_rad (world frame, exact; yaws in [-pi, pi]); "goal_category" Discrete(8), the category
    of the goal to find now (GOAL_COLOURS order); "goal_index" Discrete(num_goals + 1), how many
    goals are found (num_goals once all are).

    ## Reward
    Decrease of the geodesic distance to the current goal (metres) each step, +`found_reward` when a
    goal is found, -`step_penalty` per step. The step that finds a goal also gets the distance that
    was still left to it (found within 1.5 m counts as reaching it), so the progress terms of one
    goal sum to its whole starting distance. (The camera-policy reward of the paper is in
    activenav.camera.reward; this one rewards the task itself.)

    ## Starting State
    With `options={"episode": Episode}` that episode; otherwise a procedural house and an m-ON
    episode in it drawn from `self.np_random` (with `scenes` given, a scene of that source).

    ## Episode End
    Terminated when the last goal is found; truncated after `max_steps` steps. The registered id
    leaves the budget to Gymnasium's TimeLimit (max_steps=None, `max_episode_steps=500`), so
    `gym.make(ENV_ID, max_episode_steps=N)` or `TimeLimit(env, N)` sets it.

    ## Arguments
    num_goals (m of m-ON, default 3), max_steps (500), scenes (a SuiteSpec for LIFULL/ROS scenes;
    None = procedural houses), camera (CameraConfig: resolution), found_reward (2.5), step_penalty
    (0.01), render_rgb (False skips RGB rendering: "rgb" is then all zeros), depth_uint8 (False).
    `info`: the step's collided flag, distance moved, goals found, the episode's metrics
    (success, progress, spl, ppl, ...) and "is_success" (all goals found so far; what SB3 reads at
    an episode's end).
    `render()` (render_mode "rgb_array") is the camera's RGB frame, rendered on demand when
    render_rgb is False.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, num_goals: int = 3, max_steps: int | None = 500, scenes: SuiteSpec | None = None,
                 camera: CameraConfig = CameraConfig(), found_reward: float = 2.5, step_penalty: float = 0.01,
                 render_rgb: bool = True, render_mode: str | None = None, depth_uint8: bool = False):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not supported; choose one of "
                             f"{self.metadata['render_modes']} (the viewer of a run is `activenav run --viz`)")
        self.num_goals = num_goals
        self.task_config = TaskConfig(max_steps=max_steps if max_steps is not None else NO_BUDGET_STEPS)
        self.camera_config = camera
        self.found_reward = found_reward
        self.step_penalty = step_penalty
        self.render_rgb = render_rgb
        self.render_mode = render_mode
        self.depth_uint8 = depth_uint8
        self.suite = EpisodeSuite(scenes or SuiteSpec(num_goals=num_goals), AgentConfig())
        h, w = camera.height_px, camera.width_px
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (h, w, 3), np.uint8),
            "depth": spaces.Box(0, 255, (h, w, 1), np.uint8) if depth_uint8 else
            spaces.Box(camera.min_depth_m, camera.max_depth_m, (h, w, 1), np.float32),
            "semantic": spaces.Box(0, 255, (h, w, 1), np.uint8),
            "pose": spaces.Box(np.array([-POSE_LIMIT_M, -POSE_LIMIT_M, -np.pi, -np.pi], np.float32),
                               np.array([POSE_LIMIT_M, POSE_LIMIT_M, np.pi, np.pi], np.float32), dtype=np.float32),
            "goal_category": spaces.Discrete(len(GOAL_COLOURS)),
            "goal_index": spaces.Discrete(num_goals + 1),
        })
        self.action_space = spaces.MultiDiscrete([len(NavAction), len(CameraAction)])
        self._worlds = WorldCache(camera=camera)
        self._task: MultiONTask | None = None
        self._last_obs = None
        self._distance_m = 0.0
        self._episodes = 0

    def _draw_episode(self) -> Episode:
        if self.suite.spec.scenes is None and self.suite.spec.dataset is None:
            scene_id = f"procedural:{int(self.np_random.integers(PROCEDURAL_HOUSES))}"
        else:
            scene_id = self.suite.scene_id_for(int(self.np_random.integers(1 << 30)))
        self._episodes += 1
        return generate_episodes(scene_id, self.suite.navgrid(scene_id), 1, self.num_goals, self.np_random,
                                 first_episode_index=self._episodes - 1)[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._episodes = 0  # episode ids count the episodes drawn since the last seed
        episode = (options or {}).get("episode") or self._draw_episode()
        world = self._worlds.get(self.suite, episode.scene_id)
        world.render_rgb = self.render_rgb
        self._task = MultiONTask(world, self.suite.navgrid(episode.scene_id), self.task_config)
        observation = self._task.reset(episode)
        self._distance_m = self._task.distance_to_goal_m()
        return self._observation(observation), self._info(False, 0.0)

    def step(self, action):
        if self._task is None:
            raise RuntimeError("call reset() before step()")
        nav, cam = (int(a) for a in np.asarray(action).reshape(2))
        found_before = self._task.goals_found
        result = self._task.step(NavAction(nav), CameraAction(cam))
        reward = -self.step_penalty
        if self._task.goals_found > found_before:
            reward += self.found_reward
            # progress toward the goal just found, then a fresh distance to the next one
            reward += self._distance_m
            self._distance_m = self._task.distance_to_goal_m()
        else:
            distance = self._task.distance_to_goal_m()
            reward += self._distance_m - distance
            self._distance_m = distance
        obs = self._observation(result.observation)
        return obs, float(reward), result.terminated, result.truncated, self._info(result.collided, result.moved_m)

    def _depth(self, depth_m: np.ndarray) -> np.ndarray:
        if not self.depth_uint8:
            return depth_m.astype(np.float32, copy=False)
        scaled = np.rint(np.clip(depth_m, 0.0, self.camera_config.max_depth_m) * (255.0 / self.camera_config.max_depth_m))
        return scaled.astype(np.uint8)

    def _observation(self, observation) -> dict:
        pose = observation.pose
        index = self._task.goal_index
        category = self._task.episode.goals[index if index is not None else -1][0]
        rgb = observation.rgb if observation.rgb is not None else np.zeros(self.observation_space["rgb"].shape, np.uint8)
        self._last_obs = rgb
        return {
            "rgb": rgb,
            "depth": self._depth(observation.depth)[..., None],
            "semantic": observation.semantic[..., None],
            "pose": np.array([pose.x_m, pose.y_m, pose.yaw_rad, pose.camera_yaw_rad], dtype=np.float32),
            "goal_category": GOAL_COLOURS.index(category),
            "goal_index": self._task.goals_found,
        }

    def _info(self, collided: bool, moved_m: float) -> dict:
        return {"collided": collided, "moved_m": moved_m, "goals_found": self._task.goals_found,
                "is_success": self._task.goals_found == self._task.episode.num_goals,
                "scene_id": self._task.episode.scene_id, "episode_id": self._task.episode.episode_id,
                **self._task.metrics().as_dict()}

    def render(self):
        if self._task is None:
            return None
        if not self.render_rgb:  # no RGB rendered per step: render this frame now
            pose = self._task.world.pose
            return self._task.world.observe_view(pose.camera_yaw_rad, rgb=True).rgb
        return self._last_obs

    def close(self) -> None:
        self._worlds.close()
        self._task = None

    def __del__(self):  # an env dropped without close() must not keep its pybullet connection
        try:
            self.close()
        except Exception:
            pass
