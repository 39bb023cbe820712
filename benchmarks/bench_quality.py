"""Quality benchmark: every planner x camera combination on a fixed, seeded set of 1/2/3-ON
episodes, printed in the supplement's Table D layout.

Small by default (2 procedural + 2 LIFULL-test episodes per m-ON, when ../shared is there), about
10-20 minutes on 2 cores; ACTIVENAV_FULL=1 runs 20 + 20 per m-ON. Each (source, m) runs
`activenav eval --compare` into benchmarks/results/quality/<source>-<m>on/ (resumable: a rerun
reuses finished episodes), then all records are merged into one table written to
benchmarks/results/quality.md and quality.json (with ACTIVENAV_RECORD=1, benchmarks/results_io.py).

What it asserts is what a table of this size can show: every record's Success, Progress and SPL
recomputed from its raw fields (goals found, geodesic, walked path) by DESIGN.md section 4's
formulas; every method ran the same episodes; the oracle, planning on the true map, fails in at
most 3% of the distinct episodes, at least one allowed (DESIGN.md's target is >= 97%; 99-100% at
500 steps on the benchmarks, docs/scenes.md). With 2
episodes per cell no ranking between methods is asserted: docs/results.md does that, with intervals.
"""

import json
import os
from pathlib import Path

from activenav import registry
from activenav.cli import main
from results_io import record_text
from activenav.report import BootstrapConfig, summarise, table_d
from activenav.sim.scenes import default_lifull_root

RESULTS = Path(__file__).parent / "results"
PLANNERS = tuple(p for p in registry.PLANNERS if p != "occant-gt")  # its rows cost much; the house tables have them
CAMERAS = tuple(c for c in registry.CAMERAS if c != "expo-sample")
FULL = os.environ.get("ACTIVENAV_FULL") == "1"
EPISODES = 20 if FULL else 2


def _sources():
    yield "procedural", []
    lifull = default_lifull_root()
    if lifull is not None:
        yield "lifull-test", ["--scenes", str(lifull), "--split", "test"]


def _read_jsonl(path: Path) -> list[dict]:
    rows = []
    for line in path.read_text().splitlines():
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:  # a line cut short by a kill
                continue
    return rows


def test_quality_table_d():
    workers = str(min(2, os.cpu_count() or 1))
    records = []
    for source, scene_args in _sources():
        for m in (1, 2, 3):
            out = RESULTS / "quality" / f"{source}-{m}on"
            argv = ["eval", "--compare", "--planner", *PLANNERS, "--camera", *CAMERAS, "--episodes", str(EPISODES),
                    "--goals", str(m), "--workers", workers, "--out", str(out), *scene_args]
            assert main(argv) == 0
            records += [dict(r, source=source) for r in _read_jsonl_dir(out)]
    summary = summarise(records, BootstrapConfig(seed=0))
    table = table_d(summary)
    print("\n" + table)
    sources = ", ".join(s for s, _ in _sources())
    text = (f"# Quality benchmark (Table D layout)\n\n{EPISODES} episodes per source and m-ON; sources: {sources}; "
            f"max 500 steps, seed 0. Made by `pytest benchmarks/bench_quality.py -s`"
            f"{' with ACTIVENAV_FULL=1' if FULL else ''}.\n\n{table}\n")
    record_text(RESULTS / "quality.md", text)
    record_text(RESULTS / "quality.json", json.dumps({"episodes_per_cell": EPISODES, "summary": {
        method: {f"{m}-ON": row for m, row in by_m.items()} for method, by_m in summary.items()}}, indent=2) + "\n")
    for r in records:
        _check_metrics(r)
    episodes = {}
    for r in records:
        episodes.setdefault((r["planner"], r["camera"]), set()).add((r["source"], r["num_goals"], r["episode_id"]))
    assert len({frozenset(v) for v in episodes.values()}) == 1, "every method must run the same episodes"
    oracle = [r for r in records if r["planner"] == "oracle"]
    distinct = {(r["source"], r["num_goals"], r["episode_id"]) for r in oracle}
    failed = {(r["source"], r["num_goals"], r["episode_id"]) for r in oracle if r["success"] < 1.0}
    assert oracle and len(failed) <= max(1, int(0.03 * len(distinct))), f"the oracle plans on the true map: {failed}"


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


def _read_jsonl_dir(out: Path) -> list[dict]:
    rows = []
    for path in sorted(out.glob("*.jsonl")):
        rows += _read_jsonl(path)
    return rows

