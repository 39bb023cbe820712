"""Paired-difference report: numbers checked by hand, pairing by episode, the command's errors; recipes
compared over trainings (the two-level bootstrap by hand)."""

import argparse
import json

import numpy as np
import pytest

from activenav.app.paired import explored_at, paired_difference, paired_table
from activenav.app.report import BootstrapConfig
from activenav.app.report_command import report_command
from activenav.app.trainings import hierarchical_difference, trainings_table
from activenav.errors import InputError

RUN = {"source": "procedural", "split": None, "goals": 3, "seed": 0, "max_steps": 500}


def rec(index, planner, camera, spl, success=1.0, collisions=0, walked_m=10.0, curve=(0.0, 1.0), run=RUN, goals=3):
    return {"episode_index": index, "planner": planner, "camera": camera, "num_goals": goals, "success": success,
            "progress": 1.0, "spl": spl, "ppl": spl, "steps": 100, "walked_m": walked_m, "collisions": collisions,
            "max_steps": 500, "found_steps": [10, 20, 30], "explored_curve_m2": list(curve), "run": run}


def test_difference_is_per_episode_and_only_on_shared_episodes():
    method = {i: rec(i, "fbe", "expo", spl) for i, spl in enumerate([0.9, 0.5, 0.7])}
    reference = {i: rec(i, "fbe", "fixed", spl) for i, spl in zip([0, 1, 7], [0.6, 0.5, 0.1])}
    n, diff = paired_difference(method, reference, "spl")
    assert n == 2  # episodes 0 and 1 only; episode 7 has no partner, 2 has none either
    assert diff["mean"] == pytest.approx(((0.9 - 0.6) + (0.5 - 0.5)) / 2)
    assert diff["low"] == pytest.approx(0.0) and diff["high"] == pytest.approx(0.3)  # the two possible extremes
    assert paired_difference(method, {9: rec(9, "fbe", "fixed", 0.1)}, "spl") is None


def test_a_constant_gain_has_a_zero_width_interval_whatever_the_episode_spread():
    spls = [0.1, 0.9, 0.4, 0.6, 0.2, 0.8]
    method = {i: rec(i, "fbe", "expo", v + 0.05) for i, v in enumerate(spls)}
    reference = {i: rec(i, "fbe", "fixed", v) for i, v in enumerate(spls)}
    _, diff = paired_difference(method, reference, "spl", BootstrapConfig(resamples=500))
    assert diff["mean"] == pytest.approx(0.05) and diff["low"] == pytest.approx(0.05)
    assert diff["high"] == pytest.approx(0.05)  # unpaired intervals of the two means would overlap widely


def test_explored_at_holds_the_final_area():
    r = rec(0, "fbe", "fixed", 1.0, curve=[0.0, 2.0, 5.0])
    assert explored_at(r, 1) == 2.0 and explored_at(r, 50) == 5.0


def test_table_rows_and_references():
    records = [rec(0, "fbe", "fixed", 0.6, collisions=2), rec(1, "fbe", "fixed", 0.4, walked_m=20.0),
               rec(0, "fbe", "expo", 0.8), rec(1, "fbe", "expo", 0.6), rec(0, "occant", "expo", 0.7)]
    by_camera = paired_table(records)
    row = next(line for line in by_camera.splitlines() if line.startswith("| fbe+expo"))
    assert "| 2 | 100.0 | 70.0 | +0.0 [+0.0, +0.0] (n=2) | +20.0 [+20.0, +20.0] (n=2) |" in row
    fixed = next(line for line in by_camera.splitlines() if line.startswith("| fbe+fixed"))
    assert "| 1.00 | 15.0 | 1.0 / 1.0 |" in fixed  # collisions 2 + 0, walked 10 + 20, explored final 1.0
    occ = next(line for line in by_camera.splitlines() if line.startswith("| occant+expo"))
    assert "—" in occ  # no occant+fixed to compare with
    by_planner = paired_table(records, against="planner")
    occ = next(line for line in by_planner.splitlines() if line.startswith("| occant+expo"))
    assert "-10.0 [-10.0, -10.0] (n=1)" in occ


