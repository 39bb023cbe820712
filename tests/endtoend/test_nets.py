"""The end-to-end navigation network: deterministic under a seed, a sequence equals its steps,
checkpoints round-trip and malformed ones are refused in one line."""

import pytest
import torch

from activenav.endtoend.nets import NavNet, NavNetConfig, load_nav_net, read_nav_checkpoint, save_nav_checkpoint
from activenav.errors import CheckpointError


def observations(t: int, n: int, views: int = 1, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {"depth": torch.randint(0, 256, (t, n, views, 64, 64), generator=g, dtype=torch.uint8),
            "goal_mask": (torch.rand(t, n, views, 64, 64, generator=g) < 0.05).to(torch.uint8),
            "goal": torch.randint(0, 8, (t, n), generator=g), "prev_action": torch.randint(0, 4, (t, n), generator=g)}


def built(seed: int, config: NavNetConfig = NavNetConfig()) -> NavNet:
    torch.manual_seed(seed)
    return NavNet(config)


def test_forward_is_deterministic_under_a_seed():
    obs, masks = observations(5, 3), torch.ones(5, 3)
    a, b, c = built(7), built(7), built(8)
    out_a = a.forward_obs(obs, a.initial_state(3), masks)
    out_b = b.forward_obs(obs, b.initial_state(3), masks)
    for x, y in zip(out_a, out_b):
        assert torch.equal(x, y)
    assert not torch.equal(out_a[1], c.forward_obs(obs, c.initial_state(3), masks)[1])  # the seed matters
    again = a.forward_obs(obs, a.initial_state(3), masks)
    assert torch.equal(again[0], out_a[0])
    assert out_a[0].shape == (5, 3, 4) and out_a[1].shape == (5, 3) and out_a[2].shape == (3, 256)


@pytest.mark.parametrize("agent", ["ddppo", "multion"])
def test_a_sequence_equals_its_steps_and_masks_reset_the_state(agent):
    """The PPO update's sequence path equals the rollout's step-by-step path (the GRU and, multion,
    the projected map of its recurrent state), and an episode start cuts off the state before it."""
    from activenav.endtoend.nets import MULTION_MAP_CELLS

    if agent == "ddppo":
        net = built(1, NavNetConfig(camera="joint", num_actions=10, views=("front", "left", "right", "back")))
    else:
        net = built(1, NavNetConfig(agent="multion", map_cells=MULTION_MAP_CELLS, camera="joint", num_actions=10))
    t, n = 6, 2
    obs = observations(t, n, views=len(net.config.views))
    obs["prev_action"] = torch.randint(0, 10, (t, n))
    if agent == "multion":
        obs["pose"] = torch.randn(t, n, 4, generator=torch.Generator().manual_seed(2))
    masks = torch.ones(t, n)
    masks[3, 1] = 0.0  # env 1 starts an episode at step 3
    h0 = torch.rand_like(net.initial_state(n))
    logits, values, h = net.forward_obs(obs, h0, masks)
    if agent == "multion":  # the GRU's 256 values, then the 16 x 80 x 80 map, which the frames wrote into
        assert h.shape == (n, 256 + 16 * 80 * 80) and not net.initial_state(n).any()
        assert (h[1, 256:] > 0).sum() > 100 and (h[1, 256:] != h0[1, 256:]).any()
    hs, step_logits = h0, []
    for i in range(t):
        lo, _, hs = net.forward_obs({k: v[i : i + 1] for k, v in obs.items()}, hs, masks[i : i + 1])
        step_logits.append(lo[0])
    torch.testing.assert_close(torch.stack(step_logits), logits, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(hs, h, rtol=1e-5, atol=1e-6)
    # after the reset, env 1's outputs do not depend on its state before
    other = net.forward_obs(obs, h0 + torch.rand_like(h0), masks)[0]
    torch.testing.assert_close(other[3:, 1], logits[3:, 1], rtol=1e-5, atol=1e-6)
    assert not torch.allclose(other[:3, 1], logits[:3, 1])


def test_initial_policy_is_near_uniform():
    net = built(3)
    logits = net.forward_obs(observations(1, 4), net.initial_state(4), torch.ones(1, 4))[0]
    probs = logits.softmax(-1)
    assert torch.allclose(probs, torch.full_like(probs, 0.25), atol=0.02)  # actor gain 0.01


def test_checkpoint_round_trip(tmp_path):
    config = NavNetConfig(views=("front", "back"))
    net = built(2, config)
    save_nav_checkpoint(tmp_path / "n.pt", net, update=3)
    loaded = load_nav_net(tmp_path / "n.pt")
    assert loaded.config == config and read_nav_checkpoint(tmp_path / "n.pt")["update"] == 3
    obs = observations(2, 1, views=2)
    torch.testing.assert_close(loaded.forward_obs(obs, loaded.initial_state(1), torch.ones(2, 1))[0],
                               net.forward_obs(obs, net.initial_state(1), torch.ones(2, 1))[0])


@pytest.mark.parametrize("change,message", [
    (lambda p: p.update(net_config={"agent": "ddppo"}), "not an end-to-end navigation network configuration"),
    (lambda p: p["net_config"].update(hidden=0), "not a positive number"),
    (lambda p: p["net_config"].update(map_resolution_m=-0.5), "not a positive number"),
    (lambda p: p["net_config"].update(map_cells=80), "ddppo none"),
    (lambda p: p["net_config"].update(agent="multion"), "multion has a map"),
    (lambda p: p["net_config"].update(agent="multion", map_cells=80, map_crop=5), "too small for the map encoder"),
    (lambda p: p["net_config"].update(max_depth_m=float("inf")), "not a positive number"),
    (lambda p: p["net_config"].update(hfov_deg=200.0), "not a pinhole camera's"),
    (lambda p: p["net_config"].update(min_depth_m=6.0), "not a pinhole camera's"),
    (lambda p: p["net_config"].update(agent="rnn"), "not one this version knows"),
    (lambda p: p["net_config"].update(num_actions=10), "the fixed action space has 4"),
    (lambda p: p["net_config"].update(views=["left"]), "front first"),
    (lambda p: p["net_config"].update(camera_inputs=1), "camera_inputs 1 is not true or false"),
    (lambda p: p["net_config"].update(camera_inputs=True), "does not match the navigation network"),
    (lambda p: p["model"].pop("actor.weight"), "does not match the navigation network"),
])
def test_malformed_checkpoints_are_one_line_errors(tmp_path, change, message):
    from activenav.endtoend.nets import CHECKPOINT_FORMAT
    from activenav.io.checkpoint import write_checkpoint

    net = built(0)
    payload = read_nav_checkpoint(_saved(tmp_path, net))
    payload.pop("format")
    change(payload)
    write_checkpoint(tmp_path / "bad.pt", CHECKPOINT_FORMAT, payload)
    with pytest.raises(CheckpointError) as err:
        load_nav_net(tmp_path / "bad.pt")
    assert message in str(err.value) and "bad.pt" in str(err.value) and "\n" not in str(err.value)


def test_a_checkpoint_from_before_the_offset_input_loads(tmp_path):
    from activenav.endtoend.nets import CHECKPOINT_FORMAT
    from activenav.io.checkpoint import write_checkpoint

    payload = read_nav_checkpoint(_saved(tmp_path, built(0)))
    payload.pop("format")
    for key in ("camera_offsets", "offset_embedding"):
        payload["net_config"].pop(key)
    write_checkpoint(tmp_path / "old.pt", CHECKPOINT_FORMAT, payload)
    assert load_nav_net(tmp_path / "old.pt").config == NavNetConfig()


def test_the_joint_network_reads_the_camera_offset():
    net = built(5, NavNetConfig(camera="joint", num_actions=10, camera_offsets=12))
    obs = observations(1, 2)
    obs["prev_action"] = torch.tensor([[5, 5]])
    outs = []
    for offset in (0, 6):
        obs["camera_offset"] = torch.full((1, 2), offset)
        outs.append(net.forward_obs(obs, net.initial_state(2), torch.ones(1, 2))[1])
    assert not torch.allclose(outs[0], outs[1])


def test_an_expo_checkpoint_is_not_a_navigation_network(tmp_path):
    from activenav.camera.expo import ExpoNet, save_expo_checkpoint

    save_expo_checkpoint(tmp_path / "expo.pt", ExpoNet())
    with pytest.raises(CheckpointError, match="end-to-end navigation"):
        load_nav_net(tmp_path / "expo.pt")


def _saved(tmp_path, net):
    save_nav_checkpoint(tmp_path / "good.pt", net)
    return tmp_path / "good.pt"


@pytest.mark.parametrize("agent,offset", [("ddppo", None), ("multion", None), ("ddppo", -8.0)])
def test_a_joint_network_started_from_a_fixed_one_acts_as_it(agent, offset):
    """joint_from_fixed: fed the same frames (and poses: multion's map), the joint counterparts of
    the same previous actions and any camera offset, the warm-started joint network has the fixed
    one's state and value; its logits of the official code's fixed-camera actions (0, 1, 5, 9) are
    the fixed network's, and the two camera variants of each body motion sit exactly 3 below it
    (~9% of its mass together), or the offset asked for."""
    from activenav.endtoend.actions import FIXED_TO_JOINT
    from activenav.endtoend.nets import MULTION_MAP_CELLS
    from activenav.endtoend.warm_start import CAMERA_VARIANT_LOGIT_OFFSET, joint_from_fixed

    fixed = built(3, NavNetConfig(agent=agent, map_cells=MULTION_MAP_CELLS if agent == "multion" else 0))
    with torch.no_grad():  # non-zero biases, as after training
        for p in fixed.parameters():
            p.add_(0.05 * torch.randn(p.shape, generator=torch.Generator().manual_seed(p.numel())))
    joint = joint_from_fixed(fixed) if offset is None else joint_from_fixed(fixed, offset)
    assert joint.config.camera == "joint" and joint.config.num_actions == 10 and joint.config.camera_offsets == 12
    t, n = 7, 3
    obs = observations(t, n, seed=5)
    if agent == "multion":
        obs["pose"] = torch.randn(t, n, 4, generator=torch.Generator().manual_seed(4))
    masks = torch.ones(t, n)
    masks[3, 1] = 0.0  # an episode start inside the sequence
    to_joint = torch.tensor([FIXED_TO_JOINT[nav] for nav in sorted(FIXED_TO_JOINT)])
    joint_obs = {**obs, "prev_action": to_joint[obs["prev_action"]],
                 "camera_offset": torch.randint(0, 12, (t, n), generator=torch.Generator().manual_seed(9))}
    f_logits, f_values, f_hidden = fixed.forward_obs(obs, fixed.initial_state(n), masks)
    j_logits, j_values, j_hidden = joint.forward_obs(joint_obs, joint.initial_state(n), masks)
    torch.testing.assert_close(j_values, f_values)
    torch.testing.assert_close(j_hidden, f_hidden)
    torch.testing.assert_close(j_logits[..., to_joint], f_logits)
    for j, nav_action in ((2, 1), (3, 1), (4, 2), (6, 2), (7, 3), (8, 3)):
        torch.testing.assert_close(j_logits[..., j], f_logits[..., nav_action] + (offset or CAMERA_VARIANT_LOGIT_OFFSET))
    with pytest.raises(ValueError, match="one-view fixed-camera"):
        joint_from_fixed(joint)


def _inputs(t: int, n: int, seed: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {"crop": (torch.rand(t, n, 3, 50, 50, generator=g) < 0.3).to(torch.uint8),
            "heuristic_bin": torch.randint(0, 36, (t, n), generator=g)}


@pytest.mark.parametrize("camera", ["joint", "fixed"])
def test_the_network_reads_the_crop_and_the_heuristic_direction(camera):
    joint = camera == "joint"
    net = built(5, NavNetConfig(camera=camera, num_actions=10 if joint else 4, camera_offsets=12 if joint else 0,
                                camera_inputs=True))
    obs = observations(1, 2)
    if joint:
        obs.update(prev_action=torch.tensor([[5, 5]]), camera_offset=torch.zeros(1, 2, dtype=torch.long))
    base = _inputs(1, 2, 0)
    values = [net.forward_obs({**obs, **change}, net.initial_state(2), torch.ones(1, 2))[1]
              for change in (base, {**base, "crop": _inputs(1, 2, 1)["crop"]},
                             {**base, "heuristic_bin": (base["heuristic_bin"] + 18) % 36})]
    assert not torch.allclose(values[0], values[1]) and not torch.allclose(values[0], values[2])


@pytest.mark.parametrize("agent", ["ddppo", "multion"])
def test_a_joint_network_started_from_a_fixed_one_does_not_read_them_at_first(agent):
    """joint_from_fixed(camera_inputs=True): whatever the crops and directions, the fixed network's
    values, states and fixed-camera logits; the new encoder is EXPO's (its layers' shapes)."""
    from activenav.endtoend.actions import FIXED_TO_JOINT
    from activenav.endtoend.nets import MULTION_MAP_CELLS
    from activenav.endtoend.warm_start import joint_from_fixed

    fixed = built(3, NavNetConfig(agent=agent, map_cells=MULTION_MAP_CELLS if agent == "multion" else 0))
    joint = joint_from_fixed(fixed, camera_inputs=True)
    assert joint.config.camera_inputs and joint.crop_fc[1].in_features == 32 * 10 * 10
    t, n = 4, 2
    obs = observations(t, n, seed=2)
    if agent == "multion":
        obs["pose"] = torch.randn(t, n, 4, generator=torch.Generator().manual_seed(4))
    to_joint = torch.tensor([FIXED_TO_JOINT[nav] for nav in sorted(FIXED_TO_JOINT)])
    joint_obs = {**obs, "prev_action": to_joint[obs["prev_action"]], "camera_offset": torch.zeros(t, n, dtype=torch.long)}
    masks = torch.ones(t, n)
    f_logits, f_values, f_hidden = fixed.forward_obs(obs, fixed.initial_state(n), masks)
    for seed in (0, 1):
        j_logits, j_values, j_hidden = joint.forward_obs({**joint_obs, **_inputs(t, n, seed)}, joint.initial_state(n), masks)
        torch.testing.assert_close(j_values, f_values)
        torch.testing.assert_close(j_hidden, f_hidden)
        torch.testing.assert_close(j_logits[..., to_joint], f_logits)


def test_a_fixed_network_with_the_offset_input_starts_as_the_fixed_one_and_a_joint_one_keeps_its_reading():
    """fixed_from_fixed(camera_offsets=True) (the start of a --random-pan run): for any camera offset, the fixed
    network's logits, values and states; then joint_from_fixed of it (after training moved the
    offset weights) keeps reading the offset as it does."""
    from activenav.endtoend.actions import FIXED_TO_JOINT
    from activenav.endtoend.warm_start import fixed_from_fixed, joint_from_fixed

    fixed = built(3)
    panned = fixed_from_fixed(fixed, camera_offsets=True)
    assert panned.config.camera == "fixed" and panned.config.camera_offsets == 12
    t, n = 4, 2
    obs, masks = observations(t, n, seed=6), torch.ones(t, n)
    expected = fixed.forward_obs(obs, fixed.initial_state(n), masks)
    for offset in (0, 5):
        got = panned.forward_obs({**obs, "camera_offset": torch.full((t, n), offset)}, panned.initial_state(n), masks)
        for x, y in zip(got, expected):
            torch.testing.assert_close(x, y)
    with torch.no_grad():  # as after a run with random pans: the offset is read
        panned.gru.weight_ih.add_(0.05 * torch.randn(panned.gru.weight_ih.shape, generator=torch.Generator().manual_seed(1)))
    joint = joint_from_fixed(panned)
    to_joint = torch.tensor([FIXED_TO_JOINT[nav] for nav in sorted(FIXED_TO_JOINT)])
    for offset in (0, 5):
        p_obs = {**obs, "camera_offset": torch.full((t, n), offset)}
        p_logits, p_values, _ = panned.forward_obs(p_obs, panned.initial_state(n), masks)
        j_logits, j_values, _ = joint.forward_obs({**p_obs, "prev_action": to_joint[obs["prev_action"]]},
                                                  joint.initial_state(n), masks)
        torch.testing.assert_close(j_values, p_values)
        torch.testing.assert_close(j_logits[..., to_joint], p_logits)
    again = fixed_from_fixed(panned, camera_offsets=True)  # a run that trains it on: a copy
    assert again.config == panned.config
    for key, value in panned.state_dict().items():
        torch.testing.assert_close(again.state_dict()[key], value, rtol=0, atol=0)


def test_a_fixed_network_with_the_camera_inputs_starts_as_the_fixed_one_and_a_joint_one_keeps_its_reading():
    """fixed_from_fixed(camera_inputs=True) (the joint agent's fixed-camera control, `train-nav
    --camera fixed --camera-inputs --init-from`): whatever the crops and directions, the fixed
    network's logits, values and states; after training moved the new weights, joint_from_fixed of
    it reads the inputs as it does, and a start that would drop them is refused."""
    from activenav.endtoend.actions import FIXED_TO_JOINT
    from activenav.endtoend.warm_start import fixed_from_fixed, joint_from_fixed

    fixed = built(3)
    seeing = fixed_from_fixed(fixed, camera_inputs=True)
    assert seeing.config == NavNetConfig(camera_inputs=True) and seeing.crop_fc[1].in_features == 32 * 10 * 10
    t, n = 4, 2
    obs, masks = observations(t, n, seed=6), torch.ones(t, n)
    expected = fixed.forward_obs(obs, fixed.initial_state(n), masks)
    for seed in (0, 1):
        got = seeing.forward_obs({**obs, **_inputs(t, n, seed)}, seeing.initial_state(n), masks)
        for x, y in zip(got, expected):
            torch.testing.assert_close(x, y)
    with torch.no_grad():  # as after a run: the inputs are read
        seeing.gru.weight_ih.add_(0.05 * torch.randn(seeing.gru.weight_ih.shape, generator=torch.Generator().manual_seed(1)))
    joint = joint_from_fixed(seeing, camera_inputs=True)
    to_joint = torch.tensor([FIXED_TO_JOINT[nav] for nav in sorted(FIXED_TO_JOINT)])
    s_obs = {**obs, **_inputs(t, n, 0)}
    s_logits, s_values, _ = seeing.forward_obs(s_obs, seeing.initial_state(n), masks)
    j_logits, j_values, _ = joint.forward_obs({**s_obs, "prev_action": to_joint[obs["prev_action"]],
                                               "camera_offset": torch.zeros(t, n, dtype=torch.long)},
                                              joint.initial_state(n), masks)
    torch.testing.assert_close(j_values, s_values)
    torch.testing.assert_close(j_logits[..., to_joint], s_logits)
    with pytest.raises(ValueError, match="keeps every input"):
        joint_from_fixed(seeing, camera_inputs=False)
