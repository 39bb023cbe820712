"""`activenav train-camera`: training scenes (never LIFULL val/test), one real short run through
the CLI on the full stack, and bad input -> one line, exit status 2."""

import json
from pathlib import Path

import pytest
import torch

from activenav.app.cli import main
from activenav.camera.expo import load_expo_net
from activenav.learn.train_camera import TRAIN_PROCEDURAL_OFFSET, export_policy, minibatches_for, training_scene_ids
from activenav.sim.scenes import lifull_split

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
LIFULL = SHARED / "scenes" / "lifull"


def test_minibatches_divide_the_envs():
    assert [minibatches_for(n) for n in (1, 2, 3, 4, 6, 8)] == [1, 2, 3, 4, 3, 4]


@pytest.mark.skipif(not LIFULL.is_dir(), reason=f"shared LIFULL plans not found at {LIFULL}")
def test_training_scenes_are_procedural_and_lifull_train_only():
    ids = training_scene_ids(None, 3)
    assert ids[:3] == [f"procedural:{TRAIN_PROCEDURAL_OFFSET + i}" for i in range(3)]
    lifull = [i for i in ids if i.startswith("lifull:")]
    stems = [p.stem for p in LIFULL.glob("*.txt")]
    assert len(lifull) == sum(lifull_split(s) == "train" for s in stems) > 0.7 * len(stems)
    assert all(lifull_split(i.split(":", 1)[1]) == "train" for i in lifull)
    # a folder holding only held-out plans gives no LIFULL scene at all
    held_out = next(p for p in sorted(LIFULL.glob("*.txt")) if lifull_split(p.stem) == "test")
    assert training_scene_ids(held_out, 1) == [f"procedural:{TRAIN_PROCEDURAL_OFFSET}"]
    with_houses = training_scene_ids(held_out, 1, 3)
    assert with_houses == [f"procedural:{TRAIN_PROCEDURAL_OFFSET}", "house:0", "house:1", "house:2"]
    from activenav.sim.scenes import house_split

    assert all(house_split(int(i.split(":")[1])) == "train" for i in with_houses[1:])


def one_plan() -> list[str]:
    """--scenes naming one LIFULL train plan when the shared data is there (keeps the run short)."""
    if not LIFULL.is_dir():
        return []
    plan = next(p for p in sorted(LIFULL.glob("*.txt")) if lifull_split(p.stem) == "train")
    return ["--scenes", str(plan)]


