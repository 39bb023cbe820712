"""Supervised training (`activenav train-occant`, activenav.app.train) of the OccAnt-style anticipation model.

Data: npz shards of activenav.learn.occant_data (generated into `data_dir` on first use, deterministic).
Loss: binary cross-entropy of both logit channels (occupied, explored), averaged over the
inferable cells of each window (the shards' mask). Augmentation: a left-right mirror of the
window (the camera sits on its vertical axis of symmetry) with probability 1/2.

Outputs in `out_dir`, after every epoch:
- `checkpoint.pt`: model, optimizer, scheduler, RNG states, epoch (atomic: temporary file + os.replace);
- `occant.pt`: the model alone (activenav.navigation.save_occant_model), what the `occant` planner reads;
- `train_log.jsonl`: one line per epoch (train loss, validation loss, validation IoU/accuracy).
`resume=True` continues after the last completed epoch of `checkpoint.pt` with the same batches
and augmentation draws an uninterrupted run would have had.
"""

import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from activenav.errors import CheckpointError, InputError
from activenav.io.atomic import output_folder, write_text
from activenav.io.checkpoint import read_checkpoint, write_checkpoint
from activenav.learn.occant_data import (SPLIT_TRAIN, SPLIT_VAL, DataConfig, Dataset, Track, generate_split, load_split,
                                         untracked)
from activenav.navigation import save_occant_model
from mapping.cells import EXPLORED, OBSTACLE
from planners.anticipation import OccAntConfig, anticipation_window
from planners.occant import OccAntModel

log = logging.getLogger(__name__)

TRAINER_FORMAT = "activenav-occant-trainer-v1"
"""`format` entry of the trainer's checkpoint.pt."""


@dataclass(frozen=True)
class TrainConfig:
    """The trainer's settings. Its data are rendered for the default robot (`RobotConfig()`, which
    `generate_split` takes): a model for another camera or map needs data generated for it."""

    out_dir: Path = Path("runs/occant")
    """Folder of checkpoint.pt, occant.pt and train_log.jsonl."""
    data_dir: Path | None = None
    """Folder of the npz shards (generated there when absent); None = out_dir / "data"."""
    data: DataConfig = DataConfig()
    """Training split: scenes, frames per scene, seed."""
    val_data: DataConfig = DataConfig(house_scenes=12, lifull_scenes=40, samples_per_scene=24)
    """Validation split (held-out scenes, see activenav.learn.occant_data), evaluated after every epoch."""
    model: OccAntConfig = OccAntConfig()
    """Network and inference thresholds."""
    epochs: int = 5
    """Passes over the training samples."""
    batch_size: int = 96
    """Samples per optimizer step."""
    lr: float = 2e-3
    """Adam learning rate at the start; cosine-annealed to lr_min over all steps."""
    lr_min: float = 1e-4
    """Learning rate at the last step."""
    weight_decay: float = 0.0
    """Adam L2 weight decay."""
    seed: int = 0
    """Seed of initialisation, batch order and augmentation."""
    threads: int = 1
    """torch CPU threads (on a shared 2-core machine one thread trains 2-5x faster than two)."""
    max_steps: int | None = None
    """Stop each epoch after this many optimizer steps (tiny smoke runs); None = the whole epoch."""
    resume: bool = False
    """Continue from out_dir/checkpoint.pt (a finished run returns at once)."""


@dataclass
class TrainResult:
    model_path: Path
    """The model-only checkpoint (occant.pt)."""
    history: list[dict] = field(default_factory=list)
    """One dict per epoch, as in train_log.jsonl."""


