"""Paired comparisons of evaluation runs: every method against a reference on the same episodes.

Two methods evaluated by `activenav eval` with the same settings ran the same episodes (episode
N of a source is fixed by the seed and N), so their difference is measured per episode: for a
metric x, d_i = x_i(method) - x_i(reference) over the episodes both have, and its mean comes with
a percentile bootstrap interval over episodes (activenav.app.report.bootstrap_mean on the d_i).
Pairing removes the episode-to-episode variance the two methods share, which unpaired intervals
of each mean would double count.

References: a camera policy is compared with the same planner's fixed camera, a planner with FBE
under the same camera (both configurable), or a method with itself in another run folder (two
models of one agent, evaluated apart: `paired_runs_table`). Besides the metrics, the rows give the diagnostics
the active-camera issue reads: collisions per episode, metres walked and the explored area after
10 and 50 steps.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence

import numpy as np

from activenav.app.report import METRIC_TITLES, BootstrapConfig, bootstrap_mean, method_name

PAIRED_METRICS = ("success", "spl")
"""Metrics whose paired difference is reported."""
EXPLORED_AT_STEPS = (10, 50)
"""Steps at which the explored area is reported."""


def explored_at(record: dict, step: int) -> float:
    """Explored area (m²) after `step` steps; an episode that ended earlier holds its final area."""
    curve = record["explored_curve_m2"]
    return float(curve[min(step, len(curve) - 1)]) if curve else 0.0


def by_method_and_m(records: Iterable[dict]) -> dict[tuple[str, int], dict[int, dict]]:
    """{(method, m): {episode_index: record}}."""
    out: dict[tuple[str, int], dict[int, dict]] = defaultdict(dict)
    for r in records:
        out[(method_name(r), int(r["num_goals"]))][int(r["episode_index"])] = r
    return dict(out)


def paired_difference(method: dict[int, dict], reference: dict[int, dict], metric: str,
                      config: BootstrapConfig = BootstrapConfig()) -> tuple[int, dict] | None:
    """(paired episodes, {mean, low, high} of metric(method) - metric(reference)) over the episode
    indices both hold; None when they share none."""
    common = sorted(set(method) & set(reference))
    if not common:
        return None
    diff = [float(method[i][metric]) - float(reference[i][metric]) for i in common]
    return len(common), bootstrap_mean(diff, config).as_dict()


def reference_of(method: str, against: str, reference_camera: str, reference_planner: str) -> str | None:
    """The method `method` (planner+camera) is compared with: same planner and the reference camera
    (against="camera"), or the reference planner and the same camera (against="planner")."""
    planner, camera = method.split("+", 1)
    ref = f"{planner}+{reference_camera}" if against == "camera" else f"{reference_planner}+{camera}"
    return None if ref == method else ref


def signed_pct(value: float) -> str:
    """A difference of fractions in signed percentage points, one decimal."""
    return f"{100 * value:+.1f}"


def interval_text(estimate: dict) -> str:
    """"[low, high]" of a {low, high} estimate, as signed_pct."""
    return f"[{signed_pct(estimate['low'])}, {signed_pct(estimate['high'])}]"


def _header(m: int, what: str, ref_name: str) -> list[str]:
    diff_titles = [f"{METRIC_TITLES[k]} − {ref_name} [95% CI]" for k in PAIRED_METRICS]
    explored_title = "explored m² @" + " / @".join(str(s) for s in EXPLORED_AT_STEPS) + " steps"
    return [f"**{m}-ON**, paired against {what}", "",
            "| method | episodes | " + " | ".join(METRIC_TITLES[k] for k in PAIRED_METRICS) + " | "
            + " | ".join(diff_titles) + f" | collisions / ep | walked m | {explored_title} |",
            "|---|---:|" + "---:|" * (2 * len(PAIRED_METRICS) + 3)]


def _row(label: str, episodes: dict[int, dict], reference: dict[int, dict] | None, config: BootstrapConfig) -> str:
    """One table row: means of `episodes`, their paired differences with `reference` (— without one)."""
    rows = list(episodes.values())
    means = [f"{100 * np.mean([r[k] for r in rows]):.1f}" for k in PAIRED_METRICS]
    diffs = []
    for k in PAIRED_METRICS:
        result = None if reference is None else paired_difference(episodes, reference, k, config)
        diffs.append("—" if result is None else
                     f"{signed_pct(result[1]['mean'])} {interval_text(result[1])}"
                     f" (n={result[0]})")
    explored = " / ".join(f"{np.mean([explored_at(r, s) for r in rows]):.1f}" for s in EXPLORED_AT_STEPS)
    return (f"| {label} | {len(rows)} | " + " | ".join(means) + " | " + " | ".join(diffs)
            + f" | {np.mean([r['collisions'] for r in rows]):.2f} | "
            f"{np.mean([r['walked_m'] for r in rows]):.1f} | {explored} |")


FOOTNOTE = ("\n\nDifferences in percentage points, per episode on the episodes both methods ran, with 95% "
            "percentile-bootstrap intervals over episodes.")


def paired_table(records: Sequence[dict], against: str = "camera", reference_camera: str = "fixed",
                 reference_planner: str = "fbe", config: BootstrapConfig = BootstrapConfig()) -> str:
    """Markdown table per m-ON: each method's Success and SPL (percent), their paired differences
    with the reference [95% interval], collisions per episode, metres walked, explored m² at 10 /
    50 steps. Methods without their reference in the records are listed without differences."""
    if against not in ("camera", "planner"):
        raise ValueError(f"against must be 'camera' or 'planner', got {against!r}")
    groups = by_method_and_m(records)
    ref_name = reference_camera if against == "camera" else reference_planner
    parts = []
    for m in sorted({m for _, m in groups}):
        lines = _header(m, f"the {against} `{ref_name}`", ref_name)
        for (method, mm), episodes in sorted(groups.items()):
            if mm == m:
                ref = reference_of(method, against, reference_camera, reference_planner)
                lines.append(_row(method, episodes, groups.get((ref, m)), config))
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + FOOTNOTE


def paired_runs_table(runs: Sequence[tuple[str, Sequence[dict]]], config: BootstrapConfig = BootstrapConfig()) -> str:
    """The table of `paired_table`, each method of each (label, records) run after the first paired
    with the same method at the same m-ON in the first run (e.g. two models of one agent)."""
    groups = [by_method_and_m(records) for _, records in runs]
    first_label = runs[0][0]
    if not any(key in groups[0] for g in groups[1:] for key in g):
        raise ValueError(f"no method at the same m-ON in {first_label} and another folder: nothing to pair")
    parts = []
    for m in sorted({m for g in groups for _, m in g}):
        lines = _header(m, f"the same method in `{first_label}` (first)", "first")
        for k, ((label, _), g) in enumerate(zip(runs, groups)):
            for (method, mm), episodes in sorted(g.items()):
                if mm == m:
                    ref = groups[0].get((method, m)) if k else None
                    unpaired = k and ref is None
                    lines.append(_row(f"{method} ({label}{', not in first' if unpaired else ''})", episodes, ref, config))
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + FOOTNOTE
