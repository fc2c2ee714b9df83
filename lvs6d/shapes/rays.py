"""The fast inside test for closed meshes: signed ray crossings on Open3D's Embree scenes.

For a closed surface (a 2-cycle, see :mod:`lvs6d.shapes.mesh_check`) the winding number of a
point equals the number of times a ray from it leaves through a triangle facing along the
ray, minus the times it enters through one facing against it. We count the two separately
with :meth:`open3d.t.geometry.RaycastingScene.count_intersections` on two scenes, one holding
the triangles that face along the ray direction and one the others, and subtract. This is
exact on self-intersecting and overlapping closed shells, where the plain parity of
``compute_occupancy`` calls a point inside two shells "outside", and it costs about the same
(two half-size scenes). Open3D counts a ray through a shared edge once: it drops a hit of the
same geometry at the same distance as the hit before. That rule would also drop one of two
*coincident* faces, so each connected component goes in as its own geometry (overlapping
shells with a common face plane; up to :data:`MAX_GEOMETRIES`, then shared round-robin), and
the second, third, ... copy of a duplicated triangle goes into a geometry of its own (a
duplicated or flipped scan triangle, and the caps of :mod:`lvs6d.shapes.capped` over it).
Measured on 8M grid points of a box and 400k near-surface points of a sphere, the only
disagreement with the analytic answer was one point 1e-8 from the surface (float32 round-off).
:func:`lvs6d.shapes.occupancy.build_occupancy` still cross-checks the rays against the winding
number on a few thousand points and falls back to it if they disagree.
"""

from __future__ import annotations

import numpy as np

from lvs6d.optional import is_available, optional_import
from lvs6d.shapes.mesh_check import vertex_components

# One fixed, "generic" ray direction (unit; no simple ratio between components, so no
# alignment with axis-aligned faces or grid diagonals). Fixed keeps results deterministic.
RAY_DIRECTION = np.array([0.4472136, 0.7236068, 0.5257311]) / np.linalg.norm(
    [0.4472136, 0.7236068, 0.5257311])

# Connected components beyond this many share geometries (round-robin); see the docstring.
MAX_GEOMETRIES = 64
# Copies of one triangle beyond this many share a geometry (the cross-check catches those).
MAX_COPIES = 8

# Query points are sent in chunks of this many (24 bytes of float32 rays per point).
CHUNK_POINTS = 1 << 20


def _open3d():
    return optional_import("open3d", purpose="the 'rays' occupancy method", package="Open3D",
                           pip="open3d-cpu==0.20.0 (on Debian also: apt-get install libusb-1.0-0)",
                           alternative="or use method='winding'")


def has_open3d() -> bool:
    """Whether Open3D is installed (without importing it)."""
    return is_available("open3d")


