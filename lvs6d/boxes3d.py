"""Oriented 3D boxes: a centre, three extents along the box's own axes and the rotation from
those axes to the camera; the tightest box of an orientation around points, and the axes of
(about) the smallest box around them.

Plain geometry (numpy; scipy's qhull for :func:`min_volume_box_axes`), shared by the model (box fit,
the box axes it writes) and the evaluation; the exact 3D IoU of two boxes is
:mod:`lvs6d.eval.boxes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box3D:
    """An oriented box.

    Attributes
    ----------
    center_m : (3,) float64
        Box centre, metres, left camera frame.
    size_m : (3,) float64
        Full extents along the box axes, metres.
    R_cam_from_box : (3, 3) float64
        Rotation taking box-axis coordinates to camera coordinates (identity: axis-aligned in
        the camera frame).
    """

    center_m: np.ndarray
    size_m: np.ndarray
    R_cam_from_box: np.ndarray

    @property
    def volume_m3(self) -> float:
        return float(np.prod(self.size_m))

    def corners(self) -> np.ndarray:
        """(8, 3) float64, metres, camera frame: the eight corners."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        return self.center_m + (signs * (0.5 * self.size_m)) @ self.R_cam_from_box.T

    def rotated_about_own_axis(self, angle_rad: float, axis: int = 2) -> "Box3D":
        """The same box spun by ``angle_rad`` about its own axis ``axis`` (0 x, 1 y, 2 z)."""
        return Box3D(self.center_m, self.size_m, self.R_cam_from_box @ axis_rotation(angle_rad, axis))


