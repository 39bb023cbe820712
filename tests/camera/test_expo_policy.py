"""The numpy EXPO forward pass against the torch network it must equal, and the torch-free
checkpoint reader against torch.load."""

import os

import numpy as np
import pytest
import torch

from activenav.camera.expo import ExpoNet, ExpoNetConfig, save_expo_checkpoint
from activenav.camera.expo_policy import ExpoInference, load_expo_inference
from activenav.errors import CheckpointError
from activenav.io.tensorfile import read_torch_file


def _net(seed: int, config: ExpoNetConfig = ExpoNetConfig()) -> ExpoNet:
    torch.manual_seed(seed)
    net = ExpoNet(config)
    with torch.no_grad():  # untrained heads give near-equal logits; spread them so argmax means something
        net.actor.weight.mul_(300.0)
    return net.eval()


@pytest.mark.parametrize("side", [125, 50])
@pytest.mark.parametrize("strides", [(2, 2, 1), (2, 1, 1)])
def test_numpy_forward_equals_the_torch_network(side, strides):
    net = _net(1, ExpoNetConfig(conv_strides=strides))
    model = ExpoInference(net.config, {k: v.numpy() for k, v in net.state_dict().items()})
    g = torch.Generator().manual_seed(2)
    crop = (torch.rand(25, 1, 3, side, side, generator=g) < 0.3).to(torch.uint8) * 3
    hb, nav = torch.randint(0, 36, (25, 1), generator=g), torch.randint(0, 4, (25, 1), generator=g)
    with torch.no_grad():
        logits, _, _ = net(crop, hb, nav, net.initial_state(1), torch.ones(25, 1))
    hidden = model.initial_state()
    actions = set()
    for t in range(25):
        got, hidden = model.step(crop[t, 0].numpy(), int(hb[t, 0]), int(nav[t, 0]), hidden)
        np.testing.assert_allclose(got, logits[t, 0].numpy(), rtol=1e-5, atol=1e-5)
        assert int(np.argmax(got)) == int(torch.argmax(logits[t, 0]))
        actions.add(int(np.argmax(got)))
    assert len(actions) > 1  # the comparison covered more than one decision


def test_reader_equals_torch_load_on_a_training_checkpoint(tmp_path):
    net = _net(4)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    net(torch.zeros(1, 1, 3, 50, 50, dtype=torch.uint8), torch.zeros(1, 1, dtype=torch.int64),
        torch.zeros(1, 1, dtype=torch.int64), net.initial_state(1), torch.ones(1, 1))[1].sum().backward()
    opt.step()
    path = tmp_path / "checkpoint.pt"
    save_expo_checkpoint(path, net, optimizer=opt.state_dict(), update=3, rng={"torch": torch.get_rng_state()},
                         hidden=torch.randn(2, 256)[:, ::2], done=torch.ones(2))
    ours, ref = read_torch_file(path), torch.load(path, weights_only=True)
    for key, tensor in ref["model"].items():
        assert ours["model"][key].dtype == tensor.numpy().dtype and np.array_equal(ours["model"][key], tensor.numpy())
    assert np.array_equal(ours["hidden"], ref["hidden"].numpy())  # a strided view is rebuilt as such
    assert np.array_equal(ours["rng"]["torch"], ref["rng"]["torch"].numpy())
    assert ours["optimizer"]["param_groups"][0]["lr"] == 1e-3 and ours["update"] == 3
    assert load_expo_inference(path).config == net.config


def test_reader_refuses_code_and_garbage(tmp_path):
    evil = tmp_path / "evil.pt"
    torch.save({"format": "activenav-expo-v1", "x": os.system}, evil)  # a global outside the allow-list
    with pytest.raises(CheckpointError, match="evil.pt: not a readable checkpoint"):
        read_torch_file(evil)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"PK\x03\x04" + b"\x00" * 64)
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        read_torch_file(garbage)
    with pytest.raises(CheckpointError, match="no such checkpoint file"):
        load_expo_inference(tmp_path / "missing.pt")


def test_inference_refuses_nan_weights_and_a_bad_config(tmp_path):
    net = _net(5)
    with torch.no_grad():
        net.map_fc[1].weight[0, 0] = float("nan")
    nan_path = tmp_path / "nan.pt"
    save_expo_checkpoint(nan_path, net)
    with pytest.raises(CheckpointError, match="map_fc.1.weight holds NaN"):
        load_expo_inference(nan_path)
    payload = torch.load(nan_path, weights_only=True)
    payload["net_config"] = "hidden=256"
    bad = tmp_path / "bad_config.pt"
    torch.save(payload, bad)
    with pytest.raises(CheckpointError, match="net_config is not an EXPO network configuration"):
        load_expo_inference(bad)


