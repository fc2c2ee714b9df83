import numpy as np
import pytest

from lvs6d.eval.detection import match_frame, voc_average_precision


def test_hand_computed_pr_curve():
    # scores 0.9 TP, 0.8 FP, 0.7 TP, 0.6 FP; 3 GT
    # precision 1, 1/2, 2/3, 1/2; recall 1/3, 1/3, 2/3, 2/3
    # envelope at recall 1/3: 1; at 2/3: 2/3 -> AP = 1/3 * 1 + 1/3 * 2/3 = 5/9
    ap = voc_average_precision(np.array([0.7, 0.9, 0.6, 0.8]), np.array([True, True, False, False]), 3)
    assert ap == pytest.approx(5 / 9)


def test_ap_edge_cases():
    assert voc_average_precision(np.array([0.5]), np.array([True]), 1) == pytest.approx(1.0)
    assert voc_average_precision(np.array([]), np.array([], bool), 2) == 0.0
    assert np.isnan(voc_average_precision(np.array([0.5]), np.array([False]), 0))


def test_greedy_matching_score_order():
    # pred 0 (score 0.5) prefers gt 0; pred 1 (score 0.9) goes first and takes gt 0
    iou = np.array([[0.8, 0.3], [0.6, 0.1]])
    m = match_frame(iou, np.array([0.5, 0.9]), np.array([False, False]), 0.25)
    assert m.gt_of_pred.tolist() == [1, 0]
    m = match_frame(iou, np.array([0.5, 0.9]), np.array([False, False]), 0.5)
    assert m.gt_of_pred.tolist() == [-1, 0]  # gt 1 below threshold for pred 0


def test_ignored_gt_drops_prediction():
    iou = np.array([[0.9, 0.0], [0.0, 0.7]])
    m = match_frame(iou, np.array([0.9, 0.8]), np.array([False, True]), 0.5)
    assert m.gt_of_pred.tolist() == [0, -1] and m.pred_ignored.tolist() == [False, True]
