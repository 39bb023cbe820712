"""Training the end-to-end agents: a short PPO run learns to find the goal in a small room (a
learning test, not a smoke test), resume is exact, and `activenav train-nav` checks its input."""

import json
import math

import numpy as np
import pytest
import torch

from activenav.app.cli import main
from activenav.app.plot_training import plot_training
from activenav.endtoend.nets import read_nav_checkpoint
from activenav.learn.nav_env import NavEnvConfig
from activenav.learn.ppo import PPOConfig
from activenav.learn.train_nav import NavEnvFactory, export_nav_model, train_nav
from activenav.task.multion import TaskConfig


def room_factory(room: str, agent: str = "ddppo") -> NavEnvFactory:
    return NavEnvFactory((room,), NavEnvConfig(num_goals=1, task=TaskConfig(max_steps=60), pose=agent == "multion"))


@pytest.mark.parametrize("agent", ["ddppo", "multion"])
def test_a_short_run_learns_to_find_the_goal(room, tmp_path, agent):
    """1-ON in the room, 60-step episodes, 8 envs x 32 steps x 40 updates (10k env steps, ~30 s):
    the first updates act near-randomly (return ~0.5, about a third of the episodes succeed); by
    the last ones the agent turns to the goal it sees and walks to it (measured with seeds 1, 2, 3:
    return 5.0-5.9 per episode over the last 8 updates, against about -0.7-1.2 over the first 10;
    multion: 5.1-5.5 against -0.5-0.9, success 96-98% against 7-29%)."""
    cfg = PPOConfig(num_envs=8, num_steps=32, num_minibatches=2, total_env_steps=8 * 32 * 40, start_method=None,
                    learning_rate=1e-3, anneal_lr=False, ent_coef=0.01, seed=1)
    rows = []
    train_nav(cfg, room_factory(room, agent), tmp_path, agent, on_update=rows.append)
    assert len(rows) == 40

    def episodes(part):
        returns = [r for row in part for r in [row["episode_return_mean"]] * row["episodes"] if row["episodes"]]
        success = [s for row in part for s in row.get("episode_success", [])]
        return float(np.mean(returns)), float(np.mean(success))

    first_return, first_success = episodes(rows[:10])
    last_return, last_success = episodes(rows[-8:])
    assert last_return > first_return + 2.5
    assert last_success >= 0.8 and last_success > first_success + 0.3


def test_resume_continues_exactly(room, tmp_path):
    cfg = PPOConfig(num_envs=2, num_steps=16, num_minibatches=1, total_env_steps=2 * 16 * 4, start_method=None,
                    checkpoint_every=2, seed=3)
    straight, split = tmp_path / "straight", tmp_path / "split"
    train_nav(cfg, room_factory(room), straight)
    train_nav(cfg, room_factory(room), split, stop_after_updates=2)
    train_nav(cfg, room_factory(room), split, resume=True)
    a, b = read_nav_checkpoint(straight / "checkpoint.pt"), read_nav_checkpoint(split / "checkpoint.pt")
    assert a["update"] == b["update"] == 4
    for key, value in a["model"].items():
        assert torch.equal(value, b["model"][key]), key
    meta = export_nav_model(straight / "checkpoint.pt", tmp_path / "model.pt")  # the shipped form: weights only
    exported = read_nav_checkpoint(tmp_path / "model.pt")
    assert meta["env_steps"] == 2 * 16 * 4 and "optimizer" not in exported and "envs" not in exported
    assert all(torch.equal(v, exported["model"][k]) for k, v in a["model"].items())
    rows = lambda d: [json.loads(x) for x in (d / "metrics.jsonl").read_text().splitlines()]  # noqa: E731
    plot_training(rows(straight), tmp_path / "curve.png")  # the navigation run's panels (success, SPL)
    assert (tmp_path / "curve.png").stat().st_size > 10_000
    first = rows(straight)[0]  # 32 steps of 60-step episodes: none ended, the statistics are still logged
    assert first["episodes"] == 0 and all(first[f"episode_{k}"] == [] for k in ("success", "spl", "progress", "goals_found"))
    drop = ("env_steps_per_s", "rollout_env_steps_per_s")
    assert [{k: v for k, v in r.items() if k not in drop} for r in rows(straight)] == \
           [{k: v for k, v in r.items() if k not in drop} for r in rows(split)]