def test_the_sampling_policy_follows_the_distribution_and_its_rng():
    from activenav.camera import make_camera_policy
    from activenav.camera.base import CameraObservation
    from activenav.sim.actions import NavAction

    obs = CameraObservation(np.zeros((3, 125, 125), np.uint8), 0.0, 0, NavAction.FORWARD, 0.0, 0.0)
    runs = []
    for _ in range(2):
        policy = make_camera_policy("expo-sample", rng=np.random.default_rng(5))
        runs.append([int(policy.act(obs)) for _ in range(60)])
    assert runs[0] == runs[1]  # the rng alone decides
    greedy = make_camera_policy("expo")
    assert len(set(runs[0])) > 1 or set(runs[0]) != {int(greedy.act(obs))}  # not the argmax every step


def test_a_policy_trained_on_another_map_is_refused(tmp_path):
    """The network records the crop geometry it was trained on (mapping.geometry); an agent whose
    mapper makes other crops refuses it with a one-line CheckpointError naming the file. Older
    checkpoints without the resolution load as 0.08 m (all of them were)."""
    from activenav.agent import Agent
    from activenav.camera.expo_policy import ExpoCameraPolicy
    from activenav.navigation import nav_policy_factory
    from activenav.robot import RobotConfig
    from mapping.geometry import MapGeometry

    path = tmp_path / "coarse.pt"
    save_expo_checkpoint(path, ExpoNet(ExpoNetConfig(map_resolution_m=0.1)))
    policy = ExpoCameraPolicy.from_checkpoint(path)
    with pytest.raises(CheckpointError, match="trained on 125-cell crops of 0.1 m cells, the mapper gives 125 cells of 0.08 m"):
        Agent(nav_policy_factory("fbe"), policy)
    Agent(nav_policy_factory("fbe"), policy, robot=RobotConfig(map=MapGeometry(resolution_m=0.1, crop_extent_m=12.5)))  # a matching map
    payload = torch.load(path, weights_only=True)
    del payload["net_config"]["map_resolution_m"]
    torch.save(payload, tmp_path / "old.pt")
    assert ExpoCameraPolicy.from_checkpoint(tmp_path / "old.pt").model.config.map_resolution_m == 0.08


def test_executed_action_of_body_relative_actions_by_hand():
    """Pan and turn 30 deg. NONE keeps the offset (turns with the body); LEFT / RIGHT change it by
    one pan step where one world pan reaches that, else get as near as one pan goes."""
    import math

    from activenav.camera.base import CameraObservation, executed_action
    from activenav.sim.actions import CameraAction as C
    from activenav.sim.actions import NavAction as N

    d30 = math.radians(30)
    cases = [  # (nav, offset before in pan steps, relative action) -> world action
        (N.FORWARD, 0, C.NONE, C.NONE), (N.FORWARD, 0, C.LEFT, C.LEFT), (N.FORWARD, 2, C.RIGHT, C.RIGHT),
        (N.TURN_LEFT, 0, C.NONE, C.LEFT), (N.TURN_RIGHT, 1, C.NONE, C.RIGHT),
        (N.TURN_LEFT, 0, C.RIGHT, C.NONE), (N.TURN_RIGHT, 0, C.LEFT, C.NONE),
        (N.TURN_LEFT, 0, C.LEFT, C.LEFT), (N.TURN_RIGHT, -1, C.RIGHT, C.RIGHT),  # +-60 deg: one pan is the nearest
    ]
    for nav, offset, relative, expected in cases:
        obs = CameraObservation(np.zeros((3, 4, 4), np.uint8), 0.0, 0, nav, 0.3, 0.3 + offset * d30)
        assert executed_action(relative, "body", obs, d30, d30) == expected, (nav, offset, relative)
        assert executed_action(relative, "world", obs, d30, d30) == relative


def test_executed_action_relative_to_the_lookahead_rule_by_hand():
    """Pan and turn 30 deg, camera on the body heading. Path point 20 deg left on a FORWARD step:
    the rule aims at +20 deg, so NONE (the rule) pans LEFT (offset +30 is nearest), LEFT aims at
    +50 (LEFT, the nearest reachable), RIGHT at -10 (NONE). With no path the rule aims at 0: the
    actions are the body-relative ones. Path point 60 deg left on a TURN_LEFT step: the rule aims at
    +30 deg from the turned body (60 - 30), so NONE pans LEFT (offset 0 after the step, the nearest
    reachable); RIGHT aims at 0, also LEFT."""
    import math

    from activenav.camera.base import CameraObservation, LookaheadCameraPolicy, executed_action
    from activenav.sim.actions import CameraAction as C
    from activenav.sim.actions import NavAction as N

    d = math.radians
    rule = LookaheadCameraPolicy()
    cases = [  # (nav, path bearing in the camera frame or None, choice) -> world action
        (N.FORWARD, d(20), C.NONE, C.LEFT), (N.FORWARD, d(20), C.LEFT, C.LEFT), (N.FORWARD, d(20), C.RIGHT, C.NONE),
        (N.FORWARD, None, C.NONE, C.NONE), (N.FORWARD, None, C.LEFT, C.LEFT), (N.FORWARD, None, C.RIGHT, C.RIGHT),
        (N.TURN_LEFT, d(60), C.NONE, C.LEFT), (N.TURN_LEFT, d(60), C.RIGHT, C.LEFT),
    ]
    for nav, path, choice, expected in cases:
        obs = CameraObservation(np.zeros((3, 4, 4), np.uint8), 0.0, 0, nav, 0.3, 0.3, path_angle_rad=path)
        assert executed_action(choice, "lookahead", obs, d(30), d(30), rule) == expected, (nav, path, choice)
        if choice == C.NONE:
            assert rule.act(obs) == expected
    with pytest.raises(ValueError, match="needs the rule"):
        executed_action(C.NONE, "lookahead", obs, d(30), d(30))
    with pytest.raises(ValueError, match="not one of world, body, lookahead"):
        executed_action(C.NONE, "sideways", obs, d(30), d(30), rule)


