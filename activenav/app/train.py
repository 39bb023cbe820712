"""The training commands, `activenav train-camera`, `activenav train-nav` and `activenav
train-occant`: their options turned into configs, the run folder's settings checked on --resume,
the progress bar and what is printed. The training itself is activenav.learn (PPO on the
camera-training env or the end-to-end navigation env; the OccAnt trainer).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import sys
from dataclasses import asdict, replace
from pathlib import Path

from activenav.camera.reward import RewardConfig
from activenav.errors import InputError
from activenav.learn.train_camera import DEFAULT_WORKERS, EnvFactory, minibatches_for, training_scene_ids

log = logging.getLogger(__name__)


def _shared_settings(args: argparse.Namespace, ids: list[str]) -> dict:
    """The run.json entries train-camera and train-nav both keep: scenes, episode length, budget,
    learning-rate schedule and seed."""
    return {"scenes": len(ids), "scenes_sha256": hashlib.sha256("\n".join(ids).encode()).hexdigest(),
            "max_steps": args.max_steps, "total_steps": args.total_steps, "learning_rate": args.learning_rate,
            "anneal_lr": not args.constant_lr, "seed": args.seed}


def run_settings(args: argparse.Namespace, ids: list[str]) -> dict:
    """What decides a camera run's environments besides the PPO config, and its seed (kept in
    OUT/run.json; a resume must ask for the same)."""
    return {**_shared_settings(args, ids), "reward": asdict(reward_from_args(args)), "action_frame": args.action_frame}


def reward_from_args(args: argparse.Namespace) -> RewardConfig:
    if args.versus_rule and args.action_frame != "lookahead":
        raise InputError("--versus-rule", "pays relative to the look-ahead rule: it needs --action-frame lookahead")
    if args.versus_rule and args.path_area_weight:
        raise InputError("--versus-rule", "does not pay the path-area term relative to the rule: "
                                          "leave --path-area-weight at 0")
    return RewardConfig(heading_weight=args.heading_weight, turn_weight=args.turn_weight,
                        goal_weight=args.goal_weight, collision_weight=args.collision_weight,
                        progress_weight=args.progress_weight, path_area_weight=args.path_area_weight,
                        versus_rule=args.versus_rule)


def _prepare_run(args: argparse.Namespace, settings: dict, read_checkpoint, upgrade=None) -> int:
    """Check --out and --resume against the run folder and its run.json (a resume must ask for the
    run's settings; `upgrade(before)` fills in keys older versions did not write); returns the env
    steps the checkpoint has done (0 for a new run). InputError on any mismatch."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(out, "--out must be a folder")
    ckpt = out / "checkpoint.pt"
    if not args.resume and ckpt.exists():
        raise InputError(ckpt, "already exists; pass --resume to continue this run or choose another --out")
    if args.resume and not ckpt.exists():
        raise InputError(ckpt, "no checkpoint to resume from")
    settings_path = out / "run.json"
    if args.resume and settings_path.is_file():
        try:
            before = json.loads(settings_path.read_text())
        except (OSError, ValueError):
            raise InputError(settings_path, "is not the run's settings (unreadable JSON)") from None
        if isinstance(before, dict) and upgrade is not None:
            upgrade(before)
        changed = sorted(k for k in settings if not isinstance(before, dict) or before.get(k, settings[k]) != settings[k])
        if changed:  # a key the file lacks (written by an older version) is not held against it
            raise InputError(settings_path, f"--resume with other settings than the run's ({', '.join(changed)})")
    # a corrupt checkpoint fails here, before the workers
    return int(read_checkpoint(ckpt).get("env_steps", 0)) if args.resume else 0


def _workers(args: argparse.Namespace) -> int:
    workers = min(DEFAULT_WORKERS, args.num_envs) if args.workers is None else args.workers
    if workers > args.num_envs:
        raise InputError("--workers", f"{workers} workers for {args.num_envs} envs (at most one worker per env)")
    return workers


def _start_run(args: argparse.Namespace, cfg, settings: dict, done_steps: int, name: str):
    """Write run.json of a new run; None when the run is already finished (said on stdout), else
    (on_update callback, the progress bar to close)."""
    from tqdm import tqdm

    out = Path(args.out)
    if cfg.num_updates < 1:
        raise InputError("--total-steps", f"{args.total_steps} is less than one rollout "
                         f"({cfg.num_steps} steps x {cfg.num_envs} envs)")
    if not args.resume or not (out / "run.json").is_file():  # a new run (a stale file of a killed one is replaced)
        from activenav.io.atomic import output_folder, write_text

        output_folder(out)
        write_text(out / "run.json", json.dumps(settings, indent=1) + "\n")
    per_update = cfg.num_steps * cfg.num_envs
    log.info("%s: %d updates of %d env steps", name, cfg.num_updates, per_update)
    if done_steps >= cfg.num_updates * per_update:
        print(f"{out / 'checkpoint.pt'}: the run is finished ({done_steps} of {cfg.num_updates * per_update} env steps); "
              "nothing to do")
        return None
    bar = tqdm(total=cfg.num_updates * per_update, initial=done_steps, unit="step", desc=name,
               file=sys.stderr, dynamic_ncols=True)  # a resumed run starts where it is

    def on_update(m: dict) -> None:
        bar.update(per_update)
        bar.set_postfix({"env-steps/s": f"{m['env_steps_per_s']:.0f}", "reward": f"{m['reward_total']:.3f}",
                         "entropy": f"{m['entropy']:.3f}"}, refresh=False)

    return on_update, bar


def _upgrade_camera_settings(before: dict) -> None:
    """run.json keys added to train-camera since the first runs: their default is what those runs used."""
    from activenav.learn.ppo import PPOConfig

    if isinstance(before.get("reward"), dict):
        before["reward"] = {**asdict(RewardConfig()), **before["reward"]}
    if "action_frame" not in before:  # runs before it said body-relative or world-frame
        before["action_frame"] = "body" if before.pop("body_relative_actions", False) else "world"
    before.setdefault("learning_rate", PPOConfig().learning_rate)  # and at the paper's annealed rate
    before.setdefault("anneal_lr", True)


def train_camera_command(args: argparse.Namespace) -> int:
    from activenav.camera.expo import read_checkpoint
    from activenav.camera.expo_policy import ExpoNetConfig
    from activenav.learn.ppo import PPOConfig, train

    workers = _workers(args)
    ids = training_scene_ids(args.scenes, args.procedural, args.houses)
    settings = run_settings(args, ids)
    done_steps = _prepare_run(args, settings, read_checkpoint, _upgrade_camera_settings)
    cfg = PPOConfig(num_envs=args.num_envs, num_workers=workers, num_minibatches=minibatches_for(args.num_envs),
                    total_env_steps=args.total_steps, checkpoint_every=args.checkpoint_every, seed=args.seed,
                    learning_rate=args.learning_rate, anneal_lr=not args.constant_lr)
    started = _start_run(args, cfg, settings, done_steps, "train-camera")
    if started is None:
        return 0
    on_update, bar = started
    log.info("training on %d scenes", len(ids))
    try:
        net_config = ExpoNetConfig(action_frame=args.action_frame)  # the rule's settings: the network's, in both
        rule = (net_config.lookahead_ahead_m, net_config.lookahead_max_offset_deg)
        train(cfg, EnvFactory(tuple(ids), args.max_steps, reward_from_args(args), args.action_frame, rule), args.out,
              net_config=net_config, resume=args.resume,
              on_update=on_update, ray_address=args.ray)
    finally:
        bar.close()
    print(f"checkpoint: {Path(args.out) / 'checkpoint.pt'}\nmetrics: {Path(args.out) / 'metrics.jsonl'}")
    return 0


def train_nav_command(args: argparse.Namespace) -> int:
    from activenav.endtoend.actions import MODEL_SETTINGS, SWEEP_STEPS
    from activenav.endtoend.nets import read_nav_checkpoint
    from activenav.endtoend.warm_start import CAMERA_VARIANT_LOGIT_OFFSET, dropped_inputs
    from activenav.learn.nav_env import NavEnvConfig
    from activenav.learn.ppo import PPOConfig
    from activenav.learn.train_nav import NavEnvFactory, net_config_for, train_nav
    from activenav.task.multion import TaskConfig

    if args.max_steps <= SWEEP_STEPS:
        raise InputError("--max-steps", f"{args.max_steps}: the forced sweep alone takes {SWEEP_STEPS} steps")
    workers = _workers(args)
    ids = training_scene_ids(args.scenes, args.procedural, args.houses)
    camera, views = MODEL_SETTINGS[args.camera]
    if args.random_pan is not None and args.camera != "fixed":
        raise InputError("--random-pan", f"pans the camera of a fixed-camera run; --camera is {args.camera}")
    env = NavEnvConfig(num_goals=args.num_goals, task=TaskConfig(max_steps=args.max_steps), camera=camera, views=views,
                       pose=args.agent == "multion", camera_inputs=args.camera_inputs, random_pan=args.random_pan or 0.0,
                       area_weight=args.area_reward or 0.0)
    settings = {"agent": args.agent, "camera": args.camera, "num_goals": args.num_goals, **_shared_settings(args, ids),
                "ent_coef": args.entropy_coef}
    if args.camera_inputs:  # recorded only when set: the settings of the runs from before them stay as they were
        settings["camera_inputs"] = True
    if args.random_pan is not None:
        settings["random_pan"] = args.random_pan
    if args.area_reward is not None:
        settings["area_weight"] = args.area_reward
    init_from, variant_offset = None, CAMERA_VARIANT_LOGIT_OFFSET
    if args.init_from is not None:
        from activenav.endtoend.agent import load_setting_model
        from activenav.endtoend.observation import E2E_ROBOT
        from activenav.io.model_files import file_digest

        if args.camera not in ("joint", "fixed"):
            raise InputError("--init-from", f"starts a joint or fixed-camera network from a fixed-camera model; "
                                            f"--camera is {args.camera}")
        init_from = load_setting_model(args.agent, "fixed", args.init_from, E2E_ROBOT)
        dropped = dropped_inputs(init_from.config, net_config_for(env, args.agent))
        if dropped:
            raise InputError(args.init_from, f"reads the {' and the '.join(dropped)}, which this run does not give "
                                             "(--camera-inputs gives the camera policy's inputs, --random-pan or "
                                             "--camera joint the camera offset)")
        settings["init_from_sha256"] = file_digest(args.init_from)
        if args.camera_variant_drop is not None:
            if args.camera != "joint":
                raise InputError("--camera-variant-drop", f"sets the camera variants of a joint start; --camera is "
                                                          f"{args.camera}")
            variant_offset = settings["init_variant_logit_offset"] = -args.camera_variant_drop
    elif args.camera_variant_drop is not None:
        raise InputError("--camera-variant-drop", "sets the start of a network warm-started with --init-from")
    done_steps = _prepare_run(args, settings, read_nav_checkpoint)
    cfg = PPOConfig(num_envs=args.num_envs, num_workers=workers, num_minibatches=minibatches_for(args.num_envs),
                    total_env_steps=args.total_steps, checkpoint_every=args.checkpoint_every, seed=args.seed,
                    learning_rate=args.learning_rate, anneal_lr=not args.constant_lr, ent_coef=args.entropy_coef)
    started = _start_run(args, cfg, settings, done_steps, "train-nav")
    if started is None:
        return 0
    on_update, bar = started
    log.info("training %s (%s camera) on %d scenes", args.agent, args.camera, len(ids))
    try:
        train_nav(cfg, NavEnvFactory(tuple(ids), env), args.out, args.agent, resume=args.resume, on_update=on_update,
                  init_from=init_from, init_variant_logit_offset=variant_offset)
    finally:
        bar.close()
    print(f"checkpoint: {Path(args.out) / 'checkpoint.pt'}\nmetrics: {Path(args.out) / 'metrics.jsonl'}")
    return 0


def occant_config_from_args(args: argparse.Namespace):
    """TrainConfig from the `activenav train-occant` options (defined in activenav.app.cli; InputError
    for values out of range)."""
    from activenav.learn.occant_data import HOUSE_SEED_BLOCKS, SPLIT_TRAIN, DataConfig
    from activenav.learn.occant_train import TrainConfig

    for name in ("house_scenes", "procedural_scenes", "lifull_scenes"):
        if getattr(args, name) < 0:
            raise InputError(f"--{name.replace('_', '-')}", f"must be >= 0, got {getattr(args, name)}")
    if args.house_scenes > len(HOUSE_SEED_BLOCKS[SPLIT_TRAIN]):
        raise InputError("--house-scenes", f"at most {len(HOUSE_SEED_BLOCKS[SPLIT_TRAIN])} (the training block of the "
                                           f"house benchmark's train split), got {args.house_scenes}")
    for name in ("samples_per_scene", "epochs", "batch_size"):
        if getattr(args, name) <= 0:
            raise InputError(f"--{name.replace('_', '-')}", f"must be > 0, got {getattr(args, name)}")
    if not args.lr > 0:
        raise InputError("--lr", f"must be > 0, got {args.lr}")
    d = TrainConfig()
    data = DataConfig(house_scenes=args.house_scenes, procedural_scenes=args.procedural_scenes, lifull_scenes=args.lifull_scenes,
                      samples_per_scene=args.samples_per_scene, seed=args.seed)
    return TrainConfig(out_dir=args.out, data_dir=args.data_dir, data=data, val_data=replace(d.val_data, seed=args.seed),
                       epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                       resume=args.resume)


def progress_bar(items, description: str):
    """`items` behind a tqdm bar on stderr (the OccAnt trainer's `track`)."""
    from tqdm import tqdm

    return tqdm(items, desc=description, file=sys.stderr, dynamic_ncols=True)