def test_train_nav_command_runs_and_refuses_bad_input(room, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train-nav", "--out", str(out), "--total-steps", "256", "--num-envs", "2", "--workers", "1",
            "--procedural", "2", "--num-goals", "1", "--camera", "multi-fixed"]
    assert main(args) == 0
    payload = read_nav_checkpoint(out / "checkpoint.pt")
    assert tuple(payload["net_config"]["views"]) == ("front", "left", "right", "back")
    assert json.loads((out / "run.json").read_text())["camera"] == "multi-fixed"
    assert main(args) == 2  # the checkpoint exists and no --resume
    assert "already exists" in capsys.readouterr().err
    assert main([*args, "--resume"]) == 0  # finished: nothing to do
    assert "nothing to do" in capsys.readouterr().out
    changed = [a if a != "multi-fixed" else "joint" for a in args]
    assert main([*changed, "--resume"]) == 2
    err = capsys.readouterr().err
    assert "run.json" in err and "camera" in err and len(err.strip().splitlines()) == 1
    assert json.loads((out / "run.json").read_text())["seed"] == 1  # train-nav's default
    assert main([*args, "--seed", "2", "--resume"]) == 2  # another seed is another run
    err = capsys.readouterr().err
    assert "run.json" in err and "(seed)" in err and len(err.strip().splitlines()) == 1
    assert main(["train-nav", "--out", str(tmp_path / "new"), "--resume"]) == 2
    assert "no checkpoint to resume from" in capsys.readouterr().err
    assert main(["train-nav", "--out", str(tmp_path / "short"), "--max-steps", "3"]) == 2
    err = capsys.readouterr().err
    assert "--max-steps: 3: the forced sweep alone takes 3 steps" in err and len(err.strip().splitlines()) == 1


def test_training_windows_by_hand(tmp_path, capsys):
    """Episodes counted in the window their update ends in, each episode weighing the same."""
    from activenav.app.plot_training import episode_windows
    from activenav.app.plot_training import main as plot_main

    log = [{"env_steps": 100, "env_steps_per_s": 10.0, "episode_success": [1.0, 0.0], "episode_spl": [0.5, 0.0]},
           {"env_steps": 200, "env_steps_per_s": 30.0, "episode_success": [1.0], "episode_spl": [0.8]},
           {"env_steps": 300, "env_steps_per_s": 50.0, "episode_success": [], "episode_spl": []}]
    windows = episode_windows(log, 200)
    assert [(w["from_steps"], w["to_steps"], w["episodes"]) for w in windows] == [(0, 200, 3), (200, 400, 0)]
    assert windows[0]["success"] == pytest.approx(200 / 3) and windows[0]["spl"] == pytest.approx(130 / 3)
    assert windows[0]["env_steps_per_s"] == 20.0 and math.isnan(windows[1]["success"])
    path = tmp_path / "metrics.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in log))
    assert plot_main([str(path), "--table", "200"]) == 0
    assert "| 0-0.0002 M | 3 | 66.7 | 43.3 | 20 |" in capsys.readouterr().out
    assert plot_main([str(path), "--table", "0"]) == 2 and "--table: '0' is not a positive" in capsys.readouterr().err


