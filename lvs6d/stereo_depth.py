"""Depth from a rectified stereo pair with OpenCV's semi-global block matching (SGBM).

The disparity search range follows from the focal length, the baseline and a working depth
range (``z_min_m`` .. ``z_max_m``), so the same parameters serve 1920 x 1200 and smaller
renders; the block size and speckle window scale with the image width (tuned at 1920 px).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REF_WIDTH_PX = 1920  # width the block and speckle sizes were tuned at


@dataclass(frozen=True)
class SgbmParams:
    """Matcher parameters.

    Attributes
    ----------
    z_min_m, z_max_m : float
        Depth range searched, metres (the tabletop lies 0.5 - 2 m away in LVS6D renders).
    block_size_px : int or None
        Matching block side, pixels (odd); None = 5 px at 1920 px wide, scaled, at least 3.
    uniqueness_ratio : int
        Percent margin the best cost must win by (OpenCV ``uniquenessRatio``).
    speckle_window_px : int or None
        Largest speckle region removed, pixels; None = 200 px at 1920 px wide, scaled by area.
    speckle_range_px : int
        Disparity variation inside a connected region, pixels (OpenCV multiplies by 16).
    disp12_max_diff_px : int
        Left-right consistency tolerance, pixels.
    """

    z_min_m: float = 0.4
    z_max_m: float = 3.0
    block_size_px: int | None = None
    uniqueness_ratio: int = 10
    speckle_window_px: int | None = None
    speckle_range_px: int = 2
    disp12_max_diff_px: int = 1


def disparity_range(fx_px: float, baseline_m: float, p: SgbmParams) -> tuple[int, int]:
    """(minDisparity, numDisparities) in pixels covering depths z_min_m .. z_max_m."""
    d_min = int(np.floor(fx_px * baseline_m / p.z_max_m))
    d_max = int(np.ceil(fx_px * baseline_m / p.z_min_m))
    n = int(np.ceil(max(d_max - d_min, 16) / 16.0)) * 16  # OpenCV wants a multiple of 16
    return d_min, n


def check_disparity_range(fx_px: float, baseline_m: float, width_px: int, p: SgbmParams) -> tuple[int, int]:
    """(minDisparity, numDisparities) of :func:`disparity_range`, or ValueError when that search
    does not fit an image ``width_px`` wide: OpenCV's SGBM needs minDisparity + numDisparities <
    width (at or beyond it, it crashes the process or fails to allocate), and a depth range whose
    disparities exceed the width is not seen by both cameras anyway (a baseline given in cm, a
    focal length of another image size)."""
    if not (np.isfinite(fx_px) and fx_px > 0 and np.isfinite(baseline_m) and baseline_m > 0):
        raise ValueError(f"block matching needs a finite focal length and baseline > 0, got fx {fx_px} px, "
                         f"baseline {baseline_m} m")
    d_far, d_near = fx_px * baseline_m / p.z_max_m, fx_px * baseline_m / p.z_min_m
    if not d_near < 2.0 ** 31:
        raise ValueError(f"disparities fx * baseline / z = {d_far:.3g} .. {d_near:.3g} px (depths {p.z_max_m:g} .. "
                         f"{p.z_min_m:g} m) do not fit the {width_px}-px-wide image")
    d_min, n = disparity_range(fx_px, baseline_m, p)
    if d_min + n >= width_px:
        raise ValueError(f"disparities fx * baseline / z = {d_far:.0f} .. {d_near:.0f} px (depths {p.z_max_m:g} .. "
                         f"{p.z_min_m:g} m) do not fit the {width_px}-px-wide image")
    return d_min, n


def sgbm_disparity(left_rgb: np.ndarray, right_rgb: np.ndarray, fx_px: float, baseline_m: float,
                   p: SgbmParams) -> np.ndarray:
    """Disparity of the left view.

    Parameters
    ----------
    left_rgb, right_rgb : (H, W, 3) uint8
        Rectified sRGB pair.
    fx_px : float
        Focal length, pixels.
    baseline_m : float
        Baseline, metres.

    Returns
    -------
    (H, W) float32 disparity, pixels; NaN where SGBM found no valid match.
    """
    import cv2
    left_rgb, right_rgb = np.asarray(left_rgb), np.asarray(right_rgb)
    if left_rgb.shape != right_rgb.shape or left_rgb.ndim != 3 or left_rgb.shape[2] != 3 or left_rgb.dtype != np.uint8:
        raise ValueError(f"block matching needs two (H, W, 3) uint8 images of one size, got {left_rgb.shape} "
                         f"{left_rgb.dtype} and {right_rgb.shape} {right_rgb.dtype}")
    h, w = left_rgb.shape[:2]
    scale = w / REF_WIDTH_PX
    bs = p.block_size_px or max(3, int(round(5 * scale)) | 1)
    speckle = p.speckle_window_px if p.speckle_window_px is not None else int(200 * scale * scale)
    d_min, n_disp = check_disparity_range(fx_px, baseline_m, w, p)   # never a crash inside OpenCV
    matcher = cv2.StereoSGBM_create(
        minDisparity=d_min, numDisparities=n_disp, blockSize=bs,
        P1=8 * 3 * bs * bs, P2=32 * 3 * bs * bs,  # OpenCV's recommended smoothness penalties
        disp12MaxDiff=p.disp12_max_diff_px, uniquenessRatio=p.uniqueness_ratio,
        speckleWindowSize=max(speckle, 0), speckleRange=p.speckle_range_px,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    # OpenCV expects BGR; the order does not matter for matching but keep it conventional.
    raw = matcher.compute(left_rgb[:, :, ::-1].copy(), right_rgb[:, :, ::-1].copy())  # (H, W) int16, 1/16 px
    disp = raw.astype(np.float32) / 16.0
    disp[raw < (d_min * 16)] = np.nan  # OpenCV marks invalid pixels as (minDisparity - 1) * 16
    disp[disp <= 0] = np.nan
    return disp


def depth_from_disparity(disp_px: np.ndarray, fx_px: float, baseline_m: float) -> np.ndarray:
    """(H, W) float64 depth Z = fx * B / d, metres; NaN where the disparity is NaN."""
    return fx_px * baseline_m / np.asarray(disp_px, np.float64)


def backproject(depth_m: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points of the valid pixels.

    Parameters
    ----------
    depth_m : (H, W) float64
        Depth, metres; NaN or <= 0 = missing.
    K : (3, 3) float64
        Intrinsics, pixels (pixel centres at integer coordinates, OpenCV).

    Returns
    -------
    points_m : (N, 3) float64, metres, camera frame.
    pixels : (N, 2) int64, (row, column) of each point.
    """
    valid = np.isfinite(depth_m) & (depth_m > 0)
    rows, cols = np.nonzero(valid)
    return pixel_points(rows, cols, depth_m[rows, cols], K), np.stack([rows, cols], axis=1)


def pixel_points(rows: np.ndarray, cols: np.ndarray, z_m: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(N, 3) float64 camera-frame points, metres, of the pixels (``rows``, ``cols``) (N,) at
    depths ``z_m`` (N,) metres, images of ``K`` (3, 3) (pixel centres at integer coordinates)."""
    x = (cols - K[0, 2]) * z_m / K[0, 0]
    y = (rows - K[1, 2]) * z_m / K[1, 1]
    return np.stack([x, y, z_m], axis=1)
