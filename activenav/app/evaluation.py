"""`activenav eval`: many episodes, several methods, results that survive a kill.

Layout of `--out DIR`:
- `<planner>-<camera>.jsonl`: one JSON object per finished episode (see `record_from_result`),
  appended as episodes finish, each line with one write() of the whole line followed by fsync. A
  rerun with the same settings skips the episode indices already there; a line cut short by a kill
  (no trailing newline) is ignored and cut off before appending. Lines written with other settings
  (source, goals, seed, max_steps, split) or of other model files (SHA-256) make the rerun stop
  with an error instead of mixing results (activenav.app.result_log).
- `summary.md`, `summary.json`: the tables by m-ON (activenav.app.report), written atomically.
- `explored_area.png`, `success_vs_budget.png`: the figures.
Summary and figures cover every method of the folder run with the same settings (at this call's
episode indices), not only the call's methods.

Episode N of an evaluation is exactly `activenav run --episode N` with the same settings: the same
suite, the same rng seeded with (seed, N), an agent built the same way (activenav.app.run.build_agent).
With `--workers N > 1` episodes run in N 'spawn' processes, each with its own suite, world cache
and agents (with `--ray`, on N Ray actors: activenav.ray_cluster); results come back per episode
to the parent, the only writer of the files.
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing as mp
import sys
import time
from dataclasses import dataclass, field
from functools import partial
from itertools import product
from pathlib import Path

import numpy as np

from activenav import registry
from activenav.app.report import BootstrapConfig, method_table, report_markdown, summarise, table_d, write_figures
from activenav.app.result_log import ResultLog, other_methods
from activenav.app.run import build_agent
from activenav.episode_loop import EpisodeResult, run_episode
from activenav.errors import InputError
from activenav.heap import return_freed_memory
from activenav.io import atomic
from activenav.io.model_files import check_unchanged, digest_and_stamp
from activenav.suite import EpisodeSuite, SuiteSpec

log = logging.getLogger(__name__)

DEFAULT_EPISODES = 50
"""Episodes generated when neither --episodes nor --dataset is given."""


def model_kinds(planner: str, camera: str) -> tuple[str, ...]:
    """The learned models ("expo", "occant", "nav:<agent>-<camera>" of an end-to-end agent) method
    planner+camera loads."""
    if planner in registry.END_TO_END_AGENTS:
        from activenav.endtoend.actions import model_setting

        return (f"nav:{planner}-{model_setting(camera)}",) + (("expo",) if camera == "separated" else ())
    return (("expo",) if camera in ("expo", "expo-sample") else ()) + (("occant",) if planner == "occant" else ())


@dataclass(frozen=True)
class EvalSetup:
    """Everything a worker needs besides the job (picklable)."""

    spec: SuiteSpec
    """Where the episodes come from."""
    max_steps: int
    """Step budget per episode."""
    seed: int
    """Seed of the agents' rngs (with the episode index)."""
    checkpoint: Path | None
    """EXPO checkpoint (None = the shipped one)."""
    checkpoint_sha256: str | None = None
    """SHA-256 of that checkpoint's bytes (recorded with the methods that use it)."""
    occant_checkpoint: Path | None = None
    """Anticipation model of the occant planner (None = the shipped one)."""
    occant_sha256: str | None = None
    """SHA-256 of that model's bytes (recorded with the occant methods)."""
    model_files: dict = field(default_factory=dict)
    """Model kind (`model_kinds`) -> (the file loaded, its stamp when hashed): a worker refuses to go
    on when a file it loads changed since (activenav.io.model_files.check_unchanged)."""
    nav_checkpoints: dict = field(default_factory=dict)
    """End-to-end camera setting -> the model given with --nav-checkpoint (others: the shipped one)."""
    nav_sha256: dict = field(default_factory=dict)
    """"nav:<agent>-<camera>" -> SHA-256 of the model that method loads."""

    def check_models_unchanged(self, planner: str, camera: str) -> None:
        for kind in model_kinds(planner, camera):
            if kind in self.model_files:
                check_unchanged(*self.model_files[kind])

    def run_config(self) -> dict:
        """The settings that make two result lines comparable (stored in every line)."""
        spec = self.spec
        source = str(spec.dataset) if spec.dataset else str(spec.scenes) if spec.scenes else "procedural"
        return {"source": source, "split": spec.split, "goals": None if spec.dataset else spec.num_goals,
                "seed": self.seed, "max_steps": self.max_steps}

    @property
    def checkpoint_name(self) -> str | None:
        """--checkpoint as given (what records written before `models` existed kept in "run")."""
        return None if self.checkpoint is None else str(self.checkpoint)

    def models_of(self, planner: str, camera: str) -> dict:
        """The learned models method planner+camera loads, by content: a file replaced between two
        runs gives other records (kept beside "run", which stays the same for every method so that
        methods pair in `report`)."""
        models = {}
        kinds = model_kinds(planner, camera)
        if "expo" in kinds:
            models["expo_sha256"] = self.checkpoint_sha256
        if "occant" in kinds:
            models["occant_checkpoint"] = None if self.occant_checkpoint is None else str(self.occant_checkpoint)
            models["occant_sha256"] = self.occant_sha256
        for kind in kinds:
            if kind.startswith("nav:"):
                given = self.nav_checkpoints.get(kind.partition("-")[2])
                models["nav_checkpoint"] = None if given is None else str(given)
                models["nav_sha256"] = self.nav_sha256.get(kind)
        return models


