"""What the end-to-end agents observe: small depth and goal-mask images of each view, the current
goal's category, the previous action and, for the map agent, the pose.

The agents see the world through `E2E_CAMERA`, the robot's camera at 64 x 64 pixels (same field
of view, height and depth range): the DD-PPO / MultiON encoders downsample their 256 x 256 input
with an 8 x 8 stride-4 convolution first, and rendering 64 x 64 costs ~0.46 ms per step against
~0.77 ms at the mapping stack's 128 x 128 (the training loop's budget is ~1 ms per env step).
Depth is stored as uint8, 0..255 over 0..max_depth_m (2 cm steps), the goal mask as 0 / 1: a
rollout of 16 envs x 128 steps x 4 views stays ~67 MB.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from activenav.robot import RobotConfig
from activenav.sim.config import CameraConfig

E2E_CAMERA = replace(CameraConfig(), width_px=64, height_px=64)
"""The camera of the end-to-end agents."""

E2E_ROBOT = replace(RobotConfig(), camera=E2E_CAMERA)
"""The default robot with the end-to-end agents' camera (the worlds of their training and
episodes render through it)."""

VIEW_OFFSETS_RAD = {"front": 0.0, "left": np.pi / 2, "right": -np.pi / 2, "back": np.pi}
"""Camera heading relative to the body of each fixed view of the 4-camera rig (Table A)."""


def view_yaws_rad(views) -> tuple[float, ...]:
    """The headings relative to the body (`VIEW_OFFSETS_RAD`) of the named views, in their order."""
    return tuple(VIEW_OFFSETS_RAD[name] for name in views)


def encode_views(depths, semantics, goal_category: int, max_depth_m: float) -> dict[str, np.ndarray]:
    """{"depth": (V, S, S) uint8, "goal_mask": (V, S, S) uint8} of V views: depth in metres
    (S, S float) quantised over [0, max_depth_m], the mask 1 where the semantic image (category + 1
    per goal pixel, 0 elsewhere) shows the current goal."""
    depth = np.stack([np.asarray(d, dtype=np.float32) for d in depths])
    depth = np.rint(np.clip(depth / max_depth_m, 0.0, 1.0) * 255.0).astype(np.uint8)
    mask = np.stack([np.asarray(s) == goal_category + 1 for s in semantics]).view(np.uint8)
    return {"depth": depth, "goal_mask": mask}


def camera_offset_bin(pose, num_bins: int) -> int:
    """The camera's heading relative to the body in `num_bins` equal sectors of the circle (bin 0
    centred on the body heading, counting anticlockwise): with one pan step per bin, the offset
    in pan steps, mod the circle."""
    return offset_bin(pose.camera_yaw_rad - pose.yaw_rad, num_bins)


def offset_bin(offset_rad: float, num_bins: int) -> int:
    """`camera_offset_bin` of the camera's heading minus the body's, `offset_rad`."""
    offset = math.remainder(offset_rad, 2 * math.pi)
    return int(round(offset / (2 * math.pi / num_bins))) % num_bins


def offset_steps(offset_rad: float, num_bins: int) -> int:
    """`offset_bin` as a signed count of sectors: anticlockwise positive, half the circle (bin
    num_bins / 2) counted positive."""
    b = offset_bin(offset_rad, num_bins)
    return b - num_bins if b > num_bins // 2 else b


def relative_pose(x_m: float, y_m: float, yaw_rad: float, camera_yaw_rad: float, origin_m) -> np.ndarray:
    """float32 (4,) "pose" input of the map agent (`projmap.POSE_KEYS`): the body's position
    relative to `origin_m` (x, y of the body at the episode's first observation; world axes,
    MultiON's GPS) and the body's and camera's world headings."""
    return np.array([x_m - origin_m[0], y_m - origin_m[1], yaw_rad, camera_yaw_rad], dtype=np.float32)


def encode_observation(obs, prev_action: int, max_depth_m: float, offset_bins: int = 0,
                       origin_m=None, camera_inputs=None) -> dict[str, np.ndarray]:
    """The network's input of one step from an agent `Observation` (activenav.agent): its own
    camera's frame then its extra views (`encode_views`), the goal to find now, the previous
    action, with `offset_bins` where the camera looks relative to the body
    (`camera_offset_bin`: an agent that moves its camera apart from the body is told where it
    points), with an `origin_m` (x, y), the pose relative to it (`relative_pose`) and, with
    `camera_inputs` (`endtoend.camera_inputs.CameraInputs`, its mapper fed this frame), the camera
    policy's crop and heuristic direction at the pose. What the training env returns and what
    the agents feed their network."""
    views = encode_views([obs.depth, *(v.depth for v in obs.extra_views)],
                         [obs.semantic, *(v.semantic for v in obs.extra_views)], obs.goal, max_depth_m)
    views["goal"], views["prev_action"] = np.int64(obs.goal), np.int64(prev_action)
    if offset_bins:
        views["camera_offset"] = np.int64(camera_offset_bin(obs.pose, offset_bins))
    if origin_m is not None:
        p = obs.pose
        views["pose"] = relative_pose(p.x_m, p.y_m, p.yaw_rad, p.camera_yaw_rad, origin_m)
    if camera_inputs is not None:
        views.update(camera_inputs(obs.pose))
    return views
