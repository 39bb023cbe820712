"""PPO's update: `update_epochs` passes of clipped PPO over `num_minibatches` minibatches of whole
env sequences (recurrent PPO: a minibatch is a set of envs, each replayed from its hidden state at
the start of the rollout, episode boundaries inside reset by the masks).

Data-parallel update (`UpdateHelper`, `PPOConfig.update_processes` = 2): while the trainer computes
the gradient of one half of a minibatch's envs, a helper process computes the other half's on a copy
of the network that it receives with every minibatch; the trainer averages the two by their sample
counts, clips and steps. The loss of a minibatch is a mean over its samples, so that average is
the whole minibatch's gradient (up to float rounding: the sums run in another order), and the
advantages are normalised over the whole minibatch before it is split. The env workers wait during
the update, so the helper has a core of its own; one process per half synchronises once per
minibatch, not inside every operator as torch's intra-op threads do.
"""

from __future__ import annotations

import multiprocessing as mp

import numpy as np
import torch
from torch import nn


def minibatch_loss(net, buf, advantages: torch.Tensor, returns: torch.Tensor, envs: torch.Tensor, cfg):
    """(loss, stats) of the env sequences `envs` of the rollout `buf` (ppo.Rollout); `advantages`
    (T, len(envs)) already normalised as the update wants them; stats: detached 0-d tensors."""
    logits, values, _ = net.forward_obs({k: v[:, envs] for k, v in buf.obs.items()},
                                        buf.init_hidden[envs], 1.0 - buf.dones[:, envs])
    dist = torch.distributions.Categorical(logits=logits)
    logprob = dist.log_prob(buf.actions[:, envs])
    entropy = dist.entropy().mean()
    log_ratio = logprob - buf.logprobs[:, envs]
    ratio = log_ratio.exp()
    with torch.no_grad():
        approx_kl = ((ratio - 1) - log_ratio).mean()
        clipfrac = ((ratio - 1.0).abs() > cfg.clip_coef).float().mean()
    pg_loss = torch.max(-advantages * ratio,
                        -advantages * torch.clamp(ratio, 1 - cfg.clip_coef, 1 + cfg.clip_coef)).mean()
    ret, old_v = returns[:, envs], buf.values[:, envs]
    if cfg.clip_vloss:
        v_clipped = old_v + torch.clamp(values - old_v, -cfg.clip_coef, cfg.clip_coef)
        v_loss = 0.5 * torch.max((values - ret) ** 2, (v_clipped - ret) ** 2).mean()
    else:
        v_loss = 0.5 * ((values - ret) ** 2).mean()
    loss = pg_loss - cfg.ent_coef * entropy + cfg.vf_coef * v_loss
    stats = {"policy_loss": pg_loss, "value_loss": v_loss, "entropy": entropy, "approx_kl": approx_kl,
             "clipfrac": clipfrac}
    return loss, {k: v.detach() for k, v in stats.items()}


def flat_parameters(net: nn.Module) -> torch.Tensor:
    """All parameters in one vector (any memory format; `parameters_to_vector` needs contiguous)."""
    return torch.cat([p.detach().reshape(-1) for p in net.parameters()])


def _load_flat(tensors, flat: torch.Tensor) -> None:
    at = 0
    for t in tensors:
        t.copy_(flat[at : at + t.numel()].view(t.shape))
        at += t.numel()


def _flat_grads(net: nn.Module) -> torch.Tensor:
    return torch.cat([(p.grad if p.grad is not None else torch.zeros_like(p)).reshape(-1) for p in net.parameters()])


def _helper(conn, net: nn.Module) -> None:
    torch.set_num_threads(1)
    rollout = None
    try:
        while True:
            cmd, data = conn.recv()
            if cmd == "close":
                break
            if cmd == "rollout":
                rollout = data
                continue
            flat, envs, adv = data
            with torch.no_grad():
                _load_flat(list(net.parameters()), flat)
            buf, returns, cfg = rollout
            net.zero_grad(set_to_none=True)
            loss, stats = minibatch_loss(net, buf, adv, returns, envs, cfg)
            loss.backward()
            conn.send((_flat_grads(net), stats))
    finally:
        conn.close()


class UpdateHelper:
    """A process computing the gradient of part of each minibatch (module docstring)."""

    def __init__(self, net: nn.Module, start_method: str):
        ctx = mp.get_context(start_method)
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_helper, args=(child, net), daemon=True)
        self._proc.start()
        child.close()

    def set_rollout(self, buf, returns: torch.Tensor, cfg) -> None:
        """The rollout the next `start`s read (sent once per update)."""
        self._conn.send(("rollout", (buf, returns, cfg)))

    def start(self, net: nn.Module, envs: torch.Tensor, advantages: torch.Tensor) -> None:
        """Begin the gradient of `envs` (their normalised advantages) at `net`'s parameters."""
        self._conn.send(("grad", (flat_parameters(net), envs, advantages)))

    def wait(self) -> tuple[torch.Tensor, dict]:
        """(flat gradient, stats) of the last `start`."""
        return self._conn.recv()

    def close(self) -> None:
        try:
            self._conn.send(("close", None))
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.terminate()


def ppo_update(net, optimizer, buf, advantages, returns, cfg, rng: np.random.Generator,
               helper: UpdateHelper | None = None) -> dict:
    """update_epochs x num_minibatches clipped-PPO steps over whole env sequences (cfg: ppo.PPOConfig);
    returns the losses' means. With a `helper`, the second half of each minibatch's envs is its part."""
    n = cfg.num_envs
    per_mb = n // cfg.num_minibatches
    own = per_mb - per_mb // 2 if helper is not None else per_mb
    if helper is not None:
        helper.set_rollout(buf, returns, cfg)
    stats = {"policy_loss": [], "value_loss": [], "entropy": [], "approx_kl": [], "clipfrac": []}
    for _ in range(cfg.update_epochs):
        order = rng.permutation(n)
        for start in range(0, n, per_mb):
            envs = torch.from_numpy(order[start : start + per_mb])
            adv = advantages[:, envs]
            if cfg.norm_adv:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            if own < per_mb:
                helper.start(net, envs[own:], adv[:, own:])
            loss, mb_stats = minibatch_loss(net, buf, adv[:, :own], returns, envs[:own], cfg)
            optimizer.zero_grad()
            loss.backward()
            if own < per_mb:  # the average of the parts' mean gradients, by their sample counts
                grads, helper_stats = helper.wait()
                share = own / per_mb
                at = 0
                for p in net.parameters():
                    part = grads[at : at + p.numel()].view(p.shape)
                    p.grad = share * p.grad + (1 - share) * part if p.grad is not None else (1 - share) * part
                    at += p.numel()
                mb_stats = {k: share * v + (1 - share) * helper_stats[k] for k, v in mb_stats.items()}
            nn.utils.clip_grad_norm_(net.parameters(), cfg.max_grad_norm)
            optimizer.step()
            for k, v in mb_stats.items():
                stats[k].append(float(v))
    return {k: float(np.mean(v)) for k, v in stats.items()}
