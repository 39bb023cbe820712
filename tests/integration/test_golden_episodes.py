"""Fixed-seed episodes must not change when the code is made faster or reorganised.

`tests/data/golden_episodes.json` holds, for a few procedural episodes of each planner x camera
pairing (and a short run of the camera-training env), the exact action sequence, a SHA-256 of
every pose (x, y, body yaw, camera yaw as float64 bytes) and the final metrics, recorded at commit
87dab15 (before the speed work of the speed issue). A refactor or optimisation that changes
any of them changes behaviour: it must be explained, not re-recorded.

The learned models are pinned, not the shipped ones: the OccAnt episodes load
`tests/data/golden_occant.pt` (the anticipation model shipped at 87dab15), so shipping a retrained
model does not change what this test guards, the code.

Regenerate only on purpose (a deliberate behaviour change): `python tests/integration/test_golden_episodes.py`.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden_episodes.json"
GOLDEN_OCCANT = GOLDEN.parent / "golden_occant.pt"
CASES = [("fbe", "expo", 0), ("fbe", "expo", 1), ("fbe", "expo", 2), ("occant", "expo", 0), ("occant", "expo", 1),
         ("oracle", "fixed", 0), ("oracle", "fixed", 1), ("oracle", "fixed", 2), ("fbe", "fixed", 0),
         ("fbe", "multi-fixed", 0), ("fbe", "heuristic", 0), ("occant", "fixed", 2)]
TRAIN_ENV_STEPS = 120


def record_episode(planner: str, camera: str, index: int) -> dict:
    from activenav.episode_loop import run_episode
    from activenav.app.run import build_agent
    from activenav.suite import EpisodeSuite, SuiteSpec

    suite = EpisodeSuite(SuiteSpec(num_goals=3, seed=0))
    episode = suite.episode(index)
    rng = np.random.default_rng([0, index])
    agent = build_agent(planner, camera, None, rng, GOLDEN_OCCANT if planner == "occant" else None)
    actions: list[str] = []
    poses = hashlib.sha256()

    def hook(step_index, task, agent_, step) -> None:
        if step is None:
            return
        p = step.observation.pose
        poses.update(np.array([p.x_m, p.y_m, p.yaw_rad, p.camera_yaw_rad], dtype=np.float64).tobytes())

    class Recorder:
        """Wraps agent.act to record the (nav, camera) pair of every step."""

        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def act(self, obs):
            nav, cam, decision = self.inner.act(obs)
            actions.append(f"{int(nav)}{int(cam)}")
            return nav, cam, decision

    result = run_episode(suite, episode, Recorder(agent), rng, max_steps=500, hook=hook)
    m = result.metrics
    return {"actions": "".join(actions), "poses_sha256": poses.hexdigest(), "steps": result.steps,
            "success": float(m.success), "progress": float(m.progress), "spl": float(m.spl), "ppl": float(m.ppl),
            "walked_m": float(result.walked_m), "explored_m2": float(result.explored_m2),
            "collisions": int(result.collisions)}


def record_train_env() -> dict:
    """The camera-training env on two procedural houses, actions 0, 1, 2, 2, 1, 0, ... from reset(7)."""
    from activenav.learn.train_camera import EnvFactory

    env = EnvFactory(("procedural:500000", "procedural:500001"))(0)
    digest = hashlib.sha256()
    rewards = []
    try:
        obs = env.reset(7)
        for t in range(TRAIN_ENV_STEPS):
            for key in sorted(obs):
                digest.update(np.ascontiguousarray(obs[key]).tobytes())
            obs, terms, done, _ = env.step((0, 1, 2, 2, 1, 0)[t % 6])
            rewards.append([float(terms[k]) for k in ("area", "heading", "turn")])  # recorded before goal / collision
            assert terms["goal"] == 0.0 and terms["collision"] == 0.0
            if done:
                obs = env.reset(8)
    finally:
        env.close()
    return {"obs_sha256": digest.hexdigest(), "rewards": rewards}


def _golden() -> dict:
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("planner,camera,index", CASES)
def test_episode_matches_golden(planner, camera, index):
    want = _golden()["episodes"][f"{planner}+{camera}:{index}"]
    got = record_episode(planner, camera, index)
    assert got["actions"] == want["actions"]
    assert got == want


def test_train_env_matches_golden():
    want = _golden()["train_env"]
    got = record_train_env()
    assert got["rewards"] == want["rewards"]
    assert got["obs_sha256"] == want["obs_sha256"]


if __name__ == "__main__":
    data = {"episodes": {f"{p}+{c}:{i}": record_episode(p, c, i) for p, c, i in CASES},
            "train_env": record_train_env()}
    GOLDEN.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {GOLDEN}", file=sys.stderr)
