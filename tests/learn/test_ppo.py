import json
import math
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch

from activenav.camera.expo import ExpoNetConfig, load_expo_net
from activenav.errors import CheckpointError
from activenav.learn.ppo import PPOConfig, compute_gae, train
from activenav.learn.vec_env import SerialVecEnv, SubprocVecEnv, episode_seed, worker_slices

CROP = 25
NET = ExpoNetConfig(crop_size=CROP, resized=16, hidden=32, map_features=32)


MIRROR = {0: 0, 1: 0, 2: 1, 3: 2}
"""Camera action that turns with the body for each nav action (FOUND, FORWARD: NONE; LEFT; RIGHT)."""


class ToyEnv:
    """Cheap deterministic env with the CameraTrainEnv interface: episodes of 5..12 steps, area
    reward for the camera action equal to heuristic_bin % 3 (or always LEFT with left_only, or
    MIRROR[nav_action] with mirror_nav)."""

    def __init__(self, index: int, left_only: bool = False, mirror_nav: bool = False):
        self.index, self.left_only, self.mirror_nav = index, left_only, mirror_nav

    def _obs(self):
        self._bin = int(self._rng.integers(0, 36))
        crop = (self._rng.random((3, CROP, CROP)) < 0.3).astype(np.uint8)
        self._nav = int(self._rng.integers(0, 4))
        return {"crop": crop, "heuristic_bin": np.int64(self._bin), "nav_action": np.int64(self._nav)}

    def reset(self, seed):
        self._rng = np.random.default_rng(seed)
        self._len, self._t, self._area = int(self._rng.integers(5, 13)), 0, 0.0
        return self._obs()

    def step(self, action):
        good = action == (1 if self.left_only else MIRROR[self._nav] if self.mirror_nav else self._bin % 3)
        terms = {"area": 1.0 if good else 0.0, "heading": 0.1 * (self._bin % 2), "turn": -0.1 if action else 0.0,
                 "goal": 0.0, "collision": 0.0, "progress": 0.0, "path_area": 0.0}
        self._area += terms["area"]
        self._t += 1
        done = self._t >= self._len
        return self._obs(), terms, done, ({"explored_m2": self._area} if done else {})

    def close(self):
        pass


def test_gae_hand_computed():
    # gamma = lam = 0.5; obs 2 starts a new episode (dones[2] = 1), so transition 1 is terminal.
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    values = torch.tensor([[0.5], [1.0], [1.5]])
    dones = torch.tensor([[0.0], [0.0], [1.0]])
    adv, ret = compute_gae(rewards, values, dones, torch.tensor([2.0]), torch.tensor([0.0]), 0.5, 0.5)
    # d2 = 3 + .5*2 - 1.5 = 2.5; A2 = 2.5.  d1 = 2 - 1 = 1 (terminal); A1 = 1.
    # d0 = 1 + .5*1 - .5 = 1; A0 = 1 + .25*A1 = 1.25.
    assert adv[:, 0].tolist() == [1.25, 1.0, 2.5]
    assert ret[:, 0].tolist() == [1.75, 2.0, 4.0]
    # last_done = 1 cuts the bootstrap: A2 = 3 - 1.5 = 1.5, A1 unchanged.
    adv2, _ = compute_gae(rewards, values, dones, torch.tensor([2.0]), torch.tensor([1.0]), 0.5, 0.5)
    assert adv2[:, 0].tolist() == [1.25, 1.0, 1.5]


def test_gae_matches_discounted_returns_when_lambda_is_one():
    g = torch.Generator().manual_seed(0)
    r, v = torch.rand(6, 2, generator=g), torch.rand(6, 2, generator=g)
    dones = torch.zeros(6, 2)
    _, ret = compute_gae(r, v, dones, torch.zeros(2), torch.ones(2), 0.9, 1.0)
    expected = [sum(0.9**k * r[t + k, 0].item() for k in range(6 - t)) for t in range(6)]
    assert ret[:, 0].tolist() == pytest.approx(expected, abs=1e-6)


