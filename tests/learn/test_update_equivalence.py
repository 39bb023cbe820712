"""ExpoNet.forward on sequences (the GRU over episode segments; the PPO update) equals the old
network (`expo_gru_loop.GRUCellLoopExpoNet`: the GRU-cell loop) within float tolerance, and one
step (episodes, rollout collection) is bit-identical to it."""

from dataclasses import fields

import numpy as np
import pytest
import torch

from activenav.camera import SHIPPED_EXPO_CHECKPOINT
from activenav.camera.expo import ExpoNet, load_expo_net
from activenav.learn.ppo import PPOConfig, Rollout
from activenav.learn.ppo_update import UpdateHelper, ppo_update
from expo_gru_loop import GRUCellLoopExpoNet

T, N = 128, 4


def twin_nets(seed=0) -> tuple[ExpoNet, GRUCellLoopExpoNet]:
    torch.manual_seed(seed)
    new = ExpoNet()
    ref = GRUCellLoopExpoNet()
    ref.load_state_dict(new.state_dict())
    return new, ref


def random_inputs(t, n, seed=0, crop_size=50):
    g = torch.Generator().manual_seed(seed)
    crop = (torch.rand(t, n, 3, crop_size, crop_size, generator=g) < 0.3).to(torch.uint8)
    hb = torch.randint(0, 36, (t, n), generator=g)
    nav = torch.randint(0, 4, (t, n), generator=g)
    hidden = 0.5 * torch.randn(n, 256, generator=g)
    return crop, hb, nav, hidden, g


def episode_masks(t, n):
    """Episode starts at step 0 of env 0, twice in env 1, once in env 2 (same step as env 1's
    second), none in env 3, and at the last step of env 3."""
    masks = torch.ones(t, n)
    masks[0, 0] = masks[17, 1] = masks[90, 1] = masks[90, 2] = masks[t - 1, 3] = 0.0
    return masks


@pytest.mark.parametrize("n,crop_size", [(1, 125), (1, 50), (16, 50)])
def test_one_step_is_bit_identical_to_the_old_network(n, crop_size):
    """Episodes (batch 1, 125-cell crops) and rollout collection (all envs, 50-cell crops)."""
    new, ref = twin_nets()
    shipped = load_expo_net(SHIPPED_EXPO_CHECKPOINT)
    ref_shipped = GRUCellLoopExpoNet()
    ref_shipped.load_state_dict(shipped.state_dict())
    crop, hb, nav, hidden, _ = random_inputs(1, n, crop_size=crop_size)
    masks = torch.ones(1, n)
    masks[0, 0] = 0.0
    with torch.no_grad():
        for a, b in ((new, ref), (shipped, ref_shipped)):
            for got, want in zip(a(crop, hb, nav, hidden, masks), b(crop, hb, nav, hidden, masks)):
                assert torch.equal(got, want)


def test_sequence_matches_the_gru_cell_loop():
    new, ref = twin_nets()
    crop, hb, nav, hidden, _ = random_inputs(T, N)
    masks = episode_masks(T, N)
    out_new, out_ref = new(crop, hb, nav, hidden, masks), ref(crop, hb, nav, hidden, masks)
    for got, want in zip(out_new, out_ref):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
    (out_new[0].square().sum() + out_new[1].sum() + out_new[2].sum()).backward()
    (out_ref[0].square().sum() + out_ref[1].sum() + out_ref[2].sum()).backward()
    for (name, p), q in zip(new.named_parameters(), ref.parameters()):
        torch.testing.assert_close(p.grad, q.grad, rtol=1e-5, atol=1e-5 * float(q.grad.abs().max()), msg=name)