def _always_none(config):
    net = ExpoNet(config)
    with torch.no_grad():
        net.actor.weight.zero_()
        net.actor.bias.copy_(torch.tensor([5.0, 0.0, 0.0]))
    return net


def test_a_body_relative_policy_that_keeps_choosing_none_is_the_fixed_camera(tmp_path):
    """An EXPO checkpoint with body-relative actions whose network always picks index 0 turns the
    camera with the body every step (FixedCameraPolicy's actions); the frame survives the file,
    files from before it was stored read as world-frame, files from before "lookahead" (a
    `body_relative_actions` bool) as that bool says, and values of neither kind are refused."""
    from activenav.camera.base import CameraObservation, FixedCameraPolicy
    from activenav.camera.expo_policy import ExpoCameraPolicy, ExpoNetConfig
    from activenav.sim.actions import NavAction

    path = tmp_path / "relative.pt"
    save_expo_checkpoint(path, _always_none(ExpoNetConfig(action_frame="body")))
    policy = ExpoCameraPolicy.from_checkpoint(path)
    assert policy.model.config.action_frame == "body" and policy.aim_ahead_m is None
    rng = np.random.default_rng(0)
    for _ in range(20):
        nav = NavAction(int(rng.integers(1, 4)))
        obs = CameraObservation(np.zeros((3, 125, 125), np.uint8), 0.0, 0, nav, 1.0, 1.0 + float(rng.integers(-3, 4)) * 0.5236)
        assert policy.act(obs) == FixedCameraPolicy().act(obs)
    payload = torch.load(path, weights_only=True)
    del payload["net_config"]["action_frame"]
    for stored, frame in (({}, "world"), ({"body_relative_actions": True}, "body"),
                          ({"body_relative_actions": False}, "world")):
        torch.save({**payload, "net_config": {**payload["net_config"], **stored}}, tmp_path / "old.pt")
        assert ExpoCameraPolicy.from_checkpoint(tmp_path / "old.pt").model.config.action_frame == frame
    for bad, message in (({"body_relative_actions": 1}, "body_relative_actions is 1, not true or false"),
                         ({"action_frame": "sideways"}, "action_frame is 'sideways', not one of world, body, lookahead"),
                         ({"lookahead_ahead_m": -1.0}, "lookahead_ahead_m is -1.0, not a positive number")):
        torch.save({**payload, "net_config": {**payload["net_config"], **bad}}, tmp_path / "bad.pt")
        with pytest.raises(CheckpointError, match=message):
            ExpoCameraPolicy.from_checkpoint(tmp_path / "bad.pt")


def test_a_lookahead_relative_policy_that_keeps_choosing_none_is_the_lookahead_rule(tmp_path):
    """action_frame "lookahead": a network that always picks index 0 acts as LookaheadCameraPolicy
    with the settings stored in the checkpoint, and asks the agent for the path bearing at its
    `ahead_m`."""
    import math

    from activenav.camera.base import CameraObservation, LookaheadCameraPolicy
    from activenav.camera.expo_policy import ExpoCameraPolicy, ExpoNetConfig
    from activenav.sim.actions import NavAction

    path = tmp_path / "rule.pt"
    save_expo_checkpoint(path, _always_none(ExpoNetConfig(action_frame="lookahead", lookahead_ahead_m=2.0,
                                                          lookahead_max_offset_deg=60.0)))
    policy = ExpoCameraPolicy.from_checkpoint(path)
    assert policy.aim_ahead_m == 2.0
    rule = LookaheadCameraPolicy(2.0, 60.0)
    rng = np.random.default_rng(1)
    differs_from_30 = 0
    for _ in range(60):
        nav = NavAction(int(rng.integers(1, 4)))
        offset = float(rng.integers(-3, 4)) * math.radians(30)
        path_angle = None if rng.random() < 0.2 else float(rng.uniform(-math.pi, math.pi))
        obs = CameraObservation(np.zeros((3, 125, 125), np.uint8), 0.0, 0, nav, 1.0, 1.0 + offset, path_angle_rad=path_angle)
        assert policy.act(obs) == rule.act(obs)
        differs_from_30 += rule.act(obs) != LookaheadCameraPolicy().act(obs)
    assert differs_from_30 > 0  # the stored limit is the one in effect
