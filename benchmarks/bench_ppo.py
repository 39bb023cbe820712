"""EXPO training throughput: the camera-training env, the network, and PPO end to end.

Measured on procedural houses (no shared data needed), torch with one thread in this process:
1. env: `CameraTrainingEnv` (raycast world -> mapper -> FBE -> heuristic direction -> crop) in
   this process, ms per step, and the share of its parts (cProfile cumulative times);
2. net: EXPO inference per rollout step (one batch of `NUM_ENVS` observations), and one PPO
   update (128 x NUM_ENVS samples, 4 minibatches, 2 epochs) in ms per sample: the reference (the
   network before the speed work, `tests/learn/expo_gru_loop.py`: one GRU-cell call per step),
   the new update (GRU over episode segments), and the new update once the trainer keeps freed
   memory in the heap (`keep_freed_memory_in_the_heap`, which `train` does);
3. train: `activenav.learn.ppo.train` with NUM_ENVS envs over NUM_WORKERS spawned worker processes
   for UPDATES updates (the first, with the workers' start-up, not timed): collection and update
   ms per env step and the overall env-steps/s, beside the target (TARGET_STEPS_PER_S).
The machine's load average is recorded with the figures (the 2 cores are shared with other jobs;
figures scale with it). Writes benchmarks/results/ppo.json atomically.
Run: pytest benchmarks/bench_ppo.py -s   (or python benchmarks/bench_ppo.py)
"""

import cProfile
import json
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from activenav.camera.expo import ExpoNet, count_parameters
from activenav.heap import keep_freed_memory_in_the_heap
from activenav.learn.ppo import PPOConfig, Rollout, train
from activenav.learn.ppo_update import ppo_update
from activenav.learn.train_camera import EnvFactory
from results_io import write_json

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "learn"))
from expo_gru_loop import GRUCellLoopExpoNet  # noqa: E402  (the reference lives with the tests)

RESULTS = ROOT / "benchmarks" / "results" / "ppo.json"
SCENES = tuple(f"procedural:{500_000 + i}" for i in range(4))
NUM_ENVS = 16
NUM_WORKERS = 2
ENV_STEPS = 300
UPDATES = 3
TARGET_STEPS_PER_S = 400.0
PARTS = {
    "world step + render": ("multion.py", "step"),
    "mapper update": ("mapper.py", "update"),
    "FBE act": ("fbe.py", "act"),
    "heuristic direction": ("agent.py", "_heuristic"),
    "crop": ("mapper.py", "crop"),
}
"""Profile rows (file name, function) whose cumulative time is reported as a share of the step."""


def bench_env() -> dict:
    env = EnvFactory(SCENES)(0)
    rng = np.random.default_rng(0)
    try:
        env.reset(1)

        def run(n):
            for _ in range(n):
                if env.step(int(rng.integers(0, 3)))[2]:
                    env.reset(int(rng.integers(1 << 30)))

        run(20)
        t0 = time.perf_counter()
        run(ENV_STEPS)
        ms = (time.perf_counter() - t0) / ENV_STEPS * 1e3
        prof = cProfile.Profile()
        prof.enable()
        run(ENV_STEPS)
        prof.disable()
    finally:
        env.close()
    stats = pstats.Stats(prof).stats
    total = sum(tt for (_, _, tt, _, _) in stats.values())
    parts = {}
    for name, key in PARTS.items():
        cum = sum(ct for (f, _, fn), (_, _, _, ct, _) in stats.items() if (Path(f).name, fn) == key)
        parts[name] = round(cum / total, 3)
    return {"ms_per_step": round(ms, 2), "steps_per_s_one_process": round(1e3 / ms, 1), "profile_share": parts}


def random_rollout(t: int, n: int) -> Rollout:
    """A rollout buffer of random observations with a few episode starts (1 % of the steps)."""
    g = torch.Generator().manual_seed(0)
    buf = Rollout.empty(t, {"crop": np.zeros((n, 3, 50, 50), np.uint8), "heuristic_bin": np.zeros(n, np.int64),
                            "nav_action": np.zeros(n, np.int64)}, 256)
    buf.obs["crop"][:] = (torch.rand(buf.obs["crop"].shape, generator=g) < 0.3).to(torch.uint8)
    buf.obs["heuristic_bin"][:] = torch.randint(0, 36, (t, n), generator=g)
    buf.obs["nav_action"][:] = torch.randint(0, 4, (t, n), generator=g)
    buf.dones[:] = (torch.rand(t, n, generator=g) < 0.01).float()
    buf.logprobs[:] = -1.1
    return buf


@torch.no_grad()
def inference_ms_per_step(net, buf: Rollout) -> float:
    """Mean time of one batched policy forward over the rollout's N envs, step after step."""
    t, n = buf.rewards.shape
    h = net.initial_state(n)
    t0 = time.perf_counter()
    for i in range(t):
        _, _, h = net.forward_obs({k: v[i][None] for k, v in buf.obs.items()}, h, torch.ones(1, n))
    return (time.perf_counter() - t0) / t * 1e3


