import numpy as np
import pytest

from lvs6d.eval.shape import extents_m, shape_proportion_error, shape_scores
from lvs6d.eval.protocol_unipr import grid_points
from lvs6d.eval.pose import pose_hits


def test_chamfer_hand_computed():
    pred = np.array([[0, 0, 0], [1, 0, 0]], float)
    gt = np.array([[0, 0, 0]], float)
    s = shape_scores(pred, gt, threshold_m=0.5)
    # pred->gt: (0 + 1) / 2 = 0.5; gt->pred: 0 -> CD = 0.25 (not squared)
    assert s.chamfer_m == pytest.approx(0.25)
    # precision 1/2, recall 1 -> F = 2/3
    assert s.fscore == pytest.approx(2 / 3)


def test_chamfer_identical_and_shifted():
    pts = np.random.default_rng(0).random((500, 3))
    assert shape_scores(pts, pts).chamfer_m == 0.0 and shape_scores(pts, pts).fscore == 1.0
    far = shape_scores(pts, pts + 10.0)
    assert far.fscore == 0.0


def test_spe_and_extents():
    assert shape_proportion_error([1.1, 2.0, 2.7], [1.0, 2.0, 3.0]) == pytest.approx((0.1 + 0 + 0.1) / 3)
    pts = np.array([[0, 0, 0], [1, 2, 3]], float)
    R = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float)  # object x -> camera y
    assert np.allclose(extents_m(pts, None, np.zeros(3)), [1, 2, 3])
    assert np.allclose(extents_m(pts, R, np.zeros(3)), [2, 1, 3])


def test_grid_points():
    g = grid_points(np.array([[0.01, 0.01, 0.01], [0.02, 0.02, 0.02], [-0.9, 0, 0]]), np.zeros(3), 1.0, res=2)
    assert len(g) == 2 and np.allclose(sorted(g[:, 0]), [-0.5, 0.5])


def test_pose_hits():
    h = pose_hits(4.0, 0.03)
    assert h == {"5deg2cm": False, "5deg5cm": True, "10deg5cm": True, "10deg10cm": True}
