"""Quality benchmark: rank the planners and cameras on the multi-room house benchmark, with paired
intervals narrow enough to separate a 5-point SPL difference.

Default (about 20-25 min on 2 idle cores): EPISODES (300) seeded 3-ON episodes of `house:val` (the
benchmark's val split; never test) for FBE with the fixed, naive, look-ahead, shipped EXPO and 4
fixed cameras, and the OccAnt (learned), OccAnt-GT and oracle planners with the fixed camera,
every method on the same episodes. ACTIVENAV_FULL=1 is the paper-size run: every planner x camera
(expo-sample and random left out) at 1-, 2- and 3-ON, EPISODES each (several hours). Each
(m, method) runs `activenav eval` into benchmarks/results/quality/house-val-<m>on/ (resumable: a
rerun reuses finished episodes). Printed, and written with ACTIVENAV_RECORD=1 to
benchmarks/results/quality.md and quality.json: the methods ranked by SPL with 95% intervals, and
the paired differences (per episode, bootstrap 95% interval) against the fixed camera with the
same planner and against FBE with the same camera.

Asserts: every record's Success, Progress and SPL recomputed from its raw fields (goals found,
geodesic, walked path) by DESIGN.md section 4's formulas; every method ran the same episodes; the
oracle, planning on the true map, fails in at most 3% of the episodes and beats FBE (interval
above zero); and every paired SPL interval is at most +-5 points wide about its mean: what makes
the ranking meaningful (a 5-point difference is then told apart from none). Which camera or
planner wins is the measurement, not an assertion: docs/results.md discusses it.
"""

import json
import os
from pathlib import Path

from activenav import registry
from activenav.app.cli import main
from activenav.app.paired import by_method_and_m, paired_difference
from activenav.app.report import BootstrapConfig, summarise
from results_io import record_text

RESULTS = Path(__file__).parent / "results"
FULL = os.environ.get("ACTIVENAV_FULL") == "1"
EPISODES = int(os.environ.get("ACTIVENAV_QUALITY_EPISODES", "300"))
GOALS = (1, 2, 3) if FULL else (3,)
if FULL:
    METHODS = [(p, c) for p in registry.PLANNERS for c in registry.CAMERAS if c not in ("expo-sample", "random")]
else:
    METHODS = [("fbe", c) for c in ("fixed", "naive", "lookahead", "expo", "multi-fixed")] + \
              [(p, "fixed") for p in ("occant", "occant-gt", "oracle")]
RESOLUTION_SPL = 5.0
"""Largest half-width (SPL points) a paired interval may have: the difference the ranking resolves."""


def _read_jsonl(path: Path) -> list[dict]:
    rows = []
    for line in path.read_text().splitlines():
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:  # a line cut short by a kill
                continue
    return rows


def _pct(estimate: dict) -> str:
    return f"{100 * estimate['mean']:+.1f} [{100 * estimate['low']:+.1f}, {100 * estimate['high']:+.1f}]"


def _tables(records: list[dict]) -> tuple[str, list[dict]]:
    """The ranking and paired-difference tables as markdown, and the paired rows."""
    summary = summarise(records, BootstrapConfig(seed=0))
    grouped = by_method_and_m(records)
    lines, paired = [], []
    for m in GOALS:
        rows = sorted(((method, by_m[m]) for method, by_m in summary.items() if m in by_m),
                      key=lambda item: -item[1]["spl"]["mean"])
        lines += [f"**{m}-ON**, ranked by SPL ({EPISODES} episodes each; values in percent, [95% interval])", "",
                  "| rank | method | Success | SPL | SPL − fixed camera | SPL − FBE |", "|---:|---|---:|---:|---:|---:|"]
        for rank, (method, row) in enumerate(rows, 1):
            planner, camera = method.split("+", 1)
            cells = []
            for against, ref in (("camera", f"{planner}+fixed"), ("planner", f"fbe+{camera}")):
                pair = None if ref == method or (ref, m) not in grouped else \
                    paired_difference(grouped[(method, m)], grouped[(ref, m)], "spl", BootstrapConfig(seed=0))
                cells.append("—" if pair is None else _pct(pair[1]))
                if pair is not None:
                    paired.append({"m": m, "method": method, "against": ref, "episodes": pair[0], **pair[1]})
            succ, spl = row["success"], row["spl"]
            lines.append(f"| {rank} | {method} | {100 * succ['mean']:.1f} | {100 * spl['mean']:.1f} "
                         f"[{100 * spl['low']:.1f}, {100 * spl['high']:.1f}] | {cells[0]} | {cells[1]} |")
        lines.append("")
    return "\n".join(lines), paired


