"""Does the multion agent's map hold it back after a goal is found? Its map keeps the features of
every frame of the episode, and the goal-mask input of those frames showed the goal to find
*then*: after the first goal is found, the map still shows where it was. This runs the model on
the same episodes twice, as `activenav eval --planner multion --camera fixed` runs it (episode N,
agent rng seeded with (seed, N)), once as is and once with its map cleared whenever the goal to
find changes (its GRU state kept), and prints the paired differences:

    python benchmarks/e2e_map_memory.py --scenes house:val --goals 2 --episodes 100

Half of the episodes run in a second process (the two halves are the same either way).
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from activenav.app.report import bootstrap_mean
from activenav.app.run import build_agent
from activenav.episode_loop import run_episode
from activenav.suite import EpisodeSuite, SuiteSpec


class ClearedOnNewGoal:
    """A multion `EndToEndAgent` whose map (the recurrent state after the GRU's) is zeroed at the
    first decision after the goal to find changes."""

    def __init__(self, agent):
        self.agent = agent
        self._goal = None

    def __getattr__(self, name):
        return getattr(self.agent, name)

    def reset(self, rng, context) -> None:
        self._goal = None
        self.agent.reset(rng, context)

    def act(self, obs):
        if self._goal is not None and obs.goal != self._goal:
            self.agent._stepper._hidden[:, self.agent.net.config.hidden:] = 0.0
        self._goal = obs.goal
        return self.agent.act(obs)


def run_half(args: argparse.Namespace, indices: list[int]) -> list[dict]:
    suite = EpisodeSuite(SuiteSpec(scenes=args.scenes, num_goals=args.goals, seed=args.seed))
    models = {"fixed": args.nav_checkpoint} if args.nav_checkpoint else {}
    rows = []
    for index in indices:
        row = {}
        for variant in ("as is", "cleared"):
            rng = np.random.default_rng([args.seed, index])
            agent = build_agent("multion", "fixed", None, rng, nav_checkpoints=models)
            if variant == "cleared":
                agent = ClearedOnNewGoal(agent)
            result = run_episode(suite, suite.episode(index), agent, rng, max_steps=args.max_steps)
            m = result.metrics
            row[variant] = {"success": 100 * float(m.success), "spl": 100 * float(m.spl),
                            "progress": 100 * float(m.progress), "walked_m": result.walked_m}
        rows.append(row)
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nav-checkpoint", type=Path, default=None, help="the multion model (default: the shipped one)")
    p.add_argument("--scenes", default="house:val")
    p.add_argument("--goals", type=int, default=2)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=500)
    args = p.parse_args(argv)
    halves = [list(range(0, args.episodes, 2)), list(range(1, args.episodes, 2))]
    with ProcessPoolExecutor(2) as pool:
        rows = [row for half in pool.map(run_half, [args, args], halves) for row in half]
    print(f"{args.scenes}, {args.episodes} {args.goals}-ON episodes, seed {args.seed}, multion + fixed")
    print("| metric | as is | map cleared at each new goal | cleared − as is [95% CI] |\n|---|---:|---:|---:|")
    for key in ("success", "progress", "spl", "walked_m"):
        a = [r["as is"][key] for r in rows]
        b = [r["cleared"][key] for r in rows]
        d = bootstrap_mean([y - x for x, y in zip(a, b)])
        print(f"| {key} | {np.mean(a):.1f} | {np.mean(b):.1f} | {d.mean:+.1f} [{d.low:+.1f}, {d.high:+.1f}] |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
