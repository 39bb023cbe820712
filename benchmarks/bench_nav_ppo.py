"""End-to-end agents' training throughput, beside the SLAM loop's (EXPO's camera training), in the
same run: the navigation env alone, the network, and PPO end to end.

Measured on procedural houses (no shared data needed), torch with one thread in this process:
1. env: `NavTrainingEnv` (raycast world at 64 x 64 -> depth + goal mask; no mapping, no planner)
   in this process, ms per step, for the fixed camera and the 4-camera rig;
2. net: `NavNet` inference per rollout step (one batch of NUM_ENVS observations) and one PPO
   update (128 x NUM_ENVS samples, 4 minibatches, 2 epochs) in ms per sample, for the ddppo agent
   and the multion one (its projected feature map in the loop);
3. train: `activenav.learn.train_nav.train_nav` (ddppo and multion agents, fixed camera, 3-ON) and, as the
   reference, `activenav.learn.ppo.train` on the camera-training env (FBE + mapper in the loop),
   each with bench_ppo's NUM_ENVS envs over NUM_WORKERS spawned workers (`bench_ppo.train_throughput`;
   the first update, with the workers' start-up, not timed): collection and update ms per env step and the overall
   env-steps/s, beside the target (TARGET_STEPS_PER_S). Each loop runs in the three LOOPS, one
   after the other: the reference (the rollout deciding for all envs in one batch, the update in
   the trainer alone: `PPOConfig.env_groups` = `update_processes` = 1), the rollout in 2 groups
   (the network decides for one half while the workers step the other), and both that and the
   update split over 2 processes (`activenav.learn.ppo_update`; the defaults).
The machine's load average is recorded with the figures. ACTIVENAV_RECORD=1 writes
benchmarks/results/nav_ppo.json.
Run: pytest benchmarks/bench_nav_ppo.py -s   (or python benchmarks/bench_nav_ppo.py)
"""

import math
import os
import time
from pathlib import Path

import numpy as np
import torch

from activenav.endtoend.nets import NavNet
from activenav.learn.nav_env import NavEnvConfig, NavTrainingEnv
from activenav.learn.ppo import PPOConfig, Rollout
from activenav.learn.ppo_update import ppo_update
from activenav.learn.train_nav import NavEnvFactory, net_config_for, train_nav
from bench_ppo import NUM_ENVS, NUM_WORKERS, SCENES, inference_ms_per_step, train_slam_loop, train_throughput
from results_io import write_json

RESULTS = Path(__file__).resolve().parent / "results" / "nav_ppo.json"
ENV_STEPS = 1000
TARGET_STEPS_PER_S = 1000.0
RIG = ("front", "left", "right", "back")
AGENTS = ("ddppo", "multion")
LOOP_SETTINGS = {"reference": {"env_groups": 1, "update_processes": 1},
                 "2 groups": {"env_groups": 2, "update_processes": 1},
                 "2-process update": {"env_groups": 1, "update_processes": 2},
                 "both": {"env_groups": 2, "update_processes": 2}}
"""The training loop's settings (PPOConfig fields); "both" is the default."""
LOOPS = ("reference", "2 groups", "both")
"""The settings this bench times (benchmarks/ppo_loop_settings.py times any, in alternating rounds)."""


def nav_loop(agent: str):
    """`run(cfg, out_dir)` of `bench_ppo.train_throughput`: train-nav's loop for `agent`, fixed camera."""
    return lambda cfg, out: train_nav(cfg, NavEnvFactory(SCENES, NavEnvConfig(pose=agent == "multion")), out, agent)


def bench_env(views) -> float:
    """ms per step of one env in this process (random actions, episodes reset as they end)."""
    env = NavTrainingEnv(SCENES, NavEnvConfig(views=views))
    rng = np.random.default_rng(0)
    env.reset(0)
    t0 = time.perf_counter()
    for i in range(ENV_STEPS):
        _, _, done, _ = env.step(int(rng.integers(4)))
        if done:
            env.reset(i)
    ms = (time.perf_counter() - t0) / ENV_STEPS * 1e3
    env.close()
    return ms


