"""Pose accuracy thresholds: a pose is correct when rotation error < deg and centre error < cm.

The rotation error is symmetry-aware (:func:`lvs6d.eval.symmetry.rotation_error_deg`).
"""

from __future__ import annotations

# (name, max rotation error in degrees, max centre error in metres); strict "<" as NOCS.
POSE_THRESHOLDS: tuple[tuple[str, float, float], ...] = (
    ("5deg2cm", 5.0, 0.02), ("5deg5cm", 5.0, 0.05), ("10deg5cm", 10.0, 0.05), ("10deg10cm", 10.0, 0.10),
)


def pose_hits(rot_err_deg: float, trans_err_m: float) -> dict[str, bool]:
    """Whether a pose passes each of :data:`POSE_THRESHOLDS`, keyed by name."""
    return {name: bool(rot_err_deg < deg and trans_err_m < m) for name, deg, m in POSE_THRESHOLDS}
