"""The geometry of one prediction: its point set and its box, in the left camera frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lvs6d.boxes3d import Box3D, box_from_points, build_box
from lvs6d.dataset.predictions import PredObject, load_prediction_mesh
from lvs6d.eval.ground_truth import sample_surface_m


def prediction_points_m(obj: PredObject, base_dir: str | Path, n_points: int, seed: int) -> np.ndarray | None:
    """(N, 3) float64, metres, left camera frame: the reconstruction of ``obj``, or None.

    ``points_m`` are used as given (randomly subsampled to ``n_points`` with ``seed`` when
    more); a ``mesh_path`` (metres, camera frame, relative to ``base_dir``) is surface-sampled
    with ``n_points`` and ``seed``.
    """
    if obj.points_m is not None:
        pts = np.asarray(obj.points_m, float).reshape(-1, 3)
        if len(pts) > n_points:
            pts = pts[np.random.default_rng(seed).choice(len(pts), n_points, replace=False)]
        return pts
    if obj.mesh_path is not None:
        mesh = load_prediction_mesh(base_dir, obj.mesh_path, "mesh_path of a prediction")
        return sample_surface_m(mesh, n_points, seed)
    return None


def prediction_axes(obj: PredObject) -> np.ndarray | None:
    """(3, 3) float64 the axes of a prediction's box, left camera frame: its ``R_cam_from_obj``,
    else its ``R_cam_from_box`` (a box orientation without a pose); None: the camera axes."""
    R = obj.R_cam_from_obj if obj.R_cam_from_obj is not None else obj.R_cam_from_box
    return None if R is None else np.asarray(R, float).reshape(3, 3)


def prediction_box(obj: PredObject, points_m: np.ndarray | None) -> Box3D:
    """The box of a prediction, left camera frame.

    ``size_m`` given: centred at ``center_m`` with the predicted rotation (:func:`prediction_axes`:
    ``R_cam_from_obj``, else ``R_cam_from_box``, else the camera axes). Otherwise the tightest box
    of that orientation around the reconstruction. With neither, the cube whose circumscribed
    sphere is the predicted sphere (side 2 r / sqrt 3).
    """
    R = prediction_axes(obj)
    if obj.size_m is not None:
        return build_box(obj.center_m, obj.size_m, R)
    if points_m is not None and len(points_m):
        return box_from_points(points_m, R)
    return build_box(obj.center_m, np.full(3, 2 * obj.scale_m / np.sqrt(3)), R)
