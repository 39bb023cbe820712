"""What makes a PPO run resumable exactly: the RNG states saved with a checkpoint, the metrics lines
of updates after it dropped on resume, the keys a resumable checkpoint holds, and how a trainer
stores its network (`PolicyFiles`)."""

from __future__ import annotations

import json
import random
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from activenav.errors import CheckpointError
from activenav.io.atomic import write_text


def rng_states(trainer_rng: np.random.Generator) -> dict:
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    return {
        "torch": torch.get_rng_state(),
        "numpy": [kind, torch.from_numpy(keys.astype(np.int64)), pos, has_gauss, cached],
        "python": random.getstate(),
        "trainer": trainer_rng.bit_generator.state,
    }


def set_rng_states(states: dict, trainer_rng: np.random.Generator) -> None:
    torch.set_rng_state(states["torch"])
    kind, keys, pos, has_gauss, cached = states["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
    random.setstate((states["python"][0], tuple(states["python"][1]), states["python"][2]))
    trainer_rng.bit_generator.state = states["trainer"]


def keep_metrics_until(path: Path, update: int) -> None:
    """Drop metric lines written after the checkpoint being resumed (atomic rewrite)."""
    if not path.exists():
        return
    lines = path.read_text().splitlines()
    kept = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            row_update = int(json.loads(line)["update"])
        except (ValueError, KeyError, TypeError):
            if number == len(lines):  # a torn last line of a killed run
                break
            raise CheckpointError(path, f"line {number} is not a metrics record; remove it to resume") from None
        if row_update <= update:
            kept.append(line)
    write_text(path, "".join(ln + "\n" for ln in kept))


RESUME_KEYS = ("model", "optimizer", "rng", "update", "env_steps", "envs", "done", "hidden")
"""What a training checkpoint must hold to be resumed."""


@dataclass(frozen=True)
class PolicyFiles:
    """How a trainer stores its network in checkpoint.pt: `save(path, net, **extra)` writes it
    atomically with the extra keys, `read(path)` returns a checkpoint's payload, and
    `stored_config(payload, path)` the network configuration in it (both CheckpointError when it
    is not one of theirs); `config` is this run's network configuration (a dataclass)."""

    save: Callable[..., None]
    read: Callable[[Path], dict]
    stored_config: Callable[[dict, Path], object]
    config: object
