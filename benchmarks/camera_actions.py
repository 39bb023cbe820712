"""What a learned camera policy does: the share of each executed camera action, per navigation
action, over the first episodes of a scene set (FBE, greedy or sampled EXPO).

    python benchmarks/camera_actions.py --scenes house:val --episodes 5 \
        activenav/data/expo_fbe.pt checkpoints/ablation/progress-300k.pt

Camera actions are world-frame pans (NONE keeps the camera's world heading; the fixed camera pans
with every body turn). A policy that answers LEFT at every step spins the camera at 30 degrees
per step, whatever it sees; one that answers NONE at every step lets each body turn carry the
camera off the heading. Prints one markdown row per checkpoint: the share of NONE / LEFT / RIGHT
overall and when the body turns left (a policy that turns the camera with the body answers LEFT
there).
"""

from __future__ import annotations

import argparse
import collections
import sys

import numpy as np

from activenav.app.run import build_agent
from activenav.episode_loop import run_episode
from activenav.sim.actions import CameraAction, NavAction
from activenav.suite import EpisodeSuite, SuiteSpec


def action_shares(checkpoint: str, suite: EpisodeSuite, episodes: int, camera: str) -> dict:
    """{(nav or None for all, camera action): share} of the executed camera actions after the sweep."""
    counts: collections.Counter = collections.Counter()
    for index in range(episodes):
        rng = np.random.default_rng([suite.spec.seed, index])
        agent = build_agent("fbe", camera, checkpoint, rng)
        act = agent.act

        def counted_act(obs, act=act, agent=agent):
            nav, cam, decision = act(obs)
            if agent.steps >= agent.config.initial_sweep_steps:
                counts[(None, CameraAction(cam))] += 1
                counts[(NavAction(nav), CameraAction(cam))] += 1
            return nav, cam, decision

        agent.act = counted_act
        run_episode(suite, suite.episode(index), agent, rng)
    shares = {}
    for nav in (None, NavAction.TURN_LEFT):
        total = sum(c for (n, _), c in counts.items() if n == nav) or 1
        shares.update({(nav, a): counts[(nav, a)] / total for a in CameraAction})
    return shares


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoints", nargs="+", help="EXPO checkpoints")
    p.add_argument("--scenes", default="house:val")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--goals", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--camera", default="expo", choices=("expo", "expo-sample"))
    args = p.parse_args(argv)
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    suite = EpisodeSuite(SuiteSpec(scenes=args.scenes, num_goals=args.goals, seed=args.seed))
    print(f"{args.scenes}, episodes 0-{args.episodes - 1}, FBE + {args.camera}: share of camera actions (%)")
    print("| checkpoint | NONE | LEFT | RIGHT | on TURN_LEFT: NONE | LEFT | RIGHT |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for checkpoint in args.checkpoints:
        s = action_shares(checkpoint, suite, args.episodes, args.camera)
        cells = [f"{100 * s[(nav, a)]:.1f}" for nav in (None, NavAction.TURN_LEFT) for a in CameraAction]
        print(f"| {checkpoint} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