@dataclass(frozen=True)
class EvalJob:
    planner: str
    camera: str
    index: int
    """Episode index in the suite."""


def record_from_result(result: EpisodeResult, job: EvalJob, setup: EvalSetup) -> dict:
    """One JSONL line: identity, metrics, the per-step curves the figures need, the settings."""
    return {
        "episode_index": job.index, "episode_id": result.episode_id, "scene_id": result.scene_id,
        "planner": job.planner, "camera": job.camera, **result.metrics.as_dict(),
        "steps": result.steps, "walked_m": round(result.walked_m, 4), "explored_m2": round(result.explored_m2, 4),
        "collisions": result.collisions, "max_steps": setup.max_steps, "found_steps": list(result.found_steps),
        "explored_curve_m2": [round(float(v), 3) for v in result.explored_curve_m2], "run": setup.run_config(),
        "models": setup.models_of(job.planner, job.camera),
    }


class EpisodeRunner:
    """Runs jobs in this process (one suite, reused between jobs)."""

    def __init__(self, setup: EvalSetup):
        self.setup = setup
        self.suite = EpisodeSuite(setup.spec)

    def __call__(self, job: EvalJob) -> dict:
        episode = self.suite.episode(job.index)
        rng = np.random.default_rng([self.setup.seed, job.index])
        self.setup.check_models_unchanged(job.planner, job.camera)
        agent = build_agent(job.planner, job.camera, self.setup.checkpoint, rng, self.setup.occant_checkpoint,
                            nav_checkpoints=self.setup.nav_checkpoints)
        result = run_episode(self.suite, episode, agent, rng, max_steps=self.setup.max_steps)
        del agent
        return_freed_memory()  # one episode's footprint, not the heap's high-water mark (activenav.heap)
        return record_from_result(result, job, self.setup)


_WORKER: EpisodeRunner | None = None


def _init_worker(setup: EvalSetup, log_level: int) -> None:
    global _WORKER
    logging.basicConfig(level=log_level, format="%(levelname)s %(name)s: %(message)s")
    _WORKER = EpisodeRunner(setup)


def job_outcome(runner: EpisodeRunner, job: EvalJob) -> tuple:
    """("ok", record) or ("input_error", source, problem) of `job` run by a worker's `runner`:
    InputError does not survive pickling (its constructor takes two arguments), so it travels as
    plain strings."""
    try:
        return ("ok", runner(job))
    except InputError as err:
        return ("input_error", err.source, err.problem)


def raise_if_failed(outcome: tuple) -> dict:
    """The record of a `job_outcome`, or its InputError raised here."""
    if outcome[0] == "input_error":
        raise InputError(outcome[1], outcome[2])
    return outcome[1]


