"""Recurrent PPO for any recurrent actor-critic over a dict of observations (the EXPO camera policy,
the end-to-end navigation agents), in cleanrl's order, with the logic in functions.

One update: collect `num_steps` steps from `num_envs` envs into explicit (steps, envs) buffers
(`collect_rollout`), compute GAE (`compute_gae`), then `update_epochs` passes of clipped PPO over
`num_minibatches` minibatches of whole env sequences (`activenav.learn.ppo_update`).
`train_policy` runs the loop for a `RecurrentPolicy`, logs one JSON line per update to
`metrics.jsonl` and writes `checkpoint.pt` atomically every `checkpoint_every` updates;
`resume=True` continues exactly where the last checkpoint left off (model, optimizer, update
index, torch / numpy / python / trainer RNG states, and the envs via seed + action replay). `train`
is EXPO's trainer on top of it.

The network stays in train mode throughout (the policies have no dropout or batch norm, so there
is no train() / eval() switching): the rollout runs it under no_grad one step at a time, one
group of envs per batch (`PPOConfig.env_groups`); the update runs it over whole sequences (the GRU
over episode segments, `activenav.recurrent.gru_segments`).
"""

from __future__ import annotations

import json
import logging
import os
import random
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from activenav.camera.expo import ExpoNet, ExpoNetConfig, read_checkpoint, save_expo_checkpoint
from activenav.camera.reward import RewardTerms
from activenav.errors import CheckpointError
from activenav.heap import keep_freed_memory_in_the_heap
from activenav.io.atomic import open_append
from activenav.learn.ppo_state import RESUME_KEYS, PolicyFiles, keep_metrics_until, rng_states, set_rng_states
from activenav.learn.ppo_update import UpdateHelper, ppo_update
from activenav.learn.vec_env import make_vec_env, worker_slices

log = logging.getLogger(__name__)

TERMS = tuple(f.name for f in fields(RewardTerms))
"""Reward terms of the camera-training env (camera.reward.RewardTerms), logged separately."""

CAMERA_STATS = ("explored_m2",)
"""Episode statistics of the camera-training env logged per update (vec_env.EPISODE_STATS)."""


class RecurrentPolicy(Protocol):
    """What PPO trains: an actor-critic with a recurrent state, over a dict of observations."""

    def initial_state(self, num_envs: int) -> torch.Tensor:
        """(num_envs, H) state before an episode's first step."""

    def forward_obs(self, obs: dict[str, torch.Tensor], hidden: torch.Tensor, masks: torch.Tensor):
        """T steps of N envs: obs values (T, N, ...), hidden (N, H), masks (T, N) (0 where a step
        starts an episode) -> (logits (T, N, A), values (T, N), hidden after the last step)."""

    def parameters(self): ...


@dataclass(frozen=True)
class PPOConfig:
    learning_rate: float = 2.5e-4
    """Adam learning rate at the first update (paper)."""
    anneal_lr: bool = True
    """Decay the learning rate linearly to 0 over the run (official code)."""
    gamma: float = 0.99
    """Discount factor (paper)."""
    gae_lambda: float = 0.95
    """GAE lambda (paper)."""
    ent_coef: float = 0.001
    """Entropy bonus weight (paper; official code 0.01)."""
    vf_coef: float = 0.5
    """Value-loss weight (paper)."""
    clip_coef: float = 0.2
    """PPO ratio clip (paper); also used to clip the value loss."""
    clip_vloss: bool = True
    """Clip the value loss around the rollout's values (cleanrl default)."""
    norm_adv: bool = True
    """Normalise advantages per minibatch (cleanrl default)."""
    max_grad_norm: float = 0.2
    """Global gradient-norm clip (official code)."""
    num_minibatches: int = 4
    """Minibatches per epoch; each holds num_envs / num_minibatches whole env sequences (paper)."""
    update_epochs: int = 2
    """Passes over the rollout per update (paper)."""
    num_steps: int = 128
    """Steps per env per rollout (official code)."""
    num_envs: int = 16
    """Parallel environments."""
    num_workers: int = 2
    """Worker processes the envs are spread over (consecutive slices; ignored when start_method is
    None). Results do not depend on it: env i is seeded by its index whatever its worker."""
    total_env_steps: int = 2_000_000
    """Env steps of the whole run (paper: 2 M frames); updates = this // (num_steps * num_envs)."""
    checkpoint_every: int = 10
    """Write checkpoint.pt every this many updates (and after the last one)."""
    seed: int = 1
    """Seeds torch, numpy, python, the minibatch shuffler and every env's episode seeds."""
    torch_threads: int = 1
    """torch intra-op threads in the trainer process while it collects (the workers use the cores)."""
    update_torch_threads: int = 1
    """torch intra-op threads during the PPO update (the workers wait then). 2 is 30-40 % faster on
    an idle 2-core machine but many times slower whenever another process takes a core (OpenMP
    barriers wait for the preempted thread; docs/training.md); it also changes float rounding."""
    env_groups: int = 2
    """The rollout decides for the envs in this many consecutive groups, one batch each, and steps
    each group while it decides for the next, so the workers rarely wait for the network
    (`collect_rollout`). 1: all envs in one batch. Results depend on it (batch and sampling
    order), not on num_workers."""
    update_processes: int = 2
    """Processes computing each minibatch's gradient (`ppo_update.UpdateHelper`): 2 splits every
    minibatch's envs between the trainer and a helper process (the workers wait during the
    update, so it has a core); 1 computes it in the trainer alone. Ignored when start_method is
    None. Changes float rounding only, whatever num_workers."""
    start_method: str | None = "spawn"
    """Worker start method ("spawn", "fork", "forkserver"), or None to run the envs in-process."""

    @property
    def num_updates(self) -> int:
        return self.total_env_steps // (self.num_steps * self.num_envs)


