"""``sample_shape``: the contract's arrays, normalisation and labels."""

import numpy as np
import pytest
import trimesh

from lvs6d.shapes.generate import prepare_shape, sample_shape

pytest.importorskip("open3d")
pytest.importorskip("igl")

SMALL = dict(n_surface=2048, n_uniform=20_000, n_near_per_level=10_000)


def _sphere_m(radius_m=0.04, centre=(0.0, 0.0, 0.0)):
    m = trimesh.creation.icosphere(4, radius=radius_m)
    m.apply_translation(centre)
    return m


def test_arrays_follow_the_contract():
    s = sample_shape(_sphere_m(), np.random.default_rng(0), **SMALL)
    assert s.surface_points.shape == (2048, 3) and s.surface_points.dtype == np.float32
    assert s.surface_normals.shape == (2048, 3) and s.surface_normals.dtype == np.float32
    assert s.query_points.shape == (40_000, 3) and s.query_points.dtype == np.float32
    assert s.occupancy.shape == (40_000,) and s.occupancy.dtype == np.uint8
    assert s.n_uniform == 20_000
    assert np.isclose(s.radius_mm, 40.0)
    assert np.allclose(np.linalg.norm(s.surface_normals, axis=1), 1.0, atol=1e-6)
    assert np.linalg.norm(s.query_points[s.uniform_slice], axis=1).max() < 1.0
    assert np.linalg.norm(s.surface_points, axis=1).max() <= 1.0 + 1e-6


def test_sphere_normalisation_centres_at_the_aabb_and_divides_by_the_radius():
    # An off-centre box: centre = AABB centre, radius = half the diagonal.
    m = trimesh.creation.box(extents=(0.06, 0.04, 0.02))
    m.apply_translation([0.3, -0.1, 0.05])
    s = sample_shape(m, np.random.default_rng(1), **SMALL)
    assert np.isclose(s.radius_mm, 1000 * 0.5 * np.linalg.norm([0.06, 0.04, 0.02]))
    half = np.array([0.06, 0.04, 0.02]) / 2 / (s.radius_mm / 1000)
    assert np.allclose(np.abs(s.surface_points).max(0), half, atol=1e-3)
    assert np.allclose(s.surface_points.min(0), -s.surface_points.max(0), atol=2e-3)
    # Labels: inside the normalised box.
    q = s.query_points.astype(np.float64)
    truth = np.all(np.abs(q) < half, axis=1)
    away = np.min(np.abs(np.abs(q) - half), axis=1) > 1e-4
    assert np.array_equal(s.occupancy[away].astype(bool), truth[away])


def test_samples_do_not_depend_on_placement_or_unit_scale():
    a = sample_shape(_sphere_m(0.04), np.random.default_rng(2), **SMALL)
    b = sample_shape(_sphere_m(0.08, centre=(1.0, 2.0, 3.0)), np.random.default_rng(2), **SMALL)
    assert np.allclose(a.query_points, b.query_points, atol=1e-6)
    assert np.allclose(a.surface_points, b.surface_points, atol=1e-6)
    assert np.mean(a.occupancy == b.occupancy) > 0.9999
    assert np.isclose(b.radius_mm, 2 * a.radius_mm)


def test_normals_point_outward_even_on_an_inside_out_mesh():
    m = _sphere_m()
    inv = trimesh.Trimesh(m.vertices, m.faces[:, ::-1], process=False)
    for mesh in (m, inv):
        s = sample_shape(mesh, np.random.default_rng(3), **SMALL)
        radial = np.einsum("ij,ij->i", s.surface_normals, s.surface_points)
        assert radial.min() > 0.99
        assert s.occupancy[s.uniform_slice].mean() > 0.99   # the ball is (nearly) all inside


def test_normals_agree_with_the_labels_on_a_torus():
    m = trimesh.creation.torus(0.04, 0.015, major_sections=96, minor_sections=48)
    shape = prepare_shape(m)
    s = sample_shape(m, np.random.default_rng(4), **SMALL)
    p, n = s.surface_points.astype(np.float64), s.surface_normals.astype(np.float64)
    assert shape.field(p + 1e-3 * n).sum() == 0
    assert shape.field(p - 1e-3 * n).all()


def test_near_surface_levels_straddle_the_surface():
    s = sample_shape(_sphere_m(), np.random.default_rng(5), **SMALL)
    near = s.query_points[s.near_slice].astype(np.float64)
    r = np.linalg.norm(near, axis=1)
    fine, coarse = r[:10_000] - 1.0, r[10_000:] - 1.0
    assert abs(np.std(fine) - 0.005) < 5e-4 and abs(np.std(coarse) - 0.05) < 5e-3
    assert 0.4 < s.occupancy[s.near_slice].mean() < 0.6


def test_the_input_mesh_is_not_modified():
    m = _sphere_m(centre=(0.1, 0.0, 0.0))
    v, f = m.vertices.copy(), m.faces.copy()
    sample_shape(m, np.random.default_rng(6), **SMALL)
    assert np.array_equal(m.vertices, v) and np.array_equal(m.faces, f)


def test_same_rng_same_samples_and_contract_floor():
    a = sample_shape(_sphere_m(), np.random.default_rng(7), **SMALL)
    b = sample_shape(_sphere_m(), np.random.default_rng(7), **SMALL)
    assert np.array_equal(a.query_points, b.query_points) and np.array_equal(a.occupancy, b.occupancy)
    with pytest.raises(ValueError, match="2048"):
        sample_shape(_sphere_m(), np.random.default_rng(0), n_surface=100)
