"""activenav.learn.occant_data and activenav.learn.occant_train on the simulator: the label window's geometry
agrees with mapping's projection, samples and shards are consistent and deterministic, the splits
keep LIFULL val/test plans out of training, a tiny training run lowers the loss, resume continues
from the saved epoch, and the shipped checkpoint loads."""

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from activenav.sim.camera import mapping_sensor
import pytest
import torch

from activenav.errors import CheckpointError
from activenav.learn.occant_data import (SPLIT_EVAL, SPLIT_TRAIN, SPLIT_VAL, DataConfig, GroundTruth, generate_split,
                                   lifull_stems, load_split, scene_ids, scene_samples,
                                   window_cell_centres)
from activenav.learn.occant_train import TrainConfig, evaluate, train
from activenav.navigation import load_occant_model
from activenav.sim.scene import Box, Scene
from activenav.sim.scenes import generate_house, lifull_split, shared_root
from activenav.sim.world import World
from mapping.cells import EXPLORED, OBSTACLE
from mapping.projection import LocalMapSpec, Projector
from planners.occant import OccAntModel
import activenav.learn.occant_train as occant_train

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "activenav" / "data" / "occant.pt"
TINY = DataConfig(house_scenes=0, procedural_scenes=3, lifull_scenes=0, samples_per_scene=16, shard_samples=20)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_window_cell_centres_by_hand():
    x, y = window_cell_centres((1.0, 2.0, math.pi / 2))  # camera at (1, 2) looking north
    # Cell (60, 30): the bottom-middle cell, 0.04 m ahead; cell (0, 0): far left corner.
    assert math.isclose(x[60, 30], 1.0, abs_tol=1e-12) and math.isclose(y[60, 30], 2.04)
    assert math.isclose(x[0, 0], 1.0 - 30 * 0.08, abs_tol=1e-12)  # 2.4 m to the left (west)
    assert math.isclose(y[0, 0], 2.0 + 60.5 * 0.08)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.3])
def test_wall_ahead_lands_on_the_same_cells_in_projection_and_labels(yaw):
    """A 0.1 m wall whose face is 2.03 m ahead: depth marks row floor(61 - 2.03 / 0.08) = 35; the
    footprint [2.03, 2.13] m overlaps rows 35 ([2.00, 2.08]) and 34 ([2.08, 2.16]) in every column."""
    cx, cy, d = 0.3, -0.2, 2.03
    c, s = math.cos(yaw), math.sin(yaw)
    wall = Box(cx + (d + 0.05) * c, cy + (d + 0.05) * s, 0.05, 3.0, 2.5, yaw_rad=yaw)
    scene = Scene("test:wall", walls=(wall,), bounds_m=(-4, -4, 4, 4))
    projector = Projector(mapping_sensor(), LocalMapSpec())
    with World(scene) as world:
        world.reset_agent(cx, cy, yaw)
        depth = world.observe(rgb=False).depth
    local = projector(depth)
    label = GroundTruth(scene).occupied((cx, cy, yaw))
    rows, cols = np.nonzero(local[OBSTACLE])
    assert cols.size > 30 and set(rows.tolist()) == {35}
    assert label[rows, cols].all()                               # every depth obstacle cell is a label cell
    assert np.array_equal(np.nonzero(label.any(axis=1))[0], [34, 35])
    assert label[34].all() and label[35].all()


def test_procedural_samples_agree_with_depth():
    scene = generate_house(7)
    projector = Projector(mapping_sensor(), LocalMapSpec())
    out = scene_samples(scene, 12, np.random.default_rng(0), DataConfig(), projector)
    x, y, m = out["inputs"], out["labels"], out["mask"]
    assert x.shape == (12, 2, 61, 61) and y.shape == x.shape and m.shape == (12, 61, 61)
    seen = x[:, EXPLORED]
    assert m[seen].all()                                          # every seen cell is in the loss
    assert y[:, EXPLORED][seen].mean() > 0.99                     # depth sees the inside of the house
    assert y[:, OBSTACLE][x[:, OBSTACLE]].mean() > 0.9            # depth obstacles are true obstacles
    assert not (y[:, OBSTACLE] & ~y[:, EXPLORED]).any()           # obstacles count as explored
    assert (m & ~seen).sum() > 0.5 * seen.sum()                   # there is something to anticipate


def test_shards_round_trip_and_are_deterministic(tmp_path):
    a = generate_split(SPLIT_TRAIN, tmp_path / "a", TINY)
    b = generate_split(SPLIT_TRAIN, tmp_path / "b", TINY)
    assert [p.name for p in a] == [p.name for p in b] == ["train-000.npz", "train-001.npz"]  # 16 + 16 >= 20 samples, then 16
    da, db = load_split(tmp_path / "a", SPLIT_TRAIN), load_split(tmp_path / "b", SPLIT_TRAIN)
    assert len(da) == 48 and list(da.scene_ids[:16]) == ["procedural:2000000"] * 16
    for u, v in zip(da.batch(np.arange(48)), db.batch(np.arange(48))):
        assert u.dtype == np.float32 and np.array_equal(u, v)
    with pytest.raises(ValueError, match="no val-NNN.npz shards"):
        load_split(tmp_path / "a", SPLIT_VAL)


