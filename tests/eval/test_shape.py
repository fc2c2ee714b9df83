import numpy as np
import pytest

from lvs6d.boxes3d import build_box
from lvs6d.eval.occupancy import grid_axis, occupancy_from_box, occupancy_from_points, occupied_vertices_cm
from lvs6d.eval.pose import pose_hits
from lvs6d.eval.shape import extents_m, shape_proportion_error, shape_scores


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


def test_grid_of_points_nearest_vertex_and_placement():
    # res 2: vertices at -1, 0, 1 per axis. (0.01, ...) and (0.02, ...) both snap to the centre
    # vertex, (-0.9, 0, 0) to (-1, 0, 0); (5, 0, 0) is off the grid and dropped.
    occ = occupancy_from_points(np.array([[0.01, 0.01, 0.01], [0.02, 0.02, 0.02], [-0.9, 0, 0], [5, 0, 0]]),
                                np.zeros(3), 1.0, res=2)
    assert occ.sum() == 2 and occ[1, 1, 1] and occ[0, 1, 1]
    # placed with the object's own centre and scale, in centimetres: c + s v
    v = occupied_vertices_cm(occ, np.array([0.0, 0.0, 1.0]), 0.1)
    assert np.allclose(sorted(map(tuple, v)), [(-10.0, 0.0, 100.0), (0.0, 0.0, 100.0)])
    assert np.allclose(grid_axis(32)[[0, 16, 32]], [-1, 0, 1])


def test_grid_of_a_closed_surface_is_solid():
    # a dense sphere of radius 0.6 decodes as the ball: every vertex inside it is occupied,
    # none further out than the shell (the vertices nearest to a sample)
    p = np.random.default_rng(0).normal(size=(20000, 3))
    p = 0.6 * p / np.linalg.norm(p, axis=1, keepdims=True)
    occ = occupancy_from_points(p, np.zeros(3), 1.0, res=32)
    a = grid_axis(32)
    r = np.linalg.norm(np.stack(np.meshgrid(a, a, a, indexing="ij"), -1), axis=-1)
    assert occ[r <= 0.6].all() and not occ[r > 0.6 + np.sqrt(3) / 32].any()
    # a box decodes as the vertices inside it
    b = occupancy_from_box(build_box([0, 0, 0], [1.0, 1.0, 0.5]), np.zeros(3), 1.0, res=4)
    assert b.sum() == 3 * 3 * 1  # |x|, |y| <= 0.5: 3 vertices each; |z| <= 0.25: 1


def test_pose_hits():
    h = pose_hits(4.0, 0.03)
    assert h == {"5deg2cm": False, "5deg5cm": True, "10deg5cm": True, "10deg10cm": True}
