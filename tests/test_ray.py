"""Ray for users who outgrow one machine (activenav.ray_cluster), on a local Ray instance:
`eval --ray` writes the per-episode records `--workers` writes, a killed Ray eval resumes without
duplicates, and `train-camera --ray` trains the network worker processes train (the rollouts and
resume state of envs on Ray actors: tests/learn/test_ppo.py::test_envs_in_workers_match_serial_envs)."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

ray = pytest.importorskip("ray", reason="the Ray extra (pip install 'activenav[ray]') is not installed")

from activenav.app.cli import main  # noqa: E402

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
    command = [sys.executable, "-m", "activenav.app.cli", "eval", "--episodes", "8", "--max-steps", "40", "--camera",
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


def test_more_workers_than_the_cluster_has_cpus_are_capped(tmp_path, caplog):
    """Actors beyond the cluster's CPUs would never be scheduled: the run would wait forever."""
    assert main(["eval", "--episodes", "2", "--max-steps", "20", "--camera", "fixed", "--ray", "--workers", "64",
                 "--out", str(tmp_path)]) == 0
    assert len(_records(tmp_path, "fbe-fixed")) == 2
    assert "--workers 64 capped to the Ray cluster's" in caplog.text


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
