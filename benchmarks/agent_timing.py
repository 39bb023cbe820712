"""Times the agent loop on fixed procedural episodes; run as a script by bench_agent.py, once on
this checkout and once on the reference checkout (whichever `activenav` PYTHONPATH selects), and
prints one JSON object: per planner+camera, steps, seconds, the raycast render's share of them and
a digest of every episode's actions and metrics (the two checkouts must agree on it).

Usage: python agent_timing.py EPISODES fbe+fixed fbe+expo ...
"""

import hashlib
import json
import sys
import time

import numpy as np


def main(argv: list[str]) -> None:
    from activenav.episode_loop import run_episode
    from activenav.runner import build_agent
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
    out = {}
    for method in methods:
        planner, camera = method.split("+")
        warm = np.random.default_rng(99)  # compiles numba, loads checkpoints: not timed
        run_episode(suite, suite.episode(episodes), build_agent(planner, camera, None, warm), warm, max_steps=60)
        digest, steps, total_s, render_s[0] = hashlib.sha256(), 0, 0.0, 0.0
        for i in range(episodes):
            rng = np.random.default_rng([0, i])
            t0 = time.perf_counter()
            agent = build_agent(planner, camera, None, rng)
            result = run_episode(suite, suite.episode(i), agent, rng, max_steps=500)
            total_s += time.perf_counter() - t0
            steps += result.steps
            m = result.metrics
            digest.update(json.dumps([result.steps, result.walked_m, result.explored_m2, m.spl, m.progress,
                                      result.collisions]).encode())
        out[method] = {"steps": steps, "seconds": total_s, "render_seconds": render_s[0],
                       "digest": digest.hexdigest()[:16]}
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1:])
