"""What an end-to-end model does with its actions: the share of each (body, camera) pair it takes.

    python benchmarks/e2e_actions.py --camera joint --nav-checkpoint activenav/data/ddppo_joint.pt \
        --scenes house:val --goals 1 --episodes 40

Runs the episodes `activenav eval --planner PLANNER --camera CAMERA` runs (PLANNER ddppo or multion), with its agent (same
--scenes / --goals / --seed: episode N, agent rng seeded with (seed, N)), and counts the model's
actions after the forced sweep.
"camera with the body" is the camera action a fixed camera would take (FORWARD + NONE, TURN_LEFT +
LEFT, TURN_RIGHT + RIGHT: camera actions pan in the world frame); every other pair of a body
motion moves the camera against the body. Prints the shares and the episodes' success.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from activenav.app.run import build_agent
from activenav.endtoend.actions import FIXED_TO_JOINT, JOINT_ACTIONS, SWEEP_STEPS
from activenav.episode_loop import run_episode
from activenav.suite import EpisodeSuite, SuiteSpec

WITH_BODY = {JOINT_ACTIONS[index] for index in FIXED_TO_JOINT.values()}
"""(nav, camera) pairs of the fixed camera: the camera turns with the body (and FOUND)."""


class ActionCounter:
    """An end-to-end agent whose (nav, camera) actions after the forced sweep are counted."""

    def __init__(self, agent):
        self.agent = agent
        self.counts: Counter = Counter()
        self._steps = 0

    def __getattr__(self, name):
        return getattr(self.agent, name)

    def reset(self, rng, context) -> None:
        self._steps = 0
        self.agent.reset(rng, context)

    def act(self, obs):
        nav, camera, decision = self.agent.act(obs)
        self._steps += 1
        if self._steps > SWEEP_STEPS:
            self.counts[(nav, camera)] += 1
        return nav, camera, decision


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--planner", default="ddppo", choices=["ddppo", "multion"])
    p.add_argument("--camera", default="joint", choices=["fixed", "multi-fixed", "joint"])
    p.add_argument("--nav-checkpoint", type=Path, default=None, help="the model (default: the shipped one)")
    p.add_argument("--scenes", default="house:val")
    p.add_argument("--goals", type=int, default=1)
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=500)
    args = p.parse_args(argv)
    suite = EpisodeSuite(SuiteSpec(scenes=args.scenes, num_goals=args.goals, seed=args.seed))
    models = {args.camera: args.nav_checkpoint} if args.nav_checkpoint else {}
    counts: Counter = Counter()
    successes = []
    for index in range(args.episodes):
        rng = np.random.default_rng([args.seed, index])
        agent = ActionCounter(build_agent(args.planner, args.camera, None, rng, nav_checkpoints=models))
        result = run_episode(suite, suite.episode(index), agent, rng, max_steps=args.max_steps)
        counts += agent.counts
        successes.append(float(result.metrics.success))
    total = sum(counts.values())
    print(f"{args.scenes}, {args.episodes} {args.goals}-ON episodes, seed {args.seed}: success "
          f"{100 * np.mean(successes):.1f}%, {total} steps after the sweep")
    print("| body | camera | share of steps |\n|---|---|---:|")
    for (nav, camera), n in counts.most_common():
        print(f"| {nav.name} | {camera.name} | {100 * n / total:.1f}% |")
    with_body = sum(n for pair, n in counts.items() if pair in WITH_BODY)
    print(f"camera with the body (or FOUND): {100 * with_body / total:.1f}%; against it: "
          f"{100 * (total - with_body) / total:.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