def test_a_joint_run_starts_from_a_fixed_model(room, tmp_path, capsys):
    """--init-from: the joint run's network after one update is the warm start moved by one PPO
    update, far closer to it than to a fresh network (with --camera-variant-drop, to the start
    with that drop); run.json names the model's SHA-256 (and the drop); a model of another
    setting, --init-from with --camera multi-fixed, or --camera-variant-drop without --init-from
    or with a fixed start, is a one-line error."""
    from activenav.endtoend.agent import shipped_checkpoint
    from activenav.endtoend.nets import load_nav_net
    from activenav.endtoend.warm_start import joint_from_fixed
    from activenav.io.model_files import file_digest

    fixed_path = shipped_checkpoint("ddppo", "fixed")
    out = tmp_path / "joint"
    args = ["train-nav", "--out", str(out), "--total-steps", "256", "--num-envs", "2", "--workers", "1",
            "--procedural", "2", "--num-goals", "1", "--camera", "joint"]
    assert main([*args, "--init-from", str(fixed_path)]) == 0
    assert json.loads((out / "run.json").read_text())["init_from_sha256"] == file_digest(fixed_path)
    start = joint_from_fixed(load_nav_net(fixed_path)).state_dict()
    trained = read_nav_checkpoint(out / "checkpoint.pt")["model"]
    assert main([*args, "--out", str(tmp_path / "fresh")]) == 0
    fresh = read_nav_checkpoint(tmp_path / "fresh" / "checkpoint.pt")["model"]
    for key in ("encoder.0.weight", "gru.weight_hh", "actor.weight"):
        moved = (trained[key] - start[key]).abs().mean()
        assert moved < 0.1 * (fresh[key] - start[key]).abs().mean(), key
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "x"), "--camera", "multi-fixed", "--init-from", str(fixed_path)]) == 2
    err = capsys.readouterr().err
    assert "--init-from: starts a joint or fixed-camera network from a fixed-camera model; --camera is multi-fixed" \
        in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "x").exists()
    assert main([*args, "--out", str(tmp_path / "v"), "--camera", "fixed", "--init-from", str(fixed_path),
                 "--camera-variant-drop", "6"]) == 2
    err = capsys.readouterr().err
    assert "--camera-variant-drop: sets the camera variants of a joint start; --camera is fixed" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "v").exists()
    assert main([*args, "--out", str(tmp_path / "y"), "--init-from", str(out / "checkpoint.pt")]) == 2
    assert "not ddppo with --camera fixed" in capsys.readouterr().err
    assert main([*args, "--out", str(tmp_path / "drop"), "--init-from", str(fixed_path), "--camera-variant-drop", "6"]) == 0
    assert json.loads((tmp_path / "drop" / "run.json").read_text())["init_variant_logit_offset"] == -6.0
    dropped = read_nav_checkpoint(tmp_path / "drop" / "checkpoint.pt")["model"]["actor.bias"]
    start_bias = joint_from_fixed(load_nav_net(fixed_path), -6.0).actor.bias.detach()
    assert (dropped - start_bias).abs().max() < 0.1 < (trained["actor.bias"] - start_bias).abs().max()
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "z"), "--camera-variant-drop", "6"]) == 2
    err = capsys.readouterr().err
    assert "--camera-variant-drop: sets the start of a network warm-started with --init-from" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "z").exists()


@pytest.mark.parametrize("camera", ["joint", "fixed"])
def test_a_run_with_the_camera_inputs(room, tmp_path, capsys, camera):
    """--camera-inputs: the run's network reads the crop and the heuristic direction (its
    checkpoint and run.json say so), started from the fixed model with the new inputs unread
    and moved by one update: the joint agent, and its fixed-camera control; a run without them
    from a model that reads them is a one-line error with nothing written."""
    from activenav.endtoend.agent import shipped_checkpoint
    from activenav.endtoend.nets import load_nav_net
    from activenav.endtoend.warm_start import fixed_from_fixed, joint_from_fixed

    fixed_path = shipped_checkpoint("ddppo", "fixed")
    out = tmp_path / "inputs"
    args = ["train-nav", "--total-steps", "256", "--num-envs", "2", "--workers", "1", "--procedural", "2",
            "--num-goals", "1", "--camera-inputs"]
    assert main([*args, "--out", str(out), "--camera", camera, "--init-from", str(fixed_path)]) == 0
    assert json.loads((out / "run.json").read_text())["camera_inputs"] is True
    net = load_nav_net(out / "checkpoint.pt")
    assert net.config.camera_inputs and net.config.camera == camera
    fixed = load_nav_net(fixed_path)
    start = (joint_from_fixed(fixed, camera_inputs=True) if camera == "joint"
             else fixed_from_fixed(fixed, camera_inputs=True)).state_dict()
    trained = net.state_dict()
    assert (trained["crop_convs.0.weight"] - start["crop_convs.0.weight"]).abs().max() > 0  # it learns from them
    assert (trained["gru.weight_ih"] - start["gru.weight_ih"]).abs().max() < 0.1
    if camera == "fixed":  # a run from a model that reads them must read them too
        capsys.readouterr()
        no_inputs = [a for a in args if a != "--camera-inputs"]
        assert main([*no_inputs, "--out", str(tmp_path / "x"), "--camera", "joint", "--init-from",
                     str(out / "checkpoint.pt")]) == 2
        err = capsys.readouterr().err
        assert "checkpoint.pt: reads the camera policy's inputs, which this run does not give" in err
        assert len(err.strip().splitlines()) == 1 and not (tmp_path / "x").exists()


