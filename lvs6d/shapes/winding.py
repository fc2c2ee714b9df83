"""The robust inside test for open meshes: generalised winding numbers.

The generalised winding number (Jacobson et al. 2013) of a point is the signed solid angle the
surface subtends there, over 4 pi. It is 1 inside and 0 outside a closed surface and degrades
gracefully on holes, cracks and loose flaps (about 0.5 in the plane of a hole), so thresholding
it at 0.5 labels scans with holes correctly away from the holes. Two evaluations:

- :class:`FastWindingOccupancy`: libigl's Barnes-Hut ``fast_winding_number`` (Barill et al.
  2018): exact near-field, dipole far-field, O(log F) per point.
- :class:`ExactWindingOccupancy`: the exact sum over all triangles (van Oosterom and
  Strackee's solid angle), O(F) per point in NumPy. The reference the tests and the docs
  measure the others against; too slow for production beyond a few thousand faces.
"""

from __future__ import annotations

import numpy as np

from lvs6d.optional import is_available, optional_import

# Threshold on |w|: the non-zero rule of the ray test, made continuous.
WINDING_THRESHOLD = 0.5

# The exact sum works on (points x faces) blocks of at most this many elements (8 MB per
# temporary; larger blocks are slower, not faster, as they leave the cache).
EXACT_BLOCK_ELEMENTS = 1 << 20


def _igl():
    return optional_import("igl", purpose="the 'winding' occupancy method", package="libigl",
                           pip="libigl==2.6.3", alternative="or use method='exact' on small meshes")


def has_igl() -> bool:
    """Whether libigl is installed (without importing it)."""
    return is_available("igl")


def winding_occupancy(winding: np.ndarray) -> np.ndarray:
    """Occupancy from generalised winding numbers.

    Parameters
    ----------
    winding : (N,) float
        Winding numbers, e.g. from any field's ``winding_numbers``.

    Returns
    -------
    (N,) uint8
        1 where ``|w| > WINDING_THRESHOLD`` (inside, either orientation), else 0.
    """
    return (np.abs(winding) > WINDING_THRESHOLD).astype(np.uint8)


def exact_winding_numbers(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Exact generalised winding numbers, summed over every triangle.

    Parameters
    ----------
    vertices : (V, 3) float
        Positions, any unit and frame.
    faces : (F, 3) int
        Triangle vertex indices, counter-clockwise seen from outside.
    points : (N, 3) float
        Query points, unit and frame of the vertices.

    Returns
    -------
    (N,) float64
        Winding numbers (1 inside a closed, outward-oriented surface, 0 outside).
    """
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]  # (F, 3, 3)
    # Nine (F,) coordinate rows: plain arithmetic on (n, F) blocks is ~5x faster than
    # einsum / cross on (n, F, 3) ones.
    t = [np.ascontiguousarray(tri[:, k, j]) for k in range(3) for j in range(3)]
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(p), dtype=np.float64)
    block = max(1, EXACT_BLOCK_ELEMENTS // max(len(tri), 1))
    for s in range(0, len(p), block):
        qx, qy, qz = (p[s:s + block, j:j + 1] for j in range(3))            # (n, 1) each
        ax, ay, az = t[0] - qx, t[1] - qy, t[2] - qz                        # (n, F) each
        bx, by, bz = t[3] - qx, t[4] - qy, t[5] - qz
        cx, cy, cz = t[6] - qx, t[7] - qy, t[8] - qz
        la = np.sqrt(ax * ax + ay * ay + az * az)
        lb = np.sqrt(bx * bx + by * by + bz * bz)
        lc = np.sqrt(cx * cx + cy * cy + cz * cz)
        det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
        den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
               + (bx * cx + by * cy + bz * cz) * la + (cx * ax + cy * ay + cz * az) * lb)
        # tan(omega / 2) = det / den (van Oosterom and Strackee 1983); atan2 keeps the branch.
        out[s:s + block] = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return out


class FastWindingOccupancy:
    """Occupancy by libigl's fast generalised winding number.

    Parameters
    ----------
    vertices : (V, 3) float
        Positions, any unit and frame (queries must use the same).
    faces : (F, 3) int
        Triangle vertex indices; any triangle soup (holes, self-intersections).

    Notes
    -----
    libigl threads its loop with ``IGL_NUM_THREADS`` (read once, at its first parallel call);
    the process pool of :mod:`lvs6d.shapes.dataset_shapes` sets it to 1 per worker.
    """

    method = "winding"

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self._igl = _igl()
        self._v = np.ascontiguousarray(vertices, dtype=np.float64)
        self._f = np.ascontiguousarray(faces, dtype=np.int64)

    def winding_numbers(self, points: np.ndarray) -> np.ndarray:
        """Approximate generalised winding numbers.

        Parameters
        ----------
        points : (N, 3) float
            Query points, frame and unit of the vertices.

        Returns
        -------
        (N,) float64
        """
        q = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        if len(q) == 0:
            return np.zeros(0, dtype=np.float64)
        return np.asarray(self._igl.fast_winding_number(self._v, self._f, q), dtype=np.float64)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(N,) uint8 occupancy: 1 where ``|w| > 0.5``; see :meth:`winding_numbers`."""
        return winding_occupancy(self.winding_numbers(points))


class ExactWindingOccupancy:
    """Occupancy by the exact generalised winding number (slow; reference and fallback).

    Parameters
    ----------
    vertices : (V, 3) float
        Positions, any unit and frame.
    faces : (F, 3) int
        Triangle vertex indices; any triangle soup.
    """

    method = "exact"

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self._v = np.asarray(vertices, dtype=np.float64)
        self._f = np.asarray(faces, dtype=np.int64)

    def winding_numbers(self, points: np.ndarray) -> np.ndarray:
        """(N,) float64 exact winding numbers at (N, 3) points; see :func:`exact_winding_numbers`."""
        return exact_winding_numbers(self._v, self._f, points)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(N,) uint8 occupancy: 1 where ``|w| > 0.5``."""
        return winding_occupancy(self.winding_numbers(points))


def build_winding_occupancy(vertices: np.ndarray, faces: np.ndarray, *, exact: bool = False):
    """Factory: :class:`FastWindingOccupancy`, or :class:`ExactWindingOccupancy` if ``exact``."""
    if exact:
        return ExactWindingOccupancy(vertices, faces)
    return FastWindingOccupancy(vertices, faces)