def bench_net(agent: str) -> dict:
    torch.manual_seed(0)
    env_cfg = NavEnvConfig(pose=agent == "multion")
    net = NavNet(net_config_for(env_cfg, agent))
    t, n = 128, NUM_ENVS
    g = torch.Generator().manual_seed(0)
    obs = {"depth": np.zeros((n, 1, 64, 64), np.uint8), "goal_mask": np.zeros((n, 1, 64, 64), np.uint8),
           "goal": np.zeros(n, np.int64), "prev_action": np.zeros(n, np.int64)}
    if agent == "multion":
        obs["pose"] = np.zeros((n, 4), np.float32)
    buf = Rollout.empty(t, obs, net.initial_state(1).shape[1], 3)
    buf.obs["depth"][:] = torch.randint(0, 256, buf.obs["depth"].shape, generator=g, dtype=torch.uint8)
    buf.obs["goal_mask"][:] = (torch.rand(buf.obs["goal_mask"].shape, generator=g) < 0.02).to(torch.uint8)
    buf.obs["goal"][:] = torch.randint(0, 8, (t, n), generator=g)
    buf.obs["prev_action"][:] = torch.randint(0, 4, (t, n), generator=g)
    if agent == "multion":  # a walk: 0.25 m steps, turns of 30 deg
        turns = torch.randint(-1, 2, (t, n), generator=g).float().mul(math.pi / 6).cumsum(0)
        step = 0.25 * torch.stack([turns.cos(), turns.sin()], dim=-1)
        buf.obs["pose"][:] = torch.cat([step.cumsum(0), turns[..., None], turns[..., None]], dim=-1)
    buf.dones[:] = (torch.rand(t, n, generator=g) < 0.004).float()
    buf.logprobs[:] = -1.386
    infer_ms = inference_ms_per_step(net, buf)
    cfg = PPOConfig(num_envs=n)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, eps=1e-5)
    adv, ret = torch.randn(t, n, generator=g), torch.randn(t, n, generator=g)
    ppo_update(net, opt, buf, adv, ret, cfg, np.random.default_rng(0))  # warm-up
    t0 = time.perf_counter()
    ppo_update(net, opt, buf, adv, ret, cfg, np.random.default_rng(1))
    update_ms = (time.perf_counter() - t0) / (t * n) * 1e3
    return {"parameters": sum(p.numel() for p in net.parameters()), "inference_ms_per_step": round(infer_ms, 2),
            "num_envs": n, "update_ms_per_sample": round(update_ms, 3)}


def test_bench_nav_ppo():
    torch.set_num_threads(1)
    load_before = os.getloadavg()[0]
    env_ms = {"fixed": round(bench_env(("front",)), 3), "multi-fixed": round(bench_env(RIG), 3)}
    nets = {agent: bench_net(agent) for agent in AGENTS}
    loops = {f"end-to-end ({agent}, fixed)": nav_loop(agent) for agent in AGENTS}
    loops["SLAM loop (EXPO camera)"] = train_slam_loop
    trained = {name: {setting: train_throughput(run, **LOOP_SETTINGS[setting]) for setting in LOOPS}
               for name, run in loops.items()}
    result = {"cpus": os.cpu_count(), "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
              "num_envs": NUM_ENVS, "num_workers": NUM_WORKERS, "env_ms_per_step": env_ms, "net": nets["ddppo"],
              "net_multion": nets["multion"], "train": trained, "target_env_steps_per_s": TARGET_STEPS_PER_S}
    write_json(RESULTS, result)
    print(f"\nEnd-to-end training throughput ({os.cpu_count()} CPUs, load {load_before:.1f} -> {os.getloadavg()[0]:.1f})")
    print(f"  env step (one process): fixed camera {env_ms['fixed']:.2f} ms, 4 views {env_ms['multi-fixed']:.2f} ms")
    for agent, net in nets.items():
        print(f"  {agent} net ({net['parameters']} params): inference {net['inference_ms_per_step']:.2f} ms per step "
              f"of {net['num_envs']} envs; PPO update {net['update_ms_per_sample']:.3f} ms per sample (2 epochs)")
    for name, runs in trained.items():
        for setting, tr in runs.items():
            print(f"  {name:<28} {setting:<10} collection {tr['collection_ms_per_env_step']:.2f} + "
                  f"update {tr['update_ms_per_env_step']:.2f} ms per env step = {tr['overall_env_steps_per_s']:.0f} "
                  f"env-steps/s (collection alone {tr['rollout_env_steps_per_s']:.0f})")
    print(f"  target for the end-to-end loop: {TARGET_STEPS_PER_S:.0f} env-steps/s")
    assert all(tr["overall_env_steps_per_s"] > 0 for runs in trained.values() for tr in runs.values())


if __name__ == "__main__":
    test_bench_nav_ppo()