def axis_rotation(angle_rad: float, axis: int) -> np.ndarray:
    """(3, 3) float64: rotation by ``angle_rad`` (radians) about coordinate axis ``axis``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def box_from_points(points_m: np.ndarray, R_cam_from_box: np.ndarray | None = None) -> Box3D:
    """The tightest box of the given orientation around points.

    Parameters
    ----------
    points_m : (N, 3) float64
        Points, metres, camera frame.
    R_cam_from_box : (3, 3) float64 or None
        Box orientation; None gives the camera-axis-aligned box (AABB).
    """
    R = np.eye(3) if R_cam_from_box is None else np.asarray(R_cam_from_box, float)
    local = np.asarray(points_m, float) @ R  # (N, 3): R^T p, coordinates along the box axes
    lo, hi = local.min(axis=0), local.max(axis=0)
    return Box3D(R @ (0.5 * (lo + hi)), hi - lo, R)


def _plane_bases(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3) u and v completing each of ``normals`` (M, 3) unit to a right-handed frame
    (u, v, n): u x v = n."""
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(normals, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(normals, u)


def _box_volumes(points: np.ndarray, normals: np.ndarray, u: np.ndarray, v: np.ndarray,
                 angles_rad: np.ndarray) -> np.ndarray:
    """(M, K) volumes of the boxes around ``points`` (P, 3) with axes (cos a u + sin a v,
    -sin a u + cos a v, n) for each frame m and each of ``angles_rad`` (K,) or (M, K)."""
    ang = np.broadcast_to(angles_rad, (len(normals), np.shape(angles_rad)[-1]))
    c, sn = np.cos(ang)[..., None], np.sin(ang)[..., None]                 # (M, K, 1)
    d1 = c * u[:, None] + sn * v[:, None]                                   # (M, K, 3)
    d2 = c * v[:, None] - sn * u[:, None]
    dirs = np.concatenate([normals, d1.reshape(-1, 3), d2.reshape(-1, 3)])  # (M + 2MK, 3)
    proj = points @ dirs.T                                                  # (P, M + 2MK)
    ext = proj.max(axis=0) - proj.min(axis=0)
    M, K = ang.shape
    return ext[:M, None] * ext[M:M + M * K].reshape(M, K) * ext[M + M * K:].reshape(M, K)


def _distinct(normals: np.ndarray, cells: float) -> np.ndarray:
    """One of each group of ``normals`` (M, 3) unit whose coordinates round alike at 1/``cells``."""
    q = np.round(normals * cells).astype(np.int64) + int(cells) + 1       # each in 0 .. 2 cells + 2
    base = 2 * int(cells) + 3
    _, first = np.unique((q[:, 0] * base + q[:, 1]) * base + q[:, 2], return_index=True)
    return normals[np.sort(first)]


def _best(points: np.ndarray, normals: np.ndarray, angles_rad: np.ndarray, top: int):
    """The ``top`` smallest boxes around ``points`` among ``normals`` (M, 3) x ``angles_rad``
    (M, K): (normals (T, 3), angles (T,), volumes (T,)), smallest first."""
    u, v = _plane_bases(normals)
    vol = _box_volumes(points, normals, u, v, angles_rad)
    order = np.argsort(vol, axis=None)[:top]
    m, k = np.unravel_index(order, vol.shape)
    return normals[m], np.broadcast_to(angles_rad, vol.shape)[m, k], vol[m, k]


def min_volume_box_axes(points_m: np.ndarray, sample_points: int = 256) -> np.ndarray:
    """(3, 3) float64 R_cam_from_box: the axes of (about) the smallest box around ``points_m``
    (N, 3); a proper rotation (det +1). The camera axes for fewer than 4 points or a flat set.

    The box is taken to have a face on a face of the points' convex hull (scipy's qhull; the
    points' smallest principal axis is tried too) and searched coarse to fine, every step one
    vectorised pass: hull normals ~10 degrees apart with the in-plane angle every 6 degrees, on
    ``sample_points`` of the hull's vertices; then the hull normals ~3 degrees apart within 10
    degrees of the 4 best, every 3 degrees; then the 8 best within 3 degrees, every 0.25 degree,
    on all the hull's vertices. About 15 ms for a 5,000-vertex decoded mesh, where trimesh's
    ``oriented_bounds`` (which solves each plane's rectangle exactly, in a Python loop) takes
    ~150 ms; the volumes agree to within 1.5 % (median 0.0 %, tests/test_boxes3d.py)."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points_m, float).reshape(-1, 3)
    if len(pts) < 4:
        return np.eye(3)
    centred = pts - pts.mean(axis=0)
    try:
        hull = ConvexHull(centred)
    except (QhullError, ValueError):   # a degenerate (coplanar, collinear) set
        return np.eye(3)
    hv = centred[hull.vertices]
    normals = hull.equations[:, :3]
    normals = normals * np.where(normals @ [1e-3, 1e-2, 1.0] < 0, -1.0, 1.0)[:, None]   # one hemisphere
    sub = hv[np.linspace(0, len(hv) - 1, min(len(hv), sample_points)).astype(int)]
    pca = np.linalg.svd(sub - sub.mean(axis=0), full_matrices=False)[2][2:]
    deg = np.deg2rad
    coarse = np.vstack([_distinct(normals, 6.0), pca])
    n1, _, _ = _best(sub, coarse, deg(np.arange(0.0, 90.0, 6.0))[None], 4)
    near = _distinct(normals, 20.0)
    near = np.vstack([near[np.abs(near @ n1.T).max(axis=1) > np.cos(deg(10.0))], n1])
    n2, a2, _ = _best(sub, near, deg(np.arange(0.0, 90.0, 3.0))[None], 8)
    n3, a3, _ = _best(hv, n2, a2[:, None] + deg(np.arange(-3.0, 3.0 + 1e-9, 0.25))[None], 1)
    n, (uu,), (vv,) = n3[0], *_plane_bases(n3)
    d1 = np.cos(a3[0]) * uu + np.sin(a3[0]) * vv
    return np.stack([d1, np.cross(n, d1), n], axis=1)


def build_box(center_m, size_m, R_cam_from_box=None) -> Box3D:
    """A :class:`Box3D` from lists or arrays (R None: camera-axis-aligned; R may be (9,) row-major)."""
    R = np.eye(3) if R_cam_from_box is None else np.asarray(R_cam_from_box, float).reshape(3, 3)
    return Box3D(np.asarray(center_m, float).reshape(3), np.asarray(size_m, float).reshape(3), R)
