"""Windowed map layers equal the from-scratch builds; the FBE explorer explores a two-room world,
switches to the goal once seen, and reaches it (a tiny kinematic sim and a field-of-view reveal)."""

import math

import numpy as np
import pytest

from mapping.cells import EXPLORED, GOAL, MARKED, NUM_CHANNELS, OBSTACLE, goal_bit
from mapping.grid import GridSpec
from planners.astar import AStarPlanner
from planners.costmap import CostmapConfig, build_costmap
from planners.fbe import ExplorerConfig, FrontierExplorer, Selection
from planners.follower import NavCode
from planners.frontiers import detect_frontiers
from planners.layers import MapLayers
from planners.policy import NavigationPolicy

RES = 0.08


def two_rooms():
    """8.8 m x 4.8 m: two 4.3 m rooms side by side, a 0.96 m door in the wall between them
    (rows 24..35 of column 54..55), a box in the west room."""
    spec = GridSpec(resolution_m=RES, rows=60, cols=110)
    occ = np.zeros(spec.shape, dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    occ[:, 54:56] = True
    occ[24:36, 54:56] = False
    occ[10:18, 20:30] = True
    return spec, occ


class RevealSim:
    """Body disc of 0.1 m on an occupancy grid; FORWARD 0.25 m (blocked moves stop short),
    turns 30 degrees; `reveal` marks what a 79-degree camera at the body sees within 3 m
    (rays stop at the first obstacle cell, which is marked), goal cells get their bit."""

    def __init__(self, occ, spec, cell, yaw, goal_mask=None, goal_category=0):
        self.occ, self.spec = occ, spec
        self.x, self.y = spec.cell_to_world(*cell)
        self.yaw = yaw
        self.goal_mask = np.zeros(spec.shape, bool) if goal_mask is None else goal_mask
        self.bit = goal_bit(goal_category)
        self.maps = np.zeros((NUM_CHANNELS, *spec.shape), dtype=np.uint8)

    def blocked(self, x, y):
        r, c = self.spec.world_to_cell_float(x, y)
        rows, cols = np.mgrid[int(r) - 2 : int(r) + 3, int(c) - 2 : int(c) + 3]
        near_r = np.clip(r, rows, rows + 1) - r
        near_c = np.clip(c, cols, cols + 1) - c
        touching = np.hypot(near_r, near_c) * RES < 0.1
        return bool((self.occ[rows, cols] & touching).any())

    def step(self, action):
        if action == NavCode.TURN_LEFT:
            self.yaw += math.radians(30)
        elif action == NavCode.TURN_RIGHT:
            self.yaw -= math.radians(30)
        elif action == NavCode.FORWARD:
            moved = 0.0
            for _ in range(5):
                x, y = self.x + 0.05 * math.cos(self.yaw), self.y + 0.05 * math.sin(self.yaw)
                if self.blocked(x, y):
                    return True, moved
                self.x, self.y, moved = x, y, moved + 0.05
            return False, moved
        return False, 0.0

    def reveal(self):
        r0, c0 = self.spec.world_to_cell_float(self.x, self.y)
        angles = self.yaw + np.deg2rad(np.linspace(-39.5, 39.5, 60))
        dist = np.arange(0.0, 3.0 / RES, 0.5)
        rr = (r0 - np.outer(np.sin(angles), dist)).astype(int)
        cc = (c0 + np.outer(np.cos(angles), dist)).astype(int)
        for ray_r, ray_c in zip(rr, cc):
            inside = (ray_r >= 0) & (ray_r < self.spec.rows) & (ray_c >= 0) & (ray_c < self.spec.cols)
            ray_r, ray_c = ray_r[inside], ray_c[inside]
            hits = np.flatnonzero(self.occ[ray_r, ray_c])
            end = hits[0] + 1 if len(hits) else len(ray_r)
            self.maps[EXPLORED, ray_r[:end], ray_c[:end]] = MARKED
            if len(hits):
                self.maps[OBSTACLE, ray_r[hits[0]], ray_c[hits[0]]] = MARKED
            seen_goal = self.goal_mask[ray_r[:end], ray_c[:end]]
            self.maps[GOAL, ray_r[:end][seen_goal], ray_c[:end][seen_goal]] |= self.bit

    @property
    def pose(self):
        return self.x, self.y, self.yaw


def run(explorer, sim, steps, goal=0, stop_on_found=True):
    """Run until STOP (when stop_on_found) or `steps`; returns (actions, explored fraction of the
    free cells after each step)."""
    free = ~sim.occ
    actions, coverage = [], []
    for _ in range(steps):
        sim.reveal()
        action = explorer.act(sim.maps, sim.pose, goal)
        actions.append(action)
        if action == NavCode.STOP and stop_on_found:
            break
        explorer.observe_result(*sim.step(action))
        coverage.append(np.count_nonzero((sim.maps[EXPLORED] != 0) & free) / np.count_nonzero(free))
    return actions, coverage


def longest_turn_run(actions):
    best = run_ = 0
    for a in actions:
        run_ = run_ + 1 if a in (NavCode.TURN_LEFT, NavCode.TURN_RIGHT) else 0
        best = max(best, run_)
    return best


def test_layers_match_from_scratch_builds():
    """After reveals window by window and collision marks, the layers equal build_costmap and
    detect_frontiers on the whole maps, cell for cell."""
    spec, occ = two_rooms()
    sim = RevealSim(occ, spec, (30, 12), 0.0)
    config = CostmapConfig(margin_m=0.8)
    layers = MapLayers(spec.shape, RES, config)
    rng = np.random.default_rng(3)
    collision = np.zeros(spec.shape, bool)
    for k in range(12):
        sim.x, sim.y = spec.cell_to_world(*rng.integers([5, 5], [55, 105]))
        sim.yaw = rng.uniform(-math.pi, math.pi)
        sim.reveal()
        r, c = spec.world_to_cell(sim.x, sim.y)
        layers.update(sim.maps[OBSTACLE], sim.maps[EXPLORED], sim.maps[GOAL], (r - 40, c - 40, r + 41, c + 41))
        if k % 4 == 3:
            collision[r - 1 : r + 2, c + 2 : c + 4] = True
            layers.update_collision(collision)
        ref = build_costmap(sim.maps[OBSTACLE] != 0, sim.maps[EXPLORED] != 0, RES, config, collision=collision)
        got = layers.costmap()
        assert got.offset == ref.offset and got.shape == ref.shape
        np.testing.assert_array_equal(got.cost, ref.cost)
        np.testing.assert_array_equal(got.weights, ref.weights)
        want = detect_frontiers(sim.maps[EXPLORED] != 0, sim.maps[OBSTACLE] != 0, min_size=3)
        have = layers.frontiers(min_size=3)
        assert [f.size for f in have] == [f.size for f in want]
        for a, b in zip(have, want):
            np.testing.assert_array_equal(a.cells, b.cells)
            np.testing.assert_allclose(a.centroid, b.centroid)


def test_bounded_distance_field_is_exact_inside_the_bound():
    spec, occ = two_rooms()
    cm = build_costmap(occ, None, RES, CostmapConfig(unknown_is_free=False))
    planner = AStarPlanner()
    full = planner.distance_field((30, 12), cm).cost
    bounded = planner.distance_field((30, 12), cm, max_cost=25.0).cost
    inside = full <= 25.0
    assert inside.sum() > 500 and (~inside & np.isfinite(full)).sum() > 500
    np.testing.assert_allclose(bounded[inside], full[inside])
    assert np.isinf(bounded[~inside]).all()


@pytest.mark.parametrize("selection", [Selection.UTILITY, Selection.OFFICIAL])
def test_explores_both_rooms(selection):
    spec, occ = two_rooms()
    sim = RevealSim(occ, spec, (45, 10), math.pi / 2)  # west room, facing north
    explorer = FrontierExplorer(np.random.default_rng(0), ExplorerConfig(selection=selection), grid=spec)
    assert isinstance(explorer, NavigationPolicy)
    actions, coverage = run(explorer, sim, 400, stop_on_found=False)
    # The free area is ~38 m^2; the reveal covers 3 m x 79 degrees per step, so both rooms are
    # covered once the agent went through the door and looked around.
    assert coverage[-1] >= 0.9, f"explored {coverage[-1]:.0%} of the free cells"
    assert sim.spec.world_to_cell(sim.x, sim.y)[1] > 0  # still on the map
    assert longest_turn_run(actions) <= 12  # never a full circle and more on the spot
    assert coverage[150] > coverage[20]


def test_switches_to_goal_and_reaches_it():
    """The goal (a 0.3 m cylinder, cells both obstacle and goal) stands in the east room: the
    explorer explores until it sees it, then heads there and answers STOP within 1 m of it."""
    spec, occ = two_rooms()
    goal_mask = np.zeros(spec.shape, bool)
    rows, cols = np.mgrid[: spec.rows, : spec.cols]
    goal_mask[np.hypot(rows + 0.5 - 20, cols + 0.5 - 90) <= 0.15 / RES + 0.5] = True
    occ = occ | goal_mask
    sim = RevealSim(occ, spec, (45, 10), math.pi / 2, goal_mask, goal_category=3)
    explorer = FrontierExplorer(np.random.default_rng(1), grid=spec)
    seen_at = None
    for step in range(500):
        sim.reveal()
        action = explorer.act(sim.maps, sim.pose, 3)
        if seen_at is None and (sim.maps[GOAL] & goal_bit(3)).any():
            seen_at = step
            assert explorer.goal_mode
        if action == NavCode.STOP:
            break
        explorer.observe_result(*sim.step(action))
    else:
        pytest.fail("the goal was not reached in 500 steps")
    assert seen_at is not None and seen_at < step
    gx, gy = spec.cell_to_world(20, 90)
    assert math.hypot(sim.x - gx, sim.y - gy) <= 1.0 + 0.15 + RES
    # The other category's bit never appears: exploring for category 5 gives no STOP early.
    assert not (sim.maps[GOAL] & goal_bit(5)).any()


def test_reset_and_seeding():
    spec, occ = two_rooms()
    traces = []
    for _ in range(2):
        sim = RevealSim(occ, spec, (45, 10), math.pi / 2)
        explorer = FrontierExplorer(np.random.default_rng(7), grid=spec)
        traces.append(run(explorer, sim, 60, stop_on_found=False)[0])
    assert traces[0] == traces[1]
    explorer.reset()  # keeps the grid
    sim = RevealSim(occ, spec, (45, 10), math.pi / 2)
    explorer.reset(rng=np.random.default_rng(7))
    assert run(explorer, sim, 60, stop_on_found=False)[0] == traces[0]
    with pytest.raises(ValueError):
        FrontierExplorer(np.random.default_rng(0)).act(sim.maps, sim.pose, 0)


def test_nothing_known_turns_instead_of_failing():
    """An empty map (no frontier, no free cell: e.g. the camera faced a wall at 0.5 m) must not
    raise: the explorer turns to look around."""
    from mapping.grid import GridSpec
    from planners.fbe import FrontierExplorer
    from planners.follower import NavCode

    grid = GridSpec(rows=200, cols=200)
    maps = np.zeros((3, 200, 200), dtype=np.uint8)
    explorer = FrontierExplorer(np.random.default_rng(0), grid=grid)
    actions = {explorer.act(maps, (0.0, 0.0, 0.0), 0) for _ in range(5)}
    assert actions == {NavCode.TURN_LEFT}


class CountingPlanner(AStarPlanner):
    """A* that counts its calls: stands for any planner injected through the PathPlanner seam."""

    def __init__(self):
        super().__init__()
        self.calls = 0

    def __getattribute__(self, name):
        if name in ("plan", "plan_to_any", "plan_to_cells", "distance_field", "path_cost"):
            object.__setattr__(self, "calls", object.__getattribute__(self, "calls") + 1)
        return super().__getattribute__(name)


def test_an_injected_planner_does_all_the_planning(monkeypatch):
    """The explorer and its navigator plan only through the planner given to the constructor
    (planners.policy.PathPlanner): they build no A* of their own; with A* behind it the episode
    is the default one, action by action."""
    import planners.fbe
    import planners.navigator
    from planners.policy import PathPlanner

    spec, occ = two_rooms()
    default = FrontierExplorer(np.random.default_rng(7), grid=spec)
    planner = CountingPlanner()
    assert isinstance(planner, PathPlanner)

    def refuse(*args, **kwargs):
        raise AssertionError("built its own A* although a planner was injected")

    monkeypatch.setattr(planners.fbe, "AStarPlanner", refuse)
    monkeypatch.setattr(planners.navigator, "AStarPlanner", refuse)
    injected = FrontierExplorer(np.random.default_rng(7), grid=spec, planner=planner)
    assert injected.planner is planner and injected.navigator.planner is planner
    a = run(injected, RevealSim(occ, spec, (45, 10), math.pi / 2), 60, stop_on_found=False)[0]
    b = run(default, RevealSim(occ, spec, (45, 10), math.pi / 2), 60, stop_on_found=False)[0]
    assert a == b and planner.calls >= 10  # measured: 24 calls (a kept path is not re-planned)