def _run_in_worker(job: EvalJob) -> tuple:
    return job_outcome(_WORKER, job)


def execute(jobs: list[EvalJob], setup: EvalSetup, workers: int | None, on_record, ray_address: str | None = None) -> None:
    """Run `jobs`, calling on_record(record) in this process as each finishes (in any order): in
    this process, on `workers` processes, or on that many Ray actors of the cluster at
    `ray_address` (activenav.ray_cluster; workers None: one per CPU of the cluster)."""
    if not jobs:
        return
    if ray_address is not None:
        from activenav.ray_cluster import execute_on_ray

        execute_on_ray(jobs, partial(EpisodeRunner, setup), job_outcome, ray_address, workers,
                       lambda outcome: on_record(raise_if_failed(outcome)), "eval actors")
        return
    workers = workers or 1
    if workers <= 1 or len(jobs) == 1:
        runner = EpisodeRunner(setup)
        for job in jobs:
            on_record(runner(job))
        return
    context = mp.get_context("spawn")  # no fork of a process that may hold torch / pybullet state
    with context.Pool(min(workers, len(jobs)), initializer=_init_worker,
                      initargs=(setup, logging.getLogger().level)) as pool:
        for outcome in pool.imap_unordered(_run_in_worker, jobs):
            on_record(raise_if_failed(outcome))


def select_indices(suite: EpisodeSuite, episodes: int | None, from_dataset: bool) -> list[int]:
    if episodes is None:
        return list(range(len(suite) if from_dataset else DEFAULT_EPISODES))
    if episodes > len(suite):
        raise InputError("--episodes", f"{episodes} asked but this source has {len(suite)} episodes")
    return list(range(episodes))


def _methods(args: argparse.Namespace) -> list[tuple[str, str]]:
    planners, cameras = list(dict.fromkeys(args.planner)), list(dict.fromkeys(args.camera))
    if not args.compare and (len(planners) > 1 or len(cameras) > 1):
        raise InputError("--compare", "several planners or cameras given: add --compare to run every combination")
    return list(product(planners, cameras))


def eval_command(args: argparse.Namespace) -> int:
    from activenav.camera import SHIPPED_EXPO_CHECKPOINT
    from activenav.navigation import DEFAULT_OCCANT_CHECKPOINT

    if args.split is not None and args.scenes is None:
        raise InputError("--split", "selects LIFULL plans: give --scenes with a LIFULL folder")
    methods = _methods(args)
    files = {"expo": args.checkpoint or SHIPPED_EXPO_CHECKPOINT,
             "occant": args.occant_checkpoint or DEFAULT_OCCANT_CHECKPOINT}
    for planner, camera in methods:
        if planner in registry.END_TO_END_AGENTS:
            from activenav.endtoend.actions import model_setting
            from activenav.endtoend.agent import shipped_checkpoint

            setting = model_setting(camera)
            files[f"nav:{planner}-{setting}"] = args.nav_checkpoint.get(setting) or shipped_checkpoint(planner, setting)
    used = {kind for m in methods for kind in model_kinds(*m)}  # only the models this run loads are read
    read = {kind: digest_and_stamp(files[kind]) for kind in used}
    sha = {kind: digest for kind, (digest, _) in read.items()}
    setup = EvalSetup(SuiteSpec(scenes=args.scenes, dataset=args.dataset, num_goals=args.goals, seed=args.seed,
                                split=args.split), args.max_steps, args.seed, args.checkpoint, sha.get("expo"),
                      args.occant_checkpoint, sha.get("occant"),
                      {kind: (files[kind], stamp) for kind, (_, stamp) in read.items()},
                      dict(args.nav_checkpoint), {k: v for k, v in sha.items() if k.startswith("nav:")})
    suite = EpisodeSuite(setup.spec)
    indices = select_indices(suite, args.episodes, args.dataset is not None)
    probe = np.random.default_rng(0)
    for planner, camera in methods:  # bad planner / missing or corrupt checkpoint: fail before any work
        build_agent(planner, camera, args.checkpoint, probe, args.occant_checkpoint, nav_checkpoints=setup.nav_checkpoints)
    out = atomic.output_folder(args.out)
    logs = {m: ResultLog(out / f"{m[0]}-{m[1]}.jsonl") for m in methods}
    done: dict[tuple[str, str], dict[int, dict]] = {}
    try:
        for m, result_log in logs.items():
            done[m] = result_log.open(setup.run_config(), setup.models_of(*m), setup.checkpoint_name)
        jobs = [EvalJob(p, c, i) for i in indices for p, c in methods if i not in done[(p, c)]]
        total = len(indices) * len(methods)
        where = f"{args.workers or 1} worker(s)" if args.ray is None else \
            f"Ray ({args.ray}, {args.workers or 'one per CPU of the cluster'} actor(s))"
        print(f"eval: {len(methods)} method(s) x {len(indices)} episodes; {total - len(jobs)} already in {out}, "
              f"{len(jobs)} to run on {where}", flush=True)
        _run_with_progress(jobs, setup, args.workers, total, logs, done, args.ray)
    finally:
        for result_log in logs.values():
            result_log.close()
    records = [done[m][i] for m in methods for i in indices]
    records += other_methods(out, set(methods), setup.run_config(), indices, setup.checkpoint_name)
    _report(records, setup, methods, len(indices), out, args)
    return 0