def test_short_real_run_and_resume(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train-camera", "--out", str(out), "--num-envs", "1", "--total-steps", "256", "--procedural", "1",
            "--checkpoint-every", "1", "--max-steps", "60", "--learning-rate", "5e-4", *one_plan()]
    assert main(args) == 0
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["update"] for r in rows] == [1, 2] and rows[-1]["env_steps"] == 256
    assert [r["lr"] for r in rows] == [5e-4, 2.5e-4]  # annealed linearly toward 0 over the 2 updates
    assert rows[-1]["episodes"] + rows[0]["episodes"] >= 2  # 60-step episodes (57 learner steps)
    assert load_expo_net(out / "checkpoint.pt").config.resized == 50
    meta = export_policy(out / "checkpoint.pt", tmp_path / "policy.pt")
    assert meta["env_steps"] == 256 and (tmp_path / "policy.pt").stat().st_size < (out / "checkpoint.pt").stat().st_size
    for a, b in zip(load_expo_net(out / "checkpoint.pt").parameters(), load_expo_net(tmp_path / "policy.pt").parameters()):
        assert torch.equal(a, b)
    # a second fresh run into the same folder is refused; resuming a finished run is a no-op
    assert main(args) == 2
    assert "pass --resume" in capsys.readouterr().err
    # the run's settings are kept; resuming with another reward is refused before any worker starts
    settings = json.loads((out / "run.json").read_text())
    assert settings["reward"]["heading_weight"] == 10.0 and settings["reward"]["goal_weight"] == 0.0
    assert main([*args, "--resume", "--goal-weight", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "run.json" in err and "(reward)" in err
    assert main([*args, "--resume", "--learning-rate", "1e-3"]) == 2
    assert "(learning_rate)" in capsys.readouterr().err
    assert main([*args, "--resume", "--constant-lr"]) == 2
    assert "(anneal_lr)" in capsys.readouterr().err
    assert main([*args, "--resume", "--seed", "7"]) == 2  # the seed is kept too (a run.json without it: any)
    assert "(seed)" in capsys.readouterr().err
    (out / "run.json").write_text(json.dumps({k: v for k, v in settings.items() if k != "seed"}))
    assert main([*args, "--resume", "--seed", "7"]) == 0  # written before the seed was kept: not held against it
    capsys.readouterr()
    (out / "run.json").write_text(json.dumps(settings))
    assert main([*args, "--resume"]) == 0
    assert "the run is finished (256 of 256 env steps); nothing to do" in capsys.readouterr().out
    # a run.json written before a reward term existed (checkpoints/expo_2m's lacks progress_weight)
    # resumes with that term at its default, and is refused when the resume asks for another value
    del settings["reward"]["progress_weight"]
    (out / "run.json").write_text(json.dumps(settings))
    assert main([*args, "--resume"]) == 0
    capsys.readouterr()
    assert main([*args, "--resume", "--progress-weight", "1"]) == 2
    assert "(reward)" in capsys.readouterr().err
    # likewise one written before the learning-rate settings were kept: those runs used the
    # paper's annealed 2.5e-4 (this run asked for 5e-4, so the default now reads as a change)
    del settings["learning_rate"], settings["anneal_lr"]
    settings["reward"]["progress_weight"] = 0.0
    (out / "run.json").write_text(json.dumps(settings))
    assert main([*args, "--resume"]) == 2
    assert "(learning_rate)" in capsys.readouterr().err
    assert main([*[a for a in args if a not in ("--learning-rate", "5e-4")], "--resume"]) == 0
    capsys.readouterr()


def test_bad_input_is_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train-camera", "--out", str(out), "--resume"]) == 2
    assert "no checkpoint to resume from" in capsys.readouterr().err
    out.mkdir()
    (out / "checkpoint.pt").write_bytes(b"not a checkpoint")
    assert main(["train-camera", "--out", str(out), "--resume", "--procedural", "1", "--scenes", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    # --scenes names an empty folder: the scene error comes first
    assert "no LIFULL .txt plans" in err
    assert main(["train-camera", "--out", str(out), "--resume", "--procedural", "1", *one_plan()]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a readable checkpoint" in err
    assert main(["train-camera", "--out", str(tmp_path / "x"), "--total-steps", "10", "--procedural", "1",
                 *one_plan()]) == 2
    assert "less than one rollout" in capsys.readouterr().err
    assert main(["train-camera", "--out", str(tmp_path / "x"), "--num-envs", "2", "--workers", "3", "--procedural",
                 "1", *one_plan()]) == 2
    assert "3 workers for 2 envs" in capsys.readouterr().err
    for extra, message in ((["--versus-rule"], "needs --action-frame lookahead"),
                           (["--versus-rule", "--action-frame", "lookahead", "--path-area-weight", "1"],
                            "leave --path-area-weight at 0")):
        assert main(["train-camera", "--out", str(tmp_path / "x"), "--procedural", "1", *one_plan(), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--versus-rule" in err and message in err
    for bad in ("0", "-1e-3", "nan"):
        with pytest.raises(SystemExit):
            main(["train-camera", "--out", str(tmp_path / "x"), "--learning-rate", bad])
        assert "--learning-rate" in capsys.readouterr().err


def test_run_json_stale_or_corrupt(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text('{"reward": {"heading_weight": 99.0}}')  # left by a run killed early
    args = ["train-camera", "--out", str(out), "--num-envs", "1", "--total-steps", "128", "--procedural", "1",
            "--max-steps", "40", *one_plan()]
    assert main(args) == 0  # a fresh run writes its own settings over the stale file
    capsys.readouterr()  # the first run's progress bar
    assert json.loads((out / "run.json").read_text())["reward"]["heading_weight"] == 10.0
    (out / "run.json").write_text("{not json")
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "run.json: is not the run's settings" in err


def test_resume_reads_old_run_files_and_refuses_another_action_frame(tmp_path, capsys):
    """A run.json from before --action-frame (`body_relative_actions: true`) resumes as the body
    frame and refuses another; without run.json the checkpoint's own network configuration
    refuses it."""
    out = tmp_path / "run"
    args = ["train-camera", "--out", str(out), "--num-envs", "1", "--total-steps", "128", "--procedural", "1",
            "--max-steps", "40", "--action-frame", "body", *one_plan()]
    assert main(args) == 0
    settings = json.loads((out / "run.json").read_text())
    assert settings.pop("action_frame") == "body"
    (out / "run.json").write_text(json.dumps({**settings, "body_relative_actions": True}))
    capsys.readouterr()
    assert main([*args, "--resume"]) == 0 and "nothing to do" in capsys.readouterr().out
    world = [a for a in args if a not in ("--action-frame", "body")]
    assert main([*world, "--resume"]) == 2
    assert "(action_frame)" in capsys.readouterr().err
    (out / "run.json").unlink()
    assert main([*world, "--resume", "--total-steps", "256"]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("activenav: error")]
    assert len(errors) == 1 and "its network differs from this run's (action_frame)" in errors[0]