def rollout(vec, actions):
    out = [vec.reset()]
    for a in actions:
        out.append(vec.step(a))
    return out


@pytest.mark.parametrize("start_method", [None, "fork"])
def test_vec_env_autoreset_and_replay(start_method):
    vec = SerialVecEnv(ToyEnv, 2, 7) if start_method is None else SubprocVecEnv(ToyEnv, 2, 7, 2, start_method)
    try:
        obs = vec.reset()
        ref = ToyEnv(0)
        assert np.array_equal(obs["crop"][0], ref.reset(episode_seed(7, 0, 0))["crop"])
        rng = np.random.default_rng(0)
        episodes = 0
        for _ in range(30):
            a = rng.integers(0, 3, size=2)
            ref_obs, _, ref_done, _ = ref.step(int(a[0]))
            obs, terms, done, infos = vec.step(a)
            assert done[0] == ref_done
            if ref_done:  # same-step autoreset: the next episode's first observation
                episodes += 1
                ref_obs = ref.reset(episode_seed(7, 0, episodes))
                assert infos[0]["episode"]["explored_m2"] == infos[0]["explored_m2"]
            assert np.array_equal(obs["crop"][0], ref_obs["crop"])
            assert set(terms) == {"area", "heading", "turn", "goal", "collision", "progress", "path_area"} and terms["area"].shape == (2,)
        assert episodes >= 2
        state = vec.get_state()
        assert state["episode"][0] == episodes
        replayed = vec.set_state(state)
        for k in obs:
            assert np.array_equal(replayed[k], obs[k])
    finally:
        vec.close()


def test_worker_slices():
    assert worker_slices(16, 2) == [range(0, 8), range(8, 16)]
    assert worker_slices(7, 3) == [range(0, 3), range(3, 5), range(5, 7)]
    with pytest.raises(ValueError, match="num_workers"):
        worker_slices(2, 3)


def test_pipelined_steps_match_whole_steps():
    """Two halves stepped asynchronously and interleaved as the rollout does (collect the first
    half, start it again, collect the second, ...) give what one whole step of all envs gives; 3
    workers over 16 envs put one worker in both halves. Collecting out of order is refused."""
    serial, vec = SerialVecEnv(ToyEnv, 16, 5), SubprocVecEnv(ToyEnv, 16, 5, 3, "fork")
    try:
        serial.reset(), vec.reset()
        rng = np.random.default_rng(2)
        actions = rng.integers(0, 3, size=(25, 16))
        halves = ((0, 8), (8, 16))
        for lo, hi in halves:
            vec.step_async(lo, hi, actions[0, lo:hi])
        for t in range(25):
            whole = serial.step(actions[t])
            for lo, hi in halves:
                obs, terms, done, infos = vec.step_wait(lo, hi)
                for k in obs:
                    assert np.array_equal(obs[k], whole[0][k][lo:hi])
                for k in terms:
                    assert np.array_equal(terms[k], whole[1][k][lo:hi])
                assert np.array_equal(done, whole[2][lo:hi]) and infos == whole[3][lo:hi]
                if t + 1 < 25:
                    vec.step_async(lo, hi, actions[t + 1, lo:hi])
        assert vec.get_state() == serial.get_state()
        vec.step_async(0, 8, actions[0, :8])
        vec.step_async(8, 16, actions[0, 8:])
        with pytest.raises(RuntimeError, match=r"must collect the oldest step_async, pending \[\(0, 8\), \(8, 16\)\]"):
            vec.step_wait(8, 16)
    finally:
        serial.close()
        vec.close()


class CountingPolicy(torch.nn.Module):
    """A RecurrentPolicy that is deterministic in effect: it picks camera action heuristic_bin % 3
    (logits 0 / -1e4), its state counts the steps since its env's episode began, and its value is
    that count."""

    def initial_state(self, num_envs):
        return torch.zeros(num_envs, 1)

    def forward_obs(self, obs, hidden, masks):
        count = hidden[:, 0] * masks[0] + 1
        logits = torch.full((1, len(count), 3), -1e4)
        logits[0, torch.arange(len(count)), obs["heuristic_bin"][0] % 3] = 0.0
        return logits, count[None], count[:, None]


