"""The action spaces of the end-to-end agents and how each maps to the simulator's (nav, camera) pair.

- "fixed" (MultiON's 4 actions, FOUND / FORWARD / TURN_LEFT / TURN_RIGHT): the camera turns with
  the body. The official ActiveCamera code runs this setting on its 10 joint actions as
  {0: 0, 1: 1, 2: 5, 3: 9}: FORWARD keeps the camera's world heading, a body turn takes the camera
  along by one pan step (one pan step is one body turn on the default robot).
- "joint" (the official code's 10 actions): FOUND, then the 3 body motions x the 3 camera actions,
  body-major: index = (nav - 1) * 3 + camera + 1 for nav >= 1, 0 for FOUND. Camera actions are
  world-frame pans (`sim.actions.CameraAction`), as the official code's.

The first `SWEEP_STEPS` steps of every episode are forced to joint action 5 (body left + camera
left), as the official code forces them for every agent.
"""

from __future__ import annotations

from activenav.sim.actions import CameraAction, NavAction

JOINT_ACTIONS: tuple[tuple[NavAction, CameraAction], ...] = (
    (NavAction.FOUND, CameraAction.NONE),
    *((nav, cam) for nav in (NavAction.FORWARD, NavAction.TURN_LEFT, NavAction.TURN_RIGHT) for cam in CameraAction),
)
"""The 10 joint actions in the official code's order."""

FIXED_TO_JOINT = {NavAction.FOUND: 0, NavAction.FORWARD: 1, NavAction.TURN_LEFT: 5, NavAction.TURN_RIGHT: 9}
"""The official code's map from MultiON's 4 actions (camera fixed to the body) to joint actions."""

SWEEP_STEPS = 3
"""Forced body-left + camera-left steps at the start of an episode (official code)."""

SWEEP_ACTION = 5
"""Joint action of the sweep (body left, camera left)."""

ACTION_SPACES = {"fixed": len(NavAction), "joint": len(JOINT_ACTIONS)}
"""Number of actions of each camera mode's action space."""


def joint_index(nav: NavAction, camera: CameraAction) -> int:
    """The joint action of a (nav, camera) pair; FOUND takes no camera action."""
    nav, camera = NavAction(nav), CameraAction(camera)
    if nav == NavAction.FOUND:
        if camera != CameraAction.NONE:
            raise ValueError("FOUND has no camera action in the joint action space")
        return 0
    return (int(nav) - 1) * 3 + int(camera) + 1


def simulator_action(mode: str, action: int) -> tuple[NavAction, CameraAction]:
    """The (nav, camera) pair the simulator executes for `action` of the `mode` action space."""
    if mode not in ACTION_SPACES:
        raise ValueError(f"camera mode {mode!r} is not one of {', '.join(ACTION_SPACES)}")
    if not 0 <= int(action) < ACTION_SPACES[mode]:
        raise ValueError(f"action {action} is outside the {mode} action space (0..{ACTION_SPACES[mode] - 1})")
    index = FIXED_TO_JOINT[NavAction(int(action))] if mode == "fixed" else int(action)
    return JOINT_ACTIONS[index]


MODEL_SETTINGS = {"fixed": ("fixed", ("front",)), "multi-fixed": ("fixed", ("front", "left", "right", "back")),
                  "joint": ("joint", ("front",))}
"""Camera setting a model is trained for (`train-nav --camera`) -> (action space, views)."""

CAMERA_POLICIES = {"naive": "naive", "separated": "expo"}
"""Camera settings in episodes that run the fixed-camera model's navigation with a camera policy
of the modular stack choosing the camera apart (activenav.registry.CAMERAS): the paper's naive
camera, and its "separated" active camera (EXPO)."""


def model_setting(camera: str) -> str:
    """The model (`MODEL_SETTINGS` key) an episode camera setting runs."""
    return "fixed" if camera in CAMERA_POLICIES else camera


def sweep_previous_action(space: str) -> int:
    """The sweep's action in the action space `space`: the previous action the network sees at
    its first step."""
    if space == "fixed":
        return next(int(nav) for nav, joint in FIXED_TO_JOINT.items() if joint == SWEEP_ACTION)
    return SWEEP_ACTION


def offset_bins(space: str) -> int:
    """Bins of the camera-offset input of a network of action space `space` (0: none): the joint
    space moves the camera apart from the body by 30 deg pan steps, 12 to the circle."""
    return 12 if space == "joint" else 0


def returning_camera(nav: NavAction, offset_steps: int, pan: int) -> CameraAction:
    """The world-frame camera action with body motion `nav` that changes the camera's offset from
    the body (`offset_steps` pan steps, anticlockwise positive) by `pan` (+1 / -1: one pan step
    left / right of where the body takes it) or, with `pan` 0, by one step back toward the body
    (none when it is on the body): the fixed-camera training's random pans (`train-nav
    --random-pan`). One pan step at most (a body turn and a change the same way need two: one is
    made); FOUND takes no camera action, as in the joint space."""
    if pan not in (-1, 0, 1):
        raise ValueError(f"pan {pan}: one of -1, 0, 1")
    nav = NavAction(nav)
    if nav == NavAction.FOUND:
        return CameraAction.NONE
    body = {NavAction.TURN_LEFT: 1, NavAction.TURN_RIGHT: -1}.get(nav, 0)
    change = pan if pan else -(offset_steps > 0) + (offset_steps < 0)
    world = max(-1, min(1, change + body))
    return (CameraAction.RIGHT, CameraAction.NONE, CameraAction.LEFT)[world + 1]
