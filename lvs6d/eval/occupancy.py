"""The UniPR authors' shape grid, rebuilt from what lvs6d holds, and the two measures on it.

Their metric loop (``projects/mmdet3d_plugin/models/detectors/unipr.py``, commit 9f17074)
decodes a shape latent into occupancy logits at the vertices of a (res + 1)^3 grid over
[-1, 1]^3 (lines 205-213; res = ``--resolution``, 32 in ``metric.sh``), keeps the vertices above
an iso level (line 226: > -1 for the ground truth, line 247: > -2 for a prediction) and places
them with the object's *own* centre and scale, ``p = c + s * v`` in centimetres (lines 230-231,
254-255). A predictions file holds points or a mesh, not latents, and the dataset holds model
meshes, so here the occupied vertices are rebuilt from surface points (docs/evaluation.md):

1. ``v = (p - c) / s`` with the object's own centre and scale (the prediction's for a
   prediction, the ground truth's for the ground truth);
2. the grid vertex nearest to each point is marked (a point whose nearest vertex is off the
   grid is dropped: the grid is all the decoder sees);
3. the vertices the marked shell encloses are added: dilate by one vertex (so that a gap of a
   vertex between samples does not let the outside in), fill the holes, erode by one vertex.
   Occupancy is inside-ness, so a closed surface decodes as a solid.

A prediction with neither points nor a mesh decodes as its box: the vertices inside it.

On the decoded vertices: :func:`aabb_iou` (camera-axis boxes around the two vertex sets, no
rotation, no symmetry; lines 257-272) and :func:`squared_chamfer_x100` (``metric.py`` 3-26).
"""

from __future__ import annotations

import numpy as np

from lvs6d.boxes3d import Box3D

# Grid cells per axis (the vertices are res + 1 per axis): metric.sh's --resolution 32, the
# default of tools/test.py:55 and the resolution of every number in the paper (README).
GRID_RESOLUTION = 32
M_TO_CM = 100.0  # their boxes are in centimetres (lvs6d_converter.py:179, 202)


def grid_axis(res: int = GRID_RESOLUTION) -> np.ndarray:
    """(res + 1,) float64, unit-ball units: the vertex coordinates along one axis (unipr.py:207)."""
    return np.linspace(-1.0, 1.0, res + 1)


def occupancy_from_points(points_m: np.ndarray, center_m: np.ndarray, scale_m: float,
                          res: int = GRID_RESOLUTION) -> np.ndarray:
    """(res + 1, res + 1, res + 1) bool: the grid vertices a closed surface through the points occupies.

    Parameters
    ----------
    points_m : (N, 3) float64
        Surface points, metres, left camera frame.
    center_m : (3,) float64
        The object's centre, metres, left camera frame.
    scale_m : float
        The object's scale (bounding-sphere radius), metres.
    res : int
        Grid cells per axis.
    """
    from scipy import ndimage

    v = (np.asarray(points_m, float).reshape(-1, 3) - center_m) / scale_m  # (N, 3) unit-ball units
    idx = np.rint((v + 1.0) * (0.5 * res)).astype(np.int64)  # (N, 3) nearest vertex
    on_grid = np.all((idx >= 0) & (idx <= res), axis=1)
    shell = np.zeros((res + 1,) * 3, bool)
    shell[tuple(idx[on_grid].T)] = True
    # Dilate, fill, erode on a padded copy, so that the grid's border does not erode the shape.
    cube = np.ones((3, 3, 3), bool)
    dilated = ndimage.binary_dilation(np.pad(shell, 2), cube)
    # Fill: the empty vertices not connected (6-neighbours) to the padding are enclosed.
    labels, _ = ndimage.label(~dilated)
    outside = labels == labels[0, 0, 0]  # the padding is one connected empty region
    solid = ndimage.binary_erosion(~outside, cube)[2:-2, 2:-2, 2:-2]
    return solid | shell


def occupancy_from_box(box: Box3D, center_m: np.ndarray, scale_m: float,
                       res: int = GRID_RESOLUTION) -> np.ndarray:
    """(res + 1, res + 1, res + 1) bool: the grid vertices inside an oriented box (inclusive).

    Parameters
    ----------
    box : Box3D
        The box, metres, left camera frame.
    center_m : (3,) float64; scale_m : float
        The grid's placement: vertex v sits at ``center_m + scale_m * v`` (metres).
    """
    a = grid_axis(res)
    v = np.stack(np.meshgrid(a, a, a, indexing="ij"), axis=-1).reshape(-1, 3)  # (V, 3) unit-ball
    local = (center_m + scale_m * v - box.center_m) @ box.R_cam_from_box  # (V, 3) box axes, metres
    inside = np.all(np.abs(local) <= 0.5 * box.size_m + 1e-12, axis=1)
    return inside.reshape((res + 1,) * 3)


def occupied_vertices_cm(occupancy: np.ndarray, center_m: np.ndarray, scale_m: float) -> np.ndarray:
    """(K, 3) float64, centimetres, left camera frame: the occupied vertices placed as
    ``c + s * v`` (unipr.py:230-231, 254-255).

    Parameters
    ----------
    occupancy : (res + 1, res + 1, res + 1) bool
    center_m : (3,) float64; scale_m : float
        The object's centre (metres, camera frame) and scale (metres).
    """
    res = occupancy.shape[0] - 1
    v = grid_axis(res)[np.argwhere(occupancy)]  # (K, 3) unit-ball units
    return M_TO_CM * (np.asarray(center_m, float) + scale_m * v)


def aabb_iou(a_cm: np.ndarray, b_cm: np.ndarray) -> float:
    """IoU of the camera-axis boxes around two vertex sets (unipr.py:257-272).

    Parameters
    ----------
    a_cm, b_cm : (K, 3), (L, 3) float64
        Non-empty vertex sets, centimetres, camera frame.

    Returns
    -------
    float
        intersection / (volume a + volume b - intersection); NaN when the union is 0 (both
        boxes flat), as their 0 / 0, which never passes ``> 0.5``.
    """
    a_lo, a_hi = a_cm.min(axis=0), a_cm.max(axis=0)
    b_lo, b_hi = b_cm.min(axis=0), b_cm.max(axis=0)
    overlap = np.minimum(a_hi, b_hi) - np.maximum(a_lo, b_lo)
    inter = 0.0 if overlap.min() < 0 else float(np.prod(overlap))
    union = float(np.prod(a_hi - a_lo)) + float(np.prod(b_hi - b_lo)) - inter
    return inter / union if union > 0 else float("nan")


def squared_chamfer_x100(pred_cm: np.ndarray, gt_cm: np.ndarray) -> float:
    """Their Chamfer distance: 100 x (0.5 mean_g min_p |g - p|^2 + 0.5 mean_p min_g |p - g|^2).

    Squared distances in cm^2, so the value is in cm^2 x 100 (``metric.py`` 14-15: squared,
    18-19: nearest then mean, 25-26: halves and x 100).

    Parameters
    ----------
    pred_cm, gt_cm : (K, 3), (L, 3) float64
        Non-empty vertex sets, centimetres, same frame.
    """
    from scipy.spatial import cKDTree

    d_gp = cKDTree(pred_cm).query(gt_cm, k=1)[0]  # (L,) cm: each ground-truth vertex to the prediction
    d_pg = cKDTree(gt_cm).query(pred_cm, k=1)[0]  # (K,) cm
    return 100.0 * (0.5 * float(np.mean(d_gp ** 2)) + 0.5 * float(np.mean(d_pg ** 2)))
