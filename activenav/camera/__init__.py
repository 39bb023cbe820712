"""Camera policies: where to look while the planner drives.

`make_camera_policy(name, **kw)` builds one by name from `activenav.registry.CAMERAS`. "multi-fixed" is not a policy of its own: it is the fixed policy plus three extra
fixed views that the integrator renders and projects each step (`extra_views_rad`).
"""

from __future__ import annotations

import inspect
import math
from pathlib import Path

from activenav.camera.base import (
    CameraObservation,
    CameraPolicy,
    FixedCameraPolicy,
    HeuristicCameraPolicy,
    LookaheadCameraPolicy,
    NaiveCameraPolicy,
    RandomCameraPolicy,
)
from activenav.errors import InputError
from activenav.robot import RobotConfig


class MultiFixedCameraPolicy(FixedCameraPolicy):
    """Fixed camera plus views at +90, 180 and -90 deg from the body, all projected each step."""

    extra_views_rad = (0.0, math.pi / 2, math.pi, -math.pi / 2)


SHIPPED_EXPO_CHECKPOINT = Path(__file__).resolve().parents[1] / "data" / "expo_fbe.pt"
"""The EXPO checkpoint shipped in the package (trained with the FBE navigator, docs/training.md)."""


def make_expo(checkpoint=None, rng=None, robot: RobotConfig = RobotConfig()) -> CameraPolicy:
    """EXPO from `checkpoint`, or from the shipped one when None; the most likely action."""
    return _expo(checkpoint, greedy=True, rng=rng, robot=robot)


def make_expo_sampled(checkpoint=None, rng=None, robot: RobotConfig = RobotConfig()) -> CameraPolicy:
    """EXPO whose actions are sampled from its distribution with `rng`, as the official code evaluates."""
    return _expo(checkpoint, greedy=False, rng=rng, robot=robot)


def _expo(checkpoint, greedy: bool, rng, robot: RobotConfig) -> CameraPolicy:
    from activenav.camera.expo_policy import ExpoCameraPolicy

    path = SHIPPED_EXPO_CHECKPOINT if checkpoint is None else checkpoint
    return ExpoCameraPolicy.from_checkpoint(path, greedy=greedy, rng=rng, robot=robot)


CONTEXT_ARGS = ("rng", "checkpoint", "robot")
"""What a caller may offer every policy (the episode's rng, the EXPO checkpoint, the robot); a
policy that does not take one is built without it, so callers need not know which policy needs
what."""


def make_camera_policy(name: str, **kw) -> CameraPolicy:
    """The camera policy `name` (activenav.registry.CAMERAS); random and expo-sample need rng=,
    expo and expo-sample take checkpoint= (default the shipped one)."""
    from activenav.registry import CAMERAS

    if name not in CAMERAS:
        raise InputError("--camera", f"unknown camera policy {name!r} (one of {', '.join(CAMERAS)})")
    maker = CAMERAS[name].load()
    takes = inspect.signature(maker).parameters
    return maker(**{k: v for k, v in kw.items() if k in takes or k not in CONTEXT_ARGS})


__all__ = [
    "CameraObservation", "CameraPolicy", "FixedCameraPolicy", "HeuristicCameraPolicy", "LookaheadCameraPolicy",
    "MultiFixedCameraPolicy", "NaiveCameraPolicy", "RandomCameraPolicy", "SHIPPED_EXPO_CHECKPOINT",
    "make_camera_policy",
]
