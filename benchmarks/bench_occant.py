"""OccAnt-style anticipation: accuracy on held-aside scenes against "copy the depth projection"
and against its morphological closing, and inference time per window.

Held-aside scenes (activenav.learn.occant_data SPLIT_EVAL): all LIFULL "val" plans and 40 houses of the
house benchmark's val split (850000+, after the val houses `eval` tunes on), never used for
training or for the trainer's validation; frames from random
navigable poses and headings, rendered with the training renderer (raycast) and, on a subset,
with pybullet's tiny renderer (the reference) to check the model does not depend on the renderer.

Scores (activenav.learn.occant_train.evaluate) per channel (occupied, explored), IoU and accuracy, over
the inferable cells depth did NOT see ("unseen") and over all inferable cells ("all"). The model's
window is `anticipate()`'s output (what the planners register: nonzero = set); the baseline is the
depth projection itself (on unseen cells it says "free, unexplored" everywhere, so its IoU is 0)
and a baseline that can score there, a 5x5 closing of the projection (activenav.learn.occant_train
closing_baseline: gaps in seen walls become walls, holes in the seen floor explored).

Timing: one window on one CPU core (one torch / BLAS thread): the network forward pass, and the
whole `anticipate` (forward + thresholds + inferable region), median and p95 over real windows,
for the numpy network episodes run (planners.anticipation) beside the torch model it computes.
Prints the table; records benchmarks/results/occant.json with ACTIVENAV_RECORD=1. Asserts only sanity.
"""

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from threadpoolctl import threadpool_limits

from activenav.learn.occant_data import SPLIT_EVAL, DataConfig, generate_split, lifull_stems, load_split
from activenav.learn.occant_train import evaluate
from activenav.navigation import load_occant_model
from activenav.sim.world import RENDERER_PYBULLET
from planners.anticipation import AnticipationNet, anticipation_window
from results_io import write_json

REPO = Path(__file__).resolve().parents[1]
CHECKPOINT = REPO / "activenav" / "data" / "occant.pt"
RESULTS = Path(__file__).resolve().parent / "results" / "occant.json"
EVAL_DATA = DataConfig(house_scenes=40, lifull_scenes=len(lifull_stems(SPLIT_EVAL)), samples_per_scene=16, seed=1)
"""Held-aside frames: every LIFULL val plan and 40 val-split houses never evaluated on, 16 frames each."""
REFERENCE_DATA = replace(EVAL_DATA, house_scenes=10, lifull_scenes=min(20, EVAL_DATA.lifull_scenes),
                         samples_per_scene=8, renderer=RENDERER_PYBULLET)
"""A subset rendered by pybullet's tiny renderer."""
TIMED_CALLS = 300




def timings(model, windows: np.ndarray) -> dict:
    """Per window, one thread: the forward pass and the whole anticipate of the numpy network
    episodes run ("numpy", planners.anticipation) and of the torch model it was trained as ("torch")."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    net = AnticipationNet(model.config, {k: v.numpy() for k, v in model.state_dict().items()})
    out = {"calls": TIMED_CALLS, "threads": 1}
    try:
        with threadpool_limits(1):
            for name, runner in (("numpy", net), ("torch", model)):
                forward, full = [], []
                for i in range(TIMED_CALLS + 20):
                    w = windows[i % len(windows)]
                    t0 = time.perf_counter()
                    prob = runner.probabilities(w)
                    t1 = time.perf_counter()
                    anticipation_window(model.config, w, prob)
                    t2 = time.perf_counter()
                    if i >= 20:  # warm-up
                        forward.append((t1 - t0) * 1e3)
                        full.append((t2 - t0) * 1e3)
                out[name] = {f"{part}_ms_{stat}": float(fn(times)) for part, times in (("forward", forward), ("anticipate", full))
                             for stat, fn in (("median", np.median), ("p95", lambda t: np.percentile(t, 95)))}
    finally:
        torch.set_num_threads(threads)
    return out


def table(name: str, scores: dict) -> str:
    head = f"{'':>12} {'region':>7} {'occ IoU':>8} {'occ acc':>8} {'exp IoU':>8} {'exp acc':>8}"
    lines = [f"{name}: {scores['samples']} frames, {scores['unseen_cells']} unseen inferable cells", head]
    for method in ("depth_copy", "closing", "model"):
        for region in ("unseen", "all"):
            k = f"{method}/{region}"
            lines.append(f"{method:>12} {region:>7} {scores[f'{k}/occupied_iou']:8.3f} "
                         f"{scores[f'{k}/occupied_accuracy']:8.3f} {scores[f'{k}/explored_iou']:8.3f} "
                         f"{scores[f'{k}/explored_accuracy']:8.3f}")
    return "\n".join(lines)


@pytest.mark.skipif(not CHECKPOINT.is_file(), reason="no shipped activenav/data/occant.pt")
def test_occant_beats_depth_copy_on_held_aside_scenes(tmp_path):
    model = load_occant_model(CHECKPOINT)
    results = {"checkpoint": str(CHECKPOINT.relative_to(REPO)), "checkpoint_bytes": CHECKPOINT.stat().st_size,
               "parameters": sum(p.numel() for p in model.parameters()), "model_config": repr(model.config),
               "training": model.checkpoint_meta}
    for name, cfg in (("raycast", EVAL_DATA), ("pybullet", REFERENCE_DATA)):
        generate_split(SPLIT_EVAL, tmp_path / name, cfg)
        data = load_split(tmp_path / name, SPLIT_EVAL)
        scores = evaluate(model, data)
        results[name] = {"data": repr(cfg), "scene_count": len(set(data.scene_ids.tolist())), **scores}
        print("\n" + table(f"held-aside scenes, {name} renderer", scores))
    x, _, _ = data.batch(np.arange(len(data)))
    results["timing"] = timings(model, (x != 0).astype(np.uint8) * 255)
    write_json(RESULTS, results)
    print(f"\ninference per 61x61 window, 1 thread; checkpoint {results['checkpoint_bytes'] / 1e6:.2f} MB")
    for name, t in ((k, results["timing"][k]) for k in ("numpy", "torch")):
        print(f"  {name:5s} forward {t['forward_ms_median']:.2f} ms median ({t['forward_ms_p95']:.2f} p95), "
              f"anticipate {t['anticipate_ms_median']:.2f} ms median ({t['anticipate_ms_p95']:.2f} p95)")
    for name in ("raycast", "pybullet"):
        r = results[name]
        assert r["model/unseen/occupied_iou"] > r["depth_copy/unseen/occupied_iou"]
        assert r["model/unseen/explored_accuracy"] > r["depth_copy/unseen/explored_accuracy"]
    assert all(0 < results["timing"][k]["anticipate_ms_median"] < 100 for k in ("numpy", "torch"))
