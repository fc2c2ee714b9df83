"""The table plane from predicted objects alone, when no camera pose is given.

Objects rest on the table, so the plane is the common support plane of their meshes: every
vertex lies on or above it and each object's lowest point (along its normal) lies on it. Start
from the camera's "up" (-y of an OpenCV camera looking down at a table at 35-75 degrees has a
positive component along world up), then alternate: take each object's lowest vertex along the
current normal and fit a plane through those contact points (least squares; with fewer than
three objects keep the normal and only move the plane). The world frame then has z along the
normal, its origin below the objects' centroid on the plane, and x along the camera's x
projected onto the plane, so the export looks like a ground-truth one.
"""

from __future__ import annotations

import numpy as np

MAX_ITERATIONS = 20
CONVERGED_RAD = 1e-6   # change of the normal between iterations, radians


def _fit_normal(points: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """Unit normal of the least-squares plane through (N >= 3, 3) points, on ``prior``'s side."""
    centred = points - points.mean(axis=0)
    n = np.linalg.svd(centred, full_matrices=False)[2][-1]
    return n if n @ prior >= 0 else -n


def estimate_T_world_from_cam(meshes_vertices_cam: list[np.ndarray]) -> np.ndarray:
    """``T_world_from_cam`` (4, 4) with the table top at world z = 0, from predicted meshes.

    meshes_vertices_cam : list of (V_k, 3) float arrays, metres, left camera frame (OpenCV).
    """
    if not meshes_vertices_cam:
        raise ValueError("estimating the table plane needs at least one predicted mesh")
    up_cam = np.array([0.0, -1.0, 0.0])
    n = up_cam.copy()
    for _ in range(MAX_ITERATIONS):
        lowest = np.array([v[np.argmin(v @ n)] for v in meshes_vertices_cam])   # (K, 3)
        if len(lowest) < 3:
            break
        new = _fit_normal(lowest, up_cam)
        done = np.arccos(np.clip(new @ n, -1.0, 1.0)) < CONVERGED_RAD
        n = new
        if done:
            break
    # The plane sits at the lowest vertex of all (nothing below it), along the final normal.
    all_v = np.concatenate(meshes_vertices_cam, axis=0)
    d = float((all_v @ n).min())                                   # plane: n . X = d
    centroid = np.mean([v.mean(axis=0) for v in meshes_vertices_cam], axis=0)
    origin = centroid - (centroid @ n - d) * n
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n                       # camera x on the plane
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 0.0, 1.0]) - n[2] * n
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    R_cam_from_world = np.stack([x, y, n], axis=1)                 # columns: world axes in camera
    T_cam_from_world = np.eye(4)
    T_cam_from_world[:3, :3], T_cam_from_world[:3, 3] = R_cam_from_world, origin
    return np.linalg.inv(T_cam_from_world)
