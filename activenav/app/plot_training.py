"""The training curve of a `train-camera` or `train-nav` run: reward terms, explored area (camera) or
success and SPL (navigation) per episode, and policy entropy against env steps, from its
metrics.jsonl (one line per PPO update).

Run: python -m activenav.app.plot_training RUN/metrics.jsonl docs/expo_training.png
     python -m activenav.app.plot_training RUN/metrics.jsonl --table 250000   (a train-nav run:
     success and SPL of the training episodes that ended in each window of env steps, markdown)
"""

from __future__ import annotations

import json
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np

from activenav.camera.reward import RewardTerms
from activenav.errors import InputError
from activenav.io.atomic import replacing

TERM_LABELS = {"area": "dA (m^2)", "heading": "heading", "turn": "turn penalty", "goal": "goals seen",
               "collision": "collision penalty", "progress": "geodesic progress", "path_area": "dA near the path",
               "total": "total"}
"""Legend of each camera reward term (camera.reward.RewardTerms fields) and of their sum."""

NAV_TERM_LABELS = {"progress": "geodesic progress (m)", "goal": "goals found (3 each)", "slack": "slack",
                   "area": "explored area (EXPO's term)", "total": "total"}
"""Legend of each navigation reward term (learn.nav_env.TERMS) and of their sum."""


def read_metrics(path: str | Path) -> list[dict]:
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such metrics file")
    try:
        rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except json.JSONDecodeError as err:
        raise InputError(path, f"not JSON lines ({err.msg} at line {err.lineno})") from None
    if not rows:
        raise InputError(path, "no metrics yet")
    return rows


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (shorter at the start), NaN-free input."""
    if len(values) == 0:
        return values
    c = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def plot_training(rows: list[dict], png: str | Path, window: int = 10) -> None:
    """Three panels: mean reward terms per step, explored area of finished episodes, entropy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([r["env_steps"] for r in rows], dtype=float)
    camera = any("episode_explored_m2" in r for r in rows)  # else a train-nav run
    labels = TERM_LABELS if camera else NAV_TERM_LABELS
    terms = (*(f.name for f in fields(RewardTerms)), "total") if camera else tuple(NAV_TERM_LABELS)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    ax = axes[0]
    for term in terms:
        key = f"reward_{term}"
        vals = np.array([r.get(key, 0.0) for r in rows])  # a term added later is absent from older logs
        if term != "total" and not vals.any():
            continue  # a term whose weight was 0 in this run
        label = labels[term]
        ax.plot(steps, vals, alpha=0.2)
        ax.plot(steps, smooth(vals, window), color=ax.lines[-1].get_color(), label=label)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set(title="reward terms (mean per step)", xlabel="env steps")
    ax.legend(fontsize=8)
    ax = axes[1]
    if camera:
        ep_steps = [r["env_steps"] for r in rows for _ in r.get("episode_explored_m2", [])]
        ep_area = np.array([a for r in rows for a in r.get("episode_explored_m2", [])])
        ax.scatter(ep_steps, ep_area, s=4, alpha=0.3)
        if len(ep_area):
            ax.plot(ep_steps, smooth(ep_area, 4 * window), color="C3", label=f"moving mean ({4 * window} episodes)")
            ax.legend(fontsize=8)
        ax.set(title="explored area per finished episode", xlabel="env steps", ylabel="m^2")
    else:
        for key, label, colour in (("episode_success", "success", "C2"), ("episode_spl", "SPL", "C4")):
            ep_steps = [r["env_steps"] for r in rows for _ in r.get(key, [])]
            values = np.array([v for r in rows for v in r.get(key, [])])
            if len(values):
                ax.plot(ep_steps, smooth(values, 20 * window), color=colour,
                        label=f"{label}, moving mean of {20 * window} episodes")
        ax.set(title="finished training episodes", xlabel="env steps", ylim=(0, 1))
        ax.legend(fontsize=8)
    ax = axes[2]
    ent = np.array([r["entropy"] for r in rows])
    ax.plot(steps, ent, alpha=0.3)
    ax.plot(steps, smooth(ent, window), color="C0")
    if camera:
        ax.axhline(np.log(3), color="k", lw=0.5, ls="--")
    ax.set(title="policy entropy (ln 3 = uniform)" if camera else "policy entropy", xlabel="env steps", ylabel="nats")
    fig.tight_layout()
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    with replacing(png, ".png") as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def episode_windows(rows: list[dict], window_steps: int) -> list[dict]:
    """Per window (lo, hi] of env steps of a train-nav run: the episodes that ended in it (the
    updates whose env_steps fall in it), their mean success and SPL (percent, each episode
    weighing the same) and the updates' mean env-steps/s. Windows without an update are left out."""
    out = []
    last = rows[-1]["env_steps"]
    for lo in range(0, last, window_steps):
        sel = [r for r in rows if lo < r["env_steps"] <= lo + window_steps]
        if not sel:
            continue
        success = [v for r in sel for v in r.get("episode_success", [])]
        spl = [v for r in sel for v in r.get("episode_spl", [])]
        out.append({"from_steps": lo, "to_steps": lo + window_steps, "episodes": len(success),
                    "success": 100.0 * float(np.mean(success)) if success else float("nan"),
                    "spl": 100.0 * float(np.mean(spl)) if spl else float("nan"),
                    "env_steps_per_s": float(np.mean([r["env_steps_per_s"] for r in sel]))})
    return out


def windows_table(windows: list[dict]) -> str:
    lines = ["| env steps | episodes | success | SPL | env-steps/s |", "|---|---:|---:|---:|---:|"]
    for w in windows:
        lines.append(f"| {w['from_steps'] / 1e6:g}-{w['to_steps'] / 1e6:g} M | {w['episodes']} | {w['success']:.1f} "
                     f"| {w['spl']:.1f} | {w['env_steps_per_s']:.0f} |")
    return "\n".join(lines)


USAGE = "usage: python -m activenav.app.plot_training METRICS.jsonl (OUT.png | --table WINDOW_STEPS)"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    table = len(argv) == 3 and argv[1] == "--table"
    if len(argv) != 2 and not table:
        print(USAGE, file=sys.stderr)
        return 2
    try:
        rows = read_metrics(argv[0])
        if table:
            if not argv[2].isdigit() or int(argv[2]) < 1:
                raise InputError("--table", f"{argv[2]!r} is not a positive number of env steps")
            if not any("episode_success" in r for r in rows):
                raise InputError(argv[0], "has no episode success: not a train-nav run")
            print(windows_table(episode_windows(rows, int(argv[2]))))
        else:
            plot_training(rows, argv[1])
    except InputError as err:
        print(f"plot_training: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
