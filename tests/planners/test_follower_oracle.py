"""Steering, the path ahead, collision marking, loop detection, and the oracle around a corner in a tiny simulator."""

import math

import numpy as np
import pytest

from mapping.grid import GridSpec
from planners.follower import FollowerConfig, MotionMonitor, NavCode, front_cells, lookahead_point, path_neighbourhood, steer
from planners.oracle import OracleAgent, OracleConfig

CFG = FollowerConfig()


def test_steer_forward_left_right():
    path = np.array([[10, c] for c in range(10, 20)])  # eastward along row 10
    pos = (10.5, 10.5)
    assert steer(path, pos, 0.0, 0.08, CFG) == NavCode.FORWARD  # facing east
    assert steer(path, pos, math.radians(14), 0.08, CFG) == NavCode.FORWARD
    assert steer(path, pos, math.radians(90), 0.08, CFG) == NavCode.TURN_RIGHT  # facing north
    assert steer(path, pos, math.radians(-90), 0.08, CFG) == NavCode.TURN_LEFT  # facing south
    north = np.array([[r, 10] for r in range(10, 0, -1)])  # rows decrease = north
    assert steer(north, pos, math.radians(90), 0.08, CFG) == NavCode.FORWARD


def test_front_cells_are_ahead():
    cells = front_cells((10.5, 10.5), 0.0, 0.08, CFG)  # facing east: columns 12..13, rows 9..11
    assert (cells[:, 1] >= 11).all() and (cells[:, 1] <= 13).all()
    assert set(cells[:, 0]) <= {9, 10, 11}
    north = front_cells((10.5, 10.5), math.pi / 2, 0.08, CFG)
    assert (north[:, 0] < 10).all()


def test_monitor_marks_collision_and_detects_spinning():
    mon = MotionMonitor((30, 30), 0.08, CFG)
    for _ in range(CFG.failures_before_recovery):
        mon.record_action(NavCode.FORWARD, (10.5, 10.5), 0.0)
        mon.observe_result(collided=True, moved_m=0.0)
    assert mon.collision_map[10, 12] and not mon.collision_map[10, 10]
    assert mon.stuck
    mon.clear_stuck()
    assert not mon.stuck
    for _ in range(CFG.max_consecutive_turns + 1):
        mon.record_action(NavCode.TURN_LEFT, (10.5, 10.5), 0.0)
    assert mon.stuck


class TinySim:
    """Pose on a grid: FORWARD moves 0.25 m unless the 0.1 m body disc would overlap an occupied
    cell (checked at 5 points along the move), TURN_* rotate 30 degrees."""

    def __init__(self, occ, spec, x, y, yaw):
        self.occ, self.spec = occ, spec
        self.x, self.y, self.yaw = x, y, yaw

    def free(self, x, y):
        r0, c0 = self.spec.world_to_cell(x - 0.1, y + 0.1)
        r1, c1 = self.spec.world_to_cell(x + 0.1, y - 0.1)
        for r in range(r0, r1 + 1):
            for c in range(c0, c1 + 1):
                if not self.occ[r, c]:
                    continue
                cx, cy = self.spec.cell_to_world(r, c)  # nearest point of the cell square to the centre
                nx = np.clip(x, cx - 0.04, cx + 0.04)
                ny = np.clip(y, cy - 0.04, cy + 0.04)
                if math.hypot(nx - x, ny - y) < 0.1:
                    return False
        return True

    def step(self, action):
        if action == NavCode.TURN_LEFT:
            self.yaw += math.radians(30)
        elif action == NavCode.TURN_RIGHT:
            self.yaw -= math.radians(30)
        elif action == NavCode.FORWARD:
            for k in range(5, 0, -1):
                x = self.x + 0.25 * k / 5 * math.cos(self.yaw)
                y = self.y + 0.25 * k / 5 * math.sin(self.yaw)
                if all(self.free(self.x + (x - self.x) * j / 5, self.y + (y - self.y) * j / 5) for j in range(1, 6)):
                    moved = math.hypot(x - self.x, y - self.y)
                    self.x, self.y = x, y
                    return k < 5, moved
            return True, 0.0
        return False, 0.0


def l_corridor():
    """A 4 m x 4 m room split by a wall from the west edge to 1 m short of the east edge:
    start in the south half, goal in the north half, reachable only around the wall's end."""
    spec = GridSpec(resolution_m=0.08, rows=60, cols=60)
    occ = np.zeros(spec.shape, dtype=bool)
    occ[:5, :] = occ[-5:, :] = occ[:, :5] = occ[:, -5:] = True
    occ[28:32, :42] = True
    return spec, occ


@pytest.mark.parametrize("seed", [0, 1])
def test_oracle_reaches_goal_around_corner(seed):
    spec, occ = l_corridor()
    start_xy = spec.cell_to_world(45, 12)
    goal_xy = np.array(spec.cell_to_world(14, 12))
    agent = OracleAgent(occ, spec, {0: goal_xy}, np.random.default_rng(seed))
    sim = TinySim(occ, spec, *start_xy, yaw=math.pi)  # facing west, away from the gap
    for step in range(200):
        action = agent.act(None, (sim.x, sim.y, sim.yaw), 0)
        if action == NavCode.STOP:
            break
        agent.observe_result(*sim.step(action))
    else:
        pytest.fail("oracle did not reach the goal in 200 steps")
    assert math.hypot(sim.x - goal_xy[0], sim.y - goal_xy[1]) <= 1.0 + 0.08
    # Straight-line distance is ~2.5 m, the path around the wall ~6 m = 24 FORWARDs + turns.
    assert 24 <= step <= 80


