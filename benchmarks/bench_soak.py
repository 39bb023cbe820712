"""Soak: >= 1,000 seeded episodes over procedural, multi-room house, LIFULL and ROS-map scenes,
every planner and camera, with 0 crashes and flat memory (issue 13).

Sources (held aside from training; none is a test split): the embedded procedural suite, house
val, LIFULL val plans and willow (the last two when ../shared is there), 1/2/3-ON in turn.
Methods cycle per episode over METHODS, so each source sees every planner and camera. Two
worker processes (as `eval --workers 2`) each run half of the episodes in one process, like an
eval worker, and sample their resident memory (/proc/self/statm) after every episode.

Asserts: no episode raises; >= 1,000 episodes ran; per worker, the median RSS of the last quarter
of its episodes exceeds that of its second quarter by at most RSS_GROWTH_MIB (the scene and
NavGrid caches are full after the first quarter, so what still grows is a leak). Prints crashes,
episodes per source, success per method and the RSS medians. Nothing is recorded.

Run: pytest benchmarks/bench_soak.py -s   (about 30-40 min on 2 idle cores at 500 steps;
ACTIVENAV_SOAK_STEPS=200 shortens it; ACTIVENAV_SOAK_EPISODES scales the count per source)
"""

import collections
import multiprocessing
import os
import resource
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from activenav.sim.scenes import default_lifull_root, shared_root
from activenav.suite import EpisodeSuite, SuiteSpec

METHODS = (("fbe", "fixed"), ("fbe", "expo"), ("occant", "naive"), ("occant-gt", "heuristic"),
           ("oracle", "multi-fixed"), ("fbe", "random"), ("occant", "expo-sample"), ("fbe", "multi-fixed"))
MAX_STEPS = int(os.environ.get("ACTIVENAV_SOAK_STEPS", "500"))
PER_SOURCE = int(os.environ.get("ACTIVENAV_SOAK_EPISODES", "300"))
RSS_GROWTH_MIB = 48.0
WORKERS = 2


def sources() -> dict[str, tuple[Path | None, str | None, int]]:
    """name -> (--scenes, --split, episodes)."""
    out = {"procedural": (None, None, PER_SOURCE), "house-val": (Path("house:val"), None, PER_SOURCE)}
    lifull = default_lifull_root()
    if lifull is not None:
        out["lifull-val"] = (lifull, "val", PER_SOURCE)
    root = shared_root()
    if root is not None and (root / "maps" / "willow" / "willow-full.yaml").is_file():
        out["willow"] = (root / "maps" / "willow" / "willow-full.yaml", None, max(1, PER_SOURCE // 3))
    return out


def _rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def _run_jobs(jobs: list[tuple[str, int]]) -> dict:
    from activenav.episode_loop import run_episode
    from activenav.app.run import build_agent

    table = sources()
    suites: dict[tuple[str, int], EpisodeSuite] = {}
    crashes, rss, results = [], [], []
    for name, index in jobs:
        scenes, split, _ = table[name]
        goals = 1 + index % 3
        planner, camera = METHODS[index % len(METHODS)]
        try:
            key = (name, goals)
            if key not in suites:
                suites[key] = EpisodeSuite(SuiteSpec(scenes=scenes, num_goals=goals, seed=11, split=split))
            suite = suites[key]
            episode = suite.episode(index % len(suite))
            rng = np.random.default_rng([11, index])
            agent = build_agent(planner, camera, None, rng)
            result = run_episode(suite, episode, agent, rng, max_steps=MAX_STEPS)
            results.append((name, f"{planner}+{camera}", result.metrics.success))
        except Exception:  # noqa: BLE001 - a soak records every crash and goes on
            crashes.append((name, index, f"{planner}+{camera}", traceback.format_exc(limit=4)))
        rss.append(_rss_mib())
    return {"crashes": crashes, "rss_mib": rss, "results": results}


def test_soak_episodes_without_crash_or_leak():
    table = sources()
    if len(table) < 4 and "ACTIVENAV_SOAK_EPISODES" not in os.environ:
        pytest.skip("no ../shared data folder (LIFULL plans, willow): the soak needs all four sources")
    # A seeded shuffle: every worker, and every quarter of its episodes, mixes the sources alike.
    jobs = [(name, i) for name, (_, _, n) in table.items() for i in range(n)]
    jobs = [jobs[k] for k in np.random.default_rng(0).permutation(len(jobs))]
    shares = [jobs[w::WORKERS] for w in range(WORKERS)]
    with ProcessPoolExecutor(max_workers=WORKERS, mp_context=multiprocessing.get_context("spawn")) as pool:
        outs = list(pool.map(_run_jobs, shares))
    crashes = [c for o in outs for c in o["crashes"]]
    results = [r for o in outs for r in o["results"]]
    print(f"\nsoak: {len(jobs)} episodes ({', '.join(f'{k} {v[2]}' for k, v in table.items())}), "
          f"{MAX_STEPS} steps, {len(crashes)} crashes")
    by_method = collections.defaultdict(list)
    for _, method, success in results:
        by_method[method].append(success)
    for method, values in sorted(by_method.items()):
        print(f"  {method:24s} {len(values):4d} episodes, success {100 * np.mean(values):5.1f}%")
    for source, index, method, text in crashes[:5]:
        print(f"  CRASH {source} #{index} {method}:\n{text}")
    growth = []
    for w, o in enumerate(outs):
        r = np.asarray(o["rss_mib"])
        q = len(r) // 4
        second, last = float(np.median(r[q:2 * q])), float(np.median(r[3 * q:]))
        growth.append(last - second)
        print(f"  worker {w}: RSS median {second:.0f} MiB (2nd quarter) -> {last:.0f} MiB (last quarter), "
              f"max {r.max():.0f} MiB")
    assert not crashes, f"{len(crashes)} episodes crashed, first: {crashes[0][:3]}"
    assert len(results) == len(jobs) and (len(jobs) >= 1000 or "ACTIVENAV_SOAK_EPISODES" in os.environ)
    assert max(growth) <= RSS_GROWTH_MIB, f"resident memory grows by {max(growth):.0f} MiB after warm-up"
