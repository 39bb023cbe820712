"""Ray for users who outgrow one machine (activenav.ray_cluster), on a local Ray instance:
`eval --ray` writes the per-episode records `--workers` writes, a killed Ray eval resumes without
duplicates, and PPO's envs on Ray actors give the rollouts and resume state of envs in one process."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

ray = pytest.importorskip("ray", reason="the Ray extra (pip install 'activenav[ray]') is not installed")

from activenav.cli import main  # noqa: E402

EVAL = ["eval", "--episodes", "4", "--max-steps", "30", "--camera", "fixed", "expo", "--compare"]


def _records(folder, method="fbe-expo"):
    lines = (folder / f"{method}.jsonl").read_text().splitlines()
    return sorted((json.loads(line) for line in lines), key=lambda r: r["episode_index"])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("workers")
    assert main([*EVAL, "--workers", "2", "--out", str(out)]) == 0
    return out


def test_eval_on_ray_writes_the_records_of_worker_processes(tmp_path, reference, capsys):
    assert main([*EVAL, "--ray", "--workers", "2", "--out", str(tmp_path)]) == 0
    assert "to run on Ray (local, 2 actor(s))" in capsys.readouterr().out
    assert not ray.is_initialized()  # the local instance it started is stopped again
    for method in ("fbe-fixed", "fbe-expo"):
        assert _records(tmp_path, method) == _records(reference, method)


def test_a_killed_ray_eval_resumes_without_duplicates(tmp_path):
    """kill -9 of the eval and of the local Ray instance it started (one process group) after two
    records, then the same command again: every episode once, as an uninterrupted run writes them."""
    command = [sys.executable, "-m", "activenav.cli", "eval", "--episodes", "8", "--max-steps", "40", "--camera",
               "fixed", "--ray", "--workers", "2", "--out", str(tmp_path / "ray")]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    results = tmp_path / "ray" / "fbe-fixed.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if results.exists() and results.read_text().count("\n") >= 2:
            break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = results.read_text().count("\n")
    assert 2 <= killed_at < 8, "the kill came too late to test a resume"
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert main(["eval", "--episodes", "8", "--max-steps", "40", "--camera", "fixed", "--out", str(tmp_path / "one")]) == 0
    resumed = _records(tmp_path / "ray", "fbe-fixed")
    assert [r["episode_index"] for r in resumed] == list(range(8))
    assert resumed == _records(tmp_path / "one", "fbe-fixed")


class CountingEnv:
    """A deterministic toy CameraTrainEnv: episodes of 3..8 steps, observations drawn from the seed."""

    def __init__(self, index: int):
        self.index = index

    def _obs(self):
        return {"crop": self._rng.integers(0, 2, (3, 5, 5)).astype(np.uint8),
                "heuristic_bin": np.int64(self._rng.integers(36)), "nav_action": np.int64(self._rng.integers(4))}

    def reset(self, seed):
        self._rng = np.random.default_rng(seed)
        self._len, self._t = int(self._rng.integers(3, 9)), 0
        return self._obs()

    def step(self, action):
        self._t += 1
        done = self._t >= self._len
        return self._obs(), {"area": float(action == self.index % 3), "turn": -0.1 * bool(action)}, done, \
            ({"explored_m2": float(self._t)} if done else {})

    def close(self):
        pass


def test_envs_on_ray_actors_match_serial_envs():
    """16 toy envs on 2 Ray actors: the rollout, episode seeds and resume state of 16 envs in one
    process (the SubprocVecEnv test's checks)."""
    from activenav.ray_cluster import RayVecEnv
    from activenav.rl.vec_env import SerialVecEnv

    this = sys.modules[__name__]
    ray.cloudpickle.register_pickle_by_value(this)  # the actors cannot import the test module
    serial, vec = SerialVecEnv(CountingEnv, 16, 5), RayVecEnv("local", CountingEnv, 16, 5, 2)
    try:
        first_s, first_v = serial.reset(), vec.reset()
        for k in first_s:
            assert np.array_equal(first_s[k], first_v[k])
        rng = np.random.default_rng(1)
        for _ in range(30):
            a = rng.integers(0, 3, size=16)
            (obs_s, terms_s, done_s, info_s), (obs_v, terms_v, done_v, info_v) = serial.step(a), vec.step(a)
            for k in obs_s:
                assert np.array_equal(obs_s[k], obs_v[k])
            for k in terms_s:
                assert np.array_equal(terms_s[k], terms_v[k])
            assert np.array_equal(done_s, done_v) and info_s == info_v
        state = vec.get_state()
        assert state == serial.get_state() and sum(state["episode"]) >= 16
        replayed = vec.set_state(state)
        for k in obs_s:
            assert np.array_equal(replayed[k], obs_s[k])
    finally:
        serial.close()
        vec.close()
        ray.cloudpickle.unregister_pickle_by_value(this)
    assert not ray.is_initialized()


def test_an_unreachable_cluster_is_one_line(capsys, tmp_path):
    assert main([*EVAL, "--ray", "127.0.0.1:1", "--out", str(tmp_path)]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "--ray: cannot join the Ray cluster at '127.0.0.1:1'" in lines[0], lines


def test_train_camera_on_ray_trains_the_network_worker_processes_train(tmp_path):
    """`train-camera --ray`: 2 envs on 2 Ray actors, one update; the checkpoint's network equals
    the one trained with the envs in 2 worker processes (same envs, seeds and actions)."""
    import torch

    from activenav.camera.expo import load_expo_net

    args = ["train-camera", "--num-envs", "2", "--workers", "2", "--total-steps", "256", "--procedural", "2",
            "--max-steps", "60"]
    assert main([*args, "--out", str(tmp_path / "procs")]) == 0
    assert main([*args, "--out", str(tmp_path / "ray"), "--ray"]) == 0
    nets = [load_expo_net(tmp_path / name / "checkpoint.pt") for name in ("procs", "ray")]
    for a, b in zip(nets[0].parameters(), nets[1].parameters()):
        assert torch.equal(a, b)
