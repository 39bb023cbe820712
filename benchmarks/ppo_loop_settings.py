"""The PPO loop's settings side by side, in alternating rounds: how much the pipelined rollout
(`PPOConfig.env_groups`) and the two-process update (`update_processes`) each give.

    python benchmarks/ppo_loop_settings.py --agent ddppo
    python benchmarks/ppo_loop_settings.py --agent multion --settings reference both

Each round trains every chosen setting once, one after the other (`bench_ppo.train_throughput`:
NUM_ENVS envs over NUM_WORKERS spawned workers, procedural houses, fixed camera; the first update,
with the workers' start-up, not timed), so a change of the machine's load hits all settings of a
round alike. Prints collection and update ms per env step and the overall env-steps/s per round,
with the 1-minute load average after each run. Nothing is written.
"""

from __future__ import annotations

import argparse
import os

import torch

from bench_nav_ppo import LOOP_SETTINGS, nav_loop
from bench_ppo import train_slam_loop, train_throughput


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", choices=("ddppo", "multion", "slam"), default="ddppo",
                        help="train-nav's agent, or slam: EXPO's camera training (FBE + mapper)")
    parser.add_argument("--settings", nargs="+", choices=tuple(LOOP_SETTINGS), default=list(LOOP_SETTINGS))
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--updates", type=int, default=6, help="updates per run (the first is not timed)")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.updates < 2:
        parser.error("--rounds must be >= 1 and --updates >= 2")
    torch.set_num_threads(1)
    run = train_slam_loop if args.agent == "slam" else nav_loop(args.agent)
    print(f"{args.agent}: collection + update ms per env step = env-steps/s ({os.cpu_count()} CPUs)")
    for r in range(1, args.rounds + 1):
        for name in args.settings:
            tr = train_throughput(run, args.updates, **LOOP_SETTINGS[name])
            print(f"  round {r}  {name:<18} {tr['collection_ms_per_env_step']:.2f} + {tr['update_ms_per_env_step']:.2f}"
                  f" = {tr['overall_env_steps_per_s']:.0f}   (load {os.getloadavg()[0]:.1f})", flush=True)


if __name__ == "__main__":
    main()
