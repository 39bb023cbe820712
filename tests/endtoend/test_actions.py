"""The end-to-end agents' action spaces map to the simulator's (nav, camera) pairs exactly as the
official ActiveCamera code's (habitat/tasks/nav/camera_action.py: its 10 registered actions and
`joint_action`), and the simulator executes them as those actions do."""

import math

import pytest

from activenav.endtoend.actions import (ACTION_SPACES, FIXED_TO_JOINT, JOINT_ACTIONS, SWEEP_ACTION, joint_index,
                                        returning_camera, simulator_action)
from activenav.sim.actions import CameraAction as C
from activenav.sim.actions import NavAction as N

# the official code's action names, in its order (index = position)
OFFICIAL = ("found", "body_forward_camera_none", "body_forward_camera_left", "body_forward_camera_right",
            "body_left_camera_none", "body_left_camera_left", "body_left_camera_right",
            "body_right_camera_none", "body_right_camera_left", "body_right_camera_right")
NAMES = {N.FOUND: "found", N.FORWARD: "forward", N.TURN_LEFT: "left", N.TURN_RIGHT: "right"}
CAMS = {C.NONE: "none", C.LEFT: "left", C.RIGHT: "right"}


def official_name(nav, cam) -> str:
    return "found" if nav == N.FOUND else f"body_{NAMES[nav]}_camera_{CAMS[cam]}"


def test_the_joint_space_is_the_official_one_in_its_order():
    assert ACTION_SPACES == {"fixed": 4, "joint": 10}
    assert tuple(official_name(*pair) for pair in JOINT_ACTIONS) == OFFICIAL
    for index, pair in enumerate(JOINT_ACTIONS):
        assert simulator_action("joint", index) == pair
        assert joint_index(*pair) == index


def test_joint_index_is_the_official_formula():
    # joint_action(): action = (body - 1) * 3 + camera + 1, times (body >= 1)
    for nav in (N.FORWARD, N.TURN_LEFT, N.TURN_RIGHT):
        for cam in C:
            assert joint_index(nav, cam) == (int(nav) - 1) * 3 + int(cam) + 1
    assert joint_index(N.FOUND, C.NONE) == 0
    with pytest.raises(ValueError):
        joint_index(N.FOUND, C.LEFT)


def test_the_fixed_camera_is_the_official_four_to_ten_map():
    assert {int(k): v for k, v in FIXED_TO_JOINT.items()} == {0: 0, 1: 1, 2: 5, 3: 9}  # fourAction2tenAction
    assert [simulator_action("fixed", a) for a in range(4)] == [
        (N.FOUND, C.NONE), (N.FORWARD, C.NONE), (N.TURN_LEFT, C.LEFT), (N.TURN_RIGHT, C.RIGHT)]
    assert OFFICIAL[SWEEP_ACTION] == "body_left_camera_left"  # the forced first steps


@pytest.mark.parametrize("mode,action", [("fixed", 4), ("fixed", -1), ("joint", 10), ("world", 0)])
def test_out_of_range_actions_are_refused(mode, action):
    with pytest.raises(ValueError):
        simulator_action(mode, action)


def test_the_simulator_executes_each_joint_action_as_the_official_code():
    """Camera heading after each joint action from a body at yaw 0 with the camera aligned: the
    official actions turn the body by TURN_ANGLE and set the camera's world heading to its old one
    plus the camera delta (none 0, left +30 deg, right -30 deg; CCW positive here)."""
    from activenav.sim.scene import Box, Scene
    from activenav.sim.world import World

    walls = (Box(0.0, -3.0, 3.0, 0.05, 2.5), Box(0.0, 3.0, 3.0, 0.05, 2.5),
             Box(-3.0, 0.0, 0.05, 3.0, 2.5), Box(3.0, 0.0, 0.05, 3.0, 2.5))
    with World(Scene("test/box", walls=walls, bounds_m=(-3.1, -3.1, 3.1, 3.1)), renderer="raycast") as world:
        for index, (nav, cam) in enumerate(JOINT_ACTIONS):
            world.reset_agent(0.0, 0.0, 0.0, camera_yaw_rad=0.0)
            world.step(nav, cam)
            pose = world.pose
            body = {N.TURN_LEFT: 30.0, N.TURN_RIGHT: -30.0}.get(nav, 0.0)
            camera = {C.LEFT: 30.0, C.RIGHT: -30.0}.get(cam, 0.0)
            assert math.degrees(pose.yaw_rad) == pytest.approx(body, abs=1e-9), OFFICIAL[index]
            assert math.degrees(pose.camera_yaw_rad) == pytest.approx(camera, abs=1e-9), OFFICIAL[index]
            assert pose.x_m == pytest.approx(0.25 if nav == N.FORWARD else 0.0, abs=1e-6), OFFICIAL[index]


@pytest.mark.parametrize("nav,offset,pan,expected", [
    (N.FORWARD, 0, 0, C.NONE), (N.TURN_LEFT, 0, 0, C.LEFT), (N.TURN_RIGHT, 0, 0, C.RIGHT),  # the fixed camera
    (N.FORWARD, 0, 1, C.LEFT), (N.FORWARD, 0, -1, C.RIGHT),  # a pan off the body
    (N.TURN_LEFT, 0, -1, C.NONE), (N.TURN_RIGHT, 0, 1, C.NONE),  # off the turning body: the camera stays
    (N.TURN_LEFT, 0, 1, C.LEFT), (N.TURN_RIGHT, 0, -1, C.RIGHT),  # two steps asked, one made
    (N.FORWARD, 2, 0, C.RIGHT), (N.FORWARD, -1, 0, C.LEFT), (N.FORWARD, 6, 0, C.RIGHT),  # back toward the body
    (N.TURN_LEFT, 1, 0, C.NONE), (N.TURN_RIGHT, -1, 0, C.NONE),  # the body turns back under the camera
    (N.FOUND, 0, 1, C.NONE), (N.FOUND, 3, 0, C.NONE)])
def test_a_returning_camera_by_hand(nav, offset, pan, expected):
    """The offset changes by the world pan minus the body's turn (one step each, anticlockwise
    positive): the pan asked for, or one step back toward the body."""
    assert returning_camera(nav, offset, pan) == expected
    with pytest.raises(ValueError):
        returning_camera(nav, offset, 2)