@pytest.mark.skipif(shared_root() is None, reason="no ../shared data folder (LIFULL plans)")
def test_splits_never_train_on_lifull_val_or_test():
    train, val, held = (set(lifull_stems(s)) for s in (SPLIT_TRAIN, SPLIT_VAL, SPLIT_EVAL))
    assert train and val and held and not (train & val) and not (held & (train | val))
    assert all(lifull_split(s) == "train" for s in train | val)
    assert all(lifull_split(s) == "val" for s in held)
    ids = scene_ids(SPLIT_TRAIN, DataConfig(house_scenes=1, procedural_scenes=2, lifull_scenes=50))
    assert ids[:3] == ["house:0", "procedural:2000000", "procedural:2000001"] and len(ids) == 53
    assert {i.split(":", 1)[1] for i in ids[3:]} <= train


def test_splits_never_meet_what_is_evaluated_or_trained_elsewhere():
    """Houses: train / val blocks inside the benchmark's train split, the eval block in the second
    half of its val split (the first val houses are the ones `--scenes house:val` tunes on); no
    house test seed anywhere. Procedural seeds above the default suite (procedural:0, 1, ...) and
    EXPO's training houses (procedural:500000 + i)."""
    from activenav.learn.train_camera import TRAIN_PROCEDURAL_OFFSET
    from activenav.sim.scenes import house_split

    config = DataConfig(house_scenes=150, procedural_scenes=150, lifull_scenes=0)
    seeds = {s: [int(i.split(":")[1]) for i in scene_ids(s, config)] for s in (SPLIT_TRAIN, SPLIT_VAL, SPLIT_EVAL)}
    houses = {s: v[:150] for s, v in seeds.items()}
    procedural = {s: v[150:] for s, v in seeds.items()}
    assert {house_split(h) for h in houses[SPLIT_TRAIN] + houses[SPLIT_VAL]} == {"train"}
    assert {house_split(h) for h in houses[SPLIT_EVAL]} == {"val"} and min(houses[SPLIT_EVAL]) >= 850_000
    assert not set(houses[SPLIT_TRAIN]) & set(houses[SPLIT_VAL])
    with pytest.raises(ValueError, match="the val block holds 100000 houses"):
        scene_ids(SPLIT_VAL, DataConfig(house_scenes=100_001, lifull_scenes=0))
    flat = [p for v in procedural.values() for p in v]
    assert len(set(flat)) == len(flat) and min(flat) > TRAIN_PROCEDURAL_OFFSET + 100_000


def tiny_config(out: Path, data: Path, **kw) -> TrainConfig:
    return TrainConfig(out_dir=out, data_dir=data, data=TINY, val_data=replace(TINY, procedural_scenes=1),
                       epochs=2, batch_size=8, max_steps=6, lr=3e-3, threads=1, **kw)


def test_tiny_training_lowers_the_loss_and_writes_its_outputs(tmp_path):
    cfg = tiny_config(tmp_path / "run", tmp_path / "data")
    result = train(cfg)
    torch.manual_seed(cfg.seed)
    before = evaluate(OccAntModel(cfg.model), load_split(tmp_path / "data", SPLIT_VAL))["loss"]
    assert [h["epoch"] for h in result.history] == [0, 1]
    assert result.history[-1]["val_loss"] < before
    lines = [json.loads(s) for s in (tmp_path / "run" / "train_log.jsonl").read_text().splitlines()]
    assert [h["val_loss"] for h in lines] == [h["val_loss"] for h in result.history]
    assert load_occant_model(result.model_path).checkpoint_meta["epochs"] == 2


def test_resume_continues_from_the_saved_epoch(tmp_path, monkeypatch):
    data = tmp_path / "data"
    full = train(tiny_config(tmp_path / "full", data))
    calls = {"n": 0}
    real = occant_train.evaluate

    def crash_in_second_epoch(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args, **kw)

    monkeypatch.setattr(occant_train, "evaluate", crash_in_second_epoch)
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config(tmp_path / "cut", data))
    monkeypatch.setattr(occant_train, "evaluate", real)
    saved = torch.load(tmp_path / "cut" / "checkpoint.pt", weights_only=True)
    assert saved["epoch"] == 0
    resumed = train(tiny_config(tmp_path / "cut", data, resume=True))
    assert [h["epoch"] for h in resumed.history] == [0, 1]
    assert math.isclose(resumed.history[1]["val_loss"], full.history[1]["val_loss"], rel_tol=1e-5)
    a, b = load_occant_model(full.model_path).state_dict(), load_occant_model(resumed.model_path).state_dict()
    assert all(torch.allclose(a[k], b[k], atol=1e-6) for k in a)
    # resuming the run on other training data is refused (it would mix two data sets)
    with pytest.raises(CheckpointError, match="written for other training data"):
        train(replace(tiny_config(tmp_path / "cut", data, resume=True), data=replace(TINY, samples_per_scene=8)))


def test_resume_rejects_a_foreign_checkpoint(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="checkpoint.pt: not a readable checkpoint"):
        train(tiny_config(out, tmp_path / "data", resume=True))


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped activenav/data/occant.pt")
def test_shipped_checkpoint_loads_and_has_its_log():
    assert SHIPPED.stat().st_size <= 5 * 1024 * 1024
    model = load_occant_model(SHIPPED)
    assert model.anticipate(np.zeros((2, 61, 61), dtype=np.uint8)).shape == (2, 61, 61)
    log = [json.loads(s) for s in (SHIPPED.parent / "occant_train_log.jsonl").read_text().splitlines()]
    assert log and all(math.isfinite(h["val_loss"]) for h in log)
    assert model.checkpoint_meta["epochs"] == len(log)
