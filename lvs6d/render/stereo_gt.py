"""Stereo-matching ground truth from the two depth maps of a rectified pair: disparity, occlusion.

The pair is rectified and parallel (:class:`~lvs6d.scene.data.StereoRig`): a surface point at
left-camera depth Z (metres) has disparity d = fx * baseline_m / Z pixels and appears at
u_right = u_left - d on the same row; the right camera has the same Z for it (pure x shift).
So per view the disparity map is exactly ``fx * baseline_m / depth_m`` where there is a surface
(depth > 0) and 0 (no ground truth: the environment, at infinity) elsewhere, as KITTI and
SceneFlow mark invalid pixels. Both maps are in the convention of their own view: a left pixel
(u, v) matches the right pixel (u - d, v), a right pixel (u, v) matches the left (u + d, v).

Occlusion of a view (``occluded_mask``): the pixels with a surface whose point is not seen in
the other view, either because it projects outside the other image, or because the other view
sees a nearer surface there (a left-right consistency test of the two exact depth maps). The
other view's disparity is looked up at the two pixel centres around the matching position;
the point counts as seen when at least one of them carries a disparity no larger than this
pixel's + ``tolerance_px`` (the same surface, or a farther one at a silhouette). A surface
sloped in depth changes its disparity by less than a pixel per pixel except at grazing
angles, so the default tolerance of 1 px separates occluders (an occluding object is nearer
by many pixels of disparity) from the slope of the surface itself.
"""

from __future__ import annotations

import numpy as np


def disparity_from_depth(depth_m: np.ndarray, fx_px: float, baseline_m: float) -> np.ndarray:
    """Disparity of one view of a rectified pair.

    Parameters
    ----------
    depth_m : (H, W) float
        Camera z in metres; 0 where there is no surface.
    fx_px : float
        Focal length along x, pixels.
    baseline_m : float
        Distance between the camera centres, metres (> 0).

    Returns
    -------
    (H, W) float32
        fx * baseline / Z in pixels; 0 where ``depth_m`` is 0.
    """
    depth = np.asarray(depth_m)
    if depth.ndim != 2:
        raise ValueError(f"depth_m must be (H, W), got shape {depth.shape}")
    if not baseline_m > 0 or not fx_px > 0:
        raise ValueError(f"fx_px and baseline_m must be > 0, got {fx_px}, {baseline_m}")
    z = depth.astype(np.float64, copy=False)
    with np.errstate(divide="ignore"):
        # float64 division, then float32: the map's own rounding is < 1e-4 px at 1000 px
        out = np.where(z > 0, (fx_px * baseline_m) / z, 0.0).astype(np.float32)
    return out


def occluded_mask(disparity: np.ndarray, other_disparity: np.ndarray, view: str,
                  tolerance_px: float = 1.0) -> np.ndarray:
    """Pixels of ``view`` with a surface that the other view does not see.

    Parameters
    ----------
    disparity : (H, W) float
        This view's disparity (pixels, 0 = no surface).
    other_disparity : (H, W) float
        The other view's disparity, same size.
    view : "left" | "right"
        Which view ``disparity`` belongs to: its match lies at u - d (left) or u + d (right).
    tolerance_px : float
        How much nearer (in disparity) the other view's surface must be to hide this pixel.

    Returns
    -------
    (H, W) bool
        True where this pixel's point is out of the other image or hidden there; False where
        it is seen, and where there is no surface (disparity 0).
    """
    d = np.asarray(disparity, np.float32)
    o = np.asarray(other_disparity, np.float32)
    if d.shape != o.shape or d.ndim != 2:
        raise ValueError(f"disparity maps must be two (H, W) arrays of one size, got {d.shape}, {o.shape}")
    if view not in ("left", "right"):
        raise ValueError(f"view must be 'left' or 'right', got {view!r}")
    h, w = d.shape
    u = np.arange(w, dtype=np.float32)[None, :]
    x = u + d if view == "right" else u - d        # matching position in the other view (pixels)
    inside = (x > -0.5) & (x < w - 0.5)            # within the other image's pixel area
    x0 = np.clip(np.floor(x), 0, w - 1).astype(np.int32)
    x1 = np.minimum(x0 + 1, w - 1)
    limit = d + np.float32(tolerance_px)
    seen = (np.take_along_axis(o, x0, axis=1) <= limit) | (np.take_along_axis(o, x1, axis=1) <= limit)
    return (d > 0) & ~(inside & seen)


def stereo_ground_truth(depth_left_m: np.ndarray, depth_right_m: np.ndarray, fx_px: float,
                        baseline_m: float, tolerance_px: float = 1.0) -> dict[str, np.ndarray]:
    """Disparity and occlusion of both views of a rectified pair.

    Returns
    -------
    dict with "disparity_left", "disparity_right" ((H, W) float32 pixels, 0 = no surface) and
    "occluded_left", "occluded_right" ((H, W) bool, see :func:`occluded_mask`).
    """
    dl = disparity_from_depth(depth_left_m, fx_px, baseline_m)
    dr = disparity_from_depth(depth_right_m, fx_px, baseline_m)
    return {"disparity_left": dl, "disparity_right": dr,
            "occluded_left": occluded_mask(dl, dr, "left", tolerance_px),
            "occluded_right": occluded_mask(dr, dl, "right", tolerance_px)}
