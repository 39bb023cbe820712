"""The planners inside whole agent episodes (simulator, mapper, agent; procedural 3-ON episodes of
EpisodeSuite seed 0), each figure printed beside its reference measured in the same run:

- `test_oracle_steps_per_second`: oracle+fixed episodes, steps/s of the whole episode loop and
  the planner's milliseconds per step (construction + act), with the oracle planning inside the
  floor's box plus its obstacle ring (planners.oracle) and, as the reference, the same library
  planning over the whole 3000x3000 map (`floor_bounds` patched to the whole map: the cropping
  before the speed issue). Both runs must give the same actions. Writes results/oracle.json.
- `test_fbe_layers_on_episodes`: fbe+fixed episodes, FrontierExplorer.act per step, its
  MapLayers.update (recompute what the changed cells influence) beside the rule the layers
  followed before (recompute the whole registration window: `window_rule`), timed on the same
  maps and windows in the same step; and the bytes its layers and collision marks hold at the
  end of each episode beside the full-map arrays they replaced. Writes results/fbe_episodes.json.

Timings are noisy on a shared machine: compare the figures of one run only.
"""

import time
from pathlib import Path

import numpy as np

from planners.costmap import cost_layers, known_bbox
from planners.fbe import FrontierExplorer
from planners.frontiers import frontier_mask
from planners.window import grow
from results_io import write_json

RESULTS = Path(__file__).resolve().parent / "results"

ORACLE_EPISODES = range(5)
FBE_EPISODES = range(3)
"""Procedural 3-ON episodes (EpisodeSuite seed 0) of the oracle and the fbe+fixed benchmarks."""


def run_agent_episodes(make_policy, episodes, wrap):
    """Run `episodes` with an agent whose navigation policy is `make_policy(task, grid, rng)`
    passed through `wrap(policy, timings)`; returns (actions, steps/s of the whole loop, timings)."""
    from activenav.agent import Agent
    from activenav.camera import make_camera_policy
    from activenav.episode_loop import run_episode
    from activenav.suite import EpisodeSuite, SuiteSpec

    suite = EpisodeSuite(SuiteSpec(num_goals=3, seed=0))
    timings: dict[str, list[float]] = {}
    actions, steps, seconds = [], 0, 0.0
    for index in episodes:
        episode, rng = suite.episode(index), np.random.default_rng([0, index])
        agent = Agent(lambda task, grid, rng_: wrap(make_policy(task, grid, rng_), timings, actions),
                      make_camera_policy("fixed"))
        t = time.perf_counter()
        steps += run_episode(suite, episode, agent, rng, max_steps=500).steps
        seconds += time.perf_counter() - t
    return actions, steps / seconds, timings


def timing(obj, name: str, timings: dict, key: str, record=None):
    """Replace obj.name by a wrapper that appends its seconds to timings[key] (and its result to `record`)."""
    inner = getattr(obj, name)

    def timed_call(*args, **kwargs):
        t = time.perf_counter()
        out = inner(*args, **kwargs)
        timings.setdefault(key, []).append(time.perf_counter() - t)
        if record is not None:
            record.append(out)
        return out

    setattr(obj, name, timed_call)
    return obj


def test_oracle_steps_per_second():
    """The oracle (planners.oracle: costmaps and searches inside the floor's box plus a 2-cell
    obstacle ring) against the same library on the whole 3000x3000 map (`floor_bounds` giving
    the whole map: the cropping before the speed issue), on the same episodes and seeds."""
    from contextlib import nullcontext
    from unittest import mock

    from activenav.navigation import oracle_factory

    def make_timed(task, grid, rng):
        t = time.perf_counter()
        policy = oracle_factory()(task, grid, rng)
        return policy, time.perf_counter() - t

    def wrap(made, timings, actions):
        policy, reset_s = made
        timings.setdefault("reset", []).append(reset_s)
        return timing(policy, "act", timings, "act", actions)

    run_agent_episodes(make_timed, range(1), wrap)  # warm-up: worlds, numba
    rows = {}
    for name, bounds in (("whole map (before)", lambda occ: (0, 0, *occ.shape)), ("floor box (after)", None)):
        with mock.patch("planners.oracle.floor_bounds", bounds) if bounds else nullcontext():
            actions, steps_per_s, t = run_agent_episodes(make_timed, ORACLE_EPISODES, wrap)
        planner_s = sum(t["act"]) + sum(t["reset"])
        rows[name] = {"actions": actions, "loop_steps_per_s": steps_per_s, "steps": len(t["act"]),
                      "act_ms_median": 1e3 * float(np.median(t["act"])), "reset_ms_mean": 1e3 * float(np.mean(t["reset"])),
                      "planner_ms_per_step": 1e3 * planner_s / len(t["act"])}
    before, after = rows["whole map (before)"], rows["floor box (after)"]
    assert before.pop("actions") == after.pop("actions"), "the crop must not change a single action"
    print(f"\noracle+fixed, {len(ORACLE_EPISODES)} procedural 3-ON episodes, same run:")
    print(f"{'':>20} {'loop steps/s':>13} {'planner ms/step':>16} {'act ms (median)':>16} {'reset ms':>9}")
    for name, r in rows.items():
        print(f"{name:>20} {r['loop_steps_per_s']:13.1f} {r['planner_ms_per_step']:16.2f} {r['act_ms_median']:16.3f}"
              f" {r['reset_ms_mean']:9.1f}")
    print(f"speed-up: loop x{after['loop_steps_per_s'] / before['loop_steps_per_s']:.1f}, planner per step "
          f"x{before['planner_ms_per_step'] / after['planner_ms_per_step']:.1f} (target: x5)")
    write_json(RESULTS / "oracle.json", {"episodes": list(ORACLE_EPISODES), **rows})
    assert after["loop_steps_per_s"] > before["loop_steps_per_s"]


