"""The free-space check: a detection whose image disk the pair's block matching sees *through*
is not there.

A detection is a sphere (centre ``c``, radius ``r``, left camera frame). Where an object stands,
the block-matched depth inside the central part of its projected disk lies on it (within a few
radii of ``c``'s depth) or in front of it (an occluder); it lies well *behind* it only where
there is nothing: the rays pass through the sphere's place and meet the table or the wall
beyond. So of the disk's matched pixels, the share more than ``margin_radii`` radii behind the
centre is the free-space evidence, and a detection with more than ``max_fraction`` of it is
dropped. Unmatched pixels (NaN: a textureless object, a reflection) and pixels in front are no
evidence either way, and a disk with fewer than ``min_pixels`` matched pixels keeps its
detection: the check only removes what the geometry refutes, such as objects floating in the air
above the table or ghosts standing off it. On the 9-pair 1920 x 1200 and 20-pair 960 x 600 test
renders of docs/model.md it removed 3 of 14 and 7 of 50 false detections (scores 0.05-0.33) and
none of the 180 true ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FreeSpaceParams:
    """How :func:`see_through_fraction` measures and :func:`drop_see_through` decides.

    ``disk_fraction``: the part of the projected disk looked at (its radius in projected radii);
    ``margin_radii``: a pixel deeper than the centre by more than this many radii is seen
    through; ``max_fraction``: the largest seen-through share a detection may have;
    ``min_pixels``: matched pixels a disk needs for any decision."""

    disk_fraction: float = 0.7
    margin_radii: float = 1.5
    max_fraction: float = 0.6
    min_pixels: int = 20


def see_through_fraction(depth_m: np.ndarray, K: np.ndarray, center_m: np.ndarray, radius_m: float,
                         p: FreeSpaceParams = FreeSpaceParams()) -> float | None:
    """The share of the matched pixels of the sphere's central image disk whose depth lies more
    than ``p.margin_radii`` radii behind its centre; None when the centre is not in front of the
    camera or fewer than ``p.min_pixels`` pixels of the disk are matched.

    ``depth_m`` (H, W) float metres, NaN unknown, images of ``K`` (3, 3); ``center_m`` (3,)
    metres, left camera frame; ``radius_m`` metres."""
    x, y, z = (float(t) for t in np.asarray(center_m, float).reshape(3))
    if not z > 1e-6:
        return None
    H, W = depth_m.shape
    u, v = K[0, 0] * x / z + K[0, 2], K[1, 1] * y / z + K[1, 2]
    rad = p.disk_fraction * float(K[0, 0]) * radius_m / z
    c0, c1 = max(0, int(np.floor(u - rad))), min(W, int(np.ceil(u + rad)) + 1)
    r0, r1 = max(0, int(np.floor(v - rad))), min(H, int(np.ceil(v + rad)) + 1)
    if c0 >= c1 or r0 >= r1:
        return None
    rows, cols = np.mgrid[r0:r1, c0:c1]
    disk = (cols - u) ** 2 + (rows - v) ** 2 <= rad * rad
    d = depth_m[r0:r1, c0:c1][disk]
    d = d[np.isfinite(d)]
    if len(d) < p.min_pixels:
        return None
    return float(np.mean(d > z + p.margin_radii * radius_m))


def drop_see_through(objects: list, depth_m: np.ndarray, K: np.ndarray,
                     p: FreeSpaceParams = FreeSpaceParams()) -> list:
    """``objects`` (:class:`~lvs6d.model.infer.detections.PredictedObject`, left camera frame)
    without those whose :func:`see_through_fraction` on ``depth_m`` (H, W) exceeds
    ``p.max_fraction``; the order is kept."""
    depth = np.asarray(depth_m, float)
    Kf = np.asarray(K, float)
    keep = []
    for o in objects:
        f = see_through_fraction(depth, Kf, o.center_m, float(o.scale_m), p)
        if f is None or f <= p.max_fraction:
            keep.append(o)
    return keep