def masked_bce(logits: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean BCE over both channels of the masked cells (mask (B, n, n) of 0/1)."""
    per_cell = F.binary_cross_entropy_with_logits(logits, labels, reduction="none").sum(dim=1)
    return (per_cell * mask).sum() / (2.0 * mask.sum()).clamp(min=1.0)


def _scores(pred: np.ndarray, truth: np.ndarray, region: np.ndarray) -> dict[str, float]:
    p, t = pred[region], truth[region]
    inter, union = np.count_nonzero(p & t), np.count_nonzero(p | t)
    return {"iou": float(inter / union) if union else float("nan"),
            "accuracy": float(np.mean(p == t)) if p.size else float("nan")}


CLOSING_KERNEL_CELLS = 5
"""Side of the square structuring element of the closing baseline (0.4 m at 0.08 m cells)."""


def closing_baseline(windows: np.ndarray, kernel_cells: int = CLOSING_KERNEL_CELLS) -> np.ndarray:
    """bool (N, C, S, S): a morphological closing of every channel of the depth projections
    `windows` (nonzero = set). Unlike the projection itself it can score on cells depth did not
    see: gaps up to kernel_cells - 1 between seen obstacle cells become obstacles (a wall seen
    in pieces), holes in the seen floor become explored."""
    kernel = np.ones((kernel_cells, kernel_cells), dtype=np.uint8)
    pad = kernel_cells  # zero margin: cv2's erosion ignores the border, which would keep dilated edges
    out = np.empty(windows.shape, dtype=bool)
    for i in range(windows.shape[0]):
        for c in range(windows.shape[1]):
            ch = np.pad((windows[i, c] != 0).astype(np.uint8), pad)
            out[i, c] = cv2.morphologyEx(ch, cv2.MORPH_CLOSE, kernel)[pad:-pad, pad:-pad] != 0
    return out


def evaluate(model: OccAntModel, data: Dataset, batch_size: int = 256) -> dict:
    """IoU / accuracy of the anticipated windows (model.anticipate, nonzero = set) against the
    labels, of the "copy the depth projection" baseline and of its morphological closing
    (`closing_baseline`), per channel, over the masked cells depth did not see ("unseen") and
    over all masked cells ("all"). Also the masked BCE ("loss")."""
    preds, bases, closed, truths, unseen, masks, loss_sum, weight = [], [], [], [], [], [], 0.0, 0.0
    for start in range(0, len(data), batch_size):
        idx = np.arange(start, min(start + batch_size, len(data)))
        x, y, m = data.batch(idx)
        with torch.inference_mode():
            logits = model(torch.from_numpy(x))
            loss_sum += float(masked_bce(logits, torch.from_numpy(y), torch.from_numpy(m))) * float(m.sum())
            weight += float(m.sum())
        windows = (x != 0).astype(np.uint8) * 255
        preds.append(anticipation_window(model.config, windows, torch.sigmoid(logits).numpy()) != 0)
        bases.append(windows != 0)
        closed.append(closing_baseline(windows))
        truths.append(y != 0)
        masks.append(m != 0)
        unseen.append((m != 0) & (x[:, EXPLORED] == 0))
    pred, base, truth = np.concatenate(preds), np.concatenate(bases), np.concatenate(truths)
    regions = {"unseen": np.concatenate(unseen), "all": np.concatenate(masks)}
    out = {"loss": loss_sum / max(weight, 1.0), "samples": len(data)}
    for method, p in (("model", pred), ("depth_copy", base), ("closing", np.concatenate(closed))):
        for region, r in regions.items():
            for name, ch in (("occupied", OBSTACLE), ("explored", EXPLORED)):
                for k, v in _scores(p[:, ch], truth[:, ch], r).items():
                    out[f"{method}/{region}/{name}_{k}"] = v
    out["unseen_cells"] = int(regions["unseen"].sum())
    return out


def _load_or_generate(cfg: TrainConfig, track: Track) -> tuple[Dataset, Dataset]:
    data_dir = Path(cfg.data_dir) if cfg.data_dir is not None else Path(cfg.out_dir) / "data"
    out = []
    for split, data_cfg in ((SPLIT_TRAIN, cfg.data), (SPLIT_VAL, cfg.val_data)):
        stamp = data_dir / f"{split}.json"
        wanted = json.dumps(asdict(data_cfg), sort_keys=True)
        if not stamp.is_file() or stamp.read_text() != wanted:
            for old in data_dir.glob(f"{split}-[0-9][0-9][0-9].npz"):
                old.unlink()
            generate_split(split, data_dir, data_cfg, track=track)
            write_text(stamp, wanted)
        try:
            out.append(load_split(data_dir, split))
        except ValueError as err:
            raise InputError(data_dir, str(err)) from None
    return out[0], out[1]


def _rng_state(rng: np.random.Generator) -> dict:
    return {"torch": torch.get_rng_state(), "trainer": rng.bit_generator.state}


def _save_trainer(path: Path, model, optimizer, scheduler, epoch: int, rng, cfg: TrainConfig, history) -> None:
    payload = {"epoch": epoch, "model_config": asdict(cfg.model),
               "data_config": _data_settings(cfg),
               "model": model.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
               "rng": _rng_state(rng), "history": history}
    write_checkpoint(path, TRAINER_FORMAT, payload)


def _load_trainer(path: Path, cfg: TrainConfig) -> dict:
    payload = read_checkpoint(path, TRAINER_FORMAT, "an OccAnt trainer")
    saved = dict(payload.get("model_config", {}))
    if "widths" in saved:
        saved["widths"] = tuple(saved["widths"])
    if saved != asdict(cfg.model):
        raise CheckpointError(path, f"written for model {saved}, not {asdict(cfg.model)}")
    data = payload.get("data_config")  # absent in checkpoints written before it was kept
    if data is not None and data != _data_settings(cfg):
        raise CheckpointError(path, f"written for other training data ({data} vs {_data_settings(cfg)}): "
                                    "resume with the run's options or use another --out")
    return payload


def _data_settings(cfg: TrainConfig) -> dict:
    """The data configs a trainer checkpoint was made with (a resume on other data is refused)."""
    return {"train": asdict(cfg.data), "val": asdict(cfg.val_data)}


def _write_log(path: Path, history: list[dict]) -> None:
    """Rewrite the JSONL log atomically with the given epochs (drops lines of epochs not checkpointed)."""
    write_text(path, "".join(json.dumps(h, sort_keys=True) + "\n" for h in history))


def train(config: TrainConfig, track: Track = untracked) -> TrainResult:
    """Train (or resume) the anticipation model; returns the model checkpoint path and the log.
    `track` wraps the data generation's and each epoch's loops (the CLI passes progress bars)."""
    cfg = config
    for data_cfg in (cfg.data, cfg.val_data):
        if data_cfg.inferable_radius_m != cfg.model.inferable_radius_m:
            raise InputError("train-occant", f"data inferable_radius_m {data_cfg.inferable_radius_m} != model "
                             f"{cfg.model.inferable_radius_m}: the loss mask must be the region the model claims")
    out = output_folder(cfg.out_dir)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    train_data, val_data = _load_or_generate(cfg, track)
    model = OccAntModel(cfg.model)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = -(-len(train_data) // cfg.batch_size)
    if cfg.max_steps is not None:
        steps_per_epoch = min(steps_per_epoch, cfg.max_steps)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=max(1, cfg.epochs * steps_per_epoch),
                                                           eta_min=cfg.lr_min)
    ckpt_path, model_path, log_path = out / "checkpoint.pt", out / "occant.pt", out / "train_log.jsonl"
    history: list[dict] = []
    start_epoch = 0
    if cfg.resume and ckpt_path.is_file():
        payload = _load_trainer(ckpt_path, cfg)
        model.load_state_dict(payload["model"])
        optimizer.load_state_dict(payload["optimizer"])
        scheduler.load_state_dict(payload["scheduler"])
        torch.set_rng_state(payload["rng"]["torch"])
        rng.bit_generator.state = payload["rng"]["trainer"]
        history = list(payload["history"])
        start_epoch = int(payload["epoch"]) + 1
        _write_log(log_path, history)
        log.info("resuming %s after epoch %d", ckpt_path, start_epoch - 1)
    elif cfg.resume:
        log.info("resume: no %s, starting afresh", ckpt_path)
    for epoch in range(start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        model.train()
        order = rng.permutation(len(train_data))
        flips = rng.random(len(train_data)) < 0.5
        total, count = 0.0, 0
        for step in track(range(steps_per_epoch), f"epoch {epoch + 1}/{cfg.epochs}"):
            idx = order[step * cfg.batch_size:(step + 1) * cfg.batch_size]
            x, y, m = data = train_data.batch(idx)
            flip = flips[step * cfg.batch_size:(step + 1) * cfg.batch_size]
            for arr in data:
                arr[flip] = arr[flip][..., ::-1]
            loss = masked_bce(model(torch.from_numpy(x)), torch.from_numpy(y), torch.from_numpy(m))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            scheduler.step()
            value = loss.item()
            total, count = total + value * len(idx), count + len(idx)
        model.eval()
        metrics = evaluate(model, val_data)
        entry = {"epoch": epoch, "train_loss": total / max(count, 1), "val_loss": metrics.pop("loss"),
                 "lr": scheduler.get_last_lr()[0], "seconds": time.perf_counter() - t0, "train_samples": count,
                 **{f"val/{k}": v for k, v in metrics.items()}}
        history.append(entry)
        _save_trainer(ckpt_path, model, optimizer, scheduler, epoch, rng, cfg, history)
        save_occant_model(model_path, model, meta={"epochs": epoch + 1, "train_samples": len(train_data),
                                             "val_loss": entry["val_loss"], "seed": cfg.seed})
        _write_log(log_path, history)
        log.info("epoch %d: train loss %.4f, val loss %.4f", epoch, entry["train_loss"], entry["val_loss"])
    return TrainResult(model_path, history)
