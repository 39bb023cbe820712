"""Where the time and memory of an FBE + EXPO and an OccAnt + EXPO step go (the figures
docs/results.md quotes):

1. the parts of the agent step on procedural 3-ON episodes, one process, each part timed by
   wrapping its method with a wall-clock timer (no profiler overhead), beside the whole step
   (indented parts are inside the part above them);
2. EXPO's forward pass for one observation: the numpy path episodes use
   (activenav.camera.expo_policy) beside the torch network (activenav.camera.expo) in the same run;
3. resident memory after each group of imports an eval worker makes, in a fresh process.
The machine's load average is printed with the figures. Nothing is recorded.
Run: pytest benchmarks/bench_step_parts.py -s
"""

import collections
import json
import os
import subprocess
import sys
import time

import numpy as np

EPISODES = 6
COMMON = (("activenav.task.multion", "MultiONTask", "step", "world step + render"),
          ("activenav.sim.raycast", "Raycaster", "render", "  of which render"),
          ("activenav.camera.expo_policy", "ExpoCameraPolicy", "act", "EXPO"),
          ("activenav.agent", "Agent", "_heuristic", "heuristic direction"),
          ("mapping.mapper", "Mapper", "update", "mapper update"),
          ("mapping.mapper", "Mapper", "crop", "crop"))
PARTS = {"fbe": (("planners.fbe", "FrontierExplorer", "act", "FBE act"), *COMMON),
         "occant": (("planners.occant_nav", "OccAntExplorer", "act", "OccAnt act"),
                    ("planners.fbe", "FrontierExplorer", "act", "  of which FBE act"),
                    ("planners.occant_nav", "OccAntExplorer", "observe_frame", "OccAnt frame"),
                    ("planners.anticipation", "AnticipationNet", "anticipate", "  of which anticipate"), *COMMON)}
"""Per planner (with EXPO): (module, class, method, label) of each timed part."""
IMPORT_GROUPS = ("numpy", "cv2", "scipy.ndimage", "pybullet", "numba", "planners.astar", "activenav.app.evaluation")


def step_parts(planner: str) -> tuple[float, dict]:
    """(whole step in ms, {label: ms per step}) of `planner` + EXPO; the timers are removed after."""
    import importlib

    from activenav.episode_loop import run_episode
    from activenav.app.run import build_agent
    from activenav.suite import EpisodeSuite, SuiteSpec

    spent = collections.Counter()
    originals = []
    for module, cls, name, label in PARTS[planner]:
        owner = getattr(importlib.import_module(module), cls)
        inner = owner.__dict__[name]
        originals.append((owner, name, inner))

        def timed(*args, _inner=inner, _label=label, **kw):
            t0 = time.perf_counter()
            try:
                return _inner(*args, **kw)
            finally:
                spent[_label] += time.perf_counter() - t0

        setattr(owner, name, timed)
    try:
        suite = EpisodeSuite(SuiteSpec(num_goals=3, seed=0))
        warm = np.random.default_rng(99)
        run_episode(suite, suite.episode(EPISODES), build_agent(planner, "expo", None, warm), warm, max_steps=60)
        spent.clear()
        steps, total = 0, 0.0
        for i in range(EPISODES):
            episode, rng = suite.episode(i), np.random.default_rng([0, i])
            t0 = time.perf_counter()
            result = run_episode(suite, episode, build_agent(planner, "expo", None, rng), rng)
            total += time.perf_counter() - t0
            steps += result.steps
    finally:
        for owner, name, inner in originals:
            setattr(owner, name, inner)
    return 1e3 * total / steps, {label: 1e3 * spent[label] / steps for *_, label in PARTS[planner]}


def expo_forward_ms(reps: int = 500) -> dict:
    import torch
    from threadpoolctl import threadpool_limits

    from activenav.camera import SHIPPED_EXPO_CHECKPOINT
    from activenav.camera.expo import load_expo_net
    from activenav.camera.expo_policy import load_expo_inference

    threadpool_limits(1)
    torch.set_num_threads(1)
    crop = (np.random.default_rng(0).random((3, 125, 125)) < 0.3).astype(np.uint8)
    model, net = load_expo_inference(SHIPPED_EXPO_CHECKPOINT), load_expo_net(SHIPPED_EXPO_CHECKPOINT)
    h_np, h_t = model.initial_state(), net.initial_state(1)
    crop_t, hb, nav, ones = torch.from_numpy(crop)[None, None], torch.tensor([[3]]), torch.tensor([[1]]), torch.ones(1, 1)

    def numpy_step():
        model.step(crop, 3, 1, h_np)

    def torch_step():
        with torch.no_grad():
            net(crop_t, hb, nav, h_t, ones)

    out = {}
    for name, fn in (("numpy (episodes)", numpy_step), ("torch network", torch_step)):
        for _ in range(20):
            fn()
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        out[name] = 1e3 * (time.perf_counter() - t0) / reps
    return out


def import_rss_mb() -> list[tuple[str, float]]:
    code = ("import importlib, json\n"
            "def rss(): return int(open('/proc/self/status').read().split('VmRSS:')[1].split()[0]) / 1024\n"
            f"rows = [('interpreter', rss())]\n"
            f"for m in {IMPORT_GROUPS!r}:\n"
            "    importlib.import_module(m); rows.append((m, rss()))\n"
            "print(json.dumps(rows))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_bench_step_parts():
    load = os.getloadavg()[0]
    steps = {planner: step_parts(planner) for planner in PARTS}
    forward = expo_forward_ms()
    rss = import_rss_mb()
    for planner, (step_ms, parts) in steps.items():
        print(f"\n{planner} + EXPO step, {EPISODES} procedural 3-ON episodes, one process, load {load:.1f}: {step_ms:.2f} ms")
        for label, ms in parts.items():
            print(f"  {label:24s} {ms:6.3f} ms  {100 * ms / step_ms:4.0f} %")
    print("EXPO forward, one observation: " + ", ".join(f"{k} {v:.3f} ms" for k, v in forward.items()))
    print("RSS after each import group (fresh process):")
    previous = 0.0
    for name, mb in rss:
        print(f"  {name:24s} {mb:6.0f} MB  (+{mb - previous:.0f})")
        previous = mb
    for step_ms, parts in steps.values():
        assert 0 < sum(v for k, v in parts.items() if not k.startswith(" ")) < step_ms
    assert rss[-1][1] > rss[0][1]
