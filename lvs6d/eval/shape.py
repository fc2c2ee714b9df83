"""Shape metrics between a reconstruction and the ground truth: Chamfer distance, F-Score, SPE.

All point sets are in metres in the same frame (left camera unless stated).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Distance threshold of the F-Score (metres: 1 cm).
FSCORE_THRESHOLD_M = 0.01


@dataclass(frozen=True)
class ShapeScores:
    """Shape scores of one matched pair.

    Attributes
    ----------
    chamfer_m : float
        0.5 * (mean_p min_g |p - g| + mean_g min_p |g - p|), metres, NOT squared.
    fscore : float
        2 P R / (P + R) at ``threshold_m``, in [0, 1] (P: fraction of predicted points within the
        threshold of the ground truth, R: the converse).
    threshold_m : float
        F-Score threshold, metres.
    """

    chamfer_m: float
    fscore: float
    threshold_m: float


def directed_distances_m(src_m: np.ndarray, dst_m: np.ndarray) -> np.ndarray:
    """(N,) float64, metres: distance from each of ``src_m`` (N, 3) to its nearest in ``dst_m`` (M, 3)."""
    from scipy.spatial import cKDTree
    return cKDTree(np.asarray(dst_m, float)).query(np.asarray(src_m, float), k=1)[0]


def shape_scores(pred_m: np.ndarray, gt_m: np.ndarray, threshold_m: float = FSCORE_THRESHOLD_M) -> ShapeScores:
    """Chamfer distance and F-Score of two point sets.

    Parameters
    ----------
    pred_m, gt_m : (N, 3), (M, 3) float64
        Points, metres, same frame.
    threshold_m : float
        F-Score distance threshold, metres.
    """
    d_pg = directed_distances_m(pred_m, gt_m)
    d_gp = directed_distances_m(gt_m, pred_m)
    precision, recall = float(np.mean(d_pg <= threshold_m)), float(np.mean(d_gp <= threshold_m))
    f = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return ShapeScores(chamfer_m=0.5 * (float(d_pg.mean()) + float(d_gp.mean())), fscore=f,
                       threshold_m=threshold_m)


def extents_m(points_m: np.ndarray, R_cam_from_obj: np.ndarray | None, center_m: np.ndarray) -> np.ndarray:
    """(3,) float64, metres: AABB extents of points in the object frame (R given) or camera frame.

    Parameters
    ----------
    points_m : (N, 3) float64
        Points, metres, left camera frame.
    R_cam_from_obj : (3, 3) float64 or None
        Object orientation; None measures along the camera axes.
    center_m : (3,) float64
        Object centre, metres, camera frame (extents do not depend on it; it keeps the
        coordinates small).
    """
    local = np.asarray(points_m, float) - center_m
    if R_cam_from_obj is not None:
        local = local @ np.asarray(R_cam_from_obj, float)  # R^T (p - c): object coordinates
    return local.max(axis=0) - local.min(axis=0)


def shape_proportion_error(pred_extents_m: np.ndarray, gt_extents_m: np.ndarray) -> float:
    """SPE: mean over the three axes of |s_pred - s_gt| / s_gt (unitless; 0 is perfect).

    Parameters
    ----------
    pred_extents_m, gt_extents_m : (3,) float64
        Width, height and depth, metres, measured along the same axes.
    """
    p, g = np.asarray(pred_extents_m, float), np.asarray(gt_extents_m, float)
    return float(np.mean(np.abs(p - g) / g))
