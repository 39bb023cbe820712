"""Ray, for runs that outgrow one machine (`eval --ray`, `train-camera --ray`; optional extra:
`pip install 'activenav[ray]'`).

`connected(address)` joins the Ray cluster at `address` ("local": start a Ray instance on this
machine for the run and stop it after; otherwise anything `ray.init(address=...)` takes, e.g.
"auto" for the cluster this machine belongs to or "ray://head:10001"). On the cluster:
- `execute_on_ray` runs jobs on actors that each hold a runner (for `eval`: an `EpisodeRunner`, one
  suite and world cache per actor, as a `--workers` process); records come back to this process, the only
  writer of the result files, so a killed run resumes exactly as without Ray.
- `learn.vec_env.RayVecEnv` spreads PPO's environments over actors that each step a `SerialVecEnv` of their
  consecutive slice (a `SlicedVecEnv`): the same envs, seeds and resume state as `SubprocVecEnv`.
Every node must see the files the run names at the same paths (a shared filesystem) and have
activenav installed; actors work in this process's folder, so relative paths mean the same there.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from activenav.errors import InputError

log = logging.getLogger(__name__)

LOCAL = "local"
"""The --ray address that starts a Ray instance on this machine for the run."""


@contextmanager
def connected(address: str) -> Iterator:
    """The `ray` module, connected to the cluster at `address` (module docstring) for the block;
    InputError when Ray is not installed or the cluster cannot be reached."""
    try:
        import ray
    except ImportError:
        raise InputError("--ray", "needs Ray: pip install 'activenav[ray]'") from None
    started = not ray.is_initialized()
    if started:
        _check_reachable(address)
        try:
            ray.init(address=address, include_dashboard=False,  # "local": a new instance, whatever RAY_ADDRESS says
                     configure_logging=False, log_to_driver=True)
        except (Exception, SystemExit) as err:  # ConnectionError, ValueError, Ray's own; SystemExit from its GCS client
            raise InputError("--ray", f"cannot join the Ray cluster at {address!r}: "
                                      f"{str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__}") from None
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """InputError unless a "[ray://]host:port" address accepts a TCP connection: Ray itself would
    retry an unreachable one for minutes and then exit the process."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if address == LOCAL or not sep or not port.isdigit():
        return  # "local", "auto" and the like: Ray resolves them itself
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as err:
        raise InputError("--ray", f"cannot join the Ray cluster at {address!r}: "
                                  f"{err.strerror or type(err).__name__} at {host}:{port}") from None


def cluster_cpus(ray) -> int:
    """CPUs the cluster has (at least 1)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def actors_for(ray, wanted: int | None, what: str) -> int:
    """How many one-CPU actors to start: `wanted` (None: one per CPU of the cluster), at most one
    per CPU, since actors beyond the cluster's CPUs would never be scheduled and the run would wait
    for them forever."""
    cpus = cluster_cpus(ray)
    if wanted is not None and wanted > cpus:
        log.warning("--workers %d capped to the Ray cluster's %d CPUs (%s)", wanted, cpus, what)
    return min(wanted or cpus, cpus)


class _JobActor:
    """A job worker on the cluster (for `eval`: the `--workers` process's EpisodeRunner)."""

    def __init__(self, make_runner: Callable, run_job: Callable, log_level: int, folder: str):
        if os.path.isdir(folder):
            os.chdir(folder)
        logging.basicConfig(level=log_level, format="%(levelname)s %(name)s: %(message)s")
        self.runner = make_runner()
        self.run_job = run_job

    def run(self, job):
        return self.run_job(self.runner, job)


def execute_on_ray(jobs: list, make_runner: Callable, run_job: Callable, address: str, actors: int | None,
                   on_outcome: Callable, what: str = "job actors") -> None:
    """Run `jobs` on a Ray cluster: `actors` actors (default and at most one per CPU of the
    cluster, `actors_for`) each build a runner with make_runner() and turn a job into an outcome
    with run_job(runner, job); on_outcome(outcome) is called here as each finishes (in any order).
    `eval --ray` passes its EpisodeRunner and job_outcome (activenav.app.evaluation.execute)."""
    with connected(address) as ray:
        from ray.util import ActorPool

        count = min(actors_for(ray, actors, what), len(jobs))
        actor = ray.remote(num_cpus=1)(_JobActor)
        pool = ActorPool([actor.remote(make_runner, run_job, logging.getLogger().level, os.getcwd())
                          for _ in range(count)])
        for outcome in pool.map_unordered(lambda a, job: a.run.remote(job), jobs):
            on_outcome(outcome)
