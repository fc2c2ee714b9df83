"""Oriented 3D boxes (lvs6d.boxes3d): construction, corners, spins, the tightest box around points
and the axes of the smallest one."""

import numpy as np
import pytest

from lvs6d.boxes3d import axis_rotation, box_from_points, build_box, min_volume_box_axes
from lvs6d.eval.boxes import iou_3d


def test_build_box_takes_lists_and_a_row_major_rotation():
    R = axis_rotation(0.5, 1)
    b = build_box([0, 0, 1], [0.2, 0.1, 0.4], tuple(R.ravel()))
    assert np.array_equal(b.R_cam_from_box, R) and b.center_m.shape == (3,)
    assert b.volume_m3 == pytest.approx(0.008)
    assert np.array_equal(build_box([0, 0, 0], [1, 1, 1]).R_cam_from_box, np.eye(3))


def test_corners_and_spin_about_own_axis():
    b = build_box([1.0, 2.0, 3.0], [2.0, 4.0, 6.0])
    c = b.corners()
    assert c.shape == (8, 3)
    assert np.allclose(c.min(axis=0), [0, 0, 0]) and np.allclose(c.max(axis=0), [2, 4, 6])
    spun = b.rotated_about_own_axis(np.pi / 2, 2)      # a quarter turn about z swaps the x, y extents
    assert np.allclose(np.ptp(spun.corners(), axis=0), [4, 2, 6])
    assert np.allclose(axis_rotation(np.pi / 2, 0) @ [0, 1, 0], [0, 0, 1])


def test_box_from_points_aabb():
    pts = np.array([[0, 0, 0], [1, 2, 3], [0.5, 0.5, 0.5]], float)
    b = box_from_points(pts)
    assert np.allclose(b.center_m, [0.5, 1, 1.5]) and np.allclose(b.size_m, [1, 2, 3])


def test_min_volume_box_axes_recover_a_turned_box():
    rng = np.random.default_rng(0)
    R = axis_rotation(0.4, 0) @ axis_rotation(1.1, 2)
    pts = (rng.uniform(-1, 1, (500, 3)) * [0.2, 0.05, 0.02]) @ R.T + [0.1, 0, 1]
    Rb = min_volume_box_axes(pts)
    assert np.allclose(Rb @ Rb.T, np.eye(3)) and np.linalg.det(Rb) == pytest.approx(1.0)
    tight, aabb = box_from_points(pts, Rb), box_from_points(pts)
    truth = build_box([0.1, 0, 1], [0.4, 0.1, 0.04], R)
    assert np.prod(tight.size_m) < 0.5 * np.prod(aabb.size_m)
    assert iou_3d(tight, truth) > 0.9 > iou_3d(aabb, truth)
    assert np.array_equal(min_volume_box_axes(pts[:3]), np.eye(3))       # too few points: camera axes


@pytest.mark.parametrize("shape", ["box", "cylinder", "capsule", "ellipsoid"])
def test_min_volume_box_axes_as_small_as_trimesh_finds(shape):
    """The vectorised coarse-to-fine search finds a box within 2 % of the volume trimesh's
    per-plane exact search finds, for turned solids of several kinds (their surface points)."""
    import trimesh

    rng = np.random.default_rng(3)
    mesh = {"box": lambda: trimesh.creation.box([0.3, 0.12, 0.05]),
            "cylinder": lambda: trimesh.creation.cylinder(0.04, 0.2, sections=48),
            "capsule": lambda: trimesh.creation.capsule(0.15, 0.03),
            "ellipsoid": lambda: trimesh.creation.icosphere(3).apply_scale([0.1, 0.06, 0.03])}[shape]()
    R = axis_rotation(0.7, 0) @ axis_rotation(-0.3, 1) @ axis_rotation(1.9, 2)
    pts = trimesh.sample.sample_surface(mesh, 3000, seed=int(rng.integers(1 << 30)))[0] @ R.T + [0.2, -0.1, 0.9]
    ours = box_from_points(pts, min_volume_box_axes(pts)).volume_m3
    to_box, extents = trimesh.bounds.oriented_bounds(pts)
    assert ours <= 1.02 * float(np.prod(extents))
    assert ours >= 0.98 * float(np.prod(extents))       # a box around every point cannot be much smaller
