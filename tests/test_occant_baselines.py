"""The closing baseline of the anticipation benchmark scores on cells depth did not see."""

import numpy as np

from activenav.learn.occant_train import _scores, closing_baseline
from mapping.cells import EXPLORED, OBSTACLE


def test_closing_fills_a_gap_in_a_seen_wall_and_a_hole_in_the_seen_floor():
    w = np.zeros((1, 3, 15, 15), dtype=np.uint8)
    w[0, OBSTACLE, 7, 2:6] = 255  # a wall seen in two pieces with a 3-cell gap (cols 6, 7, 8)
    w[0, OBSTACLE, 7, 9:13] = 255
    w[0, EXPLORED, 9:14, 2:13] = 255
    w[0, EXPLORED, 11, 7] = 0  # one unseen floor cell inside the seen floor
    out = closing_baseline(w, kernel_cells=5)
    assert out[0, OBSTACLE, 7, 2:13].all()  # the gap is closed ...
    assert out[0, OBSTACLE].sum() == 11  # ... and nothing else is added
    assert out[0, EXPLORED, 11, 7] and out[0, EXPLORED].sum() == 5 * 11


def test_closing_scores_on_unseen_cells_where_the_projection_cannot():
    w = np.zeros((1, 3, 15, 15), dtype=np.uint8)
    w[0, OBSTACLE, 7, 2:6] = 255
    w[0, OBSTACLE, 7, 9:13] = 255
    truth = np.zeros((15, 15), dtype=bool)
    truth[7, 2:13] = True  # the true wall runs through the gap
    unseen = w[0, EXPLORED] == 0
    unseen[7, 2:6] = unseen[7, 9:13] = False  # the seen wall pieces
    copy = _scores(w[0, OBSTACLE] != 0, truth, unseen)
    closed = _scores(closing_baseline(w)[0, OBSTACLE], truth, unseen)
    assert copy["iou"] == 0.0
    assert closed["iou"] == 1.0  # the 3 gap cells, all right