def compute_gae(rewards, values, dones, last_value, last_done, gamma: float, lam: float):
    """Generalised advantage estimation over (T, N) tensors; returns (advantages, returns).

    dones[t] is 1 when observation t starts a new episode (so transition t-1 was the last of its
    episode); last_value / last_done belong to the observation after the rollout.
    """
    num_steps = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    last_gae = torch.zeros_like(last_value)
    for t in reversed(range(num_steps)):
        if t == num_steps - 1:
            next_nonterminal, next_value = 1.0 - last_done, last_value
        else:
            next_nonterminal, next_value = 1.0 - dones[t + 1], values[t + 1]
        delta = rewards[t] + gamma * next_value * next_nonterminal - values[t]
        last_gae = delta + gamma * lam * next_nonterminal * last_gae
        advantages[t] = last_gae
    return advantages, advantages + values


@dataclass
class Rollout:
    """Explicit (steps, envs) buffers of one rollout."""

    obs: dict[str, torch.Tensor]
    """(T, N, ...) observations, one buffer per key of the env's observation dict."""
    actions: torch.Tensor
    logprobs: torch.Tensor
    rewards: torch.Tensor
    dones: torch.Tensor
    values: torch.Tensor
    terms: torch.Tensor
    """(T, N, number of reward terms) reward terms, in the trainer's term order."""
    init_hidden: torch.Tensor
    """(N, H) recurrent state before step 0."""

    @classmethod
    def empty(cls, num_steps: int, obs: dict, hidden_size: int, num_terms: int = len(TERMS)) -> "Rollout":
        """Zeroed buffers for num_steps steps of the batch `obs` ((N, ...) arrays; each buffer
        takes its array's dtype)."""
        t, n = num_steps, len(next(iter(obs.values())))
        buffers = {k: torch.zeros((t, *np.shape(v)), dtype=torch.from_numpy(np.asarray(v)).dtype) for k, v in obs.items()}
        floats = [torch.zeros(t, n) for _ in range(4)]
        return cls(buffers, torch.zeros(t, n, dtype=torch.int64), *floats, torch.zeros(t, n, num_terms),
                   torch.zeros(n, hidden_size))


@dataclass
class LoopState:
    """What carries over from one rollout to the next."""

    obs: dict
    done: torch.Tensor
    hidden: torch.Tensor
    episodes: list = field(default_factory=list)


def obs_tensors(obs: dict) -> dict[str, torch.Tensor]:
    """The env batch's observation arrays as tensors (sharing memory)."""
    return {k: torch.from_numpy(np.asarray(v)) for k, v in obs.items()}


def _one_step(obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v[None] for k, v in obs.items()}


