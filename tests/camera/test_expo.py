import numpy as np
import pytest
import torch

from activenav.camera import make_camera_policy
from activenav.camera.base import CameraObservation
from activenav.camera.expo import ExpoNet, ExpoNetConfig, count_parameters, load_expo_net, save_expo_checkpoint
from activenav.camera.expo_policy import ExpoCameraPolicy, ExpoInference
from activenav.errors import CheckpointError
from activenav.sim.actions import CameraAction, NavAction


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return ExpoNet()


def batch(t, n, seed=0):
    g = torch.Generator().manual_seed(seed)
    crop = torch.randint(0, 2, (t, n, 3, 125, 125), generator=g, dtype=torch.uint8)
    hb = torch.randint(0, 36, (t, n), generator=g)
    nav = torch.randint(0, 4, (t, n), generator=g)
    return crop, hb, nav


def test_output_shapes(net):
    crop, hb, nav = batch(5, 3)
    logits, values, h = net(crop, hb, nav, net.initial_state(3), torch.ones(5, 3))
    assert logits.shape == (5, 3, 3) and values.shape == (5, 3) and h.shape == (3, 256)
    assert count_parameters(net) * 4 < 20e6  # shippable fp32 state dict


def test_categories_priority(net):
    # resize index: output i samples input floor(2.5 i + 1.25) -> 1, 3, 6, ...
    assert net.resize_index[:3].tolist() == [1, 3, 6]
    crop = torch.zeros(1, 3, 125, 125, dtype=torch.uint8)
    crop[0, 1, [1, 1, 3], [1, 3, 1]] = 1  # explored
    crop[0, 0, 1, 1] = 1  # obstacle
    crop[0, 2, 3, 1] = 4  # goal bit 2 (on an explored cell)
    crop[0, 2, 0, 0] = 1  # not sampled by the resize
    cells = net.one_hot_cells(crop)[0]
    assert cells.shape == (4, 50, 50) and torch.equal(cells.sum(0), torch.ones(50, 50))
    cat = cells.argmax(0)
    assert cat.shape == (50, 50)
    assert cat[:2, :2].tolist() == [[2, 1], [3, 0]]
    assert int(cat.sum()) == 6


def test_hidden_state_resets_where_masked(net):
    crop, hb, nav = batch(6, 2, seed=1)
    h0 = torch.randn(2, 256)
    masks = torch.ones(6, 2)
    masks[3, 0] = 0.0  # env 0 starts a new episode at step 3
    with torch.no_grad():
        logits, values, _ = net(crop, hb, nav, h0, masks)
        # Env 0 from step 3 must equal a fresh run from zero state on steps 3..5.
        fresh_l, fresh_v, _ = net(crop[3:, :1], hb[3:, :1], nav[3:, :1], net.initial_state(1), torch.ones(3, 1))
        assert torch.allclose(logits[3:, 0], fresh_l[:, 0], atol=1e-6)
        assert torch.allclose(values[3:, 0], fresh_v[:, 0], atol=1e-6)
        # Env 1 was not reset: it differs from a fresh start (state h0 carried through).
        other_l, _, _ = net(crop[3:, 1:], hb[3:, 1:], nav[3:, 1:], net.initial_state(1), torch.ones(3, 1))
        assert not torch.allclose(logits[3:, 1], other_l[:, 0], atol=1e-6)
        # Splitting the sequence and carrying the state gives the same result as one pass.
        l_a, _, h_mid = net(crop[:3], hb[:3], nav[:3], h0, masks[:3])
        l_b, _, _ = net(crop[3:], hb[3:], nav[3:], h_mid, masks[3:])
        assert torch.allclose(torch.cat([l_a, l_b]), logits, atol=1e-6)


def test_checkpoint_roundtrip_and_policy(tmp_path, net):
    path = tmp_path / "expo.pt"
    save_expo_checkpoint(path, net)
    loaded = load_expo_net(path)
    for a, b in zip(net.state_dict().values(), loaded.state_dict().values()):
        assert torch.equal(a, b)
    policy = make_camera_policy("expo", checkpoint=path)
    assert isinstance(policy, ExpoCameraPolicy)
    crop = np.zeros((3, 125, 125), np.uint8)
    o = CameraObservation(crop, 0.0, 0, NavAction.FORWARD, 0.0, 0.0)
    first = [policy.act(o) for _ in range(3)]
    policy.reset()
    assert [policy.act(o) for _ in range(3)] == first
    assert all(isinstance(a, CameraAction) for a in first)
    weights = {k: v.numpy() for k, v in loaded.state_dict().items()}
    sampler = ExpoCameraPolicy(ExpoInference(loaded.config, weights), greedy=False, rng=np.random.default_rng(0))
    assert set(sampler.act(o) for _ in range(40)) == set(CameraAction)  # near-uniform at init


def test_checkpoint_errors(tmp_path, net):
    with pytest.raises(CheckpointError, match="no such checkpoint file"):
        load_expo_net(tmp_path / "missing.pt")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_expo_net(corrupt)
    truncated = tmp_path / "truncated.pt"
    save_expo_checkpoint(truncated, net)
    truncated.write_bytes(truncated.read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="truncated.pt: not a readable checkpoint"):
        load_expo_net(truncated)
    foreign = tmp_path / "foreign.pt"
    torch.save({"model": net.state_dict()}, foreign)
    with pytest.raises(CheckpointError, match="not an EXPO checkpoint"):
        load_expo_net(foreign)
    mismatched = tmp_path / "mismatched.pt"
    save_expo_checkpoint(mismatched, ExpoNet(ExpoNetConfig(hidden=64)))
    payload = torch.load(mismatched, weights_only=True)
    payload["net_config"]["hidden"] = 256
    torch.save(payload, mismatched)
    with pytest.raises(CheckpointError, match="model does not match the EXPO network"):
        load_expo_net(mismatched)


def test_the_shipped_checkpoint_is_the_default():
    from activenav.camera import SHIPPED_EXPO_CHECKPOINT

    assert SHIPPED_EXPO_CHECKPOINT.is_file() and SHIPPED_EXPO_CHECKPOINT.stat().st_size <= 20e6
    policy = make_camera_policy("expo")  # checkpoint=None -> the shipped file
    net = load_expo_net(SHIPPED_EXPO_CHECKPOINT)
    crop, hb, nav = batch(30, 1, seed=3)
    hidden = net.initial_state(1)
    for t in range(30):
        obs = CameraObservation(crop=crop[t, 0].numpy(), heuristic_angle_rad=0.0, heuristic_bin=int(hb[t, 0]),
                                nav_action=NavAction(int(nav[t, 0])), body_yaw_rad=0.0, camera_yaw_rad=0.0)
        with torch.no_grad():
            logits, _, hidden = net(crop[t : t + 1], hb[t : t + 1], nav[t : t + 1], hidden, torch.ones(1, 1))
        assert policy.act(obs) == CameraAction(int(torch.argmax(logits[0, 0])))
