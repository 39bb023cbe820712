"""The end-to-end navigation training env: sim -> the learner's whole action (MultiON's task).

Implements `activenav.learn.vec_env.CameraTrainEnv` for the end-to-end agents: no map and no
planner, the learner chooses the action of its action space (`endtoend.actions`: "fixed", the
4 MultiON actions with the camera fixed to the body, or "joint", the official code's 10 body x
camera actions). One episode: an episode of `num_goals` goals drawn (deterministically from the
reset seed) on one of `scene_ids`, in a World rendered by the raycaster through
`endtoend.observation.E2E_CAMERA` (64 x 64).

Observation (`endtoend.observation.encode_views`): depth and the current goal's mask of each
view in `views` — the agent's own camera first ("front"), the others rendered at fixed offsets
from the body (the 4-camera rig) — the current goal's category and the previous action (in the
agent's action space) and, with the joint action space, the camera's offset from the body
(`endtoend.observation.camera_offset_bin`), with `pose`, the body's pose relative to the
episode's first observation (`endtoend.observation.relative_pose`: the map agent's input) and,
with `camera_inputs`, the camera policy's crop and heuristic direction from a mapper
of the episode (`endtoend.camera_inputs`). With
`random_pan` (fixed action space only) the env moves the camera itself: a random pan with that
probability per step, otherwise one step back toward the body (`actions.returning_camera`), and
the camera's offset is observed as the joint space's. The
first `SWEEP_STEPS` steps are forced (body left + camera left, as the
official code forces them); `reset()` runs them and returns the observation after them, with
the sweep's action as the previous one. They count toward the task's step budget.

Reward (MultiON's `NavRLEnv`): a slack of -0.01 per step, plus the decrease of the geodesic
distance to the current goal (for the step that finds a goal, the distance to that goal after
the step; the next goal's distance is the reference from then on), plus 3.0 per goal found (the
last one included), plus, with `area_weight` (not in MultiON's reward; issue 14), that weight times
the area (m^2) the step's frame newly explored on a mapper of the episode (EXPO's area term: what a
pan reveals is paid at the step that panned). Goals are found by the task's oracle rule (DESIGN.md
section 4): FOUND is in the action space, as MultiON's, and does nothing. The episode ends when the
task ends.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from activenav.endtoend.actions import (ACTION_SPACES, JOINT_ACTIONS, SWEEP_ACTION, SWEEP_STEPS, offset_bins,
                                       returning_camera, simulator_action, sweep_previous_action)
from activenav.endtoend.camera_inputs import CameraInputs
from activenav.endtoend.observation import (E2E_ROBOT, VIEW_OFFSETS_RAD, encode_observation, offset_steps,
                                           view_yaws_rad)
from activenav.episode_loop import task_observation
from activenav.learn.episode_draw import EpisodeDrawer
from activenav.robot import RobotConfig
from activenav.task.episodes import EpisodeConfig
from activenav.task.multion import TaskConfig

TERMS = ("progress", "goal", "slack", "area")
"""Reward terms of the navigation env, in the trainer's order."""

STATS = ("success", "spl", "progress", "goals_found")
"""Statistics of each episode's last step (vec_env.EPISODE_STATS), logged per update."""


@dataclass(frozen=True)
class NavEnvConfig:
    num_goals: int = 3
    """Goals per episode."""
    task: TaskConfig = field(default_factory=TaskConfig)
    """Step budget and success radius."""
    episodes: EpisodeConfig = field(default_factory=EpisodeConfig)
    """Episode-generation constraints."""
    camera: str = "fixed"
    """Action space (`endtoend.actions.ACTION_SPACES`)."""
    views: tuple[str, ...] = ("front",)
    """Views observed; the first must be "front" (the agent's own camera)."""
    pose: bool = False
    """Observe the pose relative to the episode's first observation (the multion agent)."""
    slack_reward: float = -0.01
    """Reward of every step (MultiON's SLACK_REWARD)."""
    goal_reward: float = 3.0
    """Reward of a goal found (MultiON's SUBSUCCESS_REWARD and SUCCESS_REWARD)."""
    progress_weight: float = 1.0
    """Weight of the geodesic progress in metres."""
    random_pan: float = 0.0
    """Fixed action space only: the probability per step of a random pan of the camera (one step
    left or right of the body's motion, `actions.returning_camera`); on the other steps an
    off-body camera pans one step back toward the body. The camera's offset is then observed
    (as the joint space's): a fixed-camera model that has seen the off-body views a joint start
    makes (`train-nav --random-pan`)."""
    camera_inputs: bool = False
    """Observe the camera policy's inputs too (`endtoend.camera_inputs`): a mapper fed
    every frame of the episode, the sweep's included."""
    area_weight: float = 0.0
    """Reward per m^2 newly explored by a step's frame on a mapper of the episode (the sweep's
    frames are not paid); 0: MultiON's reward."""


def observed_offset_bins(config: NavEnvConfig) -> int:
    """Bins of the camera-offset input the env observes: the joint space's, or the fixed one's
    with random pans (`NavEnvConfig.random_pan`)."""
    return offset_bins("joint") if config.random_pan else offset_bins(config.camera)