class ProgressLines:
    """Progress for logs (stderr not a terminal: CI, nohup): one line per tenth of the episodes,
    or per minute when slower, and one at the end."""

    def __init__(self, total: int, done: int, every_s: float = 60.0):
        self.total, self.done, self.every_s = total, done, every_s
        self._start = self._last = time.monotonic()
        self._next = self._step_after(done)

    def _step_after(self, done: int) -> int:
        tenth = max(1, self.total // 10)
        return (done // tenth + 1) * tenth

    def update(self) -> None:
        self.done += 1
        now = time.monotonic()
        if self.done >= self._next or self.done == self.total or now - self._last >= self.every_s:
            elapsed = now - self._start
            print(f"eval: {self.done}/{self.total} episodes ({100 * self.done / self.total:.0f}%), "
                  f"{elapsed / 60:.1f} min", file=sys.stderr, flush=True)
            self._last, self._next = now, self._step_after(self.done)


def _run_with_progress(jobs, setup, workers, total, logs, done, ray_address) -> None:
    from tqdm import tqdm

    lines = ProgressLines(total, total - len(jobs)) if not sys.stderr.isatty() else None
    with tqdm(total=total, initial=total - len(jobs), unit="episode", desc="eval", file=sys.stderr,
              dynamic_ncols=True, disable=lines is not None) as bar:  # a bar on a terminal, else lines
        def on_record(record: dict) -> None:
            method = (record["planner"], record["camera"])
            logs[method].append(record)
            done[method][record["episode_index"]] = record
            bar.update(1)
            if lines is not None:
                lines.update()

        execute(jobs, setup, workers, on_record, ray_address)


def _report(records: list[dict], setup: EvalSetup, methods, episodes: int, out: Path, args: argparse.Namespace) -> None:
    """summary.md, summary.json and the figures of `records` (the folder's methods at this call's
    `episodes` episode indices)."""
    summary = summarise(records, BootstrapConfig(seed=args.seed))
    if len(summary) > 1:
        print(table_d(summary))
    else:
        for method, by_m in summary.items():
            print(method_table(method, by_m))
    title = f"activenav eval: {episodes} episodes, max_steps {setup.max_steps}, seed {setup.seed}"
    atomic.write_text(out / "summary.md", report_markdown(summary, title) + "\n")
    payload = {"title": title, "run": setup.run_config(), "methods": [f"{p}+{c}" for p, c in methods],
               "bootstrap": {"resamples": BootstrapConfig().resamples, "level": BootstrapConfig().level, "seed": args.seed},
               "summary": {method: {f"{m}-ON": row for m, row in by_m.items()} for method, by_m in summary.items()}}
    atomic.write_text(out / "summary.json", json.dumps(payload, indent=2) + "\n")
    figures = write_figures(records, out)
    print(f"wrote {out / 'summary.md'}, {out / 'summary.json'}, " + ", ".join(str(p) for p in figures))
