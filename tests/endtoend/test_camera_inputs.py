"""The camera policy's inputs of a joint end-to-end agent (`endtoend.camera_inputs`): EXPO's crop
at the camera's pose and the heuristic direction (the network's reading of them:
tests/endtoend/test_nets.py)."""

import math

import numpy as np
import pytest

from activenav.endtoend.camera_inputs import CameraInputs
from activenav.endtoend.observation import E2E_ROBOT
from activenav.sim.world import AgentPose
from mapping.cells import EXPLORED
from mapping.synthetic import render

C = 25  # the centre row / column of the 50 x 50 sampled crop


def test_the_crop_is_heading_up_at_the_camera_and_the_heuristic_points_at_the_unseen():
    """One frame of an open floor seen at heading 0 from the origin: with the camera at 0 the
    explored floor is ahead (the crop's upper half) and the heuristic's first candidate (2.4 m
    straight ahead, seen) is skipped for the next in preference order, 45 deg left (outside the
    79 deg field of view): bin 45 / 10 -> 5 (a bin edge goes counter-clockwise). With the camera
    turned 90 deg left of the body the same floor lies right of the crop's centre and the
    candidate ahead of the camera is unseen: bin 0."""
    mapper = E2E_ROBOT.mapper()
    inputs = CameraInputs(mapper)
    depth, semantic = render((0.0, 0.0, 0.0), sensor=E2E_ROBOT.sensor())
    mapper.update(depth, semantic, (0.0, 0.0, 0.0))

    ahead = inputs(AgentPose(0.0, 0.0, 0.0, 0.0))
    assert ahead["crop"].shape == (3, 50, 50) and ahead["crop"].dtype == np.uint8
    explored = ahead["crop"][EXPLORED] > 0
    assert explored[:C].sum() > 300 and not explored[C:].any()
    assert int(ahead["heuristic_bin"]) == 5

    left = inputs(AgentPose(0.0, 0.0, 0.0, math.pi / 2))
    explored = left["crop"][EXPLORED] > 0
    assert explored[:, C:].sum() > 300 and not explored[:, :C].any()
    assert int(left["heuristic_bin"]) == 0


def test_a_mapper_of_another_crop_is_refused():
    mapper = E2E_ROBOT.mapper()
    mapper.crop_cells = 101
    with pytest.raises(ValueError, match="125"):
        CameraInputs(mapper)