@torch.no_grad()
def collect_rollout(net: RecurrentPolicy, envs, state: LoopState, buf: Rollout, terms: Sequence[str] = TERMS,
                    groups: int = 1) -> None:
    """Fill `buf` with num_steps steps; advance `state`; append finished episodes to state.episodes.
    `terms`: the env's reward-term names, in the buffer's order. `groups`: the envs are split into
    this many consecutive groups, each decided in one batch and stepped asynchronously, so the
    network decides for one group while the workers step the others (1: all envs in one batch)."""
    spans = [slice(r.start, r.stop) for r in worker_slices(buf.rewards.shape[1], min(groups, buf.rewards.shape[1]))]
    buf.init_hidden.copy_(state.hidden)

    def decide(t: int, g: slice) -> None:
        obs = obs_tensors({k: v[g] for k, v in state.obs.items()})
        for k, v in obs.items():
            buf.obs[k][t, g] = v
        buf.dones[t, g] = state.done[g]
        logits, value, state.hidden[g] = net.forward_obs(_one_step(obs), state.hidden[g], (1.0 - state.done[g])[None])
        dist = torch.distributions.Categorical(logits=logits[0])
        action = dist.sample()
        buf.actions[t, g], buf.logprobs[t, g], buf.values[t, g] = action, dist.log_prob(action), value[0]
        envs.step_async(g.start, g.stop, action.numpy())

    def finish(t: int, g: slice) -> None:
        obs, step_terms, done, infos = envs.step_wait(g.start, g.stop)
        for k, v in obs.items():
            state.obs[k][g] = v
        term_arr = torch.from_numpy(np.stack([step_terms[k] for k in terms], axis=1)).float()
        buf.terms[t, g], buf.rewards[t, g] = term_arr, term_arr.sum(1)
        state.done[g] = torch.from_numpy(done.astype(np.float32))
        state.episodes.extend(info["episode"] for info in infos if "episode" in info)

    for t in range(buf.rewards.shape[0]):
        for g in spans:
            if t > 0:
                finish(t - 1, g)
            decide(t, g)
    for g in spans:
        finish(buf.rewards.shape[0] - 1, g)


