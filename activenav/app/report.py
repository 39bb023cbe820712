"""Evaluation reports: bootstrap confidence intervals, the tables by m-ON and the figures.

Input everywhere is a list of per-episode records as written by `activenav.app.evaluation` (one JSON
object per episode with keys planner, camera, num_goals, success, progress, spl, ppl, max_steps,
found_steps, explored_curve_m2). Nothing here runs episodes.

Intervals are percentile bootstrap intervals of the mean (Efron & Tibshirani, "An Introduction to
the Bootstrap", ch. 13): resample the episodes with replacement `resamples` times with a seeded
generator, take the mean of each resample, report the (1-level)/2 and (1+level)/2 quantiles.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from activenav.io.atomic import replacing

import numpy as np

METRICS = ("success", "progress", "spl", "ppl")
"""Metrics reported per m-ON, in table order."""
METRIC_TITLES = {"success": "Success", "progress": "Progress", "spl": "SPL", "ppl": "PPL"}
BUDGETS = tuple(range(100, 1001, 100))
"""Step budgets of the success-vs-budget figure (those above an episode's max_steps are dropped)."""


@dataclass(frozen=True)
class BootstrapConfig:
    resamples: int = 2000
    """Number of bootstrap resamples."""
    level: float = 0.95
    """Coverage of the interval."""
    seed: int = 0
    """Seed of the resampling generator (the same records always give the same interval)."""
    chunk: int = 250
    """Resamples drawn at once (bounds memory to chunk x episodes indices)."""


@dataclass(frozen=True)
class Estimate:
    mean: float
    """Sample mean."""
    low: float
    """Lower end of the percentile bootstrap interval."""
    high: float
    """Upper end of the percentile bootstrap interval."""

    def as_dict(self) -> dict[str, float]:
        return {"mean": self.mean, "low": self.low, "high": self.high}


def bootstrap_mean(values: Sequence[float], config: BootstrapConfig = BootstrapConfig()) -> Estimate:
    """Mean of `values` with its percentile bootstrap interval (module docstring)."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or len(v) == 0:
        raise ValueError(f"bootstrap needs a non-empty 1-D sample, got shape {v.shape}")
    rng = np.random.default_rng(config.seed)
    means = np.empty(config.resamples)
    for start in range(0, config.resamples, config.chunk):
        count = min(config.chunk, config.resamples - start)
        means[start:start + count] = v[rng.integers(0, len(v), size=(count, len(v)))].mean(axis=1)
    alpha = (1.0 - config.level) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return Estimate(float(v.mean()), float(low), float(high))


def method_name(record: dict) -> str:
    return f"{record['planner']}+{record['camera']}"


def group_by_method(records: Iterable[dict]) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        groups[method_name(r)].append(r)
    return dict(groups)


def summarise(records: Iterable[dict], config: BootstrapConfig = BootstrapConfig()) -> dict:
    """{method: {m: {"episodes": n, metric: Estimate.as_dict()}}} with m the number of goals."""
    summary: dict = {}
    for method, rows in group_by_method(records).items():
        by_m: dict[int, list[dict]] = defaultdict(list)
        for r in rows:
            by_m[int(r["num_goals"])].append(r)
        summary[method] = {
            m: {"episodes": len(group), **{k: bootstrap_mean([r[k] for r in group], config).as_dict() for k in METRICS}}
            for m, group in sorted(by_m.items())
        }
    return summary


def _cell(estimate: dict) -> str:
    return f"{100 * estimate['mean']:.1f} [{100 * estimate['low']:.1f}, {100 * estimate['high']:.1f}]"


def method_table(method: str, by_m: dict) -> str:
    """Markdown table of one method: rows = m-ON, columns = the metrics (percent, 95% interval)."""
    lines = [f"| {method} | episodes | " + " | ".join(METRIC_TITLES[k] for k in METRICS) + " |",
             "|---|---:|" + "---:|" * len(METRICS)]
    for m, row in by_m.items():
        lines.append(f"| {m}-ON | {row['episodes']} | " + " | ".join(_cell(row[k]) for k in METRICS) + " |")
    return "\n".join(lines)


def table_d(summary: dict) -> str:
    """The supplement's Table D layout: rows = methods (planner + camera), columns = Success,
    Progress, SPL, PPL for each m-ON present; cells in percent with the 95% interval."""
    ms = sorted({m for by_m in summary.values() for m in by_m})
    header = "| Method | " + " | ".join(f"{m}-ON {METRIC_TITLES[k]}" for m in ms for k in METRICS) + " |"
    lines = [header, "|---|" + "---:|" * (len(ms) * len(METRICS))]
    for method, by_m in summary.items():
        cells = [_cell(by_m[m][k]) if m in by_m else "-" for m in ms for k in METRICS]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    counts = "; ".join(f"{method}: " + ", ".join(f"{m}-ON {row['episodes']}" for m, row in by_m.items())
                       for method, by_m in summary.items())
    return "\n".join(lines) + f"\n\nEpisodes per cell: {counts}. Values in percent, [95% bootstrap interval]."


def report_markdown(summary: dict, title: str) -> str:
    parts = [f"# {title}", "", table_d(summary), ""]
    for method, by_m in summary.items():
        parts += [method_table(method, by_m), ""]
    return "\n".join(parts)


def mean_explored_curve(records: Sequence[dict]) -> np.ndarray:
    """Mean explored area per step over episodes; an episode that ended early keeps its final area."""
    curves = [np.asarray(r["explored_curve_m2"], dtype=np.float64) for r in records if r["explored_curve_m2"]]
    if not curves:
        return np.zeros(0)
    length = max(len(c) for c in curves)
    padded = np.stack([np.pad(c, (0, length - len(c)), mode="edge") for c in curves])
    return padded.mean(axis=0)


def success_at_budgets(records: Sequence[dict], budgets: Sequence[int] = BUDGETS) -> tuple[list[int], list[float]]:
    """Fraction of episodes whose every goal was found by step B, for each budget B not above the
    smallest max_steps the episodes ran with (beyond it an episode's outcome is unknown)."""
    if not records:
        return [], []
    limit = min(int(r["max_steps"]) for r in records)
    kept = [b for b in budgets if b <= limit]
    done = [r["found_steps"][-1] if len(r["found_steps"]) == r["num_goals"] else None for r in records]
    return kept, [float(np.mean([d is not None and d <= b for d in done])) for b in kept]


def write_figures(records: Sequence[dict], out_dir: Path, budgets: Sequence[int] = BUDGETS) -> list[Path]:
    """explored_area.png (mean explored m2 vs step per method) and success_vs_budget.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = group_by_method(records)
    paths = []
    fig, ax = plt.subplots(figsize=(6, 4))
    for method, rows in groups.items():
        curve = mean_explored_curve(rows)
        ax.plot(np.arange(len(curve)), curve, label=f"{method} (n={len(rows)})")
    ax.set(xlabel="step", ylabel="explored area (m²), mean over episodes",
           title="Explored area vs step (finished episodes hold their final area)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(_save(fig, out_dir / "explored_area.png"))
    fig, ax = plt.subplots(figsize=(6, 4))
    for method, rows in groups.items():
        kept, rate = success_at_budgets(rows, budgets)
        ax.plot(kept, rate, marker="o", label=f"{method} (n={len(rows)})")
    ax.set(xlabel="step budget", ylabel="success rate", ylim=(-0.02, 1.02), title="Success vs step budget")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(_save(fig, out_dir / "success_vs_budget.png"))
    return paths


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with replacing(path, ".png") as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return path