@pytest.mark.parametrize("groups, start_method, workers", [(1, None, 1), (2, None, 1), (3, "fork", 2), (4, "fork", 3)])
def test_rollout_groups_fill_the_same_buffers(groups, start_method, workers):
    """Deciding for the envs in groups fills every buffer column as one batch does (the policy's
    choice does not depend on the random draw, so only the bookkeeping can differ); the value
    column is the per-env step count, checked against the dones by hand."""
    from activenav.learn.ppo import LoopState, Rollout, collect_rollout

    def run(groups, start_method, workers):
        vec = SerialVecEnv(ToyEnv, 6, 4) if start_method is None else SubprocVecEnv(ToyEnv, 6, 4, workers, start_method)
        try:
            net = CountingPolicy()
            state = LoopState(vec.reset(), torch.ones(6), net.initial_state(6))
            bufs = []
            for _ in range(2):
                buf = Rollout.empty(10, state.obs, 1)
                state.episodes = []
                collect_rollout(net, vec, state, buf, groups=groups)
                bufs.append((buf, len(state.episodes), state.hidden.clone(), state.done.clone()))
            return bufs
        finally:
            vec.close()

    reference, grouped = run(1, None, 1), run(groups, start_method, workers)
    for (a, eps_a, hid_a, done_a), (b, eps_b, hid_b, done_b) in zip(reference, grouped):
        for name in ("actions", "rewards", "dones", "values", "terms", "init_hidden"):
            assert torch.equal(getattr(a, name), getattr(b, name)), name
        for k in a.obs:
            assert torch.equal(a.obs[k], b.obs[k]), k
        assert eps_a == eps_b and torch.equal(hid_a, hid_b) and torch.equal(done_a, done_b)
    (first, *_), (second, *_) = reference[0], reference[1]
    dones = torch.cat([first.dones, second.dones])
    values = torch.cat([first.values, second.values])
    count = torch.zeros(6)
    for t in range(20):
        count = count * (1 - dones[t]) + 1
        assert torch.equal(values[t], count)
    assert dones[1:].sum() >= 6  # episodes of 5..12 steps: several ended inside the rollouts
    assert torch.equal(first.actions, first.obs["heuristic_bin"] % 3)


@pytest.mark.parametrize("kind, num_workers", [("fork", 2), ("fork", 3), ("ray", 2)])
def test_envs_in_workers_match_serial_envs(kind, num_workers):
    """16 envs grouped into worker processes (or Ray actors of a local instance,
    activenav.ray_cluster) give the same rollout, episode seeds and resume state as 16 envs in one
    process."""
    serial = SerialVecEnv(ToyEnv, 16, 5)
    if kind == "ray":
        ray = pytest.importorskip("ray", reason="the Ray extra (pip install 'activenav[ray]') is not installed")
        from activenav.learn.vec_env import RayVecEnv

        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # actors cannot import this module
        vec = RayVecEnv("local", ToyEnv, 16, 5, num_workers)
    else:
        vec = SubprocVecEnv(ToyEnv, 16, 5, num_workers, "fork")
    try:
        first_s, first_v = serial.reset(), vec.reset()
        for k in first_s:
            assert np.array_equal(first_s[k], first_v[k])
        rng = np.random.default_rng(1)
        for _ in range(40):
            a = rng.integers(0, 3, size=16)
            (obs_s, terms_s, done_s, info_s), (obs_v, terms_v, done_v, info_v) = serial.step(a), vec.step(a)
            for k in obs_s:
                assert np.array_equal(obs_s[k], obs_v[k])
            for k in terms_s:
                assert np.array_equal(terms_s[k], terms_v[k])
            assert np.array_equal(done_s, done_v) and info_s == info_v
        state = vec.get_state()
        assert state == serial.get_state() and sum(state["episode"]) >= 16 * 2
        replayed = vec.set_state(state)
        for k in obs_s:
            assert np.array_equal(replayed[k], obs_s[k])
    finally:
        serial.close()
        vec.close()
        if kind == "ray":
            ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
            assert not ray.is_initialized()  # the local instance it started is stopped again