def face_components(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Connected component of each face (faces linked through shared vertices).

    Parameters
    ----------
    faces : (F, 3) int
        Triangle vertex indices.
    n_vertices : int
        Number of vertices.

    Returns
    -------
    (F,) int64
        Component labels 0 .. C-1.
    """
    f = np.asarray(faces, dtype=np.int64)
    # Two edges per face connect all three of its vertices.
    label = vertex_components(np.concatenate([f[:, [0, 1]], f[:, [1, 2]]]), n_vertices)
    return label[f[:, 0]].astype(np.int64)


def duplicate_rank(faces: np.ndarray) -> np.ndarray:
    """Which copy of its triangle each face is (faces with the same vertex set are copies).

    Parameters
    ----------
    faces : (F, 3) int
        Triangle vertex indices.

    Returns
    -------
    (F,) int64
        0 for the first occurrence of a vertex set, 1 for the second, and so on.
    """
    key = np.sort(np.asarray(faces, dtype=np.int64), axis=1)
    n = int(key.max()) + 1 if key.size else 1
    if n <= 2_000_000:
        # One int64 code per vertex set (n^3 < 2^63): a 1-D unique is ~10x faster than axis=0.
        _, inverse = np.unique((key[:, 0] * n + key[:, 1]) * n + key[:, 2], return_inverse=True)
    else:
        _, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    sorted_ids = inverse[order]
    first = np.r_[0, np.flatnonzero(np.diff(sorted_ids)) + 1]         # start of each run
    run_start = np.repeat(first, np.diff(np.r_[first, len(order)]))
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order)) - run_start
    return rank


class RayCrossingOccupancy:
    """Winding numbers and occupancy of a closed mesh by signed ray crossings.

    Parameters
    ----------
    vertices : (V, 3) float
        Positions, any unit and frame (queries must use the same); float32 inside Embree, so
        keep coordinates of order 1 (the spherical voxel space is).
    faces : (F, 3) int
        Triangle vertex indices, counter-clockwise seen from outside. The mesh should be closed;
        on an open one the answer depends on the ray direction (use the winding-number method).
    n_threads : int
        Embree threads per query; 1 by default (parallelism is over models, one per process).
    """

    method = "rays"

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *, n_threads: int = 1) -> None:
        o3d = _open3d()
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces, dtype=np.int64)
        # Facing of each triangle along the ray: sign of (unnormalised normal . direction).
        t = v[f]                                                        # (F, 3, 3)
        facing = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) @ RAY_DIRECTION  # (F,)
        # Geometry of each face: its component (round-robin), and apart for each extra copy.
        copy = np.minimum(duplicate_rank(f), MAX_COPIES - 1)                       # (F,)
        group = face_components(f, len(v)) % MAX_GEOMETRIES + MAX_GEOMETRIES * copy
        v32 = o3d.core.Tensor(np.ascontiguousarray(v, dtype=np.float32))
        self._scenes = []
        for side in (facing > 0.0, facing < 0.0):   # degenerate (facing == 0) faces: neither
            scene = o3d.t.geometry.RaycastingScene()
            for g in np.unique(group[side]):
                sel = side & (group == g)
                scene.add_triangles(v32, o3d.core.Tensor(np.ascontiguousarray(f[sel], dtype=np.uint32)))
            self._scenes.append(scene)
        self._n_threads = int(n_threads)
        self._o3d = o3d

    def winding_numbers(self, points: np.ndarray) -> np.ndarray:
        """Integer winding numbers.

        Parameters
        ----------
        points : (N, 3) float
            Query points, frame and unit of the vertices.

        Returns
        -------
        (N,) int32
            Leaving minus entering crossings of the ray from each point: 1 inside a correctly
            oriented closed solid, 0 outside, 2 inside two overlapping shells, -1 inside an
            inside-out one.
        """
        p = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        out = np.empty(len(p), dtype=np.int32)
        d = np.broadcast_to(RAY_DIRECTION.astype(np.float32), (min(len(p), CHUNK_POINTS), 3))
        for s in range(0, len(p), CHUNK_POINTS):
            q = p[s:s + CHUNK_POINTS]
            rays = self._o3d.core.Tensor(np.concatenate([q, d[:len(q)]], axis=1))  # (n, 6)
            n_leave = self._scenes[0].count_intersections(rays, nthreads=self._n_threads).numpy()
            n_enter = self._scenes[1].count_intersections(rays, nthreads=self._n_threads).numpy()
            out[s:s + len(q)] = n_leave.astype(np.int32) - n_enter.astype(np.int32)
        return out

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Occupancy by the non-zero rule.

        Parameters
        ----------
        points : (N, 3) float
            Query points, frame and unit of the vertices.

        Returns
        -------
        (N,) uint8
            1 where the winding number is non-zero (inside), else 0.
        """
        return (self.winding_numbers(points) != 0).astype(np.uint8)


def build_ray_occupancy(vertices: np.ndarray, faces: np.ndarray, *, n_threads: int = 1) -> RayCrossingOccupancy:
    """Factory: :class:`RayCrossingOccupancy` of a closed mesh (same arguments)."""
    return RayCrossingOccupancy(vertices, faces, n_threads=n_threads)
