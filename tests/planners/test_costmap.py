"""Costmap values, inflation and crop."""

import numpy as np
import pytest

from planners.costmap import INSCRIBED, LETHAL, NO_INFORMATION, CostmapConfig, build_costmap


def test_inflation_and_graded_cost():
    occ = np.zeros((21, 21), dtype=bool)
    occ[10, 10] = True
    cm = build_costmap(occ, None, 0.08, CostmapConfig(margin_m=0.0))
    assert cm.cost[10, 10] == LETHAL
    # inscribed radius 0.1 + 0.04 m = 1.75 cells: 4- and diagonal neighbours, not distance 2
    assert (cm.cost[9:12, 9:12] >= INSCRIBED).all()
    assert cm.cost[10, 12] < INSCRIBED and cm.cost[12, 10] < INSCRIBED
    assert cm.cost[10, 12] < INSCRIBED and cm.cost[10, 12] > 0
    assert cm.cost[10, 12] > cm.cost[10, 13] > 0  # decays with distance
    assert cm.cost[10, 15] == 0  # beyond 0.3 m = 3.75 cells
    assert np.isinf(cm.weights[9, 9]) and cm.weights[10, 15] == 1.0
    assert 1.0 < cm.weights[10, 12] <= 2.0


def test_crop_to_known_region_with_margin():
    obstacle = np.zeros((300, 300), dtype=bool)
    explored = np.zeros((300, 300), dtype=bool)
    explored[100:120, 140:150] = True
    obstacle[110, 145] = True
    cm = build_costmap(obstacle, explored, 0.08, CostmapConfig(margin_m=0.4), include=[(200, 145)])
    assert cm.offset == (95, 135)
    assert cm.shape == (200 + 5 + 1 - 95, 150 + 5 - 135)
    assert cm.cost[tuple(np.array([110, 145]) - cm.offset)] == LETHAL
    assert cm.cost[0, 0] == NO_INFORMATION
    assert cm.contains(np.array([200, 145])) and not cm.contains(np.array([10, 10]))


def test_collision_cells_are_obstacles():
    occ = np.zeros((10, 10), dtype=bool)
    collision = np.zeros((10, 10), dtype=bool)
    collision[3, 3] = True
    cm = build_costmap(occ, None, 0.08, CostmapConfig(margin_m=0.0), collision=collision)
    assert cm.cost[3, 3] == LETHAL


def test_unknown_weight_scales_only_unexplored_passable_cells():
    # One obstacle at (5, 5); the left half (cols < 5) is explored. Weights by hand:
    # free known 1; free unknown 1 * 3; a known cell at proximity cost c: 1 + c / 252, an unknown one 3x that.
    obstacle = np.zeros((11, 11), dtype=bool)
    obstacle[5, 5] = True
    explored = np.zeros((11, 11), dtype=bool)
    explored[:, :5] = True
    plain = build_costmap(obstacle, explored, 0.08, CostmapConfig(margin_m=0.4))
    cm = build_costmap(obstacle, explored, 0.08, CostmapConfig(margin_m=0.4, unknown_weight=3.0))
    assert np.array_equal(cm.cost, plain.cost)
    assert cm.weights[0, 0] == 1.0 and cm.weights[0, 10] == 3.0
    near_known, near_unknown = (5, 3), (5, 7)  # two cells from the obstacle, either side
    c = int(cm.cost[near_known])
    assert 0 < c < INSCRIBED and cm.cost[near_unknown] == NO_INFORMATION
    assert cm.weights[near_known] == np.float32(1 + c / 252)
    assert cm.weights[near_unknown] == np.float32(3 * np.float32(1 + c / 252))
    assert np.isinf(cm.weights[5, 6]) and np.isinf(plain.weights[5, 6])  # inscribed stays impassable


def test_unknown_weight_below_one_is_refused():
    with pytest.raises(ValueError, match="unknown_weight"):
        CostmapConfig(unknown_weight=0.5)


def test_a_path_takes_a_seen_detour_when_unseen_cells_cost_more():
    # Start and goal 20 cells apart on row 10; rows 2..10 of columns 0 and 20 and all of row 2 are
    # explored free space, the straight line between them is unseen. The detour is 16 + 20 = 36
    # cells: at weight 1 the straight line (20) wins, at weight 3 (straight line ~58) the detour does.
    from planners.astar import AStarPlanner

    explored = np.zeros((30, 30), dtype=bool)
    explored[2, 0:21] = True
    explored[2:11, 0] = explored[2:11, 20] = True
    obstacle = np.zeros_like(explored)
    start, goal = np.array([10, 0]), np.array([10, 20])
    for weight, through_row_2 in ((1.0, False), (3.0, True)):
        cm = build_costmap(obstacle, explored, 0.08, CostmapConfig(margin_m=0.8, unknown_weight=weight),
                           include=[start, goal])
        path = AStarPlanner().plan_to_cells(start, goal[None], cm)
        assert tuple(path[0]) == tuple(start) and tuple(path[-1]) == tuple(goal)
        assert bool((path[:, 0] == 2).any()) == through_row_2
        assert explored[path[:, 0], path[:, 1]].all() == through_row_2
