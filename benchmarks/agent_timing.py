"""Times the agent loop on fixed procedural episodes; run as a script by bench_agent.py, once on
this checkout and once on the reference checkout (whichever `activenav` PYTHONPATH selects), and
prints one JSON object: per planner+camera, steps, seconds (agent construction and the episode;
episode generation is not timed), the raycast render's share of them and a digest of every
episode's steps and metrics (the two checkouts must agree on it). The OccAnt episodes run PINNED_OCCANT.

Usage: python agent_timing.py EPISODES fbe+fixed fbe+expo ...
"""

import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

PINNED_OCCANT = Path(__file__).resolve().parents[1] / "tests" / "data" / "golden_occant.pt"
"""The anticipation model both checkouts run: the one shipped at the reference commit (as the
golden episodes pin it), so a retrained shipped model does not change the episodes compared."""


def main(argv: list[str]) -> None:
    from activenav.episode_loop import run_episode
    try:  # the reference commit, from before activenav/app/; the OccAnt model it shipped is PINNED_OCCANT
        from activenav.runner import build_agent as reference_build

        def build_agent(planner, camera, rng):
            return reference_build(planner, camera, None, rng)
    except ImportError:
        from activenav.app.run import build_agent as current_build

        def build_agent(planner, camera, rng):
            return current_build(planner, camera, None, rng, PINNED_OCCANT)
    from activenav.sim.raycast import Raycaster
    from activenav.suite import EpisodeSuite, SuiteSpec

    episodes, methods = int(argv[0]), argv[1:]
    render_s = [0.0]
    render = Raycaster.render

    def timed_render(self, *args):
        t0 = time.perf_counter()
        out = render(self, *args)
        render_s[0] += time.perf_counter() - t0
        return out

    Raycaster.render = timed_render
    suite = EpisodeSuite(SuiteSpec(num_goals=3, seed=0))
    for method in methods:  # compiles numba, loads checkpoints: not timed
        warm = np.random.default_rng(99)
        run_episode(suite, suite.episode(episodes), build_agent(*method.split("+"), warm), warm, max_steps=60)
    out = {m: {"steps": 0, "seconds": 0.0, "render_seconds": 0.0, "digest": hashlib.sha256()} for m in methods}
    for i in range(episodes):  # episode-major, as `eval --compare` orders its jobs: one scene at a time
        episode = suite.episode(i)
        for method in methods:
            planner, camera = method.split("+")
            rng = np.random.default_rng([0, i])
            render_s[0] = 0.0
            t0 = time.perf_counter()
            agent = build_agent(planner, camera, rng)
            result = run_episode(suite, episode, agent, rng, max_steps=500)
            row = out[method]
            row["seconds"] += time.perf_counter() - t0
            row["render_seconds"] += render_s[0]
            row["steps"] += result.steps
            m = result.metrics
            row["digest"].update(json.dumps([result.steps, result.walked_m, result.explored_m2, m.spl, m.progress,
                                             result.collisions]).encode())
    for row in out.values():
        row["digest"] = row["digest"].hexdigest()[:16]
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1:])