def small_config(**kw):
    base = dict(num_envs=4, num_minibatches=2, num_steps=16, total_env_steps=4 * 16 * 4, checkpoint_every=2,
                seed=3, start_method=None)
    base.update(kw)
    return PPOConfig(**base)


def params(net):
    return [p.detach().clone() for p in net.parameters()]


@pytest.mark.parametrize("start_method", [None, "fork"])
def test_resume_is_bit_identical(tmp_path, start_method):
    cfg = small_config(start_method=start_method)
    full = train(cfg, ToyEnv, tmp_path / "full", NET)
    # "Kill" after update 3: update 3 is lost (checkpoint at 2), the resume redoes it.
    train(cfg, ToyEnv, tmp_path / "cut", NET, stop_after_updates=3)
    assert len((tmp_path / "cut" / "metrics.jsonl").read_text().splitlines()) == 3
    resumed = train(cfg, ToyEnv, tmp_path / "cut", NET, resume=True)
    for a, b in zip(params(full), params(resumed)):
        assert torch.equal(a, b)
    timing = {"env_steps_per_s", "rollout_env_steps_per_s"}
    lines = {}
    for name in ("full", "cut"):
        rows = [json.loads(x) for x in (tmp_path / name / "metrics.jsonl").read_text().splitlines()]
        lines[name] = [{k: v for k, v in r.items() if k not in timing} for r in rows]
    assert [r["update"] for r in lines["cut"]] == [1, 2, 3, 4]
    assert lines["full"] == lines["cut"]
    # The final checkpoint loads as a policy network.
    net = load_expo_net(tmp_path / "cut" / "checkpoint.pt")
    for a, b in zip(params(full), params(net)):
        assert torch.equal(a, b)


def test_worker_layout_does_not_change_training(tmp_path):
    # update_processes 1: serial runs (start_method None) never split the update, and a split
    # update differs in float rounding (test_update_equivalence checks it against one process)
    cfg = small_config(total_env_steps=2 * 16 * 4, update_processes=1)
    serial = train(cfg, ToyEnv, tmp_path / "serial", NET)
    workers = train(replace(cfg, start_method="fork", num_workers=3), ToyEnv, tmp_path / "workers", NET)
    for a, b in zip(params(serial), params(workers)):
        assert torch.equal(a, b)


def test_resume_with_another_worker_count(tmp_path):
    cfg = small_config(start_method="fork", num_workers=2)
    full = train(cfg, ToyEnv, tmp_path / "full", NET)
    train(cfg, ToyEnv, tmp_path / "cut", NET, stop_after_updates=3)
    resumed = train(replace(cfg, num_workers=4), ToyEnv, tmp_path / "cut", NET, resume=True)
    for a, b in zip(params(full), params(resumed)):
        assert torch.equal(a, b)


def test_metrics_content(tmp_path):
    train(small_config(total_env_steps=4 * 16), ToyEnv, tmp_path, NET)
    (row,) = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    for key in ("reward_area", "reward_heading", "reward_turn", "reward_total", "entropy", "value_loss",
                "policy_loss", "approx_kl", "env_steps_per_s", "lr"):
        assert math.isfinite(row[key]), key
    assert row["episodes"] == len(row["episode_explored_m2"]) >= 4  # 16 steps x 4 envs, episodes <= 12 steps
    assert row["reward_total"] == pytest.approx(row["reward_area"] + row["reward_heading"] + row["reward_turn"], abs=1e-6)
    assert row["entropy"] == pytest.approx(math.log(3), abs=0.01)  # near-uniform at initialisation


