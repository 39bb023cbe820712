"""Planner call time on office-like maps of growing explored area inside the 3000x3000 global map.

Candidates (same costmap, same random start/goal pairs among reachable free cells):
- astar_numba: planners.astar (heapq A*, octile heuristic) compiled by numba — the chosen one;
- astar_python: the same routine interpreted;
- mcp_geometric: skimage.graph.MCP_Geometric, Dijkstra from the start stopped at the goal, traceback;
- csgraph_dijkstra: scipy.sparse.csgraph.dijkstra on an 8-connected graph built per call;
- pyastar2d (if installed): C++ A*, but a diagonal costs as much as a straight step.
Also the costmap build (inflation + crop) and one frontier detection per size.

`test_fbe_step_time`: one step of the FBE explorer (planners.fbe: windowed layers, kept paths)
against the same step with everything rebuilt (costmap, frontiers, official target, A*), on a
10 m and a 40 m explored office, the agent walking with a ray-cast field-of-view reveal; and the
area both target rules explore in 300 steps. Writes benchmarks/results/fbe.json.

Prints a side-by-side table (median / p95 ms per call, path cost excess over the optimum) and
writes benchmarks/results/planners.json. Asserts only sanity. The planners inside whole agent
episodes (the oracle's steps/s, the FBE layers' update) are in bench_planner_episodes.py.
"""

import time
from pathlib import Path

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
from skimage.graph import MCP_Geometric

from mapping.grid import GridSpec
from planners.astar import HAVE_NUMBA, SQRT2, AStarPlanner, path_cost
from planners.costmap import CostmapConfig, build_costmap
from planners.errors import PlanningError
from planners.fbe import ExplorerConfig, FrontierExplorer, Selection
from planners.follower import FollowerConfig, NavCode, steer
from planners.frontiers import detect_frontiers, select_official
from results_io import write_json

RESULTS = Path(__file__).resolve().parent / "results" / "planners.json"
SIZES_M = (10, 40, 240)
CALLS = {10: 40, 40: 30, 240: 6}
"""Planning calls per map size (fewer on the whole map: the slow candidates take seconds)."""
SLOW_LIMIT = {"astar_python": 40, "csgraph_dijkstra": 40, "mcp_geometric": 240, "pyastar2d": 240}
"""Largest size each slower candidate runs on (seconds per call beyond)."""


def office(side_cells: int, rng: np.random.Generator, room_cells: int = 60, wall: int = 2,
           door: int = 12) -> np.ndarray:
    """Occupancy of a grid of 4.8 m rooms with 0.16 m walls, a 0.96 m door in each room's north
    and west walls, and two desks/cabinets per room."""
    n = side_cells
    occ = np.zeros((n, n), dtype=bool)
    occ[:wall, :] = occ[-wall:, :] = occ[:, :wall] = occ[:, -wall:] = True
    for r0 in range(0, n, room_cells):
        occ[r0 : r0 + wall, :] = True
    for c0 in range(0, n, room_cells):
        occ[:, c0 : c0 + wall] = True
    for r0 in range(0, n, room_cells):
        for c0 in range(0, n, room_cells):
            span = min(room_cells, n - max(r0, c0)) - door - 4
            if span <= wall + 2:
                continue
            if r0 > 0:
                d = c0 + rng.integers(wall + 2, span)
                occ[r0 : r0 + wall, d : d + door] = False
            if c0 > 0:
                d = r0 + rng.integers(wall + 2, span)
                occ[d : d + door, c0 : c0 + wall] = False
            for _ in range(2):
                h, w = rng.integers(5, 15, size=2)
                r = r0 + rng.integers(wall + 4, max(wall + 5, min(room_cells, n - r0) - h - 4))
                c = c0 + rng.integers(wall + 4, max(wall + 5, min(room_cells, n - c0) - w - 4))
                occ[r : r + h, c : c + w] = True
    return occ


def global_maps(side_m: float, rng: np.random.Generator, spec: GridSpec):
    """(obstacle, explored) 3000x3000 maps with a side_m square explored office at the centre."""
    n = min(int(round(side_m / spec.resolution_m)), spec.rows)
    r0, c0 = (spec.rows - n) // 2, (spec.cols - n) // 2
    obstacle = np.zeros(spec.shape, dtype=bool)
    explored = np.zeros(spec.shape, dtype=bool)
    obstacle[r0 : r0 + n, c0 : c0 + n] = office(n, rng)
    explored[r0 : r0 + n, c0 : c0 + n] = True
    return obstacle, explored


def mcp_plan(weights, s, g):
    mcp = MCP_Geometric(np.where(np.isfinite(weights), weights, -1.0), fully_connected=True)
    mcp.find_costs([tuple(s)], [tuple(g)])
    return np.array(mcp.traceback(tuple(g)))


