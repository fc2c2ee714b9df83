"""Oriented 3D boxes: a centre, three extents along the box's own axes and the rotation from
those axes to the camera; the tightest box of an orientation around points, and the axes of
(about) the smallest box around them.

Plain geometry (numpy; trimesh for :func:`min_volume_box_axes`), shared by the model (box fit,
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


def min_volume_box_axes(points_m: np.ndarray) -> np.ndarray:
    """(3, 3) float64 R_cam_from_box: the axes of the (approximately) smallest box around
    ``points_m`` (N, 3), as trimesh finds it (its convex hull's face normals and the principal
    axes); a proper rotation (det +1). The camera axes for fewer than 4 points or a flat set."""
    import trimesh

    pts = np.asarray(points_m, float).reshape(-1, 3)
    if len(pts) < 4:
        return np.eye(3)
    try:
        to_box, _ = trimesh.bounds.oriented_bounds(pts)
    except Exception:  # a degenerate (coplanar) set: qhull refuses it
        return np.eye(3)
    R = np.asarray(to_box, float)[:3, :3].T
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    return R


def build_box(center_m, size_m, R_cam_from_box=None) -> Box3D:
    """A :class:`Box3D` from lists or arrays (R None: camera-axis-aligned; R may be (9,) row-major)."""
    R = np.eye(3) if R_cam_from_box is None else np.asarray(R_cam_from_box, float).reshape(3, 3)
    return Box3D(np.asarray(center_m, float).reshape(3), np.asarray(size_m, float).reshape(3), R)
