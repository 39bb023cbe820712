"""A fixed-camera end-to-end model as the navigation policy of the modular agent loop.

`NetNavigationPolicy` is a `planners.policy.NavigationPolicy`: `activenav.agent.Agent` runs it as
it runs FBE, and a camera policy of the modular stack chooses the camera apart (the paper's naive
camera, and "separated": the EXPO policy on the agent's map, crop and heuristic direction). The
network sees the agent's own camera frame (`observe_frame`, the latest before its decision), the
goal to find and its previous navigation action, the multion model the pose relative to the
first frame's, a model trained with random pans the camera's offset from the body and a model
trained with the camera policy's inputs the crop and heuristic direction of the agent's own map
(`endtoend.camera_inputs` on the agent's mapper, fed every frame, the sweep's included, as the
training env's), exactly as in training (the camera policy beside it must take no extra views:
every frame is the agent's own camera). The agent's forced sweep
comes before its first decision, which starts from a zero state with the sweep's action as the
previous one. Actions are sampled from the network's distribution with the
episode's rng.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from activenav.endtoend.actions import sweep_previous_action
from activenav.endtoend.camera_inputs import CameraInputs
from activenav.endtoend.nets import NavNet, NetStepper
from activenav.endtoend.observation import encode_views, offset_bin, relative_pose
from activenav.sim.world import AgentPose
from planners.policy import NavigationPolicy


class NetNavigationPolicy(NavigationPolicy):
    def __init__(self, net: NavNet, rng: np.random.Generator, max_depth_m: float,
                 camera_inputs: CameraInputs | None = None):
        if (net.config.camera, net.config.views) != ("fixed", ("front",)):
            raise ValueError("a navigation policy beside a camera policy is a fixed-camera, one-view model")
        if net.config.camera_inputs != (camera_inputs is not None):
            raise ValueError("camera_inputs: the agent's map is given exactly when the model reads the camera policy's inputs")
        self.net, self.rng, self.max_depth_m = net, rng, max_depth_m
        self.camera_inputs = camera_inputs
        self.reset()

    def reset(self) -> None:
        self._stepper = NetStepper(self.net, self.rng)
        if self.camera_inputs is not None:
            self.camera_inputs.reset()
        self._prev = sweep_previous_action("fixed")
        self._frame: tuple | None = None
        self._origin_m: tuple | None = None

    def observe_frame(self, depth: np.ndarray, semantic: np.ndarray | None, camera_pose: Sequence[float]) -> None:
        self._frame = (depth, semantic, camera_pose[2])
        if self._origin_m is None:
            self._origin_m = (camera_pose[0], camera_pose[1])

    def observe_result(self, collided: bool, moved_m: float) -> None:
        pass

    @property
    def path(self) -> np.ndarray | None:
        return None

    def act(self, maps: np.ndarray, pose: Sequence[float], goal: int, window=None) -> int:
        if self._frame is None:
            raise RuntimeError("NetNavigationPolicy.act before any frame")
        depth, semantic, camera_yaw_rad = self._frame
        obs = encode_views([depth], [semantic], goal, self.max_depth_m)
        obs["goal"], obs["prev_action"] = np.int64(goal), np.int64(self._prev)
        if self.net.config.map_cells:
            obs["pose"] = relative_pose(pose[0], pose[1], pose[2], camera_yaw_rad, self._origin_m)
        if self.net.config.camera_offsets:  # a model trained with random pans (`train-nav --random-pan`)
            obs["camera_offset"] = np.int64(offset_bin(camera_yaw_rad - pose[2], self.net.config.camera_offsets))
        if self.camera_inputs is not None:
            obs.update(self.camera_inputs(AgentPose(pose[0], pose[1], pose[2], camera_yaw_rad)))
        self._prev = self._stepper.decide(obs)
        return self._prev
