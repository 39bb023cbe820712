"""Evaluation bookkeeping and reports: the JSONL log, bootstrap intervals, tables, budget curves."""

import json
import math

import numpy as np
import pytest

from activenav.app.evaluation import EpisodeRunner, EvalJob, EvalSetup
from activenav.app.report import (
    BootstrapConfig,
    bootstrap_mean,
    mean_explored_curve,
    success_at_budgets,
    summarise,
    table_d,
    write_figures,
)
from activenav.app.result_log import ResultLog
from activenav.errors import InputError
from activenav.io.atomic import write_text
from activenav.suite import SuiteSpec

RUN = {"source": "procedural", "split": None, "goals": 3, "seed": 0, "max_steps": 500}


def record(index, planner="oracle", camera="fixed", num_goals=3, found_steps=(), max_steps=500, curve=(1.0,), **kw):
    found = len(found_steps)
    base = {"episode_index": index, "episode_id": str(index), "planner": planner, "camera": camera,
            "num_goals": num_goals, "success": float(found == num_goals), "progress": found / num_goals,
            "spl": 0.5 * (found == num_goals), "ppl": 0.5 * found / num_goals, "found_steps": list(found_steps),
            "max_steps": max_steps, "explored_curve_m2": list(curve), "steps": 100, "walked_m": 10.0,
            "collisions": 0, "run": RUN}
    base.update(kw)
    return base


# ---------------------------------------------------------------- JSONL log
def test_log_round_trip_and_resume(tmp_path):
    path = tmp_path / "oracle-fixed.jsonl"
    log = ResultLog(path)
    assert log.open(RUN) == {}
    log.append(record(0))
    log.append(record(3))
    log.close()
    lines = path.read_bytes().split(b"\n")
    assert len(lines) == 3 and lines[-1] == b""  # two full lines, each newline-terminated
    again = ResultLog(path)
    assert sorted(again.open(RUN)) == [0, 3]
    again.close()


def test_torn_last_line_is_ignored_and_cut_before_appending(tmp_path):
    path = tmp_path / "m.jsonl"
    full = json.dumps(record(0)) + "\n"
    torn = json.dumps(record(1))[:40]  # what a kill in the middle of a write could leave
    path.write_text(full + torn)
    log = ResultLog(path)
    assert sorted(log.open(RUN)) == [0]
    log.append(record(1))
    log.close()
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert [r["episode_index"] for r in lines] == [0, 1]


def test_duplicate_lines_keep_the_first(tmp_path):
    path = tmp_path / "m.jsonl"
    path.write_text(json.dumps(record(2, steps=10)) + "\n" + json.dumps(record(2, steps=99)) + "\n")
    log = ResultLog(path)
    assert log.open(RUN)[2]["steps"] == 10
    log.close()


def test_other_settings_or_garbage_are_refused(tmp_path):
    path = tmp_path / "m.jsonl"
    path.write_text(json.dumps(record(0, run={**RUN, "max_steps": 100})) + "\n")
    with pytest.raises(InputError, match="other settings"):
        ResultLog(path).open(RUN)
    path.write_text("not json\n" + json.dumps(record(0)) + "\n")
    with pytest.raises(InputError, match="line 1"):
        ResultLog(path).open(RUN)


def test_a_source_named_by_another_path_to_the_same_folder_resumes(tmp_path, monkeypatch):
    """A plan folder given as a relative path once and as its resolved path the next time is the
    same source; another folder is not."""
    (tmp_path / "plans").mkdir()
    (tmp_path / "other").mkdir()
    monkeypatch.chdir(tmp_path / "other")
    path = tmp_path / "m.jsonl"
    path.write_text(json.dumps(record(0, run={**RUN, "source": "../plans"})) + "\n")
    log = ResultLog(path)
    assert list(log.open({**RUN, "source": str(tmp_path / "plans")})) == [0]
    log.append(record(1, run={**RUN, "source": str(tmp_path / "plans")}))
    log.close()
    with pytest.raises(InputError, match="other settings"):
        ResultLog(path).open({**RUN, "source": str(tmp_path / "other")})
    with pytest.raises(InputError, match="other settings"):
        ResultLog(path).open({**RUN, "source": "../plans", "seed": 1})


def test_records_older_than_models_must_name_the_checkpoint(tmp_path):
    """Records written before eval kept model files by content carry --checkpoint in their
    settings: they resume only a run of that checkpoint. Newer records are told apart by their
    models' SHA-256, so the settings of every method stay the same and methods pair."""
    path = tmp_path / "m.jsonl"
    path.write_text(json.dumps(record(0, run={**RUN, "checkpoint": "a.pt"})) + "\n")
    assert list(ResultLog(path).open(RUN, {"expo_sha256": "x"}, "a.pt")) == [0]
    with pytest.raises(InputError, match="other settings"):
        ResultLog(path).open(RUN, {"expo_sha256": "x"}, "b.pt")
    path.write_text(json.dumps(record(0, models={"expo_sha256": "x"})) + "\n")
    assert list(ResultLog(path).open(RUN, {"expo_sha256": "x"}, "b.pt")) == [0]  # a copy of the same file
    with pytest.raises(InputError, match="other model files"):
        ResultLog(path).open(RUN, {"expo_sha256": "y"}, "b.pt")
    path.write_text(json.dumps(record(0, models={"nav_checkpoint": None, "nav_sha256": "x"})) + "\n")
    assert list(ResultLog(path).open(RUN, {"nav_checkpoint": "shipped.pt", "nav_sha256": "x"})) == [0]
    with pytest.raises(InputError, match="other model files"):
        ResultLog(path).open(RUN, {"nav_checkpoint": None, "nav_sha256": "y"})