class NavTrainingEnv:
    """See the module docstring."""

    def __init__(self, scene_ids: Sequence[str], config: NavEnvConfig = NavEnvConfig(), robot: RobotConfig = E2E_ROBOT):
        if config.camera not in ACTION_SPACES:
            raise ValueError(f"camera {config.camera!r} is not one of {', '.join(ACTION_SPACES)}")
        if not config.views or config.views[0] != "front" or not set(config.views) <= set(VIEW_OFFSETS_RAD) \
                or len(set(config.views)) != len(config.views):
            raise ValueError(f"views {config.views!r}: distinct names of {', '.join(VIEW_OFFSETS_RAD)}, front first")
        if robot.camera.pan_deg != 30.0 or robot.body.turn_deg != 30.0:
            raise ValueError("the end-to-end action spaces assume the default robot's 30 deg turn and pan steps "
                             "(the fixed camera turns with the body by one pan step; 12 camera-offset bins)")
        if not 0.0 <= config.random_pan <= 1.0 or (config.random_pan and config.camera != "fixed"):
            raise ValueError(f"random_pan {config.random_pan}: a probability, with the fixed action space only")
        if not (config.area_weight >= 0.0 and math.isfinite(config.area_weight)):
            raise ValueError(f"area_weight {config.area_weight}: a finite weight >= 0")
        if config.task.max_steps <= SWEEP_STEPS:
            raise ValueError(f"max_steps {config.task.max_steps}: the forced sweep alone takes {SWEEP_STEPS} steps")
        self.config = config
        self.robot = robot
        self._extra_views_rad = view_yaws_rad(config.views[1:])
        self._drawer = EpisodeDrawer(scene_ids, config.num_goals, config.task, config.episodes, robot.body, robot.camera)
        self._goal_left_m = 0.0
        self._origin_m = None
        self._mapper = robot.mapper() if config.camera_inputs or config.area_weight else None
        self._camera_inputs = CameraInputs(self._mapper) if config.camera_inputs else None
        self._offset_bins = observed_offset_bins(config)
        self._rng = None

    @property
    def task(self):
        return self._drawer.task

    def reset(self, seed: int) -> dict:
        rng = self._rng = np.random.default_rng(seed)  # the episode, then the random pans
        episode = self._drawer.draw(rng)
        frame = self.task.reset(episode)
        self._origin_m = (frame.pose.x_m, frame.pose.y_m) if self.config.pose else None
        if self._mapper is not None:
            self._mapper.reset()
        if self._camera_inputs is not None:
            self._camera_inputs.reset()
        self._map(frame)
        for _ in range(SWEEP_STEPS):
            if self.task.done:
                break
            frame = self.task.step(*JOINT_ACTIONS[SWEEP_ACTION]).observation
            self._map(frame)
        self._goal_left_m = self._distance_m(self.task.goal_index)
        return self._observe(frame, sweep_previous_action(self.config.camera))

    def _distance_m(self, index: int | None) -> float:
        if index is None:
            return 0.0
        d = self.task.distance_to_goal_m(index)
        return d if math.isfinite(d) else math.nan

    def _map(self, frame) -> None:
        """The frame into the episode's mapper (with one)."""
        if self._mapper is not None:
            pose = frame.pose
            self._mapper.update(frame.depth, frame.semantic, (pose.x_m, pose.y_m, pose.camera_yaw_rad))

    def _observe(self, frame, prev_action: int) -> dict:
        obs = task_observation(self.task, frame, self._extra_views_rad)
        return encode_observation(obs, prev_action, self.robot.camera.max_depth_m, self._offset_bins,
                                  self._origin_m, self._camera_inputs)

    def step(self, action: int):
        if self.task.done:  # only when the episode ended inside the sweep
            raise RuntimeError("the episode is over; call reset(seed)")
        cfg = self.config
        index = self.task.goal_index
        nav, camera = simulator_action(cfg.camera, action)
        if cfg.random_pan:
            pan = int(self._rng.choice((-1, 1))) if self._rng.random() < cfg.random_pan else 0
            pose = self.task.world.pose
            camera = returning_camera(nav, offset_steps(pose.camera_yaw_rad - pose.yaw_rad, self._offset_bins), pan)
        result = self.task.step(nav, camera)
        self._map(result.observation)
        area_m2 = self._mapper.last_gain_m2 if self._mapper is not None else 0.0
        progress_m = self._goal_left_m - self._distance_m(index)
        if result.found_goal:
            self._goal_left_m = self._distance_m(self.task.goal_index)
        else:
            self._goal_left_m = self._distance_m(index)
        terms = {"progress": cfg.progress_weight * (progress_m if math.isfinite(progress_m) else 0.0),
                 "goal": cfg.goal_reward * float(result.found_goal), "slack": cfg.slack_reward,
                 "area": cfg.area_weight * area_m2}
        done = self.task.done
        info: dict = {}
        if done:
            m = self.task.metrics()
            info = {"success": float(m.success), "spl": float(m.spl), "progress": float(m.progress),
                    "goals_found": float(self.task.goals_found), "steps": self.task.steps}
        return self._observe(result.observation, int(action)), terms, done, info

    def close(self) -> None:
        self._drawer.close()
