"""End-to-end agents in episodes: the agent sees exactly what the training env gives the network,
runs the forced sweep, and `activenav run` / `eval --planner ddppo` take its models with one-line
errors for what does not fit."""

import json
import re

import numpy as np
import pytest
import torch

from activenav.app.cli import main
from activenav.camera import SHIPPED_EXPO_CHECKPOINT
from activenav.agent import Agent
from activenav.endtoend.actions import (CAMERA_POLICIES, JOINT_ACTIONS, MODEL_SETTINGS, SWEEP_ACTION, SWEEP_STEPS,
                                       model_setting)
from activenav.endtoend.agent import make_end_to_end_agent
from activenav.endtoend.nets import NavNet, NavNetConfig, save_nav_checkpoint
from activenav.endtoend.observation import E2E_ROBOT
from activenav.episode_loop import run_episode
from activenav.learn.nav_env import NavEnvConfig, NavTrainingEnv
from activenav.learn.train_nav import net_config_for
from activenav.registry import CAMERAS, END_TO_END_CAMERAS, END_TO_END_MODELS
from activenav.suite import EpisodeSuite, SuiteSpec


def model(tmp_path, camera: str = "fixed", agent: str = "ddppo", **changes):
    space, views = MODEL_SETTINGS[camera]
    torch.manual_seed(0)
    config = net_config_for(NavEnvConfig(camera=space, views=views, pose=agent == "multion"), agent)
    net = NavNet(NavNetConfig(**{**config.__dict__, **changes}))
    path = tmp_path / f"{agent}-{camera}.pt"
    save_nav_checkpoint(path, net)
    return path


def test_the_camera_settings_are_the_registry_s():
    assert set(MODEL_SETTINGS) == set(END_TO_END_MODELS) and set(CAMERA_POLICIES.values()) <= set(CAMERAS)
    assert set(END_TO_END_CAMERAS) == set(MODEL_SETTINGS) | set(CAMERA_POLICIES)


@pytest.mark.parametrize("agent_name,camera,variant", [
    *(("ddppo", c, "") for c in ("fixed", "multi-fixed", "joint", "naive", "separated")),
    *(("multion", c, "") for c in ("fixed", "multi-fixed", "joint", "naive")),
    ("ddppo", "joint", "inputs"), ("multion", "joint", "inputs"), ("ddppo", "fixed", "inputs"), ("ddppo", "fixed", "pans"),
    ("ddppo", "separated", "pans"), ("multion", "naive", "pans"), ("ddppo", "separated", "inputs"),
    ("ddppo", "naive", "inputs")])
def test_the_agent_sees_what_the_training_env_gives(room, tmp_path, agent_name, camera, variant, monkeypatch):
    """Same episode: the batch the agent feeds its network at its first decision (after the sweep)
    equals the training env's observation after reset (multion's pose and, with the camera inputs,
    the crop and heuristic direction of the mapper fed the sweep's frames included, and a model
    trained with random pans the camera offset); the sweep's three steps are body + camera left.
    naive and separated run the fixed model inside the modular agent loop."""
    space, views = MODEL_SETTINGS[model_setting(camera)]
    inputs = variant == "inputs"
    env = NavTrainingEnv([room], NavEnvConfig(num_goals=1, camera=space, views=views, pose=agent_name == "multion",
                                              camera_inputs=inputs, random_pan=0.2 if variant == "pans" else 0.0))
    expected = env.reset(4)
    assert ("pose" in expected) == (agent_name == "multion") and ("crop" in expected) == inputs
    if inputs:  # the sweep's frames are in the map
        assert (expected["crop"][1] > 0).sum() > 100
    episode = env.task.episode
    changes = {"inputs": {"camera_inputs": True}, "pans": {"camera_offsets": 12}, "": {}}[variant]
    assert ("camera_offset" in expected) == (space == "joint" or variant == "pans")
    path = model(tmp_path, model_setting(camera), agent_name, **changes)
    agent = make_end_to_end_agent(agent_name, camera, path, E2E_ROBOT, np.random.default_rng(0))
    assert isinstance(agent, Agent) == (camera in CAMERA_POLICIES)
    seen, actions = [], []
    forward = NavNet.forward_obs
    monkeypatch.setattr(NavNet, "forward_obs", lambda net, batch, h, m: (seen.append((batch, m)), forward(net, batch, h, m))[1])
    act, decided = agent.act, []

    def recording_act(obs):
        out = act(obs)
        actions.append(tuple(out[:2]))
        if len(actions) > SWEEP_STEPS and not isinstance(agent, Agent):
            decided.append(agent._prev)  # the network's action, in its action space
        return out

    agent.act = recording_act
    run_episode(EpisodeSuite(SuiteSpec(), agent=E2E_ROBOT.body), episode, agent, np.random.default_rng(0), max_steps=8)
    assert actions[:3] == [JOINT_ACTIONS[SWEEP_ACTION]] * 3 and len(seen) == 5
    assert float(seen[0][1]) == 0.0 and all(float(m) == 1.0 for _, m in seen[1:])  # a fresh state at the first only
    for key, value in expected.items():
        np.testing.assert_array_equal(seen[0][0][key][0, 0].numpy(), value, err_msg=key)
    # the same actions in the env give the agent's next inputs (motion, extra views, previous action)
    for action, (batch, _) in zip(decided[:-1] if not isinstance(agent, Agent) else [], seen[1:]):
        expected, _, _, _ = env.step(action)
        for key, value in expected.items():
            np.testing.assert_array_equal(batch[key][0, 0].numpy(), value, err_msg=key)


