"""Agent step throughput per planner x camera (sim + mapping + planner + heuristic direction +
camera policy, resets included), beside two references measured in the same run:

1. the raycast render alone, timed inside the same episodes: the whole step as a multiple of it
   (the speed issue: about 8x before its work, goal <= 4x);
2. the same episodes on the code before the speed work (REFERENCE_COMMIT, exported with
   `git archive` into a temporary folder and run in a subprocess with the same interpreter), when
   the git history is at hand: the speed-up, and whether the episodes are identical (digest of
   every episode's steps, path length, area and metrics).

Each checkout runs in its own process (benchmarks/agent_timing.py) on the same EPISODES
procedural 3-ON episodes, the two alternating ROUNDS times; each figure is the fastest round (the
2 cores are shared with other jobs, whose load moves from minute to minute; the load average is
printed with the figures).
Run: pytest benchmarks/bench_agent.py -s. Figures are recorded in benchmarks/results/agent.json
only when ACTIVENAV_RECORD=1 (a deliberate result, not a side effect of every run).
"""

import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from results_io import write_json

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "agent.json"
REFERENCE_COMMIT = "87dab15"
"""main before the speed issue's work."""
EPISODES = 6
ROUNDS = 2
METHODS = ("fbe+fixed", "fbe+expo", "occant+fixed", "occant+expo", "oracle+fixed")
TARGETS = {"fbe+expo": 2.0, "occant+expo": 2.0, "oracle+fixed": 5.0}
"""Speed-up over the reference the issue asks for."""
TARGET_RENDER_MULTIPLE = 4.0


def _timing(pythonpath: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(pythonpath)}
    cmd = [sys.executable, str(ROOT / "benchmarks" / "agent_timing.py"), str(EPISODES), *METHODS]
    done = subprocess.run(cmd, env=env, cwd=pythonpath, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _reference_tree(tmp: Path) -> Path | None:
    """The reference commit's files under tmp, or None without git history."""
    archive = tmp / "ref.tar"
    try:
        subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), REFERENCE_COMMIT],
                       check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    with tarfile.open(archive) as tar:
        tar.extractall(tmp / "ref", filter="data")
    return tmp / "ref"


def _fastest(rounds: list[dict]) -> dict:
    """Per method, the round with the fewest seconds (the digests must agree between rounds)."""
    out = {}
    for method in rounds[0]:
        runs = [r[method] for r in rounds]
        assert len({r["digest"] for r in runs}) == 1, f"{method}: episodes differ between rounds"
        out[method] = min(runs, key=lambda r: r["seconds"])
    return out


def test_bench_agent():
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        ref_root = _reference_tree(Path(tmp))
        now_rounds, ref_rounds = [], []
        for _ in range(ROUNDS):
            now_rounds.append(_timing(ROOT))
            if ref_root is not None:
                ref_rounds.append(_timing(ref_root))
    now = _fastest(now_rounds)
    ref = _fastest(ref_rounds) if ref_rounds else None
    print(f"\nagent steps/s, {EPISODES} procedural 3-ON episodes each, 1 process, best of {ROUNDS} rounds, load {load:.1f}"
          f" -> {os.getloadavg()[0]:.1f}")
    print(f"{'method':14s} {'now':>8s} {'x render':>9s} {'reference':>10s} {'x render':>9s} {'speed-up':>9s}"
          f" {'target':>7s} {'same episodes':>14s}")
    rows = {}
    for method in METHODS:
        n = now[method]
        row = {"steps_per_s": n["steps"] / n["seconds"], "render_multiple": n["seconds"] / n["render_seconds"],
               "digest": n["digest"]}
        line = f"{method:14s} {row['steps_per_s']:8.0f} {row['render_multiple']:8.1f}x"
        if ref is not None:
            r = ref[method]
            row["reference_steps_per_s"] = r["steps"] / r["seconds"]
            row["reference_render_multiple"] = r["seconds"] / r["render_seconds"]
            row["speedup"] = row["steps_per_s"] / row["reference_steps_per_s"]
            row["same_episodes"] = r["digest"] == n["digest"]
            target = f"{TARGETS[method]:.0f}x" if method in TARGETS else "-"
            line += (f" {row['reference_steps_per_s']:10.0f} {row['reference_render_multiple']:8.1f}x"
                     f" {row['speedup']:8.2f}x {target:>7s} {str(row['same_episodes']):>14s}")
        print(line)
        rows[method] = row
    print(f"goal: the whole step <= {TARGET_RENDER_MULTIPLE:.0f}x the render; reference = commit {REFERENCE_COMMIT}")
    write_json(RESULTS, {"episodes": EPISODES, "rounds": ROUNDS, "load_average_1min": load,
                         "reference_commit": REFERENCE_COMMIT, "methods": rows})
    if ref is not None:
        assert all(row["same_episodes"] for row in rows.values()), "episodes differ from the reference commit"
    assert all(row["steps_per_s"] > 0 for row in rows.values())


if __name__ == "__main__":
    test_bench_agent()
