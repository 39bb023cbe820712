"""`activenav train-camera`: PPO training of the EXPO camera policy on the full stack.

Each of the --workers processes (with --ray, Ray actors: activenav.ray_cluster) steps its share
of the --num-envs `CameraTrainingEnv`s (raycast
world -> mapper -> FBE picks the nav action -> the learner's camera action);
`activenav.rl.ppo.train` does the rest (metrics.jsonl, atomic checkpoint.pt, exact --resume).
Training scenes: procedural houses plus the LIFULL *train* split; LIFULL plans of the val and
test splits are never trained on, whatever --scenes names.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from activenav.camera.reward import RewardConfig
from activenav.errors import InputError
from activenav.sim.scenes import default_lifull_root, lifull_split, scene_ids_from_path

log = logging.getLogger(__name__)

TRAIN_PROCEDURAL_OFFSET = 500_000
"""Procedural training houses are procedural:<offset + i>; the default episode suite of `run` /
`eval` starts at procedural:0, so the houses used for training are not the ones evaluated on."""


def _lifull_stem(scene_id: str) -> str:
    return Path(scene_id.split(":", 1)[1]).stem


def training_scene_ids(scenes: Path | None, num_procedural: int, num_houses: int = 0) -> list[str]:
    """Scene ids to train on: `num_procedural` procedural houses, the first `num_houses` houses of
    the house benchmark's train split, plus the LIFULL train-split plans of `scenes` (default: the
    shared LIFULL folder when there is one). LIFULL plans of the val / test splits are dropped;
    other ids (ROS maps) are kept."""
    from activenav.sim.scenes import HouseSceneIds

    ids = [f"procedural:{TRAIN_PROCEDURAL_OFFSET + i}" for i in range(num_procedural)]
    ids += HouseSceneIds("train")[:num_houses]
    source = scenes if scenes is not None else default_lifull_root()
    if source is not None:
        ids += [i for i in scene_ids_from_path(source)
                if not i.startswith("lifull:") or lifull_split(_lifull_stem(i)) == "train"]
    if not ids:
        raise InputError(scenes if scenes is not None else "--scenes",
                         "no training scenes (no LIFULL train-split plans, --procedural 0 and --houses 0)")
    return ids


DEFAULT_WORKERS = 2
"""Worker processes when --workers is not given: one per core of the 2-core machine the trainer
was measured on (docs/training.md), fewer only when there are fewer envs."""


@dataclass(frozen=True)
class EnvFactory:
    """Picklable make_env(index) for the worker processes."""

    scene_ids: tuple[str, ...]
    max_steps: int = 500
    reward: RewardConfig = RewardConfig()
    action_frame: str = "world"

    def __call__(self, index: int):
        from activenav.camera.train_env import CameraTrainingEnv, TrainEnvConfig
        from activenav.task.multion import TaskConfig

        return CameraTrainingEnv(self.scene_ids, config=TrainEnvConfig(
            task=TaskConfig(max_steps=self.max_steps), reward=self.reward,
            action_frame=self.action_frame))


def run_settings(args: argparse.Namespace, ids: list[str]) -> dict:
    """What decides a run's environments besides the PPO config (kept in OUT/run.json; a resume
    must ask for the same)."""
    return {"scenes": len(ids), "scenes_sha256": hashlib.sha256("\n".join(ids).encode()).hexdigest(),
            "max_steps": args.max_steps, "reward": asdict(reward_from_args(args)), "total_steps": args.total_steps,
            "action_frame": args.action_frame, "learning_rate": args.learning_rate,
            "anneal_lr": not args.constant_lr}


def reward_from_args(args: argparse.Namespace) -> RewardConfig:
    return RewardConfig(heading_weight=args.heading_weight, turn_weight=args.turn_weight,
                        goal_weight=args.goal_weight, collision_weight=args.collision_weight,
                        progress_weight=args.progress_weight, path_area_weight=args.path_area_weight)


def minibatches_for(num_envs: int, wanted: int = 4) -> int:
    """The largest divisor of num_envs not above `wanted` (PPO splits whole env sequences)."""
    return max(d for d in range(1, min(wanted, num_envs) + 1) if num_envs % d == 0)


def export_policy(run_checkpoint: str | Path, dest: str | Path) -> dict:
    """Write the network of a training checkpoint without the optimizer / RNG / env state (the
    file shipped as activenav/data/expo_fbe.pt); returns the metadata kept beside the weights."""
    from activenav.camera.expo import load_expo_net, read_checkpoint, save_expo_checkpoint

    payload = read_checkpoint(run_checkpoint)
    meta = {"update": int(payload["update"]), "env_steps": int(payload["env_steps"]),
            "ppo_config": payload.get("ppo_config", {})}
    save_expo_checkpoint(dest, load_expo_net(run_checkpoint), **meta)
    return meta


def train_camera_command(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from activenav.camera.expo_policy import ExpoNetConfig
    from activenav.rl.ppo import PPOConfig, train

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(out, "--out must be a folder")
    ckpt = out / "checkpoint.pt"
    if not args.resume and ckpt.exists():
        raise InputError(ckpt, "already exists; pass --resume to continue this run or choose another --out")
    if args.resume and not ckpt.exists():
        raise InputError(ckpt, "no checkpoint to resume from")
    workers = min(DEFAULT_WORKERS, args.num_envs) if args.workers is None else args.workers
    if workers > args.num_envs:
        raise InputError("--workers", f"{workers} workers for {args.num_envs} envs (at most one worker per env)")
    ids = training_scene_ids(args.scenes, args.procedural, args.houses)
    settings = run_settings(args, ids)
    settings_path = out / "run.json"
    if args.resume and settings_path.is_file():
        try:
            before = json.loads(settings_path.read_text())
        except (OSError, ValueError):
            raise InputError(settings_path, "is not the run's settings (unreadable JSON)") from None
        if isinstance(before, dict) and isinstance(before.get("reward"), dict):  # reward terms added since: their
            before["reward"] = {**asdict(RewardConfig()), **before["reward"]}  # default is what that run used
        if isinstance(before, dict):
            if "action_frame" not in before:  # likewise: runs before it said body-relative or world-frame
                before["action_frame"] = "body" if before.pop("body_relative_actions", False) else "world"
            before.setdefault("learning_rate", PPOConfig().learning_rate)  # and at the paper's annealed rate
            before.setdefault("anneal_lr", True)
        changed = sorted(k for k in settings if not isinstance(before, dict) or before.get(k, settings[k]) != settings[k])
        if changed:  # a key the file lacks (written by an older version) is not held against it
            raise InputError(settings_path, f"--resume with other settings than the run's ({', '.join(changed)})")
    if args.resume:
        from activenav.camera.expo import read_checkpoint

        done_steps = int(read_checkpoint(ckpt).get("env_steps", 0))  # a corrupt file fails here, before the workers
    else:
        done_steps = 0
    cfg = PPOConfig(num_envs=args.num_envs, num_workers=workers, num_minibatches=minibatches_for(args.num_envs),
                    total_env_steps=args.total_steps, checkpoint_every=args.checkpoint_every, seed=args.seed,
                    learning_rate=args.learning_rate, anneal_lr=not args.constant_lr)
    if cfg.num_updates < 1:
        raise InputError("--total-steps", f"{args.total_steps} is less than one rollout "
                         f"({cfg.num_steps} steps x {cfg.num_envs} envs)")
    if not args.resume or not settings_path.is_file():  # a new run (a stale file of a killed one is replaced)
        from activenav.atomic import output_folder, write_text

        output_folder(out)
        write_text(settings_path, json.dumps(settings, indent=1) + "\n")
    log.info("training on %d scenes, %d updates of %d env steps", len(ids), cfg.num_updates,
             cfg.num_steps * cfg.num_envs)
    per_update = cfg.num_steps * cfg.num_envs
    if done_steps >= cfg.num_updates * per_update:
        print(f"{ckpt}: the run is finished ({done_steps} of {cfg.num_updates * per_update} env steps); nothing to do")
        return 0
    bar = tqdm(total=cfg.num_updates * per_update, initial=done_steps, unit="step", desc="train-camera",
               file=sys.stderr, dynamic_ncols=True)  # a resumed run starts where it is

    def on_update(m: dict) -> None:
        bar.update(per_update)
        bar.set_postfix({"env-steps/s": f"{m['env_steps_per_s']:.0f}", "reward": f"{m['reward_total']:.3f}",
                         "entropy": f"{m['entropy']:.3f}"}, refresh=False)

    try:
        train(cfg, EnvFactory(tuple(ids), args.max_steps, reward_from_args(args), args.action_frame), out,
              net_config=ExpoNetConfig(action_frame=args.action_frame), resume=args.resume,
              on_update=on_update, ray_address=args.ray)
    finally:
        bar.close()
    print(f"checkpoint: {ckpt}\nmetrics: {out / 'metrics.jsonl'}")
    return 0