def test_quality_ranking():
    workers = str(min(2, os.cpu_count() or 1))
    records = []
    for m in GOALS:
        out = RESULTS / "quality" / f"house-val-{m}on"
        for planner, camera in METHODS:
            argv = ["eval", "--planner", planner, "--camera", camera, "--scenes", "house:val", "--episodes",
                    str(EPISODES), "--goals", str(m), "--workers", workers, "--out", str(out)]
            assert main(argv) == 0
        records += [r for path in sorted(out.glob("*.jsonl")) for r in _read_jsonl(path)
                    if (r["planner"], r["camera"]) in METHODS]
    tables, paired = _tables(records)
    print("\n" + tables)
    text = (f"# Quality benchmark: planners and cameras ranked on the multi-room houses (val)\n\n"
            f"{EPISODES} seeded episodes per method and m-ON on `house:val`, max 500 steps, seed 0; paired "
            f"differences per episode. Made by `ACTIVENAV_RECORD=1 pytest benchmarks/bench_quality.py -s`"
            f"{' with ACTIVENAV_FULL=1' if FULL else ''}.\n\n{tables}")
    record_text(RESULTS / "quality.md", text)
    record_text(RESULTS / "quality.json", json.dumps({"episodes": EPISODES, "scenes": "house:val", "paired_spl": paired},
                                                     indent=2) + "\n")
    for r in records:
        _check_metrics(r)
    episodes = {}
    for r in records:
        episodes.setdefault((r["planner"], r["camera"]), set()).add((r["num_goals"], r["episode_id"]))
    assert len(episodes) == len(METHODS) and len({frozenset(v) for v in episodes.values()}) == 1, \
        "every method must run the same episodes"
    oracle = [r for r in records if r["planner"] == "oracle"]
    failed = [r["episode_id"] for r in oracle if r["success"] < 1.0]
    assert oracle and len(failed) <= max(1, int(0.03 * len(oracle))), f"the oracle plans on the true map: {failed}"
    for row in paired:
        if row["method"].startswith("oracle+") and row["against"].startswith("fbe+"):
            assert row["low"] > 0, f"the oracle must beat FBE: {row}"
    wide = [row for row in paired if 100 * max(row["high"] - row["mean"], row["mean"] - row["low"]) > RESOLUTION_SPL]
    assert not wide, f"paired intervals wider than +-{RESOLUTION_SPL} SPL points: {wide}"


def _check_metrics(r: dict) -> None:
    """Success, Progress and SPL of one record from its raw fields (DESIGN.md section 4)."""
    m, k = r["num_goals"], r["goals_found"]
    assert 0 <= k <= m and r["progress"] == k / m, r
    assert r["success"] == (1.0 if k == m else 0.0), r
    assert r["path_length_m"] >= 0.0 and r["geodesic_distance_m"] > 0.0, r
    d, walked = r["geodesic_distance_m"], r["path_length_m"]
    assert abs(r["spl"] - r["success"] * d / max(d, walked)) < 1e-9, r
    assert 0.0 <= r["ppl"] <= r["progress"] and (k > 0 or r["ppl"] == 0.0), r
    assert len(r["found_steps"]) == k and r["found_steps"] == sorted(r["found_steps"]), r
    assert all(0 <= s <= r["steps"] <= r["max_steps"] for s in r["found_steps"]) and r["steps"] <= r["max_steps"], r
    assert abs(r["path_length_m"] - r["walked_m"]) < 1e-3, r
