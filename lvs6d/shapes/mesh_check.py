"""The mesh check that decides which inside test a model gets.

The fast inside test (:mod:`lvs6d.shapes.rays`) is exact when the surface is *closed*: every
directed edge ``(a, b)`` of the triangle list is matched by as many reversed edges ``(b, a)``.
Such a surface is a 2-cycle, its winding number is an integer everywhere off the surface, and
it equals the signed count of crossings along any ray. Self-intersections, overlapping shells
and non-manifold edges do not break this, so no (quadratic) self-intersection test is needed.
A surface with a hole, a flipped triangle or a loose flap is *open*: its inside is defined by
the generalised winding number (:mod:`lvs6d.shapes.capped`, :mod:`lvs6d.shapes.winding`).

The test works on vertex indices, so vertices that coincide in space must be merged first
(:func:`lvs6d.shapes.normalise.geometry_only` does it): a scan split at its texture seams is
closed in space but open in the index list.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MeshCheck:
    """What :func:`check_mesh` found.

    Attributes
    ----------
    n_vertices, n_faces : int
        Sizes of the checked arrays.
    closed : bool
        Every directed edge has a reversed twin (the surface is a 2-cycle); the signed ray
        crossing count is then the exact winding number.
    n_open_edges : int
        Directed edges (with multiplicity) that have no reversed twin; 0 iff ``closed``.
    n_degenerate_faces : int
        Faces with a repeated vertex index or zero area (harmless to both inside tests).
    signed_volume : float
        Volume enclosed by the surface, divergence theorem, in the units of the vertices
        cubed; negative for an inside-out closed mesh. Meaningless for an open one.
    """

    n_vertices: int
    n_faces: int
    closed: bool
    n_open_edges: int
    n_degenerate_faces: int
    signed_volume: float


def open_edges(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """The directed edges without a reversed twin, with multiplicity.

    Parameters
    ----------
    faces : (F, 3) int
        Triangle vertex indices, counter-clockwise seen from outside.
    n_vertices : int
        Number of vertices (``faces.max() < n_vertices``).

    Returns
    -------
    (E, 2) int64
        Rows ``(a, b)``: edge a -> b is used more often than b -> a (once per surplus use).
        Empty iff the triangle list is a closed 2-cycle. As the boundary of a 2-chain the rows
        always form closed loops: every vertex starts as many of them as it ends.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    a = f.reshape(-1)                      # edge starts: v0, v1, v2 of each face
    b = f[:, [1, 2, 0]].reshape(-1)        # edge ends:   v1, v2, v0
    keep = a != b                          # an edge (a, a) of a degenerate face is no edge
    a, b = a[keep], b[keep]
    if a.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    n = np.int64(max(int(n_vertices), 1))
    # Multiset difference {(a, b)} - {(b, a)} on integer codes a * n + b.
    code, count = np.unique(a * n + b, return_counts=True)
    rcode, rcount = np.unique(b * n + a, return_counts=True)
    at = np.minimum(np.searchsorted(rcode, code), len(rcode) - 1)
    twins = np.where(rcode[at] == code, rcount[at], 0)
    surplus = np.repeat(code, np.maximum(count - twins, 0))
    return np.stack([surplus // n, surplus % n], axis=1)


def vertex_components(edges: np.ndarray, n_vertices: int) -> np.ndarray:
    """Connected component of each vertex in the undirected graph of some edges.

    Parameters
    ----------
    edges : (E, 2) int
        Vertex index pairs ``(a, b)``; direction and repeats do not matter.
    n_vertices : int
        Number of vertices (``edges.max() < n_vertices``).

    Returns
    -------
    (V,) int
        Component labels 0 .. C-1; a vertex on no edge is a component of its own.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    e = np.asarray(edges)
    graph = coo_matrix((np.ones(len(e), dtype=np.int8), (e[:, 0], e[:, 1])), shape=(n_vertices, n_vertices))
    _, label = connected_components(graph, directed=False)
    return label


def open_edge_count(faces: np.ndarray, n_vertices: int) -> int:
    """Number of rows of :func:`open_edges`: 0 iff the triangle list is closed."""
    return int(len(open_edges(faces, n_vertices)))


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume by the divergence theorem.

    Parameters
    ----------
    vertices : (V, 3) float
        Positions, any unit.
    faces : (F, 3) int
        Triangle vertex indices.

    Returns
    -------
    float
        Sum of signed tetrahedron volumes (origin, v0, v1, v2), unit cubed.
    """
    t = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]  # (F, 3, 3)
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def check_mesh(vertices: np.ndarray, faces: np.ndarray) -> MeshCheck:
    """Check whether a triangle mesh is closed (see the module docstring).

    Parameters
    ----------
    vertices : (V, 3) float
        Positions with coincident vertices already merged, any unit and frame.
    faces : (F, 3) int
        Triangle vertex indices.

    Returns
    -------
    MeshCheck
        The findings; ``closed`` selects the inside test.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3 or v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"expected (V, 3) vertices and (F, 3) faces, got {v.shape} and {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError("faces index vertices out of range")
    t = v[f]
    area2 = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
    n_open = open_edge_count(f, len(v))
    return MeshCheck(
        n_vertices=len(v),
        n_faces=len(f),
        closed=bool(len(f) > 0 and n_open == 0),
        n_open_edges=n_open,
        n_degenerate_faces=int(np.count_nonzero(repeated | (area2 == 0.0))),
        signed_volume=signed_volume(v, f) if len(f) else 0.0,
    )
