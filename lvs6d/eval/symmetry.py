"""Rotational symmetry of categories: the table, the symmetry-aware rotation error and IoU.

The procedural generators (``lvs6d/catalogue/generators``) build every object with z up in
its resting pose and revolve the vessels and cylinders about z, and the model frame keeps that
orientation (origin moved to the AABB centre), so "up" is the model's +z axis. The egg lies on
its side: it is revolved about its long axis, the model x.

Kinds:

- ``"none"``: no symmetry; rotation error is the geodesic angle.
- ``"z"``: continuous symmetry about the model z axis; rotation error is the angle between the
  predicted and ground-truth z axes; IoU is maximised over the continuous spin of the
  ground-truth box about its z axis (:func:`best_spin_iou`).
- ``"x"``: the same about the model x axis.
- ``"sphere"``: any rotation leaves the object unchanged; rotation error is 0 and the
  ground-truth box takes the predicted orientation for IoU.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from lvs6d.boxes3d import Box3D
from lvs6d.eval.boxes import iou_3d

KINDS = ("none", "z", "x", "sphere")
_AXIS = {"x": 0, "z": 2}   # the model axis of each revolution kind

# Default symmetry table, category name -> kind; categories not listed are "none".
DEFAULT_SYMMETRY: dict[str, str] = {
    "ball": "sphere", "orange": "z", "egg": "x", "can": "z", "cup": "z", "bowl": "z",
    "plate": "z", "bottle": "z", "medicine_bottle": "z", "cake": "z",
}

# The spin search of z-symmetric IoU: a box repeats every 180 deg about its own axis, so spins
# in [0, 180) deg are searched: a start grid of IOU_SPIN_START steps (10 deg), plus the spins
# that align the ground-truth box with the prediction's axes, then the best IOU_SPIN_REFINE
# starts are refined by bounded Brent search within one grid step, to IOU_SPIN_TOL_RAD radians.
IOU_SPIN_START = 18
IOU_SPIN_REFINE = 2
IOU_SPIN_TOL_RAD = 1e-7


def rotation_error_deg(R_pred: np.ndarray, R_gt: np.ndarray, kind: str = "none") -> float:
    """Symmetry-aware rotation error, degrees.

    Parameters
    ----------
    R_pred, R_gt : (3, 3) float64
        ``R_cam_from_obj`` of the prediction and of the ground truth.
    kind : str
        One of :data:`KINDS`.

    Returns
    -------
    float
        "none": arccos((trace(R_pred^T R_gt) - 1) / 2); "z": arccos(z_pred . z_gt) with z the
        third columns ("x": the first columns); "sphere": 0. In [0, 180].
    """
    if kind not in KINDS:
        raise ValueError(f"symmetry kind must be one of {KINDS}, got {kind!r}")
    if kind == "sphere":
        return 0.0
    if kind in _AXIS:
        a = _AXIS[kind]
        cos = float(np.dot(R_pred[:, a], R_gt[:, a]))
    else:
        cos = 0.5 * (float(np.trace(R_pred.T @ R_gt)) - 1.0)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def _alignment_spins(pred: Box3D, gt: Box3D, axis_index: int = 2) -> list[float]:
    """Spins (radians, in [0, pi)) about the ground truth's axis ``axis_index`` (2: z) that turn
    one of its other two axes onto the projection of a predicted box axis on their plane: where
    the IoU of aligned boxes peaks."""
    u, v = ((axis_index + 1) % 3, (axis_index + 2) % 3)   # right-handed: (x, y) about z
    x, y = gt.R_cam_from_box[:, u], gt.R_cam_from_box[:, v]
    out = []
    for axis in pred.R_cam_from_box.T:  # (3,) each: a predicted box axis, camera frame
        px, py = float(axis @ x), float(axis @ y)
        if np.hypot(px, py) > 1e-9:  # an axis along the gt z has no direction in the plane
            phi = np.arctan2(py, px)
            out += [phi % np.pi, (phi + 0.5 * np.pi) % np.pi]
    return out


def best_spin_iou(pred: Box3D, gt: Box3D, axis_index: int = 2) -> float:
    """max over theta of IoU(pred, gt spun by theta about its own axis ``axis_index`` (2: z)),
    theta continuous.

    The start grid and the alignment spins are evaluated, and the best starts are refined by
    bounded scalar search (see :data:`IOU_SPIN_START`); a box equal to the ground truth up to
    a spin scores 1 whatever the spin.
    """
    from scipy.optimize import minimize_scalar

    def iou_at(theta: float) -> float:
        return iou_3d(pred, gt.rotated_about_own_axis(theta, axis_index))

    step = np.pi / IOU_SPIN_START
    starts = [k * step for k in range(IOU_SPIN_START)] + _alignment_spins(pred, gt, axis_index)
    scored = sorted(((iou_at(t), t) for t in starts), reverse=True)
    best = scored[0][0]
    for _, t in scored[:IOU_SPIN_REFINE]:
        r = minimize_scalar(lambda a: -iou_at(a), bounds=(t - step, t + step), method="bounded",
                            options={"xatol": IOU_SPIN_TOL_RAD})
        best = max(best, -float(r.fun))
    return best


def symmetric_iou(pred: Box3D, gt: Box3D, kind: str = "none") -> float:
    """3D IoU of a prediction against a ground-truth box, maximised over the symmetry.

    Parameters
    ----------
    pred, gt : Box3D
        Boxes in the left camera frame; ``gt`` axes are the model axes.
    kind : str
        One of :data:`KINDS`: "none" plain IoU, "z" / "x" :func:`best_spin_iou` about that
        axis, "sphere" the ground-truth box takes the predicted orientation.
    """
    if kind == "none":
        return iou_3d(pred, gt)
    if kind == "sphere":
        return iou_3d(pred, Box3D(gt.center_m, gt.size_m, pred.R_cam_from_box))
    if kind not in _AXIS:
        raise ValueError(f"symmetry kind must be one of {KINDS}, got {kind!r}")
    return best_spin_iou(pred, gt, _AXIS[kind])


class SymmetryTable:
    """Category -> symmetry kind, with "none" for categories not in the table.

    Parameters
    ----------
    table : mapping of str to str
        Category name -> kind (one of :data:`KINDS`).
    """

    def __init__(self, table: Mapping[str, str]):
        for cat, kind in table.items():
            if kind not in KINDS:
                raise ValueError(f"symmetry of {cat!r} must be one of {KINDS}, got {kind!r}")
        self.table = dict(table)

    def kind(self, category: str) -> str:
        return self.table.get(category, "none")


def build_symmetry_table(overrides: Mapping[str, str] | None = None) -> SymmetryTable:
    """The default table with ``overrides`` applied (category -> kind)."""
    return SymmetryTable({**DEFAULT_SYMMETRY, **(overrides or {})})