def test_a_fixed_run_with_random_pans(room, tmp_path, capsys):
    """--random-pan: a fixed-camera run started from the fixed model reads the camera offset (its
    run.json records the probability); with the joint camera, or a probability out of (0, 1], or
    a fixed run without it from that model, it is a one-line error with nothing written."""
    from activenav.endtoend.agent import shipped_checkpoint
    from activenav.endtoend.nets import load_nav_net

    fixed_path = shipped_checkpoint("ddppo", "fixed")
    out = tmp_path / "panned"
    args = ["train-nav", "--total-steps", "256", "--num-envs", "2", "--workers", "1", "--procedural", "2",
            "--num-goals", "1", "--init-from", str(fixed_path)]
    assert main([*args, "--out", str(out), "--camera", "fixed", "--random-pan", "0.2"]) == 0
    assert json.loads((out / "run.json").read_text())["random_pan"] == 0.2
    net = load_nav_net(out / "checkpoint.pt")
    assert (net.config.camera, net.config.camera_offsets) == ("fixed", 12)
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "x"), "--camera", "joint", "--random-pan", "0.2"]) == 2
    err = capsys.readouterr().err
    assert "--random-pan: pans the camera of a fixed-camera run; --camera is joint" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "x").exists()
    with pytest.raises(SystemExit) as exit_:
        main([*args, "--out", str(tmp_path / "y"), "--camera", "fixed", "--random-pan", "0"])
    assert exit_.value.code == 2 and "a probability in (0, 1]" in capsys.readouterr().err
    from_panned = [*args[:-1], str(out / "checkpoint.pt")]
    assert main([*from_panned, "--out", str(tmp_path / "z"), "--camera", "fixed"]) == 2
    err = capsys.readouterr().err
    assert "checkpoint.pt: reads the camera offset, which this run does not give" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "z").exists()


def test_a_run_with_the_area_reward(room, tmp_path, capsys):
    """--area-reward: run.json records the weight and the metrics log the area term, paid (> 0)
    with the weight and 0 without it (MultiON's reward, its run.json as before); a negative
    weight is a one-line usage error."""
    args = ["train-nav", "--total-steps", "256", "--num-envs", "2", "--workers", "1", "--procedural", "2",
            "--num-goals", "1", "--camera", "joint"]
    paid = {}
    for name, extra in (("area", ["--area-reward", "0.05"]), ("plain", [])):
        out = tmp_path / name
        assert main([*args, "--out", str(out), *extra]) == 0
        run = json.loads((out / "run.json").read_text())
        assert run.get("area_weight") == (0.05 if extra else None)
        paid[name] = [json.loads(line)["reward_area"] for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert min(paid["area"]) > 0.0 and paid["plain"] == [0.0] * len(paid["plain"])
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main([*args, "--out", str(tmp_path / "y"), "--area-reward", "-1"])
    assert exit_.value.code == 2 and "a finite number >= 0" in capsys.readouterr().err
