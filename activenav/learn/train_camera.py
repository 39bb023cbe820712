"""What `activenav train-camera` trains on: the scenes and the picklable env factory of the workers
(the command itself: activenav.app.train).

Each of the --workers processes (with --ray, Ray actors: activenav.ray_cluster) steps its share
of the --num-envs `CameraTrainingEnv`s (raycast
world -> mapper -> FBE picks the nav action -> the learner's camera action);
`activenav.learn.ppo.train` does the rest (metrics.jsonl, atomic checkpoint.pt, exact --resume).
Training scenes: procedural houses plus the LIFULL *train* split; LIFULL plans of the val and
test splits are never trained on, whatever --scenes names.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from activenav.camera.base import LOOKAHEAD_AHEAD_M, LOOKAHEAD_MAX_OFFSET_DEG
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
    lookahead: tuple[float, float] = (LOOKAHEAD_AHEAD_M, LOOKAHEAD_MAX_OFFSET_DEG)
    """The look-ahead rule's (ahead_m, max_offset_deg), `TrainEnvConfig.lookahead`."""

    def __call__(self, index: int):
        from activenav.learn.camera_env import CameraTrainingEnv, TrainEnvConfig
        from activenav.task.multion import TaskConfig

        return CameraTrainingEnv(self.scene_ids, config=TrainEnvConfig(
            task=TaskConfig(max_steps=self.max_steps), reward=self.reward,
            action_frame=self.action_frame, lookahead=self.lookahead))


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