def window_rule(layers, obstacle, explored, box):
    """The rule MapLayers followed before the speed issue, from the same library calls: costs of
    the whole registration window grown by the pad (distances from the pad again), frontiers of
    the window grown by one cell, the known box of the seen cells of the window."""
    shape, pad = layers.shape, layers.pad
    rows, cols = slice(box[0], box[2]), slice(box[1], box[3])
    known_bbox((obstacle[rows, cols] != 0) | (explored[rows, cols] != 0))
    source = grow(box, 2 * pad, shape)
    rows, cols = slice(source[0], source[2]), slice(source[1], source[3])
    occ = obstacle[rows, cols] != 0
    cost_layers(occ, ~((explored[rows, cols] != 0) | occ), layers.resolution_m, layers.config)
    source = grow(box, 2, shape)
    rows, cols = slice(source[0], source[2]), slice(source[1], source[3])
    frontier_mask(explored[rows, cols] != 0, obstacle[rows, cols] != 0)


def test_fbe_layers_on_episodes():
    """fbe+fixed episodes: FrontierExplorer.act per step, and its MapLayers.update beside the
    whole-window rule on the same maps and windows (timed in the same step)."""

    def wrap(policy, timings, actions):
        layers = policy.layers
        stored.append(policy)
        update = timing(layers, "update", timings, "update").update

        def update_and_reference(obstacle, explored, goal, box):
            update(obstacle, explored, goal, box)
            clipped = grow(box, 0, layers.shape)
            t = time.perf_counter()
            window_rule(layers, obstacle, explored, clipped)
            timings.setdefault("window_rule", []).append(time.perf_counter() - t)

        layers.update = update_and_reference
        return timing(policy, "act", timings, "act", actions)

    make = lambda task, grid, rng: FrontierExplorer(rng, grid=grid)  # noqa: E731 (as activenav.navigation)
    stored: list[FrontierExplorer] = []
    run_agent_episodes(make, range(1), wrap)  # warm-up
    stored.clear()
    _, steps_per_s, t = run_agent_episodes(make, FBE_EPISODES, wrap)
    # Bytes at the end of each episode (the store only grows): the layers and the collision marks,
    # beside what full-map arrays held before (cost u8, weights f32, frontier, collision; marks).
    full_map = [7 * p.grid.rows * p.grid.cols + p.grid.rows * p.grid.cols for p in stored]
    held = [p.layers.nbytes + p.navigator.monitor.collision_map.nbytes for p in stored]
    ms = {k: 1e3 * np.asarray(v) for k, v in t.items()}
    act_without_reference = ms["act"] - ms["window_rule"]
    row = {"loop_steps_per_s": steps_per_s, "steps": len(ms["act"]),
           "act_ms_median": float(np.median(act_without_reference)),
           "update_ms_median": float(np.median(ms["update"])), "window_rule_ms_median": float(np.median(ms["window_rule"])),
           "update_ms_p95": float(np.percentile(ms["update"], 95)),
           "window_rule_ms_p95": float(np.percentile(ms["window_rule"], 95)),
           "stored_mb": [b / 1e6 for b in held], "full_map_layers_mb": [b / 1e6 for b in full_map]}
    print(f"\nfbe+fixed, {len(FBE_EPISODES)} procedural 3-ON episodes ({row['steps']} steps), same run:")
    print(f"  FrontierExplorer.act {row['act_ms_median']:.3f} ms median per step")
    print(f"  MapLayers.update     {row['update_ms_median']:.3f} ms median, {row['update_ms_p95']:.3f} p95 "
          f"(reference, whole-window rule: {row['window_rule_ms_median']:.3f} median, {row['window_rule_ms_p95']:.3f} p95)")
    print("  layers + collision marks stored: " + ", ".join(f"{b:.2f}" for b in row["stored_mb"])
          + f" MB per episode (full-map arrays: {row['full_map_layers_mb'][0]:.0f} MB)")
    write_json(RESULTS / "fbe_episodes.json", {"episodes": list(FBE_EPISODES), **row})
    assert row["update_ms_median"] > 0
