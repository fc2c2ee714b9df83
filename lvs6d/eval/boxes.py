"""The exact intersection over union of two oriented 3D boxes (:class:`lvs6d.boxes3d.Box3D`).

The intersection of two boxes is a convex polytope; its volume is computed exactly by a boolean
of two closed box meshes (manifold3d), not by sampling and not by axis-aligned reductions (the
NOCS code reduces its corner min/max over the wrong axis; nothing here is copied from it).
"""

from __future__ import annotations

import numpy as np

from lvs6d.boxes3d import Box3D
from lvs6d.optional import optional_import

# Boxes whose volume is below this are degenerate; IoU with them is 0 (m^3, i.e. 1 mm^3).
MIN_VOLUME_M3 = 1e-9


def _manifold(box: Box3D):
    Manifold = optional_import("manifold3d", purpose="3D IoU").Manifold
    affine = np.hstack([box.R_cam_from_box, box.center_m[:, None]])  # (3, 4) box -> camera
    return Manifold.cube(box.size_m.tolist(), True).transform(affine)


def intersection_volume_m3(a: Box3D, b: Box3D) -> float:
    """Exact volume (m^3) of the intersection of two oriented boxes."""
    # Quick reject: the centres are further apart than the two circumscribed spheres.
    if np.linalg.norm(a.center_m - b.center_m) > 0.5 * (np.linalg.norm(a.size_m) + np.linalg.norm(b.size_m)):
        return 0.0
    return max(0.0, float((_manifold(a) ^ _manifold(b)).volume()))


def iou_3d(a: Box3D, b: Box3D) -> float:
    """Intersection over union of two oriented boxes, in [0, 1]."""
    va, vb = a.volume_m3, b.volume_m3
    if va < MIN_VOLUME_M3 or vb < MIN_VOLUME_M3:
        return 0.0
    inter = intersection_volume_m3(a, b)
    return float(np.clip(inter / (va + vb - inter), 0.0, 1.0))
