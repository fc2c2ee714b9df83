"""The samplers: where their points land and how they are distributed."""

import numpy as np
import trimesh

from lvs6d.shapes.sampling import perturb, sample_rotation, sample_surface, sample_unit_ball


def test_surface_points_lie_on_the_surface_with_their_face_normals():
    m = trimesh.creation.icosphere(2)
    s = sample_surface(m.vertices, m.faces, 5000, np.random.default_rng(0))
    assert s.points.shape == (5000, 3) and s.normals.shape == (5000, 3)
    # Each point is in the plane of its face, and inside the face (barycentric >= 0).
    n = m.face_normals[s.face_index]
    off = np.einsum("ij,ij->i", n, m.vertices[m.faces[s.face_index, 0]])
    assert np.abs(np.einsum("ij,ij->i", n, s.points) - off).max() < 1e-12
    assert np.allclose(s.normals, n)
    bary = trimesh.triangles.points_to_barycentric(m.triangles[s.face_index], s.points)
    assert bary.min() > -1e-9


def test_surface_points_are_uniform_by_area():
    # A box with one long side: face hits must follow face areas (chi-square test).
    m = trimesh.creation.box(extents=(4.0, 1.0, 0.5))
    n = 200_000
    s = sample_surface(m.vertices, m.faces, n, np.random.default_rng(1))
    counts = np.bincount(s.face_index, minlength=len(m.faces))
    expected = n * m.area_faces / m.area
    chi2 = np.sum((counts - expected) ** 2 / expected)
    assert chi2 < 40.0, chi2           # 11 dof: p < 1e-4 for a correct sampler
    # Within a face, the mean point is the centroid.
    f = 0
    assert np.allclose(s.points[s.face_index == f].mean(0), m.triangles_center[f], atol=0.02)


def test_zero_area_faces_are_never_drawn():
    m = trimesh.creation.box()
    v = np.vstack([m.vertices, [[5.0, 5.0, 5.0]]])
    f = np.vstack([m.faces, [[8, 8, 8]]])
    s = sample_surface(v, f, 10_000, np.random.default_rng(2))
    assert not np.any(s.face_index == 12)


def test_unit_ball_is_uniform():
    p = sample_unit_ball(200_000, np.random.default_rng(3))
    r = np.linalg.norm(p, axis=1)
    assert r.max() < 1.0
    # P(r < t) = t^3 for a uniform ball; and no direction is preferred.
    for t in (0.3, 0.5, 0.8):
        assert abs(np.mean(r < t) - t ** 3) < 5e-3
    assert np.abs(p.mean(0)).max() < 5e-3


def test_perturb_has_the_asked_sigma():
    p = np.zeros((100_000, 3))
    q = perturb(p, 0.05, np.random.default_rng(4))
    assert abs(q.std() - 0.05) < 1e-3 and np.all(p == 0)


def test_rotations_are_proper_and_uniform():
    rng = np.random.default_rng(5)
    Rs = np.stack([sample_rotation(rng) for _ in range(20_000)])
    assert np.allclose(Rs @ Rs.transpose(0, 2, 1), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(Rs), 1.0)
    # Haar measure: E[R] = 0, and the rotation angle has density (1 - cos a) / pi.
    assert np.abs(Rs.mean(0)).max() < 0.02
    angle = np.arccos(np.clip((np.trace(Rs, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert abs(np.mean(angle < np.pi / 2) - (np.pi / 2 - 1) / np.pi) < 0.01


def test_same_generator_state_same_samples():
    m = trimesh.creation.torus(1.0, 0.3)
    a = sample_surface(m.vertices, m.faces, 100, np.random.default_rng(7)).points
    b = sample_surface(m.vertices, m.faces, 100, np.random.default_rng(7)).points
    assert np.array_equal(a, b)


def test_by_face_order_has_the_same_distribution():
    m = trimesh.creation.box(extents=(4.0, 1.0, 0.5))
    s = sample_surface(m.vertices, m.faces, 100_000, np.random.default_rng(8), by_face=True)
    assert np.all(np.diff(s.face_index) >= 0)
    expected = 100_000 * m.area_faces / m.area
    counts = np.bincount(s.face_index, minlength=len(m.faces))
    assert np.sum((counts - expected) ** 2 / expected) < 40.0
