"""Heuristic direction on hand-drawn maps (DESIGN.md section 4)."""

import math

import numpy as np
import pytest
from skimage.graph import MCP_Geometric

from activenav.camera.heuristic import (
    HeuristicConfig,
    angle_in_camera_frame,
    angle_to_bin,
    heuristic_direction,
    preference_order,
)
from mapping.grid import GridSpec

SPEC = GridSpec(rows=101, cols=101)
AGENT = SPEC.cell_to_world(50, 50)  # centre of cell (50, 50)
AGENT = (float(AGENT[0]), float(AGENT[1]))
# Cells of the 8 candidates for camera yaw 0 (hand-computed: 30 cells east is col 80, north is row 20,
# the diagonals land on the cells holding the point 21.2 cells away on each axis).
CANDIDATES = {0: (50, 80), 1: (29, 71), 2: (20, 50), 3: (29, 29), 4: (50, 20), 5: (71, 29), 6: (80, 50), 7: (71, 71)}


def free_path(start, goal):
    """Straight-line length (m): every candidate reachable, far below 2.88 m for 30 cells."""
    return math.hypot(start[0] - goal[0], start[1] - goal[1]) * SPEC.resolution_m


def explored_with(*cells):
    explored = np.zeros(SPEC.shape, np.uint8)
    for c in cells:
        explored[c] = 1
    return explored


def direction(explored, path=free_path, cam=0.0, body_after=0.0):
    return heuristic_direction(explored, SPEC, AGENT, cam, body_after, path)


def test_candidate_cells_and_preference_order():
    assert preference_order(8) == [0, 1, 7, 2, 6, 3, 5, 4]
    seen = {}

    def record(start, goal):
        assert start == (50, 50)
        seen[len(seen)] = goal
        return math.inf

    direction(explored_with(), record)
    assert [seen[i] for i in range(8)] == [CANDIDATES[k] for k in preference_order(8)]


def test_nearest_unexplored_is_straight_ahead():
    d = direction(explored_with())
    assert (d.index, d.angle_rad, d.bin) == (0, 0.0, 0)
    assert d.point_xy_m == pytest.approx(SPEC.cell_to_world(50, 80))


def test_explored_candidate_is_invalid_and_tie_goes_left():
    d = direction(explored_with(CANDIDATES[0]))
    assert d.index == 1  # candidates 1 (+45) and 7 (-45) both valid: the left one wins
    assert d.angle_rad == pytest.approx(math.pi / 4)
    assert d.bin == 5  # 45 deg lies on the edge between bins 4 and 5: the CCW bin
    d = direction(explored_with(CANDIDATES[0], CANDIDATES[1]))
    assert (d.index, d.bin) == (7, 32)  # -45 deg: bin 32 = [-45, -35)
    assert d.angle_rad == pytest.approx(-math.pi / 4)


def test_unreachable_and_too_long_paths_are_invalid():
    limit = 1.2 * 30 * SPEC.resolution_m  # 2.88 m
    lengths = {CANDIDATES[0]: math.inf, CANDIDATES[1]: limit, CANDIDATES[7]: limit - 1e-6}
    d = direction(explored_with(), lambda s, g: lengths.get(g, free_path(s, g)))
    assert d.index == 7  # 0 unreachable, 1 exactly at the limit (strict <), 7 just below


def test_candidate_outside_map_is_invalid():
    spec = GridSpec(rows=101, cols=101)
    x, y = spec.cell_to_world(50, 90)  # candidates 0, 1, 7 land at cols 120, 111, 111: outside
    d = heuristic_direction(explored_with(), spec, (float(x), float(y)), 0.0, 0.0, free_path)
    assert d.index == 2


def test_fallback_is_body_heading_after_nav_action():
    explored = np.ones(SPEC.shape, np.uint8)
    d = direction(explored, cam=math.radians(-60), body_after=math.radians(30))
    assert d.index == -1 and d.point_xy_m is None
    assert d.angle_rad == pytest.approx(math.pi / 2)
    assert d.bin == 9
    assert d.world_yaw_rad == pytest.approx(math.radians(30))


def test_candidates_turn_with_the_camera():
    # Camera looking north: candidate 0 is the cell 30 rows up; explore it and the next is west.
    d = direction(explored_with(CANDIDATES[2]), cam=math.pi / 2)
    assert d.index == 1
    assert d.world_yaw_rad == pytest.approx(3 * math.pi / 4)
    assert d.point_xy_m == pytest.approx(SPEC.cell_to_world(*CANDIDATES[3]))


def mcp_path_length(obstacle):
    """Independent reference: 8-connected geometric shortest path (scikit-image MCP), unknown free."""
    costs = np.where(obstacle, np.inf, 1.0)

    def length(start, goal):
        mcp = MCP_Geometric(costs)
        cum, _ = mcp.find_costs([start], [goal])
        return float(cum[goal]) * SPEC.resolution_m

    return length


