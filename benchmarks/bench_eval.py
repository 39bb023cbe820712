"""Evaluation throughput and worker memory: `activenav eval`'s job runner with 2 worker processes
on procedural 3-ON episodes (FBE + EXPO), and one worker's resident memory over many
consecutive episodes.

1. episodes per minute with `--workers 2` (the speed issue's goal: >= 120), the same jobs the
   CLI runs (`activenav.app.evaluation.execute`), timed from the pool's start to the last record;
2. the peak resident set size of the workers (getrusage of this process's reaped children: the
   largest worker), goal <= 300 MB;
3. one worker process running SERIES_EPISODES episodes in a row, its RSS after each: flat means
   the last tenth's median within SERIES_TOLERANCE_MB of the second tenth's.
The machine's load average is printed with the figures (the 2 cores are shared).
Run: pytest benchmarks/bench_eval.py -s   (ACTIVENAV_RECORD=1 records benchmarks/results/eval.json)
"""

import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from results_io import write_json

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "eval.json"
EPISODES = 60
SERIES_EPISODES = int(os.environ.get("ACTIVENAV_SERIES_EPISODES", "200"))
SERIES_TOLERANCE_MB = 10.0
TARGET_EPISODES_PER_MIN = 120.0
TARGET_WORKER_RSS_MB = 300.0


def _rss_mb(key: str = "VmRSS") -> float:
    return int(Path("/proc/self/status").read_text().split(key + ":")[1].split()[0]) / 1024


def rss_series(episodes: int) -> None:
    """In a fresh process: run `episodes` FBE + EXPO episodes as an eval worker does; print RSS after each."""
    from activenav.app.evaluation import EpisodeRunner, EvalJob, EvalSetup
    from activenav.suite import SuiteSpec

    runner = EpisodeRunner(EvalSetup(SuiteSpec(num_goals=3, seed=0), 500, 0, None))
    series = []
    for i in range(episodes):
        runner(EvalJob("fbe", "expo", i))
        series.append(_rss_mb())
    print(json.dumps({"rss_mb": series, "peak_mb": _rss_mb("VmHWM")}))


def test_bench_eval():
    from activenav.app.evaluation import EvalJob, EvalSetup, execute
    from activenav.suite import SuiteSpec

    load = os.getloadavg()[0]
    setup = EvalSetup(SuiteSpec(num_goals=3, seed=0), 500, 0, None)
    jobs = [EvalJob("fbe", "expo", i) for i in range(EPISODES)]
    records = []
    t0 = time.perf_counter()
    execute(jobs, setup, 2, records.append)
    minutes = (time.perf_counter() - t0) / 60
    worker_peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    done = subprocess.run([sys.executable, __file__, "--rss-series", str(SERIES_EPISODES)], capture_output=True,
                          text=True, check=True, cwd=ROOT)
    series = json.loads(done.stdout.strip().splitlines()[-1])
    rss = np.array(series["rss_mb"])
    tenth = max(1, len(rss) // 10)
    early, late = float(np.median(rss[tenth : 2 * tenth])), float(np.median(rss[-tenth:]))
    result = {"episodes": EPISODES, "workers": 2, "load_average_1min": load,
              "episodes_per_min": EPISODES / minutes, "worker_peak_rss_mb": worker_peak_mb,
              "series_episodes": len(rss), "series_peak_rss_mb": series["peak_mb"],
              "series_rss_early_mb": early, "series_rss_late_mb": late,
              "mean_steps": float(np.mean([r["steps"] for r in records]))}
    print(f"\neval, FBE + EXPO, procedural 3-ON, load {load:.1f} -> {os.getloadavg()[0]:.1f}")
    print(f"  {EPISODES} episodes, 2 workers: {result['episodes_per_min']:.0f} episodes/min "
          f"(goal >= {TARGET_EPISODES_PER_MIN:.0f}; mean {result['mean_steps']:.0f} steps per episode)")
    print(f"  worker peak RSS {worker_peak_mb:.0f} MB (goal <= {TARGET_WORKER_RSS_MB:.0f})")
    print(f"  one worker, {len(rss)} episodes in a row: RSS {early:.0f} MB (2nd tenth) -> {late:.0f} MB "
          f"(last tenth), peak {series['peak_mb']:.0f} MB (flat: within {SERIES_TOLERANCE_MB:.0f} MB)")
    write_json(RESULTS, result)
    assert len(records) == EPISODES
    assert late - early <= SERIES_TOLERANCE_MB, f"worker memory grows: {early:.0f} -> {late:.0f} MB"


if __name__ == "__main__":
    if sys.argv[1:2] == ["--rss-series"]:
        rss_series(int(sys.argv[2]))
    else:
        test_bench_eval()
