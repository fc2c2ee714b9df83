"""Above-table components, upright boxes and hulls (lvs6d.table_clusters) on synthetic points."""

from __future__ import annotations

import numpy as np
import pytest

from lvs6d.table_clusters import hull_mesh_world, upright_box, voxel_clusters


def test_upright_box_recovers_a_rotated_box():
    rng = np.random.default_rng(0)
    a = np.deg2rad(30.0)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    local = rng.uniform([-0.05, -0.02, 0.0], [0.05, 0.02, 0.1], (5000, 3))
    local[:4, :2] = [[-0.05, -0.02], [0.05, 0.02], [-0.05, 0.02], [0.05, -0.02]]  # the corners
    pts = local @ R.T + [0.1, -0.2, 0.0]
    box = upright_box(pts)
    assert sorted(box.size_m[:2]) == pytest.approx([0.04, 0.1], abs=1e-3)  # metres (mm-rounded rect)
    assert box.size_m[2] == pytest.approx(local[:, 2].max(), abs=1e-9)
    np.testing.assert_allclose(box.center_world_m[:2], [0.1, -0.2], atol=1e-3)  # metres
    np.testing.assert_allclose(box.R_world_from_box.T @ box.R_world_from_box, np.eye(3), atol=1e-9)
    assert np.linalg.det(box.R_world_from_box) == pytest.approx(1.0)


def test_voxel_clusters_separate_blobs():
    rng = np.random.default_rng(1)
    a = rng.normal([0, 0, 0.05], 0.01, (500, 3))
    b = rng.normal([0.2, 0, 0.05], 0.01, (300, 3))
    stray = np.array([[0.1, 0.1, 0.2]])
    pts = np.concatenate([a, b, stray])
    cl = voxel_clusters(pts, np.zeros((len(pts), 2), np.int64), voxel_m=0.01, min_points=50, min_voxel_points=1)
    assert len(cl) == 2
    assert len(cl[0].points_world_m) > len(cl[1].points_world_m)
    np.testing.assert_allclose(cl[0].points_world_m.mean(axis=0), [0, 0, 0.05], atol=3e-3)


def test_hull_reaches_the_table():
    rng = np.random.default_rng(2)
    pts = rng.uniform([0.0, 0.0, 0.03], [0.05, 0.04, 0.08], (2000, 3))  # the visible top of a box
    hull = hull_mesh_world(pts)
    assert hull.is_watertight
    lo, hi = hull.bounds
    assert lo[2] == pytest.approx(0.0) and hi[2] == pytest.approx(pts[:, 2].max())
    np.testing.assert_allclose(lo[:2], pts[:, :2].min(axis=0))


def test_points_on_one_line_give_a_box_of_positive_extents():
    # a streak of matches down one image column: every point on one vertical plane through a line
    t = np.linspace(0.0, 1.0, 200)
    pts = np.stack([0.1 + 0.3 * t, 0.2 + 0.1 * t, 0.01 + 0.05 * t[::-1]], axis=1)
    box = upright_box(pts)
    assert np.all(box.size_m >= 1e-3)
    assert box.size_m.max() == pytest.approx(np.hypot(0.3, 0.1), rel=1e-3)
