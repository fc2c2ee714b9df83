"""Rotational symmetry of categories: the table, the symmetry-aware rotation error and IoU.

The procedural generators (``lvs6d/catalogue/generators``) build every object with z up in
its resting pose and revolve the vessels and cylinders about z, and the model frame keeps that
orientation (origin moved to the AABB centre), so "up" is the model's +z axis.

Kinds:

- ``"none"``: no symmetry; rotation error is the geodesic angle.
- ``"z"``: continuous symmetry about the model z axis; rotation error is the angle between the
  predicted and ground-truth z axes; IoU is maximised over spins of the ground-truth box about
  its z axis (NOCS style, ``IOU_SPIN_STEPS`` samples).
- ``"sphere"``: any rotation leaves the object unchanged; rotation error is 0 and the
  ground-truth box takes the predicted orientation for IoU.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from lvs6d.eval.boxes import Box3D, iou_3d

KINDS = ("none", "z", "sphere")

# Default symmetry table, category name -> kind; categories not listed are "none".
DEFAULT_SYMMETRY: dict[str, str] = {
    "ball": "sphere", "orange": "z", "egg": "z", "can": "z", "cup": "z", "bowl": "z",
    "plate": "z", "bottle": "z", "medicine_bottle": "z", "cake": "z",
}

# Spins of the ground-truth box sampled for the IoU of z-symmetric objects: 36 steps of 10 deg
# over a full turn (NOCS uses 20 steps; a box repeats every 180 deg, so 36 steps give 5-deg-fine
# coverage of the distinct spins).
IOU_SPIN_STEPS = 36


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
        third columns; "sphere": 0. In [0, 180].
    """
    if kind not in KINDS:
        raise ValueError(f"symmetry kind must be one of {KINDS}, got {kind!r}")
    if kind == "sphere":
        return 0.0
    if kind == "z":
        cos = float(np.dot(R_pred[:, 2], R_gt[:, 2]))
    else:
        cos = 0.5 * (float(np.trace(R_pred.T @ R_gt)) - 1.0)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def symmetric_iou(pred: Box3D, gt: Box3D, kind: str = "none", steps: int = IOU_SPIN_STEPS) -> float:
    """3D IoU of a prediction against a ground-truth box, maximised over the symmetry.

    Parameters
    ----------
    pred, gt : Box3D
        Boxes in the left camera frame; ``gt`` axes are the model axes.
    kind : str
        One of :data:`KINDS`.
    steps : int
        Spins sampled about the model z axis for kind "z".
    """
    if kind == "none":
        return iou_3d(pred, gt)
    if kind == "sphere":
        return iou_3d(pred, Box3D(gt.center_m, gt.size_m, pred.R_cam_from_box))
    if kind != "z":
        raise ValueError(f"symmetry kind must be one of {KINDS}, got {kind!r}")
    return max(iou_3d(pred, gt.rotated_about_own_axis(2 * np.pi * k / steps, 2)) for k in range(steps))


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