def train_policy(
    cfg: PPOConfig,
    make_env: Callable,
    out_dir: str | Path,
    net,
    files: PolicyFiles,
    terms: Sequence[str] = TERMS,
    stats: Sequence[str] = CAMERA_STATS,
    resume: bool = False,
    stop_after_updates: int | None = None,
    on_update: Callable[[dict], None] | None = None,
    ray_address: str | None = None,
):
    """Train (or resume) the RecurrentPolicy `net` with PPO; returns it. Files:
    out_dir/{checkpoint.pt, metrics.jsonl}.

    make_env(index) builds one env (`vec_env.CameraTrainEnv`'s interface) whose reward terms are
    `terms` and whose episodes report `stats` (logged per update as `episode_<name>` lists, empty
    when no episode ended); `net` must be freshly built after the seeds are set (`seeded`); stop_after_updates
    ends this call early (a planned stop; resume continues from the last checkpoint); on_update
    gets each metrics dict; ray_address puts the env workers on Ray actors of that cluster
    (`vec_env.make_vec_env`).
    """
    if cfg.num_envs % cfg.num_minibatches:
        raise ValueError(f"num_envs ({cfg.num_envs}) must be a multiple of num_minibatches ({cfg.num_minibatches})")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ckpt_path, metrics_path = out_dir / "checkpoint.pt", out_dir / "metrics.jsonl"
    trainer_rng = np.random.default_rng(cfg.seed)
    optimizer = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, eps=1e-5)
    payload = None
    if resume:  # checked before any worker starts
        payload = files.read(ckpt_path)
        missing = [k for k in RESUME_KEYS if k not in payload]
        if missing:
            raise CheckpointError(ckpt_path, f"not a resumable training checkpoint (no {missing[0]!r})")
        saved = payload.get("ppo_config", {})
        for key in ("num_envs", "num_steps", "seed"):
            if saved.get(key) != getattr(cfg, key):
                raise CheckpointError(ckpt_path, f"{key} is {saved.get(key)} in the checkpoint, {getattr(cfg, key)} now")
        stored = files.stored_config(payload, ckpt_path)  # the run's own config type, or CheckpointError
        changed = [f.name for f in fields(stored) if getattr(stored, f.name) != getattr(files.config, f.name)]
        if changed:  # e.g. another --action-frame: the weights would be read in another meaning
            raise CheckpointError(ckpt_path, f"its network differs from this run's ({', '.join(changed)})")
    envs = make_vec_env(make_env, cfg.num_envs, cfg.seed, cfg.num_workers, cfg.start_method, ray_address)
    helper = UpdateHelper(net, cfg.start_method) if cfg.update_processes > 1 and cfg.start_method else None
    try:
        first_update, env_steps = 1, 0
        if payload is not None:
            net.load_state_dict(payload["model"])
            optimizer.load_state_dict(payload["optimizer"])
            set_rng_states(payload["rng"], trainer_rng)
            first_update, env_steps = payload["update"] + 1, payload["env_steps"]
            state = LoopState(envs.set_state(payload["envs"]), payload["done"], payload["hidden"])
            keep_metrics_until(metrics_path, payload["update"])
            log.info("resumed from %s at update %d", ckpt_path, payload["update"])
        else:
            state = LoopState(envs.reset(), torch.ones(cfg.num_envs), net.initial_state(cfg.num_envs))
            metrics_path.unlink(missing_ok=True)
        buf = Rollout.empty(cfg.num_steps, state.obs, state.hidden.shape[1], len(terms))
        done_updates = 0
        for update in range(first_update, cfg.num_updates + 1):
            t0 = time.perf_counter()
            lr = cfg.learning_rate * (1.0 - (update - 1) / cfg.num_updates if cfg.anneal_lr else 1.0)
            for group in optimizer.param_groups:
                group["lr"] = lr
            state.episodes = []
            collect_rollout(net, envs, state, buf, terms, cfg.env_groups)
            t_env = time.perf_counter() - t0
            with torch.no_grad():
                _, last_value, _ = net.forward_obs(_one_step(obs_tensors(state.obs)), state.hidden, (1.0 - state.done)[None])
            adv, ret = compute_gae(buf.rewards, buf.values, buf.dones, last_value[0], state.done, cfg.gamma, cfg.gae_lambda)
            torch.set_num_threads(cfg.update_torch_threads)
            losses = ppo_update(net, optimizer, buf, adv, ret, cfg, trainer_rng, helper)
            torch.set_num_threads(cfg.torch_threads)
            env_steps += cfg.num_steps * cfg.num_envs
            dt = time.perf_counter() - t0
            metrics = {"update": update, "env_steps": env_steps, "lr": lr, **losses}
            metrics.update({f"reward_{k}": float(buf.terms[..., i].mean()) for i, k in enumerate(terms)})
            metrics["reward_total"] = float(buf.rewards.mean())
            metrics["episodes"] = len(state.episodes)
            for key in stats:
                metrics[f"episode_{key}"] = [e[key] for e in state.episodes]
            metrics["episode_return_mean"] = float(np.mean([e["return"] for e in state.episodes])) if state.episodes else None
            metrics["env_steps_per_s"] = cfg.num_steps * cfg.num_envs / dt
            metrics["rollout_env_steps_per_s"] = cfg.num_steps * cfg.num_envs / t_env
            with os.fdopen(open_append(metrics_path), "a") as fh:  # never through a planted link
                fh.write(json.dumps(metrics) + "\n")
            if update % cfg.checkpoint_every == 0 or update == cfg.num_updates:
                files.save(
                    ckpt_path, net, optimizer=optimizer.state_dict(), update=update, env_steps=env_steps,
                    rng=rng_states(trainer_rng), envs=envs.get_state(), done=state.done.clone(),
                    hidden=state.hidden.clone(), ppo_config=asdict(cfg),
                )
            if on_update is not None:
                on_update(metrics)
            done_updates += 1
            if stop_after_updates is not None and done_updates >= stop_after_updates:
                break
    finally:
        envs.close()
        if helper is not None:
            helper.close()
    return net


def seeded(cfg: PPOConfig) -> None:
    """Seed python, numpy and torch from cfg.seed and set the collection threads; before the
    network of a run is built (its initial weights come from torch's generator)."""
    torch.set_num_threads(cfg.torch_threads)
    keep_freed_memory_in_the_heap()
    random.seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)


def train(
    cfg: PPOConfig,
    make_env: Callable,
    out_dir: str | Path,
    net_config: ExpoNetConfig = ExpoNetConfig(),
    resume: bool = False,
    stop_after_updates: int | None = None,
    on_update: Callable[[dict], None] | None = None,
    ray_address: str | None = None,
) -> ExpoNet:
    """Train (or resume) EXPO with PPO (`train_policy`); make_env(index) builds one
    CameraTrainEnv; returns the network."""
    seeded(cfg)
    files = PolicyFiles(save_expo_checkpoint, read_checkpoint,
                        lambda payload, path: ExpoNetConfig.from_dict(payload.get("net_config"), path), net_config)
    return train_policy(cfg, make_env, out_dir, ExpoNet(net_config), files, TERMS, CAMERA_STATS, resume,
                        stop_after_updates, on_update, ray_address)
