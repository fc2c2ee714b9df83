"""The generalised winding number of an open mesh at ray-casting speed: cap, count, subtract.

The winding number is additive over surfaces: ``w(mesh) = w(mesh + caps) - w(caps)`` for any
extra surface ``caps``. Choose caps whose boundary cancels the mesh's boundary: for each loop of
open edges (:func:`lvs6d.shapes.mesh_check.open_edges`), a cone of triangles from the loop's
mean vertex to each of its edges, reversed. Then ``mesh + caps`` is closed, and its (integer)
winding number is exact by signed ray crossings (:mod:`lvs6d.shapes.rays`), while the caps are
small surfaces whose winding number libigl's fast winding number evaluates cheaply (most query
points are far from them: its far-field expansion applies). The sum is the generalised winding
number of the open mesh itself, the robust inside test of Jacobson et al. (2013), up to the
far-field error on the caps only (measured: below 3e-4 on a GSO scan with 1% of its faces
removed, versus the exact sum). On a closed mesh there are no caps and this is the ray test.

Cost: one ray test of ``F + E`` triangles, plus a fast winding number of ``E`` triangles, where
``E`` is the number of open edges. Few, small holes (a scan) cost little over a ray test; one
hole of thousands of edges (an open cylinder) makes long, thin cap triangles, where the fast
winding number degrades towards its exact O(E) per point, yet still beats it on the whole mesh.
"""

from __future__ import annotations

import numpy as np

from lvs6d.shapes.mesh_check import open_edges, vertex_components
from lvs6d.shapes.rays import build_ray_occupancy
from lvs6d.shapes.winding import build_winding_occupancy, has_igl, winding_occupancy


def cone_caps(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cones that close every hole of a mesh.

    Parameters
    ----------
    vertices : (V, 3) float
        Positions, any unit and frame.
    faces : (F, 3) int
        Triangle vertex indices.

    Returns
    -------
    vertices : (V + L, 3) float64
        The input vertices, then one apex per boundary loop (its mean start vertex).
    caps : (E, 3) int64
        One triangle ``(b, a, apex)`` per open edge ``(a, b)``; ``faces`` plus ``caps`` is a
        closed 2-cycle. Empty when the mesh is closed.
    """
    v = np.asarray(vertices, dtype=np.float64)
    e = open_edges(faces, len(v))                                          # (E, 2)
    if len(e) == 0:
        return v, np.zeros((0, 3), dtype=np.int64)
    # Loops = connected components of the open-edge graph; each is balanced (as many edges in
    # as out at every vertex), so a cone over it from any apex has a cancelling boundary.
    label = vertex_components(e, len(v))
    loop = np.unique(label[e[:, 0]], return_inverse=True)[1]             # (E,) 0 .. L-1
    n_loops = int(loop.max()) + 1
    apex = np.zeros((n_loops, 3))
    np.add.at(apex, loop, v[e[:, 0]])
    apex /= np.bincount(loop, minlength=n_loops)[:, None]
    caps = np.stack([e[:, 1], e[:, 0], len(v) + loop], axis=1)
    return np.vstack([v, apex]), caps


class CappedWindingOccupancy:
    """Occupancy of any mesh by its generalised winding number, computed as cap-count-subtract.

    Parameters
    ----------
    vertices : (V, 3) float
        Positions, any unit and frame (queries use the same); float32 inside Embree, so keep
        coordinates of order 1.
    faces : (F, 3) int
        Triangle vertex indices, counter-clockwise seen from outside; open, self-intersecting or
        closed.
    n_threads : int
        Threads for the ray test.
    """

    method = "capped"

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *, n_threads: int = 1) -> None:
        f = np.asarray(faces, dtype=np.int64)
        v_all, caps = cone_caps(vertices, f)
        self.n_caps = len(caps)
        self._closed = build_ray_occupancy(v_all, np.vstack([f, caps]), n_threads=n_threads)
        self._caps = None
        if len(caps):
            # Only the cap triangles and their vertices (the apexes and the loop vertices).
            used, local = np.unique(caps, return_inverse=True)
            self._caps = build_winding_occupancy(v_all[used], local.reshape(-1, 3), exact=not has_igl())

    def winding_numbers(self, points: np.ndarray) -> np.ndarray:
        """Generalised winding numbers.

        Parameters
        ----------
        points : (N, 3) float
            Query points, frame and unit of the vertices.

        Returns
        -------
        (N,) float64
            About 1 inside, 0 outside, 0.5 in the plane of a hole.
        """
        w = self._closed.winding_numbers(points).astype(np.float64)
        if self._caps is not None:
            w -= self._caps.winding_numbers(points)
        return w

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(N,) uint8 occupancy: 1 where ``|w| > 0.5``."""
        return winding_occupancy(self.winding_numbers(points))


def build_capped_occupancy(vertices: np.ndarray, faces: np.ndarray, *, n_threads: int = 1) -> CappedWindingOccupancy:
    """Factory: :class:`CappedWindingOccupancy` (same arguments)."""
    return CappedWindingOccupancy(vertices, faces, n_threads=n_threads)