def _args(run_dir, **kw):
    dirs = run_dir if isinstance(run_dir, list) else [run_dir]
    return argparse.Namespace(run_dir=dirs, against=kw.get("against", "camera"), reference_camera="fixed",
                              reference_planner="fbe", seed=0, out=kw.get("out"))


def test_report_command_writes_the_table_and_refuses_mixed_runs(tmp_path, capsys):
    (tmp_path / "fbe-fixed.jsonl").write_text(json.dumps(rec(0, "fbe", "fixed", 0.5)) + "\n")
    (tmp_path / "fbe-expo.jsonl").write_text(json.dumps(rec(0, "fbe", "expo", 0.7)) + "\n" + '{"episode_ind')
    assert report_command(_args(tmp_path)) == 0  # the torn last line is ignored
    assert "+20.0 [+20.0, +20.0] (n=1)" in (tmp_path / "paired_camera.md").read_text()
    other = dict(RUN, seed=1)
    (tmp_path / "fbe-naive.jsonl").write_text(json.dumps(rec(0, "fbe", "naive", 0.7, run=other)) + "\n")
    with pytest.raises(InputError, match="other settings"):
        report_command(_args(tmp_path))
    (tmp_path / "fbe-naive.jsonl").write_text('{"episode_index": 0, "planner": "fbe"}\n')
    with pytest.raises(InputError, match="fbe-naive.jsonl: line 1 is not a result record"):
        report_command(_args(tmp_path))
    with pytest.raises(InputError, match="fbe-naive.jsonl: not a folder of eval results"):
        report_command(_args(tmp_path / "fbe-naive.jsonl"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no <planner>-<camera>.jsonl"):
        report_command(_args(tmp_path / "empty"))


def test_report_merges_folders_of_several_m_on_into_table_d(tmp_path, capsys):
    three, one = tmp_path / "3on", tmp_path / "1on"
    three.mkdir(), one.mkdir()
    run1 = dict(RUN, goals=1)
    (three / "fbe-fixed.jsonl").write_text(json.dumps(rec(0, "fbe", "fixed", 0.5)) + "\n")
    (three / "fbe-expo.jsonl").write_text(json.dumps(rec(0, "fbe", "expo", 0.6)) + "\n")
    (one / "fbe-fixed.jsonl").write_text(json.dumps(rec(0, "fbe", "fixed", 0.8, run=run1, goals=1)) + "\n")
    (one / "fbe-expo.jsonl").write_text(json.dumps(rec(0, "fbe", "expo", 0.5, run=run1, goals=1)) + "\n")
    out = tmp_path / "table.md"
    assert report_command(_args([three, one], out=out)) == 0
    text = out.read_text()
    assert "| Method | 1-ON Success" in text and "3-ON SPL" in text  # both m-ON in one Table D
    assert "**1-ON**" in text and "-30.0 [-30.0, -30.0] (n=1)" in text  # 0.5 - 0.8 on the 1-ON episode
    assert "**3-ON**" in text and "+10.0 [+10.0, +10.0] (n=1)" in text
    # the same method at the same m-ON in two folders is ambiguous
    (one / "fbe-expo.jsonl").write_text(json.dumps(rec(0, "fbe", "expo", 0.5)) + "\n")
    with pytest.raises(InputError, match="holds fbe\\+expo 3-ON results too"):
        report_command(_args([three, one], out=out))


def test_report_pairs_a_source_spelt_two_ways(tmp_path, capsys, monkeypatch):
    """Records of one plan folder named ../plans and by its resolved path pair (eval resumes
    across the two spellings); another folder does not."""
    (tmp_path / "plans").mkdir()
    (tmp_path / "other").mkdir()
    runs = tmp_path / "runs"
    runs.mkdir()
    monkeypatch.chdir(tmp_path / "other")
    relative, resolved = dict(RUN, source="../plans"), dict(RUN, source=str(tmp_path / "plans"))
    (runs / "fbe-fixed.jsonl").write_text(json.dumps(rec(0, "fbe", "fixed", 0.5, run=relative)) + "\n"
                                          + json.dumps(rec(1, "fbe", "fixed", 0.5, run=resolved)) + "\n")
    (runs / "fbe-expo.jsonl").write_text(json.dumps(rec(0, "fbe", "expo", 0.7, run=resolved)) + "\n")
    assert report_command(_args(runs)) == 0
    assert "+20.0 [+20.0, +20.0] (n=1)" in (runs / "paired_camera.md").read_text()
    (runs / "fbe-naive.jsonl").write_text(json.dumps(rec(0, "fbe", "naive", 0.7,
                                                         run=dict(RUN, source=str(tmp_path / "other")))) + "\n")
    with pytest.raises(InputError, match="other settings"):
        report_command(_args(runs))


def test_report_against_run_pairs_the_same_method_across_folders(tmp_path, capsys):
    """Two models of one agent evaluated into two folders: each method of the second folder is
    paired with itself in the first, not with another method there."""
    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir(), new.mkdir()

    def write(folder, planner, camera, spls):
        (folder / f"{planner}-{camera}.jsonl").write_text(
            "".join(json.dumps(rec(i, planner, camera, v)) + "\n" for i, v in enumerate(spls)))

    write(old, "ddppo", "fixed", [0.2, 0.4])
    write(old, "multion", "fixed", [0.9, 0.9])
    write(new, "ddppo", "fixed", [0.5, 0.7, 0.9])
    write(new, "ddppo", "naive", [0.1])
    out = tmp_path / "runs.md"
    assert report_command(_args([old, new], against="run", out=out)) == 0
    lines = out.read_text().splitlines()

    def row(label):
        return next(line for line in lines if line.startswith(f"| {label}"))

    assert "| 2 | 100.0 | 30.0 | — | — |" in row(f"ddppo+fixed ({old})")
    # paired on episodes 0 and 1 with old ddppo+fixed (0.2, 0.4), not with multion+fixed (0.9)
    assert "| 3 | 100.0 | 70.0 | +0.0 [+0.0, +0.0] (n=2) | +30.0 [+30.0, +30.0] (n=2) |" in row(f"ddppo+fixed ({new})")
    assert "| 1 | 100.0 | 10.0 | — | — |" in row(f"ddppo+naive ({new}, not in first)")
    with pytest.raises(InputError, match="holds ddppo\\+fixed 3-ON results too"):
        report_command(_args([old, new], out=out))  # --against camera: one method in two folders is ambiguous
    (new / "ddppo-fixed-copy.jsonl").write_text((new / "ddppo-fixed.jsonl").read_text())
    with pytest.raises(InputError, match="holds ddppo\\+fixed 3-ON results too"):
        report_command(_args([old, new], against="run", out=out))  # one folder holds it twice
    with pytest.raises(InputError, match="give two or more folders"):
        report_command(_args([old], against="run", out=out))
    for against in ("run", "camera"):  # a folder twice would pair with itself / count its episodes twice
        with pytest.raises(InputError, match="again: give each folder once"):
            report_command(_args([old, tmp_path / "new" / ".." / "old"], against=against, out=out))
    (new / "ddppo-fixed-copy.jsonl").unlink()
    (new / "ddppo-fixed.jsonl").unlink()
    with pytest.raises(InputError, match="nothing to pair"):
        report_command(_args([old, new], against="run", out=out))  # ddppo+naive is not in the first


def test_without_training_spread_the_interval_is_the_episode_one():
    """Identical trainings: resampling them changes nothing, and a constant per-episode gain has a
    zero-width interval whatever the spread of the episodes."""
    episodes = np.array([0.1, 0.9, 0.4, 0.6, 0.2])
    a, b = np.stack([episodes + 0.1] * 3), np.stack([episodes] * 2)
    est = hierarchical_difference(a, b, BootstrapConfig(resamples=500))
    assert est["mean"] == pytest.approx(0.1) and est["low"] == pytest.approx(0.1) and est["high"] == pytest.approx(0.1)


def test_the_interval_spans_the_luck_of_the_trainings_drawn():
    """Recipe A's two trainings score 0.2 and 0.6 on every episode, B's two 0.4: no episode spread,
    so the interval is the trainings' alone. A resample draws A's pair with replacement: mean 0.2
    (1/4), 0.4 (1/2) or 0.6 (1/4), so the difference is -0.2, 0 or +0.2 and the 2.5% and 97.5%
    quantiles are the extremes; resampling only episodes would give [0, 0]."""
    a = np.array([[0.2] * 6, [0.6] * 6])
    b = np.full((2, 6), 0.4)
    est = hierarchical_difference(a, b, BootstrapConfig(resamples=4000))
    assert est["mean"] == pytest.approx(0.0)
    assert est["low"] == pytest.approx(-0.2) and est["high"] == pytest.approx(0.2)
    with pytest.raises(ValueError, match="same episodes"):
        hierarchical_difference(a, b[:, :5])


def _training(label, planner, camera, spls):
    return label, {i: rec(i, planner, camera, v) for i, v in enumerate(spls)}


def test_table_rows_by_hand():
    recipe = [_training("a1", "ddppo", "joint", [0.2, 0.2, 0.2]), _training("a2", "ddppo", "joint", [0.6, 0.6, 0.6])]
    reference = [_training("b1", "ddppo", "fixed", [0.4, 0.4, 0.4, 0.9]), _training("b2", "ddppo", "fixed", [0.4, 0.4, 0.4])]
    text = trainings_table(recipe, reference, 3, BootstrapConfig(resamples=2000))
    lines = text.splitlines()
    assert "on the 3 episodes all of them ran" in lines[0]  # b1's episode 3 has no partner elsewhere
    assert "| a1 (ddppo+joint) | 100.0 | 20.0 | -20.0 [-20.0, -20.0] |" in lines
    assert "| a2 (ddppo+joint) | 100.0 | 60.0 | +20.0 [+20.0, +20.0] |" in lines
    # mean 40.0; SD of the trainings' means 0.2 and 0.6: sqrt(2 * 0.2**2 / 1) = 0.283
    assert "| ddppo+joint (recipe) | 2 | 100.0 (0.0) | 40.0 (28.3) |" in lines
    assert "| ddppo+fixed (reference) | 2 | 100.0 (0.0) | 40.0 (0.0) |" in lines
    assert "| SPL | +0.0 | [+0.0, +0.0] | **[-20.0, +20.0]** |" in lines
    with pytest.raises(ValueError, match="two or more trainings"):
        trainings_table(recipe[:1], reference, 3)


def _trainings_args(run_dirs, reference_runs, out):
    return argparse.Namespace(run_dir=run_dirs, reference_runs=reference_runs, against="trainings",
                              reference_camera="fixed", reference_planner="fbe", seed=0, out=out)


def _folder(tmp_path, name, planner, camera, spls, sha):
    folder = tmp_path / name
    folder.mkdir()
    models = {"nav_checkpoint": f"{name}.pt", "nav_sha256": sha}
    (folder / f"{planner}-{camera}.jsonl").write_text(
        "".join(json.dumps(dict(rec(i, planner, camera, v), models=models)) + "\n" for i, v in enumerate(spls)))
    return folder


def test_report_command_compares_recipes_and_refuses_what_is_not_two_sets_of_trainings(tmp_path, capsys):
    a = [_folder(tmp_path, f"a{k}", "ddppo", "joint", [v] * 4, f"a{k}") for k, v in ((1, 0.3), (2, 0.5))]
    b = [_folder(tmp_path, f"b{k}", "ddppo", "fixed", [0.4] * 4, f"b{k}") for k in (1, 2)]
    out = tmp_path / "recipes.md"
    assert report_command(_trainings_args(a, b, out)) == 0
    assert "| SPL | +0.0 | [+0.0, +0.0] | **[-10.0, +10.0]** |" in out.read_text()
    with pytest.raises(InputError, match="two or more trainings each"):
        report_command(_trainings_args(a[:1], b, out))
    with pytest.raises(InputError, match="give both"):
        report_command(_trainings_args(a, [], out))
    same = _folder(tmp_path, "same", "ddppo", "joint", [0.9] * 4, "a1")
    with pytest.raises(InputError, match="same: ran the same model files as .*a1"):
        report_command(_trainings_args([a[0], same], b, out))
    other = _folder(tmp_path, "other", "ddppo", "naive", [0.9] * 4, "o")
    with pytest.raises(InputError, match="holds ddppo\\+naive, the other trainings of its recipe ddppo\\+joint"):
        report_command(_trainings_args([a[0], other], b, out))
    (a[1] / "ddppo-fixed.jsonl").write_text((b[0] / "ddppo-fixed.jsonl").read_text())
    with pytest.raises(InputError, match="a2: holds ddppo\\+fixed and ddppo\\+joint: a training's folder holds one method"):
        report_command(_trainings_args(a, b, out))
    with pytest.raises(InputError, match="reference recipe of --against trainings"):
        report_command(argparse.Namespace(**dict(vars(_trainings_args(a, b, out)), against="camera")))
    # folders with no model files (a rule camera) cannot be told apart: one m-ON each is still refused
    rules = []
    for k, m in ((1, 1), (2, 3)):
        rule = tmp_path / f"rule{k}"
        rule.mkdir()
        (rule / "ddppo-naive.jsonl").write_text("".join(json.dumps(rec(i, "ddppo", "naive", 0.2, goals=m)) + "\n"
                                                        for i in range(4)))
        rules.append(rule)
    with pytest.raises(InputError, match="rule2: ran the same model files as .*rule1"):
        report_command(_trainings_args(rules, b, out))


def test_a_trainings_folders_of_other_m_on_are_one_training(tmp_path):
    """eval writes one folder per m-ON: a training's 1-ON and 3-ON folders (the same model files)
    are one training, so the report gives each m-ON the table the folders of that m-ON alone give;
    the same model files twice at one m-ON, or in both recipes, are refused."""
    def folders(name, camera, spl, sha):
        made = []
        for m in (1, 3):
            folder = tmp_path / f"{name}-{m}on"
            folder.mkdir()
            models = {"nav_checkpoint": f"{name}.pt", "nav_sha256": sha}
            (folder / f"ddppo-{camera}.jsonl").write_text("".join(
                json.dumps(dict(rec(i, "ddppo", camera, spl + 0.1 * m, goals=m), models=models)) + "\n" for i in range(4)))
            made.append(folder)
        return made

    a = [folders(f"a{k}", "joint", v, f"a{k}") for k, v in ((1, 0.3), (2, 0.5))]
    b = [folders(f"b{k}", "fixed", 0.4, f"b{k}") for k in (1, 2)]
    together = tmp_path / "together.md"
    assert report_command(_trainings_args([f for t in a for f in t], [f for t in b for f in t], together)) == 0
    text = together.read_text()
    for k, m in enumerate((1, 3)):
        alone = tmp_path / f"{m}on.md"
        assert report_command(_trainings_args([t[k] for t in a], [t[k] for t in b], alone)) == 0
        table = alone.read_text().split("## A recipe against a reference recipe, over trainings\n\n")[1]
        assert table.split("\n\nValues in percent")[0] in text
    # trainings 0.3/0.5 (+0.1 m) against 0.4: mean 0, trainings-only spread +-10 at both m-ON
    assert text.count("| SPL | +0.0 | [+0.0, +0.0] | **[-10.0, +10.0]** |") == 2
    with pytest.raises(InputError, match="a1-1on-again: ran the same model files as .*a1-1on"):
        again = tmp_path / "a1-1on-again"
        again.mkdir()
        (again / "ddppo-joint.jsonl").write_text((a[0][0] / "ddppo-joint.jsonl").read_text())
        report_command(_trainings_args([*a[0], again, *a[1]], [f for t in b for f in t], together))
    twin = tmp_path / "twin"
    twin.mkdir()
    (twin / "ddppo-joint.jsonl").write_text((a[0][0] / "ddppo-joint.jsonl").read_text())
    with pytest.raises(InputError, match="twin: ran the same model files as .*a1-1on"):
        report_command(_trainings_args([*a[0], *a[1]], [twin, *b[1]], together))