def test_write_text_leaves_no_temporary(tmp_path):
    write_text(tmp_path / "a.md", "hello\n")
    assert [p.name for p in tmp_path.iterdir()] == ["a.md"]
    assert (tmp_path / "a.md").read_text() == "hello\n"


# ---------------------------------------------------------------- bootstrap
def test_bootstrap_of_a_constant_is_a_point():
    est = bootstrap_mean([0.25] * 17)
    assert est.mean == est.low == est.high == pytest.approx(0.25)


def test_bootstrap_matches_the_normal_approximation_of_a_proportion():
    # 120 successes out of 200: the percentile interval of the mean is close to
    # p +- 1.96 sqrt(p (1 - p) / n) = 0.6 +- 0.0679 (the normal approximation, large n).
    values = [1.0] * 120 + [0.0] * 80
    est = bootstrap_mean(values, BootstrapConfig(resamples=4000, seed=3))
    half = 1.96 * math.sqrt(0.6 * 0.4 / 200)
    assert est.mean == pytest.approx(0.6)
    assert est.low == pytest.approx(0.6 - half, abs=0.012)
    assert est.high == pytest.approx(0.6 + half, abs=0.012)


def test_bootstrap_is_seeded_and_chunking_does_not_matter():
    values = np.random.default_rng(0).random(30)
    a = bootstrap_mean(values, BootstrapConfig(seed=5, chunk=2000))
    b = bootstrap_mean(values, BootstrapConfig(seed=5, chunk=7))
    assert a != bootstrap_mean(values, BootstrapConfig(seed=6))
    assert a.mean == b.mean and a.low == pytest.approx(b.low) and a.high == pytest.approx(b.high)


# ---------------------------------------------------------------- tables and curves
def test_summary_groups_by_method_and_m_and_table_d_layout():
    records = [record(0, num_goals=1, found_steps=(5,)), record(1, num_goals=1),
               record(2, num_goals=2, found_steps=(4, 9)),
               record(0, camera="heuristic", num_goals=1, found_steps=(3,))]
    summary = summarise(records)
    assert list(summary) == ["oracle+fixed", "oracle+heuristic"]
    assert summary["oracle+fixed"][1]["episodes"] == 2
    assert summary["oracle+fixed"][1]["success"]["mean"] == pytest.approx(0.5)
    assert summary["oracle+fixed"][2]["spl"]["mean"] == pytest.approx(0.5)
    table = table_d(summary).splitlines()
    assert table[0] == ("| Method | 1-ON Success | 1-ON Progress | 1-ON SPL | 1-ON PPL | "
                        "2-ON Success | 2-ON Progress | 2-ON SPL | 2-ON PPL |")
    assert table[2].startswith("| oracle+fixed | 50.0 [")
    assert table[3].split(" | ")[5:] == ["-"] * 3 + ["- |"]  # heuristic has no 2-ON episodes


def test_success_at_budgets_by_hand():
    records = [record(0, num_goals=2, found_steps=(50, 150)),   # done at 150
               record(1, num_goals=2, found_steps=(90,)),       # never done
               record(2, num_goals=1, found_steps=(300,)),      # done at 300
               record(3, num_goals=1, found_steps=(100,))]      # done at 100 (inclusive)
    budgets, rate = success_at_budgets(records, budgets=(100, 200, 300, 400, 600))
    assert budgets == [100, 200, 300, 400]  # 600 > max_steps 500 of the runs: unknown, dropped
    assert rate == [0.25, 0.5, 0.75, 0.75]


def test_mean_explored_curve_holds_final_area():
    curve = mean_explored_curve([record(0, curve=(1.0, 2.0, 4.0)), record(1, curve=(3.0,))])
    np.testing.assert_allclose(curve, [2.0, 2.5, 3.5])


def test_figures_are_written(tmp_path):
    records = [record(i, found_steps=(10, 20, 30 * i + 30), curve=np.linspace(0, 5, 40)) for i in range(3)]
    paths = write_figures(records, tmp_path)
    assert [p.name for p in paths] == ["explored_area.png", "success_vs_budget.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)


# ---------------------------------------------------------------- one episode
def test_episode_runner_is_deterministic_and_records_the_curves():
    setup = EvalSetup(SuiteSpec(num_goals=1, seed=0), max_steps=8, seed=0, checkpoint=None)
    runner = EpisodeRunner(setup)
    a = runner(EvalJob("oracle", "fixed", 2))
    b = runner(EvalJob("oracle", "fixed", 2))
    assert a == b
    assert a["episode_index"] == 2 and a["episode_id"] == "2" and a["num_goals"] == 1
    assert a["steps"] <= 8 and len(a["explored_curve_m2"]) == a["steps"] + 1
    assert a["run"] == setup.run_config() and a["run"]["max_steps"] == 8
    assert a["explored_curve_m2"] == sorted(a["explored_curve_m2"])  # explored area never shrinks