def test_resume_errors(tmp_path):
    with pytest.raises(CheckpointError, match="no such checkpoint file"):
        train(small_config(), ToyEnv, tmp_path, NET, resume=True)
    train(small_config(), ToyEnv, tmp_path, NET, stop_after_updates=2)
    with pytest.raises(CheckpointError, match="num_envs is 4 in the checkpoint, 2 now"):
        train(small_config(num_envs=2), ToyEnv, tmp_path, NET, resume=True)
    # a killed run can leave a torn last metrics line: the resume drops it and goes on
    metrics = tmp_path / "metrics.jsonl"
    metrics.write_text(metrics.read_text() + '{"update": 3, "rew')
    train(small_config(), ToyEnv, tmp_path, NET, resume=True, stop_after_updates=1)
    assert [json.loads(x)["update"] for x in metrics.read_text().splitlines()] == [1, 2, 3]
    # a corrupt line in the middle is not guessed at
    metrics.write_text("not json\n" + metrics.read_text())
    with pytest.raises(CheckpointError, match="line 1 is not a metrics record"):
        train(small_config(), ToyEnv, tmp_path, NET, resume=True)


def test_a_checkpoint_that_cannot_resume_fails_before_any_worker_starts(tmp_path, monkeypatch):
    from activenav.camera.expo import ExpoNet, save_expo_checkpoint
    from activenav.learn import ppo

    save_expo_checkpoint(tmp_path / "checkpoint.pt", ExpoNet(NET), update=2, env_steps=128)  # an exported policy
    monkeypatch.setattr(ppo, "make_vec_env", lambda *a, **k: pytest.fail("workers started"))
    with pytest.raises(CheckpointError, match="not a resumable training checkpoint"):
        train(small_config(), ToyEnv, tmp_path, NET, resume=True)


def test_ppo_learns_the_toy_task(tmp_path):
    # Sanity of the update's signs: the area reward for always turning LEFT is learnt.
    cfg = small_config(total_env_steps=4 * 32 * 12, num_steps=32, learning_rate=3e-3, ent_coef=0.0,
                       checkpoint_every=100)
    train(cfg, lambda i: ToyEnv(i, left_only=True), tmp_path, NET)
    rows = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    first, last = np.mean([r["reward_area"] for r in rows[:2]]), np.mean([r["reward_area"] for r in rows[-2:]])
    assert first < 0.45 and last > 0.7  # chance is 1/3


def greedy_accuracy(net, env: ToyEnv, rule, steps: int = 400) -> float:
    """Share of `steps` steps on which the greedy action of `net` equals rule(obs)."""
    obs, hidden, hits = env.reset(12345), net.initial_state(1), 0
    with torch.no_grad():
        for _ in range(steps):
            logits, _, hidden = net(torch.from_numpy(obs["crop"])[None, None], torch.tensor([[obs["heuristic_bin"]]]),
                                    torch.tensor([[obs["nav_action"]]]), hidden, torch.ones(1, 1))
            action = int(logits[0, 0].argmax())
            hits += action == rule(obs)
            obs, _, done, _ = env.step(action)
            if done:
                obs, hidden = env.reset(int(env._rng.integers(1 << 30))), net.initial_state(1)
    return hits / steps


def test_ppo_learns_to_read_the_nav_action(tmp_path):
    # The learner conditions on its inputs: rewarded for turning the camera with the body, the
    # greedy policy answers each nav action with its own camera action. No input-blind rule does
    # better than 50% (NONE is right for FOUND and FORWARD).
    cfg = small_config(total_env_steps=4 * 64 * 60, num_steps=64, learning_rate=3e-3, anneal_lr=False,
                       checkpoint_every=100)
    net = train(cfg, lambda i: ToyEnv(i, mirror_nav=True), tmp_path, NET)
    assert greedy_accuracy(net, ToyEnv(0, mirror_nav=True), lambda obs: MIRROR[int(obs["nav_action"])]) > 0.95