def csgraph_plan(weights, s, g):
    rows, cols = weights.shape
    ok = np.isfinite(weights)
    idx = np.arange(rows * cols).reshape(rows, cols)
    src, dst, cost = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1), (0, -1), (-1, 0), (-1, -1), (-1, 1)):
        a = (slice(max(-dr, 0), rows - max(dr, 0)), slice(max(-dc, 0), cols - max(dc, 0)))
        b = (slice(max(dr, 0), rows + min(dr, 0)), slice(max(dc, 0), cols + min(dc, 0)))
        m = ok[a] & ok[b]
        if dr and dc:  # no corner cutting, as planners.astar
            m &= ok[(b[0], a[1])] & ok[(a[0], b[1])]
        src.append(idx[a][m])
        dst.append(idx[b][m])
        cost.append((SQRT2 if dr and dc else 1.0) * weights[b][m])
    graph = scipy.sparse.csr_matrix((np.concatenate(cost), (np.concatenate(src), np.concatenate(dst))),
                                    shape=(rows * cols, rows * cols))
    dist, pred = scipy.sparse.csgraph.dijkstra(graph, indices=int(idx[tuple(s)]), return_predecessors=True)
    chain = [int(idx[tuple(g)])]
    while chain[-1] != idx[tuple(s)]:
        chain.append(int(pred[chain[-1]]))
    return np.stack(np.divmod(np.array(chain[::-1]), cols), axis=1)


def candidates():
    found = {"astar_numba": AStarPlanner(compiled=True), "astar_python": AStarPlanner(compiled=False)}
    out = {name: (lambda p: lambda cm, s, g: cm.to_local(p.plan(cm.to_full(s), cm.to_full(g), cm)))(p)
           for name, p in found.items()}
    out["mcp_geometric"] = lambda cm, s, g: mcp_plan(cm.weights.astype(np.float64), s, g)
    out["csgraph_dijkstra"] = lambda cm, s, g: csgraph_plan(cm.weights.astype(np.float64), s, g)
    try:
        import pyastar2d

        out["pyastar2d"] = lambda cm, s, g: pyastar2d.astar_path(cm.weights, tuple(s), tuple(g), allow_diagonal=True)
    except ImportError:
        pass
    return out


def local_cost(path_local, cm) -> float:
    return path_cost(cm.to_full(path_local), cm)


def timed(fn, *args):
    t = time.perf_counter()
    out = fn(*args)
    return out, (time.perf_counter() - t) * 1e3




