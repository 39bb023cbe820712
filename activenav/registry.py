"""The one list of each kind of named choice: navigation planners, camera policies, scene-id
schemes, action frames.

Each entry names the object that builds it ("module:attribute", imported only when asked for, so
the CLI can offer the choices and their help without importing torch, numba or pybullet) and says
in a line what it is. `activenav.navigation.nav_policy_factory`, `activenav.camera.make_camera_policy`,
the CLI's --planner / --camera choices and help, and the benchmarks all read these dicts; a new
planner or camera is one entry here plus its builder.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Entry:
    builder: str
    """"module:attribute" of the factory (planners) or constructor (cameras)."""
    summary: str
    """One line for --help."""

    def load(self):
        module, _, attribute = self.builder.partition(":")
        return getattr(importlib.import_module(module), attribute)


PLANNERS: dict[str, Entry] = {
    "fbe": Entry("activenav.navigation:fbe_factory", "mapping + frontier-based exploration"),
    "occant": Entry("activenav.navigation:occant_factory",
                    "FBE plus the learned occupancy anticipation (--occant-checkpoint)"),
    "occant-gt": Entry("activenav.navigation:occant_gt_factory",
                       "FBE on ground-truth anticipation grown from what the camera saw (the paper's OccAnt row)"),
    "oracle": Entry("activenav.navigation:oracle_factory", "shortest paths on the true map to the true goals"),
}
"""Planner name -> factory of its `NavPolicyFactory` (occant's takes the model checkpoint)."""

CAMERAS: dict[str, Entry] = {
    "fixed": Entry("activenav.camera.base:FixedCameraPolicy", "the camera turns with the body"),
    "naive": Entry("activenav.camera.base:NaiveCameraPolicy", "swings +-60 deg relative to the body (a fixed triangle wave)"),
    "random": Entry("activenav.camera.base:RandomCameraPolicy", "a random camera action each step"),
    "heuristic": Entry("activenav.camera.base:HeuristicCameraPolicy", "turns toward the heuristic exploration direction"),
    "lookahead": Entry("activenav.camera.base:LookaheadCameraPolicy",
                       "looks at the planned path 1 m ahead, at most 30 deg off the body heading"),
    "expo": Entry("activenav.camera:make_expo", "the learned EXPO policy, most likely action (--checkpoint)"),
    "expo-sample": Entry("activenav.camera:make_expo_sampled",
                         "EXPO with actions sampled from its distribution, as the official code evaluates"),
    "multi-fixed": Entry("activenav.camera:MultiFixedCameraPolicy",
                         "four fixed cameras (front, left, back, right) mapped at once: the reference"),
}
"""Camera name -> policy constructor (activenav.camera.make_camera_policy passes what each takes)."""

END_TO_END_AGENTS: dict[str, str] = {
    "ddppo": "the DD-PPO no-map end-to-end agent: depth + goal mask -> CNN -> GRU, no map, no planner "
             "(--nav-checkpoint; trained by train-nav)",
    "multion": "MultiON's learned-map agent (ProjNeural): ddppo plus a map of image features projected with depth "
               "and pose, read by a small CNN (--nav-checkpoint; trained by train-nav --agent multion)",
}
"""End-to-end agent name -> one line for --help: --planner values that are a whole agent
(`activenav.endtoend.agent.make_end_to_end_agent`), taking the cameras of END_TO_END_CAMERAS."""

END_TO_END_CAMERAS: dict[str, str] = {
    "fixed": "MultiON's 4 actions, the camera fixed to the body",
    "multi-fixed": "the same with front, left, right and back views (Table A)",
    "joint": "the official code's 10 actions, body x camera chosen together (Table C)",
    "naive": "the fixed model's navigation with the naive camera policy beside it",
    "separated": "the fixed model's navigation with the EXPO camera policy deciding apart (Table C; --checkpoint)",
}
"""--camera values with an end-to-end --planner (`activenav.endtoend.actions`: the first three are
models of their own, MODEL_SETTINGS; the others run the fixed one, CAMERA_POLICIES)."""

END_TO_END_MODELS = ("fixed", "multi-fixed", "joint")
"""The camera settings an end-to-end model is trained for: `train-nav --camera`, the CAMERA of
`--nav-checkpoint CAMERA=PATH`."""

SCENE_SCHEMES: dict[str, Entry] = {
    "procedural": Entry("activenav.sim.scenes:procedural_scene", "procedural:<seed>[:<size_m>], an embedded generated house"),
    "house": Entry("activenav.sim.scenes:house_scene", "house:<seed>, a house of the multi-room benchmark"),
    "lifull": Entry("activenav.sim.scenes:lifull_scene", "lifull:<stem> or lifull:<plan.txt>, a LIFULL floor plan"),
    "rosmap": Entry("activenav.sim.scenes:rosmap_scene", "rosmap:<map.yaml>, a ROS map_server map"),
}
"""Scene-id scheme -> the loader `activenav.sim.scenes.load_scene` builds a "<scheme>:..." id with."""

ACTION_FRAMES: dict[str, str] = {
    "world": "pans of the camera's world heading, as the paper's (NONE keeps the heading while the body turns)",
    "body": "changes of the camera-to-body offset (NONE = the fixed camera)",
    "lookahead": "offsets from the look-ahead rule's aim (NONE = --camera lookahead, LEFT / RIGHT one pan step beside it)",
}
"""What a learned camera policy's three actions are relative to (`camera.base.executed_action`)."""


def choices_help(entries: dict[str, Entry]) -> str:
    """'name: summary; ...' for an option's --help."""
    return "; ".join(f"{name}: {entry.summary}" for name, entry in entries.items())
