"""The newcomer flow end to end (real processes) and bad input -> one line, exit != 0.

Oracle + fixed camera and short budgets keep the whole file fast; the flow is the same for every
planner and camera."""

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from activenav.app.cli import build_parser, main
from activenav.errors import InputError
from activenav.suite import EpisodeSuite, SuiteSpec
from activenav.task.dataset import save_dataset

FAST = ["--planner", "oracle", "--camera", "fixed"]
ENTRY = Path(sys.executable).with_name("activenav")  # the console script of a fresh install
RERUN = Path(sys.executable).with_name("rerun")


def command(*args) -> list[str]:
    prefix = [str(ENTRY)] if ENTRY.exists() else [sys.executable, "-m", "activenav.app.cli"]
    return prefix + [str(a) for a in args]


def headless_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONUNBUFFERED"] = "1"
    return env


def cli(*args, cwd, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run(command(*args), cwd=cwd, env=headless_env(), capture_output=True, text=True,
                          timeout=timeout)


def jsonl_indices(path: Path) -> list[int]:
    return [json.loads(line)["episode_index"] for line in path.read_text().splitlines()]


def test_run_episode_0_saves_a_valid_rrd(tmp_path):
    done = cli("run", "--episode", 0, *FAST, "--max-steps", 25, "--save", "x.rrd", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0].startswith("episode 0 on procedural:0: 3 goals")
    assert done.stdout.splitlines()[-1].startswith("result: success ")
    assert (tmp_path / "x.rrd").stat().st_size > 10_000
    rerun = str(RERUN) if RERUN.exists() else shutil.which("rerun")
    if rerun is not None:
        verify = subprocess.run([rerun, "rrd", "verify", str(tmp_path / "x.rrd")], capture_output=True, text=True,
                                timeout=120)
        assert verify.returncode == 0, verify.stderr


def test_eval_with_two_workers_writes_table_and_jsonl(tmp_path):
    done = cli("eval", "--episodes", 4, "--workers", 2, "--goals", 1, *FAST, "--max-steps", 15, "--out", "out",
               cwd=tmp_path, timeout=240)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "out"
    assert sorted(jsonl_indices(out / "oracle-fixed.jsonl")) == [0, 1, 2, 3]
    assert "| 1-ON | 4 |" in done.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["summary"]["oracle+fixed"]["1-ON"]["episodes"] == 4
    assert "| oracle+fixed |" in (out / "summary.md").read_text()
    assert (out / "explored_area.png").exists() and (out / "success_vs_budget.png").exists()
    # stderr is a pipe here, not a terminal: progress comes as lines (one per tenth: 1, 2, 3, 4 of 4)
    progress = [line for line in done.stderr.splitlines() if line.startswith("eval: ")]
    assert [line.split()[1] for line in progress] == ["1/4", "2/4", "3/4", "4/4"]


def test_compare_prints_table_d_and_one_jsonl_per_method(capsys, tmp_path):
    argv = ["eval", "--compare", "--planner", "oracle", "--camera", "fixed", "heuristic", "--episodes", "1",
            "--goals", "1", "--max-steps", "5", "--out", str(tmp_path)]
    assert main(argv) == 0
    table = capsys.readouterr().out
    assert "| Method | 1-ON Success | 1-ON Progress | 1-ON SPL | 1-ON PPL |" in table
    assert "| oracle+fixed |" in table and "| oracle+heuristic |" in table
    assert jsonl_indices(tmp_path / "oracle-fixed.jsonl") == jsonl_indices(tmp_path / "oracle-heuristic.jsonl") == [0]


def test_the_summary_covers_the_folders_methods_of_the_same_settings(capsys, tmp_path):
    """A second eval into the folder (another method) keeps the first one's rows in summary.md /
    .json at the call's episodes; a method run with other settings, or a file that is not results,
    stays out."""
    base = ["eval", "--goals", "1", "--max-steps", "5", "--out", str(tmp_path)]
    assert main([*base, "--planner", "oracle", "--camera", "fixed", "--episodes", "2"]) == 0
    assert main([*base, "--planner", "oracle", "--camera", "heuristic", "--episodes", "2", "--seed", "3",
                 "--out", str(tmp_path / "other")]) == 0
    shutil.copy(tmp_path / "other" / "oracle-heuristic.jsonl", tmp_path)  # seed 3: other episodes
    shutil.copy(tmp_path / "oracle-fixed.jsonl", tmp_path / "oracle-fixed-kept.jsonl")  # a method twice
    (tmp_path / "notes.jsonl").write_text("not results\n")
    (tmp_path / "folder.jsonl").mkdir()
    assert main([*base, "--planner", "oracle", "--camera", "random", "--episodes", "1"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["methods"] == ["oracle+random"]  # what this call evaluated
    assert list(summary["summary"]) == ["oracle+random", "oracle+fixed"]
    assert summary["summary"]["oracle+fixed"]["1-ON"]["episodes"] == 1  # the call's one index, counted once
    assert "| oracle+fixed |" in (tmp_path / "summary.md").read_text()
    capsys.readouterr()


def test_killed_eval_resumes_without_redoing_or_duplicating(tmp_path):
    args = ("eval", "--episodes", 4, "--goals", 1, *FAST, "--max-steps", 30, "--out", "out")
    log = tmp_path / "out" / "oracle-fixed.jsonl"
    proc = subprocess.Popen(command(*args), cwd=tmp_path, env=headless_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (log.exists() and log.read_bytes().count(b"\n") >= 1):
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    before = log.read_bytes()
    finished = before.count(b"\n")
    assert 1 <= finished < 4, "the run should have been killed midway"
    with open(log, "ab") as f:  # what a kill during a write could leave: a torn last line
        f.write(b'{"episode_index": 3, "episode_id": "3", "pla')
    done = cli(*args, cwd=tmp_path, timeout=240)
    assert done.returncode == 0, done.stderr
    assert f"{finished} already in out, {4 - finished} to run" in done.stdout
    after = log.read_bytes()
    assert after.startswith(before)  # finished episodes are kept byte for byte, not redone
    assert sorted(jsonl_indices(log)) == [0, 1, 2, 3]


# ---------------------------------------------------------------- bad input: one line, exit != 0
def one_line_error(capsys, argv) -> str:
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse
        code = exit_.code
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code not in (0, None), err
    assert len(lines) == 1, err
    assert lines[0].startswith("activenav"), err
    return lines[0]


@pytest.mark.parametrize("command_", ["run", "eval"])
def test_unknown_planner(capsys, command_):
    extra = ["--episode", "0"] if command_ == "run" else []
    assert "invalid choice: 'astar'" in one_line_error(capsys, [command_, *extra, "--planner", "astar"])


def test_missing_checkpoint(capsys, tmp_path):
    line = one_line_error(capsys, ["run", "--episode", "0", "--camera", "expo", "--checkpoint", str(tmp_path / "no.pt")])
    assert "no such checkpoint file" in line
    line = one_line_error(capsys, ["eval", "--episodes", "1", "--planner", "oracle", "--camera", "expo",
                                   "--checkpoint", str(tmp_path / "no.pt"), "--out", str(tmp_path / "o")])
    assert "no such checkpoint file" in line


def test_corrupt_checkpoint(capsys, tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"this is not a checkpoint")
    line = one_line_error(capsys, ["run", "--episode", "0", "--camera", "expo", "--checkpoint", str(bad)])
    assert line.startswith(f"activenav: error: {bad}: not a readable checkpoint")


@pytest.fixture(scope="module")
def missing_scene_dataset(tmp_path_factory):
    """Two episodes: the first on a procedural house, the second on a ROS map that is not there."""
    episode = EpisodeSuite(SuiteSpec(num_goals=1)).episode(0)
    lost = dataclasses.replace(episode, episode_id="1", scene_id="rosmap:nonexistent/office.yaml")
    path = tmp_path_factory.mktemp("data") / "missing.json.gz"
    save_dataset(path, [episode, lost])
    return path


def test_dataset_for_a_scene_that_is_not_there(capsys, missing_scene_dataset):
    line = one_line_error(capsys, ["run", "--episode", "1", "--dataset", str(missing_scene_dataset)])
    assert "nonexistent/office.yaml" in line


def test_worker_input_error_is_one_line(capsys, missing_scene_dataset, tmp_path):
    # the missing scene is met inside a worker process; its InputError must come back as one line
    line = one_line_error(capsys, ["eval", "--dataset", str(missing_scene_dataset), "--workers", "2", *FAST,
                                   "--max-steps", "5", "--out", str(tmp_path / "o")])
    assert "nonexistent/office.yaml" in line


def test_episode_out_of_range(capsys, missing_scene_dataset):
    line = one_line_error(capsys, ["run", "--episode", "7", "--dataset", str(missing_scene_dataset)])
    assert "7 is out of range: this source has 2 episodes" in line
    line = one_line_error(capsys, ["eval", "--episodes", "9", "--dataset", str(missing_scene_dataset)])
    assert "9 asked but this source has 2 episodes" in line


def test_several_methods_need_compare(capsys, tmp_path):
    line = one_line_error(capsys, ["eval", "--planner", "oracle", "--camera", "fixed", "heuristic",
                                   "--out", str(tmp_path / "o")])
    assert "--compare" in line


def test_viz_without_display_says_how_to_save(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    line = one_line_error(capsys, ["run", "--episode", "0", *FAST, "--max-steps", "3", "--viz"])
    assert "--save" in line


# ---------------------------------------------------------------- a parser that loads nothing heavy
HEAVY_MODULES = ("torch", "pybullet", "numba", "scipy", "cv2", "activenav.app.run", "activenav.learn.occant_train")


def test_help_and_argument_errors_import_no_heavy_module():
    """Building the parser, --help and an argument error load no command module (no timed
    assertion: benchmarks/bench_cli.py measures the time)."""
    code = (
        "import sys\n"
        "from activenav.app.cli import main\n"
        "for argv in (['--help'], ['run', '--help'], ['run', '--episode', '0', '--scenes', '/nonexistent'],"
        " ['train-occant', '--epochs', 'x']):\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit:\n"
        "        pass\n"
        f"print(sorted(m for m in {HEAVY_MODULES!r} if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "[]"
    assert "/nonexistent: no such file or folder" in done.stderr


def test_missing_scenes_or_dataset_path_is_one_line(capsys, tmp_path):
    line = one_line_error(capsys, ["run", "--episode", "0", "--scenes", str(tmp_path / "nowhere")])
    assert f"argument --scenes: {tmp_path / 'nowhere'}: no such file or folder" in line
    line = one_line_error(capsys, ["eval", "--dataset", str(tmp_path / "none.json.gz")])
    assert "no such file or folder" in line


def test_train_occant_options_default_to_the_shipped_training_config():
    from activenav.app.train import occant_config_from_args
    from activenav.learn.occant_train import TrainConfig

    def parse(*argv):
        return build_parser().parse_args(["train-occant", *argv])

    assert occant_config_from_args(parse()) == TrainConfig()
    cfg = occant_config_from_args(parse("--epochs", "2", "--resume", "--seed", "4", "--out", "x"))
    assert (cfg.epochs, cfg.resume, cfg.seed, cfg.data.seed, cfg.out_dir) == (2, True, 4, 4, Path("x"))
    with pytest.raises(InputError, match="--batch-size: must be > 0"):
        occant_config_from_args(parse("--batch-size", "0"))


def test_scenes_takes_a_house_split(capsys, tmp_path):
    args = build_parser().parse_args(["run", "--episode", "0", "--scenes", "house:val"])
    assert args.scenes == Path("house:val")
    assert EpisodeSuite(SuiteSpec(scenes=Path("house:test"))).scene_id_for(1) == "house:900001"
    assert main(["run", "--episode", "1", "--scenes", "house:test", "--max-steps", "5", *FAST]) == 0
    assert "on house:900001:" in capsys.readouterr().out
    line = one_line_error(capsys, ["run", "--episode", "0", "--scenes", "house:dev"])
    assert "house:dev: no such file or folder" in line


def test_an_episode_out_of_range_is_answered_before_the_agent_is_loaded():
    code = (
        "import sys\n"
        "from activenav.app.cli import main\n"
        "assert main(['run', '--episode', '99999999']) == 2\n"
        "print(sorted(m for m in ('numba', 'torch', 'scipy', 'skimage', 'pybullet') if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "[]"
    assert "--episode: 99999999 is out of range" in done.stderr


def test_options_that_would_be_ignored_are_refused(capsys, missing_scene_dataset, tmp_path):
    line = one_line_error(capsys, ["eval", "--dataset", str(missing_scene_dataset), "--scenes", str(tmp_path),
                                   "--out", str(tmp_path / "o")])
    assert "--scenes" in line and "one of --scenes and --dataset" in line
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"random bytes")
    line = one_line_error(capsys, ["run", "--episode", "0", "--camera", "fixed", "--checkpoint", str(junk)])
    assert "--checkpoint" in line and "no --camera expo" in line
    line = one_line_error(capsys, ["eval", "--camera", "fixed", "naive", "--compare", "--checkpoint", str(junk),
                                   "--out", str(tmp_path / "o")])
    assert "--checkpoint: is an EXPO checkpoint, but no --camera expo, expo-sample or separated is asked for" in line


def test_workers_are_capped_by_the_cores(capsys, tmp_path, monkeypatch):
    import os

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    assert main(["eval", *FAST, "--episodes", "1", "--max-steps", "3", "--workers", "1000",
                 "--out", str(tmp_path / "o")]) == 0
    captured = capsys.readouterr()
    assert "--workers 1000 capped to this machine's 2 cores" in captured.err
    assert "1 to run on 2 worker(s)" in captured.out


def test_eval_prints_progress_lines_when_stderr_is_not_a_terminal(capsys, tmp_path):
    """Logs (CI, nohup) get one line per tenth of the episodes instead of a progress bar."""
    assert main(["eval", *FAST, "--episodes", "10", "--max-steps", "3", "--out", str(tmp_path / "o")]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("eval: ")]
    assert [line.split(" episodes")[0] for line in lines] == [f"eval: {k}/10" for k in range(1, 11)], lines
    assert lines[-1].startswith("eval: 10/10 episodes (100%), ") and lines[-1].endswith(" min")


def test_workers_are_capped_by_the_available_memory(capsys, tmp_path, monkeypatch):
    """With 900 MiB available and 400 MiB per worker, two workers fit, not eight."""
    import os

    from activenav.app import checks

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(8)))
    monkeypatch.setattr(checks, "_available_memory_mib", lambda: 900.0)
    assert main(["eval", *FAST, "--episodes", "1", "--max-steps", "3", "--workers", "8",
                 "--out", str(tmp_path / "o")]) == 0
    captured = capsys.readouterr()
    assert "--workers 8 capped to 2: 900 MiB of memory available, about 400 MiB per worker" in captured.err
    assert "1 to run on 2 worker(s)" in captured.out


def test_a_checkpoint_replaced_between_runs_is_not_mixed_into_its_results(capsys, tmp_path):
    import shutil

    from activenav.camera import SHIPPED_EXPO_CHECKPOINT
    from activenav.camera.expo import ExpoNet, load_expo_net, save_expo_checkpoint

    ckpt = tmp_path / "expo.pt"
    shutil.copy(SHIPPED_EXPO_CHECKPOINT, ckpt)
    args = ["eval", "--planner", "oracle", "--camera", "expo", "--checkpoint", str(ckpt), "--episodes", "1",
            "--max-steps", "3", "--out", str(tmp_path / "o")]
    assert main(args) == 0
    capsys.readouterr()
    save_expo_checkpoint(ckpt, ExpoNet(load_expo_net(SHIPPED_EXPO_CHECKPOINT).config))  # same path, other weights
    line = one_line_error(capsys, args)
    assert "oracle-expo.jsonl" in line and "other model files" in line


def test_a_checkpoint_rewritten_during_the_run_stops_it(capsys, tmp_path, monkeypatch):
    """The checkpoint is hashed when the eval starts; a worker that finds the file rewritten before
    an episode stops the run with one line (its episodes would load the new weights under the old
    hash); the episodes finished before stay."""
    import json
    import shutil

    from activenav.app import evaluation
    from activenav.camera import SHIPPED_EXPO_CHECKPOINT
    from activenav.camera.expo import ExpoNet, load_expo_net, save_expo_checkpoint

    ckpt = tmp_path / "expo.pt"
    shutil.copy(SHIPPED_EXPO_CHECKPOINT, ckpt)
    real = evaluation.EpisodeRunner.__call__

    def rewrite_after_the_first(self, job):
        if job.index == 1:
            save_expo_checkpoint(ckpt, ExpoNet(load_expo_net(SHIPPED_EXPO_CHECKPOINT).config))
        return real(self, job)

    monkeypatch.setattr(evaluation.EpisodeRunner, "__call__", rewrite_after_the_first)
    args = ["eval", "--planner", "oracle", "--camera", "expo", "--checkpoint", str(ckpt), "--episodes", "3",
            "--max-steps", "3", "--workers", "1", "--out", str(tmp_path / "o")]
    assert main(args) == 2
    errors = [x for x in capsys.readouterr().err.splitlines() if x.startswith("activenav: error:")]
    assert len(errors) == 1 and "expo.pt: was replaced or rewritten while the evaluation ran" in errors[0]
    kept = [json.loads(x) for x in (tmp_path / "o" / "oracle-expo.jsonl").read_text().splitlines()]
    assert [r["episode_index"] for r in kept] == [0]


def test_a_trained_occant_model_is_used_by_the_occant_planner(capsys, tmp_path):
    import shutil

    from activenav.navigation import DEFAULT_OCCANT_CHECKPOINT

    model = tmp_path / "occant.pt"
    shutil.copy(DEFAULT_OCCANT_CHECKPOINT, model)
    assert main(["eval", "--planner", "occant", "--camera", "fixed", "--occant-checkpoint", str(model), "--episodes",
                 "1", "--max-steps", "3", "--out", str(tmp_path / "o")]) == 0
    record = json.loads((tmp_path / "o" / "occant-fixed.jsonl").read_text().splitlines()[0])
    assert record["models"]["occant_checkpoint"] == str(model) and len(record["models"]["occant_sha256"]) == 64
    assert "expo_sha256" not in record["models"]  # a fixed camera loads no EXPO model
    capsys.readouterr()
    model.write_bytes(b"not a model")
    line = one_line_error(capsys, ["run", "--episode", "0", "--planner", "occant", "--occant-checkpoint", str(model)])
    assert str(model) in line
    line = one_line_error(capsys, ["run", "--episode", "0", "--planner", "fbe", "--occant-checkpoint", str(model)])
    assert "no --planner occant" in line


def test_save_and_snapshot_need_an_existing_folder(capsys, tmp_path):
    for option in ("--save", "--snapshot"):
        line = one_line_error(capsys, ["run", "--episode", "0", option, str(tmp_path / "missing" / "x.out")])
        assert "missing: no such folder" in line
        line = one_line_error(capsys, ["run", "--episode", "0", option, str(tmp_path)])
        assert "is a folder, not a file" in line
    assert not (tmp_path / "missing").exists()
    line = one_line_error(capsys, ["run", "--episode", "0", "--snapshot", "/proc/x.png"])
    assert "/proc: cannot write there" in line
    (tmp_path / "target.png").write_bytes(b"")
    (tmp_path / "link.png").symlink_to(tmp_path / "target.png")
    line = one_line_error(capsys, ["run", "--episode", "0", "--snapshot", str(tmp_path / "link.png")])
    assert "is a link; files are never written through one" in line


def test_stdout_takes_the_whole_recording(capsys, tmp_path):
    line = one_line_error(capsys, ["run", "--episode", "0", "--stdout", "--save", str(tmp_path / "x.rrd")])
    assert "--stdout: takes the whole recording" in line


def test_serve_takes_no_other_recording_sink(capsys, tmp_path):
    for other in (["--save", str(tmp_path / "x.rrd")], ["--viz"], ["--connect"], ["--stdout"]):
        line = one_line_error(capsys, ["run", "--episode", "0", "--serve", *other])
        assert "--serve: keeps the recording for its web viewer" in line, other


def test_serve_on_a_port_in_use_is_one_line(capsys):
    import socket

    from activenav.app.viz import GRPC_PORT

    with socket.socket() as taken:
        taken.bind(("0.0.0.0", GRPC_PORT))
        taken.listen()
        line = one_line_error(capsys, ["run", "--episode", "0", "--max-steps", "2", "--serve"])
    assert f"--serve: port {GRPC_PORT} is not free" in line


def test_serve_ports_are_the_ones_asked_for(capsys):
    """--serve-ports moves both servers: a port in use among them is named, while a listener on
    the default gRPC port does not matter; the option without --serve, twice the same port, or
    a number that is no port are one-line errors."""
    import socket

    from activenav.app.viz import GRPC_PORT

    run = ["run", "--episode", "0", "--max-steps", "2"]
    with socket.socket() as taken, socket.socket() as default:
        taken.bind(("0.0.0.0", 0))
        taken.listen()
        port = taken.getsockname()[1]
        default.bind(("0.0.0.0", GRPC_PORT))
        default.listen()
        other = port - 1 if port == 65535 else port + 1
        line = one_line_error(capsys, [*run, "--serve", "--serve-ports", str(other), str(port)])
    assert f"--serve: port {port} is not free" in line
    assert "--serve-ports: are the ports of --serve" in one_line_error(capsys, [*run, "--serve-ports", "7000", "7001"])
    assert "must differ, got 7000 twice" in one_line_error(capsys, [*run, "--serve", "--serve-ports", "7000", "7000"])
    assert "--serve-ports" in one_line_error(capsys, [*run, "--serve", "--serve-ports", "7000", "70000"])


def test_input_errors_cross_process_boundaries():
    """A worker process's InputError (e.g. a model rewritten mid-run) is pickled back to the
    parent, which prints it as one line: every kind must unpickle to the same message."""
    import pickle

    from activenav.errors import CheckpointError, EpisodeFormatError, InputError, SceneFormatError

    for kind in (InputError, SceneFormatError, EpisodeFormatError, CheckpointError):
        err = pickle.loads(pickle.dumps(kind("a/b.pt", "is broken")))
        assert type(err) is kind and str(err) == "a/b.pt: is broken" and err.source == "a/b.pt"
