"""Checks of a dataset's numbers that every reader needs: intrinsics, poses, image sizes.

A dataset folder may come from elsewhere (a download, a colleague's copy, a hand-made folder):
a NaN or all-zero ``cam_K``, a NaN or singular pose, an image of another size than
``camera.json`` says must be refused naming the file, not served to training (the torch
``Dataset``, :mod:`lvs6d.loaders.stereo_dataset`) or passed as OK (``lvs6d validate``,
:mod:`lvs6d.dataset.validate`). Each function returns what is wrong in words, or None.
"""

from __future__ import annotations

import numpy as np

# A rotation read from a file is orthonormal to the writer's rounding (9 decimals); anything
# off by more than this is not a rotation (a scaled, sheared or zero matrix).
ROTATION_TOL = 1e-3


def intrinsics_problem(K) -> str | None:
    """What makes ``K`` (3 x 3, pixels) unusable: NaN / inf, focal lengths <= 0 (singular), a
    last row other than 0, 0, 1; None when it is a valid pinhole K."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        return f"has shape {K.shape}, expected 3 x 3"
    if not np.isfinite(K).all():
        return "holds NaN or inf"
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        return f"focal lengths fx {K[0, 0]:g}, fy {K[1, 1]:g} must be > 0 (a singular K)"
    if not np.array_equal(K[2], [0.0, 0.0, 1.0]):
        return f"last row {K[2].tolist()} must be 0, 0, 1"
    return None


def rotation_problem(R) -> str | None:
    """What makes ``R`` (3 x 3) not a rotation: NaN / inf, not orthonormal (singular, scaled),
    a reflection; None when it is one (to :data:`ROTATION_TOL`)."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        return f"has shape {R.shape}, expected 3 x 3"
    if not np.isfinite(R).all():
        return "holds NaN or inf"
    if np.abs(R @ R.T - np.eye(3)).max() > ROTATION_TOL or np.linalg.det(R) <= 0:
        return "is not a rotation (not orthonormal with determinant 1)"
    return None


def finite_problem(values, n: int | None = None) -> str | None:
    """What makes ``values`` not ``n`` finite numbers (NaN / inf, another count); None when fine."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    if n is not None and v.size != n:
        return f"has {v.size} numbers, expected {n}"
    if not np.isfinite(v).all():
        return "holds NaN or inf"
    return None


def pose_problem(R, t, r_name: str = "R", t_name: str = "t") -> str | None:
    """What makes the pose (``R`` 3 x 3, ``t`` 3, named ``r_name`` / ``t_name`` in the message)
    unusable, e.g. ``"a NaN pose: cam_t_m2c holds NaN or inf"``; None when both are fine."""
    for name, why in ((t_name, finite_problem(t, 3)), (r_name, finite_problem(R, 9))):
        if why:
            return f"a NaN pose: {name} {why}" if "NaN" in why else f"{name} {why}"
    why = rotation_problem(np.asarray(R, dtype=np.float64).reshape(3, 3))
    return f"{r_name} {why}" if why else None


def size_problem(shape, width_px: int, height_px: int) -> str | None:
    """What differs between an image array's ``shape`` (H, W[, C]) and ``camera.json``'s size."""
    h, w = int(shape[0]), int(shape[1])
    if (h, w) != (int(height_px), int(width_px)):
        return f"{w} x {h} pixels, but camera.json says {int(width_px)} x {int(height_px)}"
    return None