def test_wall_detour_on_hand_drawn_map():
    # A wall 5 cells east of the agent spanning rows 20..80: the way to candidate 0 (50, 80) must go
    # round its end (> 36 cells), candidates 1 and 7 too; the first valid in order is 2 (north).
    obstacle = np.zeros(SPEC.shape, bool)
    obstacle[20:81, 55] = True
    explored = obstacle.astype(np.uint8)
    path = mcp_path_length(obstacle)
    assert path((50, 50), CANDIDATES[0]) > 2.88
    assert path((50, 50), CANDIDATES[2]) < 2.88
    d = direction(explored, path)
    assert d.index == 2 and d.bin == 9
    # A gap in the wall at the agent's row opens the way straight ahead.
    obstacle[48:53, 55] = False
    d = direction(obstacle.astype(np.uint8), mcp_path_length(obstacle))
    assert d.index == 0


@pytest.mark.parametrize(
    "deg, expected",
    [(0, 0), (4.99, 0), (5, 1), (-5, 0), (-5.01, 35), (45, 5), (90, 9), (180, 18), (-180, 18), (-175, 19),
     (-90, 27), (-45, 32), (175, 18), (174.9, 17)],
)
def test_angle_bins(deg, expected):
    assert angle_to_bin(math.radians(deg)) == expected


def test_angle_after_move():
    d = direction(explored_with())  # point at cell (50, 80), 2.4 m east
    # Agent 1.2 m further east and 1.2 m south, camera still east: point at +45 deg.
    theta = angle_in_camera_frame(d, (AGENT[0] + 1.2, AGENT[1] - 1.2), 0.0, 0.0)
    assert theta == pytest.approx(math.pi / 4)
    fallback = direction(np.ones(SPEC.shape, np.uint8), body_after=0.5)
    assert angle_in_camera_frame(fallback, AGENT, 0.2, 0.5) == pytest.approx(0.3)


def test_config_radius():
    cfg = HeuristicConfig(radius_m=0.8)  # 10 cells of 0.08 m
    seen = []
    heuristic_direction(explored_with(), SPEC, AGENT, 0.0, 0.0, lambda s, g: seen.append(g) or 0.0, cfg)
    assert seen == [(50, 60)]


def test_candidate_cells_helper():
    from activenav.camera.heuristic import candidate_cells

    cells = candidate_cells(SPEC, AGENT, 0.0)
    assert [tuple(c) for c in cells] == [CANDIDATES[k] for k in range(8)]


def test_with_the_planners_astar():
    from activenav.camera.heuristic import astar_path_length, candidate_cells
    from planners.astar import AStarPlanner
    from planners.costmap import CostmapConfig, build_costmap

    # Same hand-drawn wall as above, through the real costmap (unknown free, body inflation).
    obstacle = np.zeros(SPEC.shape, bool)
    obstacle[20:81, 55] = True
    explored = obstacle.copy()
    explored[45:56, 45:55] = True  # the agent's surroundings were seen
    cells = candidate_cells(SPEC, AGENT, 0.0)
    cm = build_costmap(obstacle, explored, SPEC.resolution_m, CostmapConfig(unknown_is_free=True),
                       include=np.vstack([cells, [[50, 50]]]))
    length = astar_path_length(AStarPlanner(), cm, SPEC.resolution_m)
    assert length((50, 50), CANDIDATES[0]) > 2.88
    assert length((50, 50), CANDIDATES[2]) == pytest.approx(30 * SPEC.resolution_m)  # straight north
    assert length((50, 50), (20, 55)) == math.inf  # a wall cell: GoalOccupied
    d = direction(explored.astype(np.uint8), length)
    assert d.index == 2
    # The windowed search gives the same answers without touching the rest of the map.
    from activenav.camera.heuristic import WindowPathLength

    win = WindowPathLength(AStarPlanner(), SPEC.resolution_m, 2.88)(obstacle, (50, 50))
    for goal in CANDIDATES.values():
        full, local = length((50, 50), goal), win((50, 50), goal)
        assert (full < 2.88) == (local < 2.88)
        if full < 2.88:
            assert local == pytest.approx(full)


def test_window_path_length_reuses_a_search_only_for_the_same_obstacles():
    from activenav.camera.heuristic import WindowPathLength
    from planners.astar import AStarPlanner

    obstacle = np.zeros(SPEC.shape, np.uint8)
    obstacle[45:61, 53] = 1  # a wall 3 cells east of the agent, its north end nearer
    kept = WindowPathLength(AStarPlanner(), SPEC.resolution_m, 2.88)
    east = (50, 62)
    before = kept(obstacle, (50, 50))((50, 50), east)
    assert kept(obstacle, (50, 50))((50, 50), east) == before  # same start, same obstacles: reused
    obstacle[35:45, 53] = 1  # the wall grows north: the detour goes south, longer
    after = kept(obstacle, (50, 50))((50, 50), east)
    fresh = WindowPathLength(AStarPlanner(), SPEC.resolution_m, 2.88)(obstacle, (50, 50))((50, 50), east)
    assert after == fresh and after > before
    moved = kept(obstacle, (51, 50))((51, 50), east)
    assert moved == WindowPathLength(AStarPlanner(), SPEC.resolution_m, 2.88)(obstacle, (51, 50))((51, 50), east)
