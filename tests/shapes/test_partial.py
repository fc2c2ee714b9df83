"""lvs6d.shapes.partial: a simulated view sees the side facing its camera; the completion frame's
error stays within its bounds; the completion queries' labels are the shape's."""

from __future__ import annotations

import numpy as np

from lvs6d.shapes.partial import PartialViewParams, completion_frame, completion_queries, visible_points

NOISELESS = PartialViewParams(depth_sigma=(0.0, 0.0), lateral_sigma=0.0, outlier_fraction=0.0, table_fraction=0.0,
                              halo_fraction=0.0)


def _sphere(n, rng):
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d, d.copy()


def test_a_sphere_shows_its_near_cap_to_a_camera_on_the_minus_z_side():
    rng = np.random.default_rng(0)
    pts, nrm = _sphere(4000, rng)
    for seed in range(5):
        vis = visible_points(pts, nrm, np.random.default_rng(seed), NOISELESS)
        # every returned point is a surface point, on the camera's side (the camera is within
        # 35 degrees of -z): none is on the far cap
        assert np.allclose(np.linalg.norm(vis, axis=1), 1.0)
        assert vis[:, 2].max() < np.sin(np.radians(35.0)) + 1e-9
        # a camera 5-25 radii away sees 40-50 % of a sphere
        assert 0.3 * len(pts) < len(vis) < 0.5 * len(pts)


def test_a_hidden_face_is_removed_even_when_it_faces_the_camera():
    # two parallel squares facing -z, the far one behind the near one: only the near one is seen
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.5, 0.5, (2000, 2))
    near = np.c_[xy[:1000], np.full(1000, -0.5)]
    far = np.c_[0.3 * xy[1000:], np.full(1000, 0.5)]
    nrm = np.tile([0.0, 0.0, -1.0], (2000, 1))
    vis = visible_points(np.vstack([near, far]), nrm, rng, NOISELESS)
    assert np.mean(vis[:, 2] < 0) > 0.97


def test_strays_are_a_silhouette_halo_and_a_table_under_the_object():
    rng = np.random.default_rng(4)
    pts, nrm = _sphere(4000, rng)
    halo_only = PartialViewParams(depth_sigma=(0.0, 0.0), lateral_sigma=0.0, outlier_fraction=0.0, table_fraction=0.0,
                                  halo_fraction=0.15)
    n_clean = len(visible_points(pts, nrm, np.random.default_rng(9), NOISELESS))
    vis = visible_points(pts, nrm, np.random.default_rng(9), halo_only)
    r = np.linalg.norm(vis, axis=1)
    halo = vis[r > 1.0 + 1e-9]
    assert len(vis) > n_clean and len(halo) == len(vis) - n_clean
    assert r.max() <= 1.0 + halo_only.halo_width + 1e-9     # moved across the rays by at most halo_width
    table_only = PartialViewParams(depth_sigma=(0.0, 0.0), lateral_sigma=0.0, outlier_fraction=0.0, table_fraction=0.2,
                                   halo_fraction=0.0)
    for seed in range(20):
        vis = visible_points(pts, nrm, np.random.default_rng(seed), table_only)
        extra = vis[np.abs(np.linalg.norm(vis, axis=1) - 1.0) > 1e-9]
        if len(extra) < 10:
            continue            # this view drew no table
        # the strays lie in a slab: their smallest principal axis is the plane's normal
        c = extra - extra.mean(axis=0)
        s = np.linalg.svd(c, compute_uv=False)
        assert s[2] < 0.25 * s[1]
        assert np.linalg.norm(extra, axis=1).max() < 1.1
        break
    else:
        raise AssertionError("no view drew a table")


def test_noise_and_outliers_are_bounded():
    rng = np.random.default_rng(2)
    pts, nrm = _sphere(3000, rng)
    vis = visible_points(pts, nrm, rng)
    r = np.linalg.norm(vis, axis=1)
    assert np.median(np.abs(r - 1.0)) < 0.05
    assert r.max() < 1.3


def test_the_frame_contains_the_object_and_its_queries_carry_its_labels():
    rng = np.random.default_rng(3)
    p = PartialViewParams()
    for _ in range(50):
        centre, radius = completion_frame(rng, 1.3, p)
        assert np.linalg.norm(centre) <= p.max_centre_error + 1e-12
        assert 1.3 * p.radius_factor[0] - 1e-9 <= radius <= 1.3 * p.radius_factor[1] + 1e-9
    # the shape: a ball of radius 0.5 at the object's centre; stored queries uniform in the unit ball
    d = rng.normal(size=(20000, 3))
    uni = d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0, 1, (20000, 1)) ** (1 / 3)
    occ = (np.linalg.norm(uni, axis=1) < 0.5).astype(np.uint8)
    centre, radius = np.array([0.1, -0.05, 0.0]), 1.4
    q, lab = completion_queries(uni, occ, 5000, centre, radius, rng)
    assert q.shape == (5000, 3) and lab.shape == (5000,)
    assert np.linalg.norm(q, axis=1).max() <= 1.0 + 1e-9
    truth = np.linalg.norm(q * radius + centre, axis=1) < 0.5
    assert np.array_equal(lab.astype(bool), truth)
    # uniform in the frame's ball: the ball of radius 0.5 / 1.4 takes its share of the volume
    assert abs(lab.mean() - (0.5 / 1.4) ** 3) < 0.01
