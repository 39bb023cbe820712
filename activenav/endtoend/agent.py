"""An end-to-end navigation agent in episodes: a trained `NavNet` driving `episode_loop.run_episode`.

It offers what the episode loop asks of `activenav.agent.Agent` (reset, observe, act, `robot`,
`extra_views_rad`, `mapper`), but decides from its own observations only (the multion agent's
also the pose relative to the episode's first observation, as in training): the network's action
(sampled from its distribution, as habitat-baselines evaluates, with the episode's rng) maps to
the simulator's (nav, camera) pair by the network's action space (`endtoend.actions`). The first
`SWEEP_STEPS` steps are the forced sweep, as in training (the network does not see them; its
first step starts from a zero state). The mapper measures the explored area for the records and
figures; only a model that reads the camera policy's inputs (`endtoend.camera_inputs`) sees it,
as in training.

Models are files of `activenav train-nav` (`nets.CHECKPOINT_FORMAT`); `shipped_checkpoint`
names the one shipped for an agent and camera setting.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from activenav.endtoend.actions import (CAMERA_POLICIES, JOINT_ACTIONS, MODEL_SETTINGS, SWEEP_ACTION, SWEEP_STEPS,
                                       model_setting, simulator_action, sweep_previous_action)
from activenav.endtoend.camera_inputs import CameraInputs
from activenav.endtoend.nets import NavNet, NetStepper, load_nav_net
from activenav.endtoend.observation import encode_observation, view_yaws_rad
from activenav.errors import InputError

DATA = Path(__file__).resolve().parents[1] / "data"


def shipped_checkpoint(agent: str, camera: str) -> Path:
    """The package's model of `agent` with `camera` (it may not exist: not trained yet)."""
    return DATA / f"{agent}_{camera.replace('-', '_')}.pt"


class EndToEndAgent:
    """See the module docstring."""

    def __init__(self, net: NavNet, robot):
        self.net = net
        self.robot = robot
        self.mapper = robot.mapper()
        self.extra_views_rad = view_yaws_rad(net.config.views[1:])
        self._camera_inputs = CameraInputs(self.mapper) if net.config.camera_inputs else None
        self._rng: np.random.Generator | None = None

    def reset(self, rng: np.random.Generator, context) -> None:
        if context.robot != self.robot:
            raise ValueError(f"the episode's robot {context.robot} is not the one this agent was built for ({self.robot})")
        self._rng = rng
        self.mapper.reset()
        if self._camera_inputs is not None:
            self._camera_inputs.reset()
        self._steps = 0
        self._stepper = NetStepper(self.net, rng)
        self._prev = sweep_previous_action(self.net.config.camera)
        self._observed = None
        self._origin_m = None

    def observe(self, obs) -> None:
        """The frame and its extra views go to the mapper (explored area); once per observation."""
        if obs is self._observed:
            return
        if self._rng is None:
            raise RuntimeError("EndToEndAgent.observe before reset(rng, context)")
        if len(obs.extra_views) != len(self.extra_views_rad):
            raise ValueError(f"this agent takes {len(self.extra_views_rad)} extra views; the observation carries "
                             f"{len(obs.extra_views)}")
        self._observed = obs
        pose = obs.pose
        if self._origin_m is None and self.net.config.map_cells:
            self._origin_m = (pose.x_m, pose.y_m)
        self.mapper.update(obs.depth, obs.semantic, (pose.x_m, pose.y_m, pose.camera_yaw_rad))
        for view in obs.extra_views:
            self.mapper.update(view.depth, view.semantic, (pose.x_m, pose.y_m, view.camera_yaw_rad))

    def act(self, obs):
        """(nav, camera, None) for `obs`."""
        self.observe(obs)
        self._steps += 1
        if self._steps <= SWEEP_STEPS:
            nav, camera = JOINT_ACTIONS[SWEEP_ACTION]
            return nav, camera, None
        self._prev = self._stepper.decide(encode_observation(obs, self._prev, self.robot.camera.max_depth_m,
                                                             self.net.config.camera_offsets, self._origin_m,
                                                             self._camera_inputs))
        nav, camera = simulator_action(self.net.config.camera, self._prev)
        return nav, camera, None


def load_setting_model(agent: str, setting: str, checkpoint: Path | None, robot) -> NavNet:
    """The network of `agent` for the camera setting `setting` (a MODEL_SETTINGS key) from
    `checkpoint` (None: the shipped one), on `robot`'s camera. InputError when the model is
    missing or was trained for another agent, camera setting or robot camera."""
    path = shipped_checkpoint(agent, setting) if checkpoint is None else Path(checkpoint)
    if not path.is_file():
        raise InputError(path, f"no {agent} model for --camera {setting}" + (
            f"; train one with activenav train-nav --camera {setting} and pass --nav-checkpoint {setting}=PATH"
            if checkpoint is None else ""))
    net = load_nav_net(path)  # CheckpointError (an InputError) when it is not a navigation network
    space, views = MODEL_SETTINGS[setting]
    config = net.config
    if (config.agent, config.camera, config.views) != (agent, space, views):
        raise InputError(path, f"is a {config.agent} model with the {config.camera} action space and views "
                               f"{', '.join(config.views)}, not {agent} with --camera {setting}")
    if (robot.camera.width_px, robot.camera.height_px) != (config.image_px, config.image_px):
        raise InputError(path, f"sees {config.image_px} px images; this robot's camera has "
                               f"{robot.camera.width_px} x {robot.camera.height_px}")
    camera = (robot.camera.hfov_deg, robot.camera.min_depth_m, robot.camera.max_depth_m)
    if config.map_cells and camera != (config.hfov_deg, config.min_depth_m, config.max_depth_m):
        raise InputError(path, f"projects images of a {config.hfov_deg} deg camera clipped to {config.min_depth_m}.."
                               f"{config.max_depth_m} m; this robot's camera has {camera[0]} deg, "
                               f"{camera[1]}..{camera[2]} m")
    return net


def make_end_to_end_agent(agent: str, camera: str, checkpoint: Path | None, robot, rng: np.random.Generator,
                          expo_checkpoint: Path | None = None):
    """The agent of one episode: `agent` (nets.AGENTS) with the camera setting `camera` from
    `checkpoint` (`load_setting_model` of the setting's model, `actions.model_setting`). The
    naive and separated settings are an `activenav.agent.Agent` running the fixed-camera model as
    its navigation policy (`endtoend.policy`; a model that reads the camera policy's inputs reads
    them from the agent's mapper) beside the naive or EXPO camera policy (`expo_checkpoint`,
    None: the shipped one); the others an `EndToEndAgent`."""
    net = load_setting_model(agent, model_setting(camera), checkpoint, robot)
    torch.set_num_threads(1)
    if camera not in CAMERA_POLICIES:
        return EndToEndAgent(net, robot)
    from activenav.agent import Agent
    from activenav.camera import make_camera_policy
    from activenav.endtoend.policy import NetNavigationPolicy

    policy = make_camera_policy(CAMERA_POLICIES[camera], rng=rng, checkpoint=expo_checkpoint, robot=robot)
    if policy.extra_views_rad:
        raise InputError("--camera", f"{camera}: a camera policy with extra views cannot run beside an end-to-end model")

    def navigation(context, grid, episode_rng):  # at each episode's first frame, on the agent's mapper
        inputs = CameraInputs(modular.mapper) if net.config.camera_inputs else None
        return NetNavigationPolicy(net, episode_rng, robot.camera.max_depth_m, inputs)

    modular = Agent(navigation, policy, robot=robot)
    return modular