def rollout_for(net: ExpoNet, seed=0) -> tuple[Rollout, torch.Tensor, torch.Tensor]:
    """A rollout buffer with the behaviour policy's log-probs and values perturbed (so the ratio
    and value clips are active), plus advantages and returns."""
    crop, hb, nav, hidden, g = random_inputs(T, N, seed)
    buf = Rollout.empty(T, {"crop": crop[0].numpy(), "heuristic_bin": hb[0].numpy(), "nav_action": nav[0].numpy()}, 256)
    buf.obs["crop"][:], buf.obs["heuristic_bin"][:], buf.obs["nav_action"][:], buf.init_hidden[:] = crop, hb, nav, hidden
    buf.dones[:] = 1.0 - episode_masks(T, N)
    with torch.no_grad():
        logits, values, _ = net(crop, hb, nav, hidden, 1.0 - buf.dones)
    dist = torch.distributions.Categorical(logits=logits)
    buf.actions[:] = torch.randint(0, 3, (T, N), generator=g)
    buf.logprobs[:] = dist.log_prob(buf.actions) + 0.3 * torch.randn(T, N, generator=g)
    buf.values[:] = values + 0.3 * torch.randn(T, N, generator=g)
    return buf, torch.randn(T, N, generator=g), torch.randn(T, N, generator=g)


def test_update_matches_the_gru_cell_loop():
    """Same minibatch and initial parameters: losses, (clipped) gradients, and parameters after
    the optimizer step agree to ~1e-5 relative."""
    new, ref = twin_nets(seed=1)
    buf, adv, ret = rollout_for(ref)
    cfg = PPOConfig(num_envs=N, num_minibatches=1, update_epochs=1)
    stats = {}
    for name, net in (("new", new), ("ref", ref)):
        opt = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, eps=1e-5)
        stats[name] = ppo_update(net, opt, buf, adv, ret, cfg, np.random.default_rng(0))
    assert stats["ref"]["clipfrac"] > 0.05  # the clipped branch is exercised
    for key, want in stats["ref"].items():
        assert stats["new"][key] == pytest.approx(want, rel=1e-5, abs=1e-7), key
    for (name, p), q in zip(new.named_parameters(), ref.parameters()):
        torch.testing.assert_close(p.grad, q.grad, rtol=1e-5, atol=1e-5 * float(q.grad.abs().max()), msg=name)
        torch.testing.assert_close(p.detach(), q.detach(), rtol=1e-5, atol=1e-7, msg=name)


def first_envs(buf: Rollout, n: int) -> Rollout:
    """The rollout of envs 0..n-1 of `buf`."""
    cut = {f.name: getattr(buf, f.name)[:, :n] for f in fields(buf) if f.name not in ("obs", "init_hidden")}
    return Rollout({k: v[:, :n] for k, v in buf.obs.items()}, init_hidden=buf.init_hidden[:n], **cut)


@pytest.mark.parametrize("num_envs", [4, 3])
def test_data_parallel_update_matches_one_process(num_envs):
    """With a helper process computing part of every minibatch (2 + 2 or 2 + 1 of its envs, the
    gradients averaged by sample count), two epochs end at the parameters, gradients and losses
    of the update in one process, to float rounding; the second minibatch proves the helper works
    at the parameters of the first step."""
    torch.manual_seed(2)
    alone, parallel = ExpoNet(), ExpoNet()
    parallel.load_state_dict(alone.state_dict())
    buf, adv, ret = rollout_for(alone)
    buf, adv, ret = first_envs(buf, num_envs), adv[:, :num_envs], ret[:, :num_envs]
    before = [p.detach().clone() for p in alone.parameters()]
    cfg = PPOConfig(num_envs=num_envs, num_minibatches=1, update_epochs=2)
    stats = {}
    helper = UpdateHelper(parallel, "fork")
    try:
        for name, net, h in (("alone", alone, None), ("parallel", parallel, helper)):
            opt = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, eps=1e-5)
            stats[name] = ppo_update(net, opt, buf, adv, ret, cfg, np.random.default_rng(0), h)
    finally:
        helper.close()
    assert stats["alone"]["clipfrac"] > 0.05
    for key, want in stats["alone"].items():
        assert stats["parallel"][key] == pytest.approx(want, rel=1e-5, abs=1e-7), key
    for (name, p), q in zip(parallel.named_parameters(), alone.parameters()):
        torch.testing.assert_close(p.grad, q.grad, rtol=1e-5, atol=1e-5 * float(q.grad.abs().max()), msg=name)
        torch.testing.assert_close(p.detach(), q.detach(), rtol=1e-5, atol=1e-7, msg=name)
    assert max(float((p.detach() - b).abs().max()) for p, b in zip(parallel.parameters(), before)) > 1e-4  # it moved