def update_ms_per_sample(net: ExpoNet, buf: Rollout) -> float:
    """One PPO update (PPOConfig defaults: 4 minibatches, 2 epochs) after one untimed minibatch."""
    t, n = buf.rewards.shape
    cfg = PPOConfig(num_envs=n)
    envs = slice(0, n // cfg.num_minibatches)
    logits, values, _ = net.forward_obs({k: v[:, envs] for k, v in buf.obs.items()}, buf.init_hidden[envs],
                                        1.0 - buf.dones[:, envs])
    (logits.sum() + values.sum()).backward()
    opt = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, eps=1e-5)
    g = torch.Generator().manual_seed(1)
    adv, ret = torch.randn(t, n, generator=g), torch.randn(t, n, generator=g)
    t0 = time.perf_counter()
    ppo_update(net, opt, buf, adv, ret, cfg, np.random.default_rng(0))
    return (time.perf_counter() - t0) / (t * n) * 1e3


def bench_net() -> dict:
    torch.manual_seed(0)
    net = ExpoNet()
    reference = GRUCellLoopExpoNet()
    reference.load_state_dict(net.state_dict())
    t, n = 128, NUM_ENVS
    buf = random_rollout(t, n)
    infer_ms = inference_ms_per_step(net, buf)
    reference_ms = update_ms_per_sample(reference, buf)
    new_ms = update_ms_per_sample(net, buf)
    keep_freed_memory_in_the_heap()
    kept_ms = update_ms_per_sample(net, buf)
    return {"parameters": count_parameters(net), "inference_ms_per_step": round(infer_ms, 2), "num_envs": n,
            "update_samples": t * n, "reference_update_ms_per_sample": round(reference_ms, 3),
            "update_ms_per_sample": round(new_ms, 3), "update_ms_per_sample_heap_kept": round(kept_ms, 3)}


def train_throughput(run, updates: int = UPDATES, **loop) -> dict:
    """`run(cfg, out_dir)` trains `updates` updates of NUM_ENVS envs over NUM_WORKERS workers (`loop`:
    other PPOConfig fields, e.g. env_groups); its collection and update ms per env step and
    env-steps/s, the first update (workers' start-up) untimed."""
    cfg = PPOConfig(num_envs=NUM_ENVS, num_workers=NUM_WORKERS, total_env_steps=updates * 128 * NUM_ENVS,
                    checkpoint_every=100, seed=0, **loop)
    with tempfile.TemporaryDirectory() as tmp:
        run(cfg, tmp)
        rows = [json.loads(x) for x in (Path(tmp) / "metrics.jsonl").read_text().splitlines()]
    rows = rows[1:]  # the first update includes the workers' start-up
    collect_ms = float(np.mean([1e3 / r["rollout_env_steps_per_s"] for r in rows]))
    overall_ms = float(np.mean([1e3 / r["env_steps_per_s"] for r in rows]))
    return {"num_envs": NUM_ENVS, "num_workers": NUM_WORKERS, **loop, "updates_timed": len(rows),
            "collection_ms_per_env_step": round(collect_ms, 3),
            "update_ms_per_env_step": round(overall_ms - collect_ms, 3),
            "rollout_env_steps_per_s": round(1e3 / collect_ms, 1), "overall_env_steps_per_s": round(1e3 / overall_ms, 1)}


def train_slam_loop(cfg: PPOConfig, out_dir) -> None:
    """EXPO's camera training (the SLAM loop: FBE + mapper in every env step) on SCENES."""
    train(cfg, EnvFactory(SCENES), out_dir)


def bench_train() -> dict:
    return train_throughput(train_slam_loop)


def test_bench_ppo():
    torch.set_num_threads(1)
    load_before = os.getloadavg()[0]
    env = bench_env()
    net = bench_net()
    end_to_end = bench_train()
    result = {"cpus": os.cpu_count(), "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
              "env": env, "net": net, "train": end_to_end, "target_env_steps_per_s": TARGET_STEPS_PER_S}
    write_json(RESULTS, result)
    tr = end_to_end
    print(f"\nEXPO training throughput ({os.cpu_count()} CPUs, load {load_before:.1f} -> {os.getloadavg()[0]:.1f})")
    print(f"  env step (one process)      {env['ms_per_step']:8.2f} ms  = {env['steps_per_s_one_process']:.0f} steps/s")
    for name, share in env["profile_share"].items():
        print(f"    {name:<26}{100 * share:6.1f} %")
    print(f"  net ({net['parameters']} params): inference {net['inference_ms_per_step']:.2f} ms per step of "
          f"{net['num_envs']} envs")
    print(f"  PPO update, ms per sample ({net['update_samples']} samples, 2 epochs): reference (GRU-cell loop) "
          f"{net['reference_update_ms_per_sample']:.3f} | GRU over segments {net['update_ms_per_sample']:.3f} | "
          f"+ heap kept {net['update_ms_per_sample_heap_kept']:.3f}")
    print(f"  train ({tr['num_envs']} envs over {tr['num_workers']} workers): collection "
          f"{tr['collection_ms_per_env_step']:.2f} + update {tr['update_ms_per_env_step']:.2f} ms per env step = "
          f"overall {tr['overall_env_steps_per_s']:.0f} env-steps/s  (target {TARGET_STEPS_PER_S:.0f}; "
          f"collection alone {tr['rollout_env_steps_per_s']:.0f})")
    assert env["ms_per_step"] > 0 and tr["overall_env_steps_per_s"] > 0
    assert net["parameters"] * 4 < 20e6


if __name__ == "__main__":
    test_bench_ppo()