def test_eval_and_run_take_an_end_to_end_model(room, tmp_path, capsys):
    path = model(tmp_path)
    out = tmp_path / "eval"
    assert main(["eval", "--planner", "ddppo", "--camera", "fixed", "--nav-checkpoint", f"fixed={path}",
                 "--episodes", "2", "--goals", "1", "--max-steps", "30", "--out", str(out)]) == 0
    records = [json.loads(line) for line in (out / "ddppo-fixed.jsonl").read_text().splitlines()]
    assert [r["episode_index"] for r in records] == [0, 1] and all(r["steps"] <= 30 for r in records)
    assert records[0]["models"]["nav_checkpoint"] == str(path) and len(records[0]["models"]["nav_sha256"]) == 64
    assert all(len(r["explored_curve_m2"]) == r["steps"] + 1 and r["explored_m2"] > 0 for r in records)
    assert main(["eval", "--planner", "ddppo", "--camera", "naive", "separated", "--compare", "--nav-checkpoint",
                 f"fixed={path}", "--checkpoint", str(SHIPPED_EXPO_CHECKPOINT),  # separated's EXPO
                 "--episodes", "2", "--goals", "1", "--max-steps", "30", "--out", str(out)]) == 0
    separated = [json.loads(line) for line in (out / "ddppo-separated.jsonl").read_text().splitlines()]
    assert set(separated[0]["models"]) == {"expo_sha256", "nav_checkpoint", "nav_sha256"}
    assert separated[0]["models"]["nav_sha256"] == records[0]["models"]["nav_sha256"]  # the same fixed model
    capsys.readouterr()
    assert main(["run", "--planner", "ddppo", "--camera", "fixed", "--nav-checkpoint", f"fixed={path}",
                 "--episode", "0", "--goals", "1", "--max-steps", "30"]) == 0
    assert "planner ddppo, camera fixed" in capsys.readouterr().out