def test_oracle_recovers_from_unmapped_obstacle():
    """An obstacle the oracle's map lacks (e.g. an unmodelled box) blocks the shortest route:
    bumping into it marks the collision map, and the agent goes around."""
    spec, occ = l_corridor()
    true_occ = occ.copy()
    true_occ[14:22, 46:53] = True  # unmapped box north of the gap, on the straight route
    start_xy = spec.cell_to_world(45, 50)
    goal_xy = np.array(spec.cell_to_world(8, 50))
    agent = OracleAgent(occ, spec, {0: goal_xy}, np.random.default_rng(0), OracleConfig(reach_m=0.3))
    sim = TinySim(true_occ, spec, *start_xy, yaw=math.pi / 2)
    for step in range(400):
        action = agent.act(None, (sim.x, sim.y, sim.yaw), 0)
        if action == NavCode.STOP:
            break
        agent.observe_result(*sim.step(action))
    else:
        pytest.fail("oracle did not get past the unmapped obstacle in 400 steps")
    assert agent.navigator.monitor.collision_map.any()


def test_oracle_plans_with_the_injected_planner(monkeypatch):
    """planners.policy.PathPlanner seam: the oracle's navigator plans with the planner given to the
    constructor and builds no A* of its own; with A* behind it, the same actions as the default."""
    import planners.navigator
    from planners.astar import AStarPlanner

    spec, occ = l_corridor()
    start_xy = spec.cell_to_world(45, 12)
    goal_xy = np.array(spec.cell_to_world(14, 12))
    calls = []

    class Counting(AStarPlanner):
        def plan_to_cells(self, *args, **kwargs):
            calls.append(1)
            return super().plan_to_cells(*args, **kwargs)

    def drive(agent):
        sim, actions = TinySim(occ, spec, *start_xy, yaw=math.pi), []
        for _ in range(200):
            actions.append(agent.act(None, (sim.x, sim.y, sim.yaw), 0))
            if actions[-1] == NavCode.STOP:
                return actions
            agent.observe_result(*sim.step(actions[-1]))
        return actions

    default = drive(OracleAgent(occ, spec, {0: goal_xy}, np.random.default_rng(0)))
    planner = Counting()
    monkeypatch.setattr(planners.navigator, "AStarPlanner", lambda *a, **k: pytest.fail("built its own A*"))
    agent = OracleAgent(occ, spec, {0: goal_xy}, np.random.default_rng(0), planner=planner)
    assert agent.navigator.planner is planner
    assert drive(agent) == default and default[-1] == NavCode.STOP and calls


def test_path_neighbourhood_of_a_straight_path_by_hand():
    # Path along row 10, cols 0..20; the body at (10.5, 4.5), nearest path cell (10, 4). The next
    # 5 cells of arc length: cells (10, 4) .. (10, 9). Radius 2 cells around their centres: a
    # stadium of rows 8..12; row 10 spans cols 2..11, rows 9 / 11 cols 3..10 (sqrt(1 + dc^2) <= 2
    # for dc <= 1), rows 8 / 12 cols 4..9 (exactly 2 above a centre).
    path = np.stack([np.full(21, 10), np.arange(21)], axis=1)
    window, mask = path_neighbourhood(path, (10.5, 4.5), 5.0, 2.0, (40, 40))
    full = np.zeros((40, 40), bool)
    full[window] = mask
    assert set(map(tuple, np.argwhere(full[10]))) == {(c,) for c in range(2, 12)}
    assert np.array_equal(np.flatnonzero(full[9]), np.arange(3, 11)) and np.array_equal(full[9], full[11])
    assert np.array_equal(np.flatnonzero(full[8]), np.arange(4, 10)) and np.array_equal(full[8], full[12])
    assert full.sum() == 10 + 2 * 8 + 2 * 6
    assert path_neighbourhood(np.zeros((0, 2)), (1.0, 1.0), 5.0, 2.0, (40, 40)) is None
    # clipped at the map's edge
    window, mask = path_neighbourhood(path, (10.5, 0.5), 2.0, 2.0, (40, 40))
    assert window[1].start == 0 and mask.shape == (window[0].stop - window[0].start, window[1].stop - window[1].start)


def test_lookahead_point_by_hand():
    path = np.array([[10, c] for c in range(0, 21)])  # eastward along row 10
    assert np.array_equal(lookahead_point(path, (10.5, 4.5), 3.0), [10.5, 7.5])  # 3 cells past (10, 4)
    assert np.array_equal(lookahead_point(path, (10.5, 4.5), 2.5), [10.5, 7.5])  # the first point at least that far
    assert np.array_equal(lookahead_point(path, (10.5, 19.5), 5.0), [10.5, 20.5])  # the path ends sooner
