"""Two training recipes compared over several trainings (seeds) each, on the same episodes.

A paired difference between two models (`activenav.app.paired`) resamples episodes: it says how
sure we are about *these two trained networks*, not about the recipes that made them. Two seeds
of one recipe can differ by as much as two recipes do, so a claim about a recipe needs several
trainings of it and an interval that resamples them too.

For one metric x and the E episodes every training ran (the same episode indices, so the same
episodes), with x[a, e] for training a of recipe A and x[b, e] for training b of recipe B:
- the estimate is the mean over episodes of (mean over A's trainings) − (mean over B's trainings);
- "episodes" interval: the trainings fixed, the E episodes resampled (a percentile bootstrap, as
  `activenav.app.report.bootstrap_mean` of the per-episode differences);
- "episodes and trainings" interval: a two-level (hierarchical) bootstrap: each resample draws
  A's trainings with replacement, B's with replacement and the episodes with replacement, and
  takes the estimate on the drawn sets (Davison & Hinkley, "Bootstrap Methods and their
  Application", 1997, sec. 3.8; Saravanan et al., "Application of the hierarchical bootstrap to
  multi-level data in neuroscience", 2020). With n trainings per recipe the resampled spread of
  their mean is (n − 1) / n of the plain estimate, so with three trainings the interval is still
  somewhat too narrow: read it as a lower bound on the uncertainty, and the between-training
  standard deviation beside it as the size of one training's luck.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from activenav.app.paired import PAIRED_METRICS, interval_text, signed_pct
from activenav.app.report import METRIC_TITLES, BootstrapConfig, bootstrap_mean


def common_episodes(trainings: Sequence[dict[int, dict]]) -> list[int]:
    """Episode indices every training holds, sorted."""
    common = set(trainings[0])
    for episodes in trainings[1:]:
        common &= set(episodes)
    return sorted(common)


def metric_matrix(trainings: Sequence[dict[int, dict]], episodes: Sequence[int], metric: str) -> np.ndarray:
    """(trainings, episodes) array of `metric`."""
    return np.array([[float(t[i][metric]) for i in episodes] for t in trainings], dtype=np.float64)


def hierarchical_difference(a: np.ndarray, b: np.ndarray, config: BootstrapConfig = BootstrapConfig()) -> dict:
    """{mean, low, high} of mean(a over trainings) − mean(b over trainings), averaged over episodes,
    with the two-level bootstrap interval (module docstring); a (nA, E), b (nB, E), same episodes."""
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1] or a.shape[1] == 0 or min(len(a), len(b)) == 0:
        raise ValueError(f"need (trainings, episodes) arrays over the same episodes, got {a.shape} and {b.shape}")
    rng = np.random.default_rng(config.seed)
    n_episodes = a.shape[1]
    estimates = np.empty(config.resamples)
    for start in range(0, config.resamples, config.chunk):
        count = min(config.chunk, config.resamples - start)
        per_episode = (a[rng.integers(0, len(a), size=(count, len(a)))].mean(axis=1)
                       - b[rng.integers(0, len(b), size=(count, len(b)))].mean(axis=1))  # (count, E)
        drawn = rng.integers(0, n_episodes, size=(count, n_episodes))
        estimates[start:start + count] = np.take_along_axis(per_episode, drawn, axis=1).mean(axis=1)
    alpha = (1.0 - config.level) / 2.0
    low, high = np.quantile(estimates, [alpha, 1.0 - alpha])
    return {"mean": float(a.mean(axis=0).mean() - b.mean(axis=0).mean()), "low": float(low), "high": float(high)}


def trainings_table(recipe: Sequence[tuple[str, dict[int, dict]]], reference: Sequence[tuple[str, dict[int, dict]]],
                    m: int, config: BootstrapConfig = BootstrapConfig()) -> str:
    """Markdown tables of one m-ON: each training's Success and SPL and its SPL difference with the
    reference recipe's mean [episodes interval], each recipe's mean and between-training standard
    deviation, and recipe − reference with both intervals (module docstring). `recipe` and
    `reference`: (label, {episode_index: record}) per training, two or more each."""
    if len(recipe) < 2 or len(reference) < 2:
        raise ValueError("a recipe comparison needs two or more trainings on each side")
    episodes = common_episodes([t for _, t in (*recipe, *reference)])
    if not episodes:
        raise ValueError(f"the {m}-ON results of the trainings share no episode")
    matrices = {side: {k: metric_matrix([t for _, t in group], episodes, k) for k in PAIRED_METRICS}
                for side, group in (("recipe", recipe), ("reference", reference))}
    method = {side: next(iter(group[0][1].values())) for side, group in (("recipe", recipe), ("reference", reference))}
    names = {side: f"{r['planner']}+{r['camera']}" for side, r in method.items()}
    titles = [METRIC_TITLES[k] for k in PAIRED_METRICS]
    lines = [f"**{m}-ON**: {len(recipe)} trainings of `{names['recipe']}` against {len(reference)} of "
             f"`{names['reference']}` (the reference), on the {len(episodes)} episodes all of them ran", "",
             "| training | " + " | ".join(titles) + " | SPL − reference mean [95% CI, episodes] |",
             "|---|" + "---:|" * (len(titles) + 1)]
    ref_spl = matrices["reference"]["spl"].mean(axis=0)
    for side, group in (("recipe", recipe), ("reference", reference)):
        for row, (label, _) in enumerate(group):
            means = " | ".join(f"{100 * matrices[side][k][row].mean():.1f}" for k in PAIRED_METRICS)
            diff = bootstrap_mean(matrices[side]["spl"][row] - ref_spl, config).as_dict()
            lines.append(f"| {label} ({names[side]}) | {means} | {signed_pct(diff['mean'])} {interval_text(diff)} |")
    lines += ["", "| recipe | trainings | " + " | ".join(f"{t} (between-training SD)" for t in titles) + " |",
              "|---|---:|" + "---:|" * len(titles)]
    for side, group in (("recipe", recipe), ("reference", reference)):
        cells = " | ".join(f"{100 * matrices[side][k].mean():.1f} ({100 * matrices[side][k].mean(axis=1).std(ddof=1):.1f})"
                           for k in PAIRED_METRICS)
        lines.append(f"| {names[side]} ({side}) | {len(group)} | {cells} |")
    lines += ["", "| recipe − reference | mean | 95% CI, episodes | 95% CI, episodes and trainings |",
              "|---|---:|---:|---:|"]
    for k, title in zip(PAIRED_METRICS, titles):
        a, b = matrices["recipe"][k], matrices["reference"][k]
        episodes_only = bootstrap_mean(a.mean(axis=0) - b.mean(axis=0), config).as_dict()
        both = hierarchical_difference(a, b, config)
        lines.append(f"| {title} | {signed_pct(both['mean'])} | {interval_text(episodes_only)} | **{interval_text(both)}** |")
    return "\n".join(lines)


TRAININGS_FOOTNOTE = ("\n\nValues in percent; differences in percentage points on the episodes every training ran. "
                      "\"Episodes\": percentile bootstrap over episodes with the trainings fixed; \"episodes and "
                      "trainings\": two-level bootstrap resampling each recipe's trainings and the episodes "
                      "(activenav.app.trainings), still somewhat narrow with few trainings. SD: standard deviation "
                      "of the trainings' means.")