def test_planner_call_time():
    spec = GridSpec()
    rng = np.random.default_rng(0)
    config = CostmapConfig(proximity_weight=0.0)  # uniform weights: MCP's edge-cost model agrees
    cands = candidates()
    AStarPlanner().plan((1, 1), (2, 2), build_costmap(np.zeros((5, 5), bool), None, 0.08))  # numba compile
    results = {"numba": HAVE_NUMBA, "map": "office-like, 4.8 m rooms, random reachable start/goal pairs",
               "sizes": {}}
    for side_m in SIZES_M:
        obstacle, explored = global_maps(side_m, rng, spec)
        build_ms = [timed(build_costmap, obstacle, explored, 0.08, config)[1] for _ in range(5)]
        cm = build_costmap(obstacle, explored, 0.08, config)
        _, frontier_ms = timed(detect_frontiers, explored, obstacle, 5)
        field = AStarPlanner().distance_field(cm.to_full(np.argwhere(np.isfinite(cm.weights))[len(cm.weights) // 2]), cm)
        reachable = np.argwhere(np.isfinite(field.cost))
        pairs = reachable[rng.integers(len(reachable), size=(CALLS[side_m], 2))]
        row = {"crop_cells": list(cm.shape), "costmap_build_ms_median": float(np.median(build_ms)),
               "frontier_detect_ms": frontier_ms, "planners": {}}
        optimum = None
        for name, fn in cands.items():
            if side_m > SLOW_LIMIT.get(name, 10**9):
                continue
            n = len(pairs) if name in ("astar_numba",) or side_m <= 10 else min(len(pairs), 5)
            times, costs = [], []
            for s, g in pairs[:n]:
                path, ms = timed(fn, cm, s, g)
                times.append(ms)
                costs.append(local_cost(np.asarray(path), cm))
            costs = np.array(costs)
            if name == "astar_numba":
                optimum = costs
            excess = float(np.max(np.abs(costs / np.maximum(optimum[:n], 1e-9) - 1.0)))
            row["planners"][name] = {"calls": n, "median_ms": float(np.median(times)),
                                     "p95_ms": float(np.percentile(times, 95)), "max_cost_excess": excess}
        results["sizes"][f"{side_m}m"] = row
    write_json(RESULTS, results)

    print(f"\nplanner call time (numba={HAVE_NUMBA}); costmap build and frontier detection per call")
    print(f"{'explored':>9} {'crop':>11} {'build ms':>9} {'frontier ms':>12}  " + "  ".join(f"{n:>22}" for n in cands))
    for key, row in results["sizes"].items():
        cells = []
        for name in cands:
            p = row["planners"].get(name)
            cells.append(f"{p['median_ms']:8.2f}/{p['p95_ms']:8.2f} +{p['max_cost_excess']:.1%}" if p else f"{'-':>22}")
        crop = "x".join(map(str, row["crop_cells"]))
        print(f"{key:>9} {crop:>11} {row['costmap_build_ms_median']:9.2f} {row['frontier_detect_ms']:12.2f}  " + "  ".join(cells))
    print("cells: median/p95 ms per plan call, +max relative path-cost difference from planners.astar\n(MCP may cut corners; pyastar2d charges diagonals 1)")

    for row in results["sizes"].values():
        for name, p in row["planners"].items():
            assert np.isfinite(p["median_ms"]) and p["median_ms"] > 0
            if name in ("astar_python", "csgraph_dijkstra"):  # same move rules as planners.astar
                assert p["max_cost_excess"] < 1e-6, f"{name} returned a non-optimal path"


# --- One FBE agent step: the windowed explorer vs rebuilding everything every step -------------

FBE_RESULTS = RESULTS.with_name("fbe.json")
FBE_STEPS = {10: 150, 40: 150}
"""Timed explorer steps per explored size (the 'before' step is timed on every 3rd of them)."""
COVERAGE_STEPS = 500
"""Steps of the exploration-quality runs (the MultiON budget)."""


def reveal(maps, true_occ, spec, pose, range_m=3.0, hfov_deg=79.0, rays=60) -> tuple[slice, slice]:
    """A depth-camera stand-in: mark explored what the camera at the body sees within range_m
    (rays stop at the first true obstacle, which is marked); returns the window it touched."""
    x, y, yaw = pose
    r0, c0 = spec.world_to_cell_float(x, y)
    angles = yaw + np.deg2rad(np.linspace(-hfov_deg / 2, hfov_deg / 2, rays))
    dist = np.arange(0.0, range_m / spec.resolution_m, 0.5)
    rr = (r0 - np.outer(np.sin(angles), dist)).astype(np.int64)
    cc = (c0 + np.outer(np.cos(angles), dist)).astype(np.int64)
    hit = true_occ[rr, cc]
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), dist.size)
    seen = np.arange(dist.size)[None, :] <= first[:, None]
    maps[1, rr[seen], cc[seen]] = 255
    maps[0, rr[seen & hit], cc[seen & hit]] = 255
    return slice(int(rr.min()), int(rr.max()) + 1), slice(int(cc.min()), int(cc.max()) + 1)


def move(pose, action, passable, spec):
    """Kinematics on the true map: FORWARD 0.25 m unless the end cell is not passable for the body."""
    x, y, yaw = pose
    if action == NavCode.TURN_LEFT:
        return (x, y, yaw + np.pi / 6), False
    if action == NavCode.TURN_RIGHT:
        return (x, y, yaw - np.pi / 6), False
    if action == NavCode.FORWARD:
        nx, ny = x + 0.25 * np.cos(yaw), y + 0.25 * np.sin(yaw)
        if passable[spec.world_to_cell(nx, ny)]:
            return (nx, ny, yaw), False
        return pose, True
    return pose, False


def naive_step(maps, pose, spec, rng):
    """The step before: costmap and frontiers rebuilt from the whole known region, the official
    target rule, A* to the target, steering (given bool maps: the uint8 -> bool conversion of
    the 3000x3000 maps, another ~6 ms, is not counted)."""
    obstacle, explored = maps
    cell = np.array(spec.world_to_cell(pose[0], pose[1]))
    cm = build_costmap(obstacle, explored, spec.resolution_m)
    frontiers = detect_frontiers(explored, obstacle, 5)
    target = select_official(frontiers, cell, cm.crop(explored), rng, cm.offset)
    try:
        path = AStarPlanner().plan(cell, target.cell, cm)
        return steer(path, np.array(spec.world_to_cell_float(pose[0], pose[1])), pose[2], spec.resolution_m, FollowerConfig())
    except PlanningError:
        return NavCode.TURN_LEFT


def explorer_run(true_occ, maps, spec, pose, steps, config, seed, before=False):
    """Run the explorer; returns (per-step ms of act, per-step ms of naive_step or [], explored cells)."""
    passable = np.isfinite(build_costmap(true_occ, None, spec.resolution_m).weights)
    explorer = FrontierExplorer(np.random.default_rng(seed), config, grid=spec)
    rng = np.random.default_rng(seed)
    after_ms, before_ms = [], []
    for k in range(steps):
        window = reveal(maps, true_occ, spec, pose)
        action, ms = timed(explorer.act, maps, pose, 0, window)
        after_ms.append(ms)
        if before and k % 3 == 0:
            before_ms.append(timed(naive_step, (maps[0] != 0, maps[1] != 0), pose, spec, rng)[1])
        pose, collided = move(pose, action, passable, spec)
        explorer.observe_result(collided, 0.0 if collided or action != NavCode.FORWARD else 0.25)
    return after_ms, before_ms, int(np.count_nonzero(maps[1]))


def office_world(side_m, seed, spec, unexplored_rooms=0.3):
    """True occupancy: a walled office of side_m at the map centre; the maps with that office
    explored except a random `unexplored_rooms` fraction of its 4.8 m rooms (frontiers at their
    doors); a start pose at the free cell nearest the map centre."""
    rng = np.random.default_rng(seed)
    true_occ, explored = global_maps(side_m, rng, spec)
    n = int(round(side_m / spec.resolution_m))
    r0 = (spec.rows - n) // 2
    centre_room = ((spec.rows // 2 - r0) // 60, (spec.cols // 2 - r0) // 60)
    for i in range(0, n, 60):
        for j in range(0, n, 60):
            if (i // 60, j // 60) != centre_room and rng.random() < unexplored_rooms:
                explored[r0 + i + 2 : r0 + i + 60, r0 + j + 2 : r0 + j + 60] = False
    maps = np.zeros((3, *spec.shape), dtype=np.uint8)
    maps[0][true_occ & explored] = 255
    maps[1][explored] = 255
    cm = build_costmap(true_occ, explored, spec.resolution_m)
    free = np.argwhere(np.isfinite(cm.weights)) + np.array(cm.offset)
    start = free[np.argmin(np.abs(free - np.array([spec.rows // 2, spec.cols // 2])).sum(axis=1))]
    x, y = spec.cell_to_world(*start)
    return true_occ, maps, (float(x), float(y), 0.0)


def test_fbe_step_time():
    spec = GridSpec()
    results = {"sizes": {}, "coverage": {}}
    for side_m in FBE_STEPS:
        true_occ, maps, pose = office_world(side_m, 0, spec)
        explorer_run(true_occ, maps.copy(), spec, pose, 3, ExplorerConfig(), 0)  # numba compile, cv2 warm-up
        row = {}
        for sel in Selection:
            after, before, _ = explorer_run(true_occ, maps.copy(), spec, pose, FBE_STEPS[side_m],
                                            ExplorerConfig(selection=sel), 0, before=sel is Selection.OFFICIAL)
            row[f"after_{sel.value}"] = {"median_ms": float(np.median(after)), "p95_ms": float(np.percentile(after, 95))}
            if before:
                row["before_official"] = {"median_ms": float(np.median(before)), "p95_ms": float(np.percentile(before, 95))}
        results["sizes"][f"{side_m}m"] = row
    # Exploration quality of the two target rules: explored area after COVERAGE_STEPS steps
    # starting unexplored in the middle of a 20 m office (16 rooms with doors, desks).
    for sel in Selection:
        cells = []
        for seed in range(3):
            true_occ, maps, pose = office_world(20, seed, spec)
            maps[:] = 0
            cells.append(explorer_run(true_occ, maps, spec, pose, COVERAGE_STEPS, ExplorerConfig(selection=sel), seed)[2])
        results["coverage"][sel.value] = [c * spec.resolution_m ** 2 for c in cells]
    write_json(FBE_RESULTS, results)

    print("\none FBE step (ms, median/p95): windowed explorer vs costmap+frontiers rebuilt every step")
    print(f"{'explored':>9} {'before (official, rebuilt)':>28} {'after (official)':>18} {'after (utility)':>18}")
    for key, row in results["sizes"].items():
        cells = [row[k] for k in ("before_official", "after_official", "after_utility")]
        print(f"{key:>9} " + " ".join(f"{c['median_ms']:>10.2f}/{c['p95_ms']:<7.2f}".rjust(w)
                                      for c, w in zip(cells, (28, 18, 18))))
    print(f"explored m^2 after {COVERAGE_STEPS} steps from unexplored, 20 m office, seeds 0..2:")
    for name, areas in results["coverage"].items():
        print(f"  {name:>8}: " + ", ".join(f"{a:.1f}" for a in areas) + f"  (mean {np.mean(areas):.1f})")
    for row in results["sizes"].values():
        assert all(np.isfinite(v["median_ms"]) and v["median_ms"] > 0 for v in row.values())
    assert all(min(a) > 5.0 for a in results["coverage"].values())

