"""The mesh check: closed 2-cycles vs open meshes."""

import numpy as np
import trimesh

from lvs6d.shapes.capped import cone_caps
from lvs6d.shapes.mesh_check import check_mesh, open_edge_count, open_edges, signed_volume, vertex_components
from lvs6d.shapes.normalise import geometry_only


def test_primitives_are_closed_with_positive_volume():
    for m in (trimesh.creation.box(), trimesh.creation.icosphere(2),
              trimesh.creation.torus(1.0, 0.3)):
        c = check_mesh(m.vertices, m.faces)
        assert c.closed and c.n_open_edges == 0
        assert np.isclose(c.signed_volume, m.volume)


def test_a_missing_face_opens_the_mesh():
    m = trimesh.creation.icosphere(2)
    c = check_mesh(m.vertices, m.faces[1:])
    assert not c.closed and c.n_open_edges == 3


def test_overlapping_shells_are_still_closed():
    # A self-intersecting soup of two boxes is a 2-cycle: the ray test is exact on it.
    a, b = trimesh.creation.box(), trimesh.creation.box()
    b.apply_translation([0.5, 0.3, 0.2])
    soup = trimesh.util.concatenate([a, b])
    assert check_mesh(soup.vertices, soup.faces).closed


def test_inverted_mesh_is_closed_with_negative_volume():
    m = trimesh.creation.box()
    c = check_mesh(m.vertices, m.faces[:, ::-1])
    assert c.closed and c.signed_volume < 0
    assert np.isclose(signed_volume(m.vertices, m.faces[:, ::-1]), -1.0)


def test_one_flipped_face_is_open():
    m = trimesh.creation.icosphere(1)
    f = m.faces.copy()
    f[0] = f[0, ::-1]
    assert open_edge_count(f, len(m.vertices)) == 6


def test_seam_split_vertices_are_merged_by_geometry_only():
    m = trimesh.creation.box()
    # Split every face's corners into their own vertices (like a UV-seamed export).
    v = m.vertices[m.faces].reshape(-1, 3)
    f = np.arange(len(v)).reshape(-1, 3)
    assert not check_mesh(v, f).closed
    g = geometry_only(v, f)
    assert len(g.vertices) == 8 and check_mesh(g.vertices, g.faces).closed
    assert v.shape == (36, 3)  # input untouched


def test_open_edges_are_the_boundary_and_cones_close_it():
    m = trimesh.creation.icosphere(2)
    rng = np.random.default_rng(0)
    f = m.faces[rng.random(len(m.faces)) > 0.1]
    e = open_edges(f, len(m.vertices))
    assert len(e) == check_mesh(m.vertices, f).n_open_edges > 0
    # Balanced: every vertex starts as many open edges as it ends (a 1-cycle).
    assert np.array_equal(np.bincount(e[:, 0], minlength=len(m.vertices)),
                          np.bincount(e[:, 1], minlength=len(m.vertices)))
    v2, caps = cone_caps(m.vertices, f)
    assert len(caps) == len(e) and len(v2) > len(m.vertices)
    assert check_mesh(v2, np.vstack([f, caps])).closed
    v3, none = cone_caps(m.vertices, m.faces)
    assert len(none) == 0 and len(v3) == len(m.vertices)


def test_vertex_components_split_disjoint_pieces_and_isolated_vertices():
    # Two triangles (0, 1, 2) and (3, 4, 5) as directed edges, vertex 6 on no edge.
    edges = np.array([[0, 1], [1, 2], [4, 3], [5, 4]])
    label = vertex_components(edges, 7)
    assert label.shape == (7,)
    assert len(set(label[[0, 1, 2]])) == 1 and len(set(label[[3, 4, 5]])) == 1
    assert len({label[0], label[3], label[6]}) == 3
