"""Vectorised training environments: in-process (serial) or spread over worker processes
or Ray actors (`SlicedVecEnv`: each worker steps its share of the envs per command;
`RayVecEnv`, on a cluster joined by activenav.ray_cluster).

The env interface the trainer needs (`CameraTrainEnv`): the camera-training env runs the whole
stack (sim -> mapping -> planner picks the nav action) and takes the camera action from the
learner; the end-to-end navigation env (`activenav.learn.nav_env`) takes the whole action. Either
must be deterministic given the reset seed and the actions.

Autoreset mode (chosen deliberately, as Gymnasium 1.x's "same-step" mode): when a step ends an
episode, the env is reset at once and the step returns the *first observation of the next episode*
with done=True; the finished episode's statistics come in that step's info["episode"]. The
trainer treats every episode end as terminal (no bootstrap on the 500-step time limit, as
cleanrl and the official code do).

Exact resume: episode k of env i is always reset with `episode_seed(base_seed, i, k)`, so an env's
whole state is (k, the camera actions taken in episode k). `get_state()` returns that;
`set_state()` rebuilds it by resetting with the same seed and replaying the actions. The replay
costs at most one episode of steps per env, and works for any deterministic env (pybullet
included) without pickling simulator internals.

Pipelined stepping: `step_async(lo, hi, actions)` starts a step of envs lo..hi and
`step_wait(lo, hi)` collects it (oldest first), so the trainer can decide for one group of envs
while the workers step another (`learn.ppo.collect_rollout`); `step` is both at once for all envs.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections import deque
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from typing import Any, Protocol

import numpy as np

Obs = dict[str, np.ndarray]


EPISODE_STATS = ("explored_m2", "success", "spl", "progress", "goals_found")
"""Statistics an env may report in the info of an episode's last step; those present are copied
into info["episode"] (and logged by the trainer as `episode_<name>` lists)."""


class CameraTrainEnv(Protocol):
    """What one training environment provides to the trainer.

    reset(seed) -> obs; step(action) -> (obs, reward_terms, done, info).
    obs: a dict of arrays of fixed shapes and dtypes (the camera env: {"crop": (C, S, S) uint8,
    "heuristic_bin": () int64, "nav_action": () int64}). reward_terms: name -> float, each already
    weighted, the same names every step (the camera env: camera.reward RewardTerms.as_dict); the
    reward is their sum. info: at an episode's end it may hold any of EPISODE_STATS (the camera
    env: "explored_m2", the area explored in the episode). After done=True the trainer calls reset
    before the next step.
    """

    def reset(self, seed: int) -> Obs: ...

    def step(self, action: int) -> tuple[Obs, dict[str, float], bool, dict[str, Any]]: ...

    def close(self) -> None: ...


def episode_seed(base_seed: int, env_index: int, episode_index: int) -> int:
    """Reset seed of episode `episode_index` of env `env_index` (independent streams per pair)."""
    return int(np.random.SeedSequence([base_seed, env_index, episode_index]).generate_state(1)[0])


class _AutoResetEnv:
    """One env with same-step autoreset, episode statistics and replayable state."""

    def __init__(self, env: CameraTrainEnv, base_seed: int, index: int):
        self.env, self.base_seed, self.index = env, base_seed, index
        self.episode = 0
        self.actions: list[int] = []
        self._return = 0.0

    def restore(self, episode: int, actions: list[int]) -> Obs:
        self.episode, self.actions, self._return = episode, [], 0.0
        obs = self.env.reset(episode_seed(self.base_seed, self.index, episode))
        for a in actions:
            obs, terms, done, _ = self.env.step(int(a))
            if done:
                raise RuntimeError(f"env {self.index}: replay of episode {episode} ended early; env not deterministic")
            self.actions.append(int(a))
            self._return += sum(terms.values())
        return obs

    def step(self, action: int):
        obs, terms, done, info = self.env.step(int(action))
        self.actions.append(int(action))
        self._return += sum(terms.values())
        if done:
            info = dict(info)
            info["episode"] = {"return": self._return, "length": len(self.actions),
                               **{k: float(info[k]) for k in EPISODE_STATS if k in info}}
            obs = self.restore(self.episode + 1, [])
        return obs, terms, done, info


def _stack_obs(obs: Sequence[Obs]) -> Obs:
    return {k: np.stack([o[k] for o in obs]) for k in obs[0]}


def _fresh_state(num_envs: int) -> dict:
    return {"episode": [0] * num_envs, "actions": [[] for _ in range(num_envs)]}


class _PendingSteps:
    """The started (`step_async`) and not yet collected (`step_wait`) steps of a vec env, oldest first."""

    def __init__(self):
        self._pending: deque = deque()

    def start(self, lo: int, hi: int, handle) -> None:
        self._pending.append(((lo, hi), handle))

    def take(self, lo: int, hi: int):
        if not self._pending or self._pending[0][0] != (lo, hi):
            raise RuntimeError(f"step_wait({lo}, {hi}) must collect the oldest step_async, "
                               f"pending {[span for span, _ in self._pending]}")
        return self._pending.popleft()[1]


class SerialVecEnv:
    """Envs stepped one after another in this process: all of a run's envs (tests, debugging, one
    core), or one worker's share of them. Env j here is env `first_index + j` of the run (its
    episode seeds follow that index). `step_async` steps at once; `step_wait` hands the result over."""

    def __init__(self, make_env: Callable[[int], CameraTrainEnv], num_envs: int, base_seed: int, first_index: int = 0):
        self.num_envs = num_envs
        self._envs = [_AutoResetEnv(make_env(i), base_seed, i) for i in range(first_index, first_index + num_envs)]
        self._pending = _PendingSteps()

    def reset(self) -> Obs:
        return self.set_state(_fresh_state(self.num_envs))

    def step(self, actions: Sequence[int], start: int = 0):
        """One step of envs start .. start + len(actions) (all by default); returns (obs batch,
        reward-term batch, dones, infos) of those envs."""
        envs = self._envs[start : start + len(actions)]
        obs, terms, dones, infos = zip(*(e.step(a) for e, a in zip(envs, actions)))
        term_batch = {k: np.array([t[k] for t in terms], dtype=np.float64) for k in terms[0]}
        return _stack_obs(obs), term_batch, np.array(dones, dtype=bool), list(infos)

    def step_async(self, lo: int, hi: int, actions: Sequence[int]) -> None:
        self._pending.start(lo, hi, self.step(actions[: hi - lo], lo))

    def step_wait(self, lo: int, hi: int):
        return self._pending.take(lo, hi)

    def get_state(self) -> dict:
        return {"episode": [e.episode for e in self._envs], "actions": [list(e.actions) for e in self._envs]}

    def set_state(self, state: dict) -> Obs:
        return _stack_obs([e.restore(int(k), [int(a) for a in acts])
                           for e, k, acts in zip(self._envs, state["episode"], state["actions"])])

    def close(self) -> None:
        for e in self._envs:
            e.env.close()


def _concat(parts: list[tuple]):
    """Join the step results of consecutive env groups into one batch."""
    obs, terms, dones, infos = zip(*parts)
    return (_concat_obs(obs), {k: np.concatenate([t[k] for t in terms]) for k in terms[0]},
            np.concatenate(dones), [i for group in infos for i in group])


def _concat_obs(obs: Sequence[Obs]) -> Obs:
    return {k: np.concatenate([o[k] for o in obs]) for k in obs[0]}


def worker_slices(num_envs: int, num_workers: int) -> list[range]:
    """Consecutive env indices of each worker, as even as possible (the first ones get the extra)."""
    if not 1 <= num_workers <= num_envs:
        raise ValueError(f"num_workers must be between 1 and num_envs ({num_envs}), got {num_workers}")
    sizes = [num_envs // num_workers + (w < num_envs % num_workers) for w in range(num_workers)]
    starts = np.cumsum([0, *sizes])
    return [range(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:])]


def worker_command(envs: SerialVecEnv, cmd: str, data):
    """What a worker holding `envs` answers to one command of a `SlicedVecEnv`."""
    if cmd == "step":  # (first local env, actions)
        return envs.step(data[1], data[0])
    if cmd == "set_state":
        return envs.set_state(data)
    if cmd == "get_state":
        return envs.get_state()
    raise ValueError(f"unknown vec-env command {cmd!r}")


def _worker(conn, make_env, base_seed: int, indices: range) -> None:
    envs = SerialVecEnv(make_env, len(indices), base_seed, indices.start)
    try:
        while True:
            cmd, data = conn.recv()
            if cmd == "close":
                break
            conn.send(worker_command(envs, cmd, data))
    finally:
        envs.close()
        conn.close()


class SlicedVecEnv:
    """The envs split over workers, each holding a SerialVecEnv of one consecutive slice
    (`worker_slices`) and stepping its part of a command's envs, so one vector step costs one
    message each way per worker; same interface and results as SerialVecEnv (env i is seeded by its
    index i, whatever its worker). Subclasses carry the commands: `_send` one to a worker and
    `_recv` its answers in order (answered by `worker_command`)."""

    def __init__(self, num_envs: int, num_workers: int):
        self.num_envs = num_envs
        self._slices = worker_slices(num_envs, num_workers)
        self._pending = _PendingSteps()

    def _send(self, worker: int, cmd: str, data) -> None:
        raise NotImplementedError

    def _recv(self, worker: int):
        raise NotImplementedError

    def _call(self, cmd: str, per_worker: list) -> list:
        for w, data in enumerate(per_worker):
            self._send(w, cmd, data)
        return [self._recv(w) for w in range(len(per_worker))]

    def reset(self) -> Obs:
        return self.set_state(_fresh_state(self.num_envs))

    def step_async(self, lo: int, hi: int, actions: Sequence[int]) -> None:
        workers = []
        for w, s in enumerate(self._slices):
            a, b = max(lo, s.start), min(hi, s.stop)
            if a < b:
                self._send(w, "step", (a - s.start, [int(x) for x in actions[a - lo : b - lo]]))
                workers.append(w)
        self._pending.start(lo, hi, workers)

    def step_wait(self, lo: int, hi: int):
        return _concat([self._recv(w) for w in self._pending.take(lo, hi)])

    def step(self, actions: Sequence[int]):
        self.step_async(0, self.num_envs, actions)
        return self.step_wait(0, self.num_envs)

    def get_state(self) -> dict:
        parts = self._call("get_state", [None] * len(self._slices))
        return {k: [v for p in parts for v in p[k]] for k in ("episode", "actions")}

    def set_state(self, state: dict) -> Obs:
        per_worker = [{k: state[k][s.start : s.stop] for k in ("episode", "actions")} for s in self._slices]
        return _concat_obs(self._call("set_state", per_worker))


class SubprocVecEnv(SlicedVecEnv):
    """A SlicedVecEnv over `num_workers` worker processes, talking over pipes. start_method
    "spawn" (safe with torch and pybullet in the parent; make_env must be picklable) or "fork"
    (fast start; fine when the children do not use torch threads).
    """

    def __init__(self, make_env: Callable[[int], CameraTrainEnv], num_envs: int, base_seed: int,
                 num_workers: int, start_method: str = "spawn"):
        super().__init__(num_envs, num_workers)
        ctx = mp.get_context(start_method)
        self._conns, self._procs = [], []
        for indices in self._slices:
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker, args=(child, make_env, base_seed, indices), daemon=True)
            proc.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(proc)

    def _send(self, worker: int, cmd: str, data) -> None:
        self._conns[worker].send((cmd, data))

    def _recv(self, worker: int):
        return self._conns[worker].recv()

    def close(self) -> None:
        for c in self._conns:
            try:
                c.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()


def make_vec_env(make_env: Callable[[int], CameraTrainEnv], num_envs: int, base_seed: int, num_workers: int,
                 start_method: str | None, ray_address: str | None = None):
    """RayVecEnv over num_workers Ray actors of the cluster at ray_address when one is given
    (activenav.ray_cluster); else SerialVecEnv when start_method is None, else SubprocVecEnv over
    num_workers processes."""
    if ray_address is not None:
        return RayVecEnv(ray_address, make_env, num_envs, base_seed, num_workers)
    if start_method is None:
        return SerialVecEnv(make_env, num_envs, base_seed)
    return SubprocVecEnv(make_env, num_envs, base_seed, num_workers, start_method)


class _EnvActor:
    """PPO environments on the cluster: a SerialVecEnv of one consecutive slice of the envs."""

    def __init__(self, make_env: Callable, num_envs: int, base_seed: int, first_index: int, folder: str):
        if os.path.isdir(folder):
            os.chdir(folder)
        self.envs = SerialVecEnv(make_env, num_envs, base_seed, first_index)

    def call(self, cmd: str, data):
        if cmd == "close":
            return self.envs.close()
        return worker_command(self.envs, cmd, data)


class RayVecEnv(SlicedVecEnv):
    """PPO's envs on `num_workers` Ray actors of the cluster at `address` (module docstring),
    connected (`connected`) from construction to `close`."""

    def __init__(self, address: str, make_env: Callable, num_envs: int, base_seed: int, num_workers: int):
        from activenav.ray_cluster import actors_for, connected

        self._connection = ExitStack()
        self._ray = ray = self._connection.enter_context(connected(address))
        try:  # env i is seeded by i whatever its worker, so fewer workers change no result
            super().__init__(num_envs, actors_for(ray, num_workers, "env workers"))
            actor = ray.remote(num_cpus=1)(_EnvActor)
            self._actors = [actor.remote(make_env, len(s), base_seed, s.start, os.getcwd()) for s in self._slices]
            self._futures = [deque() for _ in self._actors]
        except BaseException:
            self._connection.close()
            raise

    def _send(self, worker: int, cmd: str, data) -> None:
        self._futures[worker].append(self._actors[worker].call.remote(cmd, data))

    def _recv(self, worker: int):
        return self._ray.get(self._futures[worker].popleft())

    def close(self) -> None:
        for a in self._actors:
            try:
                self._ray.get(a.call.remote("close", None))
            except Exception:  # an actor already gone (its node lost): nothing left to close
                pass
            self._ray.kill(a)
        self._connection.close()
