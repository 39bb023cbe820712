"""Wall time of `activenav --help` and of argument errors (fresh processes, median of RUNS), beside
`python -c pass` and the parser as it was before the speed issue (building it imported
activenav.learn.occant_train, hence torch, pybullet and scipy), measured in the same run. Target of
the speed issue: 0.5 s. An error the CLI cannot see before the command's module is loaded (an
episode index past the end of the source) is timed too, as what remains slow.

Writes benchmarks/results/cli.json.
"""

import statistics
import subprocess
import sys
import time
from pathlib import Path

from results_io import write_json

RESULTS = Path(__file__).resolve().parent / "results" / "cli.json"
RUNS = 5
ENTRY = Path(sys.executable).with_name("activenav")  # the console script, as a user runs it
CLI = [str(ENTRY)] if ENTRY.exists() else [sys.executable, "-m", "activenav.app.cli"]
CASES = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "reference: old parser (imports occant_train)": [sys.executable, "-c", "import activenav.app.cli, activenav.learn.occant_train"],
    "activenav --help": [*CLI, "--help"],
    "activenav run --help": [*CLI, "run", "--help"],
    "run --scenes /nonexistent": [*CLI, "run", "--episode", "99999999", "--scenes", "/nonexistent"],
    "run --planner astar": [*CLI, "run", "--episode", "0", "--planner", "astar"],
    "run --episode 99999999 (loads the runner)": [*CLI, "run", "--episode", "99999999"],
}
TARGET_S = 0.5


def wall_s(argv: list[str]) -> tuple[float, int]:
    """(median wall seconds over RUNS fresh processes, exit status of the last)."""
    times, code = [], 0
    for _ in range(RUNS):
        t = time.perf_counter()
        code = subprocess.run(argv, capture_output=True, timeout=120).returncode
        times.append(time.perf_counter() - t)
    return statistics.median(times), code


def test_cli_answers_at_once():
    rows = {name: wall_s(argv) for name, argv in CASES.items()}
    base = rows["python -c pass"][0]
    print(f"\nCLI wall time, median of {RUNS} fresh processes (target {TARGET_S} s):")
    for name, (seconds, code) in rows.items():
        print(f"  {name:<46} {seconds:6.3f} s  (+{seconds - base:.3f} over python -c pass, exit {code})")
    write_json(RESULTS, {"runs": RUNS, "target_s": TARGET_S,
                         "cases": {name: {"median_s": s, "exit": c} for name, (s, c) in rows.items()}})
    assert rows["activenav --help"][1] == 0 and rows["run --scenes /nonexistent"][1] == 2