@pytest.mark.parametrize("argv,message", [
    (["--planner", "ddppo", "--camera", "heuristic"], "not a camera of the end-to-end agent ddppo"),
    (["--planner", "fbe", "--camera", "joint"], "is a camera of the end-to-end agents"),
    (["--planner", "fbe", "--camera", "fixed", "--nav-checkpoint", "fixed=x.pt"], "no such --planner"),
    (["--planner", "ddppo", "--camera", "naive", "--nav-checkpoint", "joint=x.pt"], "joint= is a model no --camera"),
    (["--planner", "ddppo", "--camera", "fixed", "--nav-checkpoint", "fixed=/nonexistent/m.pt"], "no ddppo model"),
    (["--planner", "ddppo", "--camera", "joint", "--nav-checkpoint", "joint=FIXED"], "not ddppo with --camera joint"),
    (["--planner", "ddppo", "--camera", "fixed", "--nav-checkpoint", "fixed=SMALL"], "sees 48 px images"),
    (["--planner", "multion", "--camera", "fixed", "--nav-checkpoint", "fixed=FIXED"], "not multion with --camera fixed"),
    (["--planner", "multion", "--camera", "fixed", "--nav-checkpoint", "fixed=NARROW"], "projects images of a 60.0 deg"),
])
def test_misfits_are_one_line_errors(tmp_path, capsys, argv, message):
    models = {"FIXED": lambda: model(tmp_path), "SMALL": lambda: model(tmp_path, image_px=48),
              "NARROW": lambda: model(tmp_path, agent="multion", hfov_deg=60.0)}  # one file name: only the one named is made
    for name, make in models.items():
        argv = [a.replace(name, str(make())) if name in a else a for a in argv]
    assert main(["eval", *argv, "--episodes", "1", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_bad_nav_checkpoint_value_is_refused(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["eval", "--planner", "ddppo", "--nav-checkpoint", "front=x.pt"])
    assert exit_.value.code == 2 and "CAMERA=PATH" in capsys.readouterr().err


def _model_beside_its_run(path, agent: str, setting: str, goals: int) -> dict:
    """Assert that the model at `path` loads as `agent`'s model of the --camera `setting`, that
    the run.json beside it (PATH_STEM_run.json) names that agent, setting and number of goals and
    that its log (PATH_STEM_train_log.jsonl) ends within one update of the run's steps; the run's
    settings."""
    from activenav.endtoend.agent import load_setting_model
    from activenav.learn.ppo import PPOConfig

    per_update = PPOConfig().num_envs * PPOConfig().num_steps  # the runs' settings: train-nav's defaults
    net = load_setting_model(agent, setting, path, E2E_ROBOT)
    assert (net.config.camera, net.config.views) == MODEL_SETTINGS[setting]
    assert bool(net.config.map_cells) == (agent == "multion")
    run = json.loads((path.parent / f"{path.stem}_run.json").read_text())
    log = (path.parent / f"{path.stem}_train_log.jsonl").read_text().splitlines()
    assert (run["agent"], run["camera"], run["num_goals"]) == (agent, setting, goals)
    assert run["total_steps"] - per_update < json.loads(log[-1])["env_steps"] <= run["total_steps"]
    return run


def test_the_shipped_models_are_their_settings_and_their_logs_name_them():
    """The package's end-to-end models (the three camera settings of each agent: the eval
    defaults; the eight trained on 3-ON episodes) load as the model of their --camera setting, each
    beside the run settings and log that made it; each joint model's run started from its agent's
    fixed model trained on the same episodes, byte for byte."""
    from activenav.endtoend.agent import DATA, shipped_checkpoint
    from activenav.io.model_files import file_digest

    shipped = [(agent, setting, shipped_checkpoint(agent, setting), 1) for agent, setting in
               (("ddppo", "fixed"), ("ddppo", "multi-fixed"), ("ddppo", "joint"), ("multion", "fixed"),
                ("multion", "multi-fixed"), ("multion", "joint"))]
    shipped += [(agent, "fixed", DATA / f"{agent}_fixed_3on.pt", 3) for agent in ("ddppo", "multion")]
    shipped += [(agent, "multi-fixed", DATA / f"{agent}_multi_fixed_3on.pt", 3) for agent in ("ddppo", "multion")]
    shipped += [(agent, "joint", DATA / f"{agent}_joint_3on{variant}.pt", 3) for agent in ("ddppo", "multion")
                for variant in ("", "_ent001")]
    for agent, setting, path, goals in shipped:
        run = _model_beside_its_run(path, agent, setting, goals)
        assert run["ent_coef"] == (0.001 if path.stem.endswith("_ent001") else 0.01)  # MultiON's, or the ablation's
    starts = [(f"{agent}_joint", shipped_checkpoint(agent, "fixed")) for agent in ("ddppo", "multion")]
    starts += [(f"{agent}_joint_3on{variant}", DATA / f"{agent}_fixed_3on.pt") for agent in ("ddppo", "multion")
               for variant in ("", "_ent001")]
    for joint, fixed in starts:
        joint_run = json.loads((DATA / f"{joint}_run.json").read_text())
        assert joint_run["init_from_sha256"] == file_digest(fixed)


def test_the_experiment_models_are_what_docs_training_md_says_made_them():
    """The models of the ablations kept in checkpoints/nav (not shipped; docs/training.md gives
    each one's command) load as the models of their setting, each beside its run settings and
    log; the warm-started runs started from the model named (their agent's 3-ON fixed model, or
    the fixed model trained with random pans), byte for byte, with the camera variants as far
    below their motion as recorded (the default 3 unrecorded), with the entropy weight 0.001;
    only the camera-inputs and area-reward runs' networks read the camera policy's inputs (the
    joint ones' and their fixed-camera control's), only the area-reward runs were paid EXPO's area
    term (0.05 per m², 0.2 for area02), and only the random-pan
    models read the camera offset with the fixed camera; the runs from scratch (the joint one and
    the plain fixed model's further trainings, ddppo_fixed_3on_seedN) from nothing; every run had
    train-nav's default seed 1 but the `_seedN` ones (seed N)."""
    from pathlib import Path

    from activenav.endtoend.agent import DATA
    from activenav.endtoend.nets import load_nav_net, read_nav_checkpoint
    from activenav.io.model_files import file_digest

    folder = Path(__file__).resolve().parents[2] / "checkpoints" / "nav"
    fixed_3on = {agent: DATA / f"{agent}_fixed_3on.pt" for agent in ("ddppo", "multion")}
    runs = {"ddppo_joint_scratch": ("ddppo", "joint", 1, 1_000_000, None, None),
            "ddppo_joint_3on_drop6": ("ddppo", "joint", 3, 600_000, -6.0, fixed_3on["ddppo"]),
            "ddppo_joint_3on_drop6_1200k": ("ddppo", "joint", 3, 1_200_000, -6.0, fixed_3on["ddppo"]),
            "ddppo_joint_3on_drop45": ("ddppo", "joint", 3, 600_000, -4.5, fixed_3on["ddppo"]),
            "ddppo_joint_3on_caminputs": ("ddppo", "joint", 3, 600_000, None, fixed_3on["ddppo"]),
            "ddppo_joint_3on_caminputs_drop6": ("ddppo", "joint", 3, 600_000, -6.0, fixed_3on["ddppo"]),
            "ddppo_joint_3on_area": ("ddppo", "joint", 3, 600_000, None, fixed_3on["ddppo"]),
            "ddppo_joint_3on_area_drop6": ("ddppo", "joint", 3, 600_000, -6.0, fixed_3on["ddppo"]),
            "ddppo_joint_3on_area02_drop6": ("ddppo", "joint", 3, 600_000, -6.0, fixed_3on["ddppo"]),
            "ddppo_joint_3on_area_drop6_seed2": ("ddppo", "joint", 3, 600_000, -6.0, fixed_3on["ddppo"]),
            "ddppo_joint_3on_area_drop6_seed3": ("ddppo", "joint", 3, 600_000, -6.0, fixed_3on["ddppo"]),
            "ddppo_fixed_3on_caminputs_area": ("ddppo", "fixed", 3, 600_000, None, fixed_3on["ddppo"]),
            "ddppo_fixed_3on_caminputs_area_seed2": ("ddppo", "fixed", 3, 600_000, None, fixed_3on["ddppo"]),
            "ddppo_fixed_3on_caminputs_area_seed3": ("ddppo", "fixed", 3, 600_000, None, fixed_3on["ddppo"]),
            "ddppo_fixed_3on_seed2": ("ddppo", "fixed", 3, 1_000_000, None, None),
            "ddppo_fixed_3on_seed3": ("ddppo", "fixed", 3, 1_000_000, None, None),
            "ddppo_fixed_3on_continued": ("ddppo", "fixed", 3, 600_000, None, fixed_3on["ddppo"]),
            "ddppo_fixed_3on_continued_seed2": ("ddppo", "fixed", 3, 600_000, None, fixed_3on["ddppo"]),
            "ddppo_fixed_3on_continued_seed3": ("ddppo", "fixed", 3, 600_000, None, fixed_3on["ddppo"]),
            "ddppo_joint_3on_area_fromcontrol": ("ddppo", "joint", 3, 600_000, None,
                                                 folder / "ddppo_fixed_3on_caminputs_area.pt"),
            "ddppo_fixed_3on_randpan": ("ddppo", "fixed", 3, 400_000, None, fixed_3on["ddppo"]),
            "ddppo_joint_3on_randpan": ("ddppo", "joint", 3, 600_000, None, folder / "ddppo_fixed_3on_randpan.pt"),
            "multion_joint_3on_drop6": ("multion", "joint", 3, 600_000, -6.0, fixed_3on["multion"]),
            "multion_joint_3on_area_drop6": ("multion", "joint", 3, 600_000, -6.0, fixed_3on["multion"]),
            "multion_fixed_3on_caminputs_area": ("multion", "fixed", 3, 600_000, None, fixed_3on["multion"])}
    assert sorted(p.stem for p in folder.glob("*.pt")) == sorted(runs)
    for stem, (agent, setting, goals, total_steps, offset, start) in runs.items():
        run = _model_beside_its_run(folder / f"{stem}.pt", agent, setting, goals)
        config = load_nav_net(folder / f"{stem}.pt").config
        assert run["total_steps"] == total_steps and run.get("init_variant_logit_offset") == offset
        named_seed = re.search(r"_seed(\d+)$", stem)
        seed = int(named_seed.group(1)) if named_seed else 1
        assert read_nav_checkpoint(folder / f"{stem}.pt")["ppo_config"]["seed"] == seed
        paid_area = "_area" in stem
        read_inputs = "_caminputs" in stem or paid_area
        assert run.get("camera_inputs", False) == read_inputs == config.camera_inputs
        assert run.get("area_weight") == ((0.2 if "area02" in stem else 0.05) if paid_area else None)
        panned = 0.2 if stem == "ddppo_fixed_3on_randpan" else None
        assert (run.get("random_pan"), config.camera_offsets) == (panned, 12 if setting == "joint" or panned else 0)
        if start is None:
            assert "init_from_sha256" not in run and run["ent_coef"] == 0.01
            if stem.startswith("ddppo_fixed_3on_seed"):  # the shipped model's settings, but for the seed
                assert run == json.loads((DATA / "ddppo_fixed_3on_run.json").read_text())
        else:
            assert run["init_from_sha256"] == file_digest(start) and run["ent_coef"] == 0.001
