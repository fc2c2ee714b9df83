"""The stereo rig and where it stands: rig poses sampled around the table.

A rig pose looks at the objects from a distance and elevation drawn from the configured
ranges, at a uniform azimuth, with a small roll. A pose is kept when enough object centres
project inside both views (``min_in_view_fraction``); otherwise it is drawn again, keeping the
best of ``max_tries``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvs6d.scene.data import Frame, Intrinsics, StereoRig
from lvs6d.scene.transforms import invert, look_at_opencv, project, transform_points


def build_rig_pose_ranges(camera_cfg, max_tries: int) -> RigPoseRanges:
    """The :class:`RigPoseRanges` of a :class:`~lvs6d.config.CameraConfig` (``max_tries``: the
    scene config's ``max_camera_tries``)."""
    c = camera_cfg
    return RigPoseRanges(distance_m=c.distance_m, elevation_deg=c.elevation_deg,
                         look_at_jitter_m=c.look_at_jitter_m, roll_deg=c.roll_deg,
                         min_in_view_fraction=c.min_in_view_fraction, max_tries=int(max_tries))


def build_rig(camera_cfg) -> StereoRig:
    """The :class:`StereoRig` of a :class:`~lvs6d.config.CameraConfig`."""
    c = camera_cfg
    return StereoRig(Intrinsics(c.width_px, c.height_px, c.fx_px, c.fy_px, c.cx_px, c.cy_px),
                     c.baseline_m)


def fraction_in_view(rig: StereoRig, T_world_from_left: np.ndarray, points_world: np.ndarray,
                     margin_px: float = 0.0) -> float:
    """Fraction of (N, 3) world points in front of and inside both views (``margin_px`` in)."""
    if len(points_world) == 0:
        return 1.0
    K = rig.intrinsics.K
    w, h = rig.intrinsics.width_px, rig.intrinsics.height_px
    ok = np.ones(len(points_world), bool)
    for T_wc in (T_world_from_left, T_world_from_left @ rig.T_left_from_right):
        X = transform_points(invert(T_wc), points_world)
        front = X[:, 2] > 1e-6
        uv = project(K, np.where(front[:, None], X, 1.0))
        inside = ((uv[:, 0] >= margin_px) & (uv[:, 0] <= w - 1 - margin_px)
                  & (uv[:, 1] >= margin_px) & (uv[:, 1] <= h - 1 - margin_px))
        ok &= front & inside
    return float(ok.mean())


@dataclass(frozen=True)
class RigPoseRanges:
    """Where a rig pose is drawn from (:func:`sample_rig_pose`).

    Attributes
    ----------
    distance_m : (float, float)
        Range of the distance from the rig's midpoint to the look-at point, metres.
    elevation_deg : (float, float)
        Range of the elevation above the table plane, degrees.
    look_at_jitter_m : float
        Std. dev. of the look-at point around the target (a third of it vertically), metres.
    roll_deg : float
        Max. absolute roll about the optical axis, degrees.
    min_in_view_fraction : float
        Fraction of the points that must project inside both views for a pose to be kept.
    max_tries : int
        Poses drawn at most; the best one is kept when none reaches the fraction.
    """

    distance_m: tuple[float, float]
    elevation_deg: tuple[float, float]
    look_at_jitter_m: float
    roll_deg: float
    min_in_view_fraction: float
    max_tries: int


def sample_rig_pose(rig: StereoRig, target_world: np.ndarray, object_points_world: np.ndarray,
                    rng: np.random.Generator, ranges: RigPoseRanges) -> Frame:
    """One stereo pair's pose: ``T_world_from_left`` looking at ``target_world`` (3,) metres.

    ``object_points_world`` (N, 3): points (object centres) that should be in both views.
    """
    r = ranges
    distance_m, elevation_deg, look_at_jitter_m = r.distance_m, r.elevation_deg, r.look_at_jitter_m
    roll_deg, min_in_view_fraction, max_tries = r.roll_deg, r.min_in_view_fraction, r.max_tries
    best, best_frac = None, -1.0
    for _ in range(max_tries):
        d = rng.uniform(*distance_m)
        el = np.deg2rad(rng.uniform(*elevation_deg))
        az = rng.uniform(0.0, 2.0 * np.pi)
        target = np.asarray(target_world, float) + rng.normal(0.0, look_at_jitter_m, 3) * [1, 1, 0.3]
        eye = target + d * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        roll = np.deg2rad(rng.uniform(-roll_deg, roll_deg))
        # The rig's midpoint looks at the target: shift the left camera half a baseline left.
        T_mid = look_at_opencv(eye, target, roll)
        T_left = T_mid.copy()
        T_left[:3, 3] -= T_mid[:3, 0] * rig.baseline_m / 2.0
        frac = fraction_in_view(rig, T_left, object_points_world, margin_px=8.0)
        if frac > best_frac:
            best, best_frac = T_left, frac
        if frac >= min_in_view_fraction:
            break
    return Frame(best)
