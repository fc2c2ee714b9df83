import numpy as np
import pytest

from lvs6d.boxes3d import axis_rotation, build_box
from lvs6d.eval.boxes import iou_3d
from lvs6d.eval.symmetry import rotation_error_deg, symmetric_iou

UNIT = build_box([0, 0, 0], [1, 1, 1])


def test_identical_boxes():
    b = build_box([0.1, -0.2, 1.0], [0.1, 0.2, 0.3], axis_rotation(0.3, 0) @ axis_rotation(0.7, 2))
    assert iou_3d(b, b) == pytest.approx(1.0, abs=1e-9)


def test_half_overlapping_unit_cubes():
    # intersection 0.5, union 1.5
    assert iou_3d(UNIT, build_box([0.5, 0, 0], [1, 1, 1])) == pytest.approx(1 / 3, abs=1e-9)
    assert iou_3d(UNIT, build_box([0, 0, -0.5], [1, 1, 1])) == pytest.approx(1 / 3, abs=1e-9)


def test_cube_rotated_45_about_z():
    # intersection: regular octagon of area 2 (sqrt 2 - 1), height 1 -> IoU = 1 / sqrt 2
    rot = build_box([0, 0, 0], [1, 1, 1], axis_rotation(np.pi / 4, 2))
    inter = 2 * (np.sqrt(2) - 1)
    assert iou_3d(UNIT, rot) == pytest.approx(inter / (2 - inter), abs=1e-9)
    assert iou_3d(UNIT, rot) == pytest.approx(1 / np.sqrt(2), abs=1e-9)


def test_disjoint_and_touching():
    assert iou_3d(UNIT, build_box([3, 0, 0], [1, 1, 1])) == 0.0
    assert iou_3d(UNIT, build_box([1.0, 0, 0], [1, 1, 1])) == pytest.approx(0.0, abs=1e-9)


def test_nested_box_not_reduced_over_wrong_axis():
    # a thin box inside: IoU = its volume / the big one's
    small = build_box([0, 0, 0], [1, 0.5, 0.2])
    assert iou_3d(UNIT, small) == pytest.approx(0.1, abs=1e-9)


def test_symmetric_iou_z_spin():
    # a square-section box spun 30 deg (a sampled spin) about its z axis scores 1 under z symmetry
    gt = build_box([0, 0, 1], [0.1, 0.1, 0.3])
    pred = build_box([0, 0, 1], [0.1, 0.1, 0.3], axis_rotation(np.pi / 6, 2))
    assert iou_3d(pred, gt) < 0.8
    assert symmetric_iou(pred, gt, "z") == pytest.approx(1.0, abs=1e-9)
    assert symmetric_iou(pred, gt, "none") == pytest.approx(iou_3d(pred, gt))


def test_rotation_error():
    R = axis_rotation(np.deg2rad(30), 2)
    assert rotation_error_deg(R, np.eye(3)) == pytest.approx(30)
    assert rotation_error_deg(R, np.eye(3), "z") == pytest.approx(0, abs=1e-6)
    Rx = axis_rotation(np.deg2rad(20), 0)
    assert rotation_error_deg(Rx @ R, np.eye(3), "z") == pytest.approx(20)
    assert rotation_error_deg(Rx, np.eye(3), "sphere") == 0.0


def test_x_symmetry_is_the_egg_axis():
    # The egg generator lies the egg on its side, revolved about the model x: a spin about x is
    # free, a tilt of the x axis is the error; about z it is the other way round.
    from lvs6d.eval.symmetry import build_symmetry_table
    assert build_symmetry_table().kind("egg") == "x"
    spin, tilt = axis_rotation(np.deg2rad(50), 0), axis_rotation(np.deg2rad(20), 2)
    assert rotation_error_deg(spin, np.eye(3), "x") == pytest.approx(0, abs=1e-6)
    assert rotation_error_deg(tilt @ spin, np.eye(3), "x") == pytest.approx(20)
    assert rotation_error_deg(spin, np.eye(3), "z") == pytest.approx(50)
    # an egg-like box with a square section across x, spun 37 deg about x, scores 1 under "x"
    gt = build_box([0, 0, 1], [0.3, 0.1, 0.1])
    pred = build_box([0, 0, 1], [0.3, 0.1, 0.1], axis_rotation(np.deg2rad(37), 0))
    assert iou_3d(pred, gt) < 0.8
    assert symmetric_iou(pred, gt, "x") == pytest.approx(1.0, abs=1e-9)
    assert symmetric_iou(pred, gt, "z") < 0.8
