"""Paired save / load of the stereo ground truth files: disparity (16-bit PNG) and occlusion masks.

Disparity is stored KITTI-style as a 16-bit grey PNG, value = round(disparity_px * scale),
0 = no ground truth, with ``scale`` recorded in the dataset (``disparity_scale``). Why not
PFM (SceneFlow): a float32 PFM of a 1920 x 1200 view is 9.2 MB uncompressed, the 16-bit PNG of
the same map compresses to a fraction of that (a smooth tabletop) and every image library reads
it. KITTI's scale of 256 caps disparities at 256 px, which the default rig (fx 1437 px, baseline
0.13 m: 187 px at 1 m) passes for anything nearer than 0.73 m; the default scale here is 64:
up to 1023.98 px (depth >= 0.18 m at the default rig) with a rounding error of at most 1/128 px
(< 0.01 px). A disparity beyond the range is stored as 0 (invalid), never clipped, so no stored
value is wrong, and :func:`disparity_to_png_values` reports how many pixels that hit.

Occlusion masks are 8-bit grey PNGs like BOP's masks: 255 = occluded (the pixel's point is not
seen in the other view), 0 = seen or no surface.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lvs6d.dataset.bop_io import load_png, save_png

DEFAULT_DISPARITY_SCALE = 64.0


def disparity_to_png_values(disparity_px: np.ndarray, scale: float) -> tuple[np.ndarray, int]:
    """(H, W) float disparity (pixels, 0 = none) -> ((H, W) uint16 value, pixels out of range).

    value = round(disparity * scale); a disparity that would not fit (> 65535 / scale), or is
    negative or not finite, is stored as 0 and counted.
    """
    if not scale > 0:
        raise ValueError(f"disparity scale must be > 0, got {scale}")
    d = np.asarray(disparity_px, np.float64)
    if d.ndim != 2:
        raise ValueError(f"disparity must be (H, W), got shape {d.shape}")
    with np.errstate(invalid="ignore"):
        v = np.rint(d * scale)
        bad = (v > 65535) | ~np.isfinite(v) | (v < 0)
    n_bad = int(np.count_nonzero(bad & (d != 0)))
    v[bad] = 0
    return v.astype(np.uint16), n_bad


def save_disparity(path: str | Path, disparity_px: np.ndarray, scale: float = DEFAULT_DISPARITY_SCALE,
                   compression: int = 1) -> int:
    """Write a disparity map as 16-bit PNG (value / scale = pixels); returns the pixels out of range."""
    values, n_bad = disparity_to_png_values(disparity_px, scale)
    save_png(path, values, compression)
    return n_bad


def load_disparity(path: str | Path, scale: float = DEFAULT_DISPARITY_SCALE) -> np.ndarray:
    """(H, W) float32 disparity in pixels (0 = no ground truth) from :func:`save_disparity`'s PNG."""
    return png_values_to_disparity(load_png(path), scale, str(path))


def png_values_to_disparity(v: np.ndarray, scale: float, where: str) -> np.ndarray:
    """A disparity PNG's pixels as (H, W) float32 pixels; ValueError naming ``where`` unless 16-bit grey."""
    if v.dtype != np.uint16 or v.ndim != 2:
        raise ValueError(f"{where}: disparity must be a 16-bit grey PNG, got {v.dtype} {v.shape}")
    return (v.astype(np.float64) / float(scale)).astype(np.float32)


def save_occlusion(path: str | Path, occluded: np.ndarray, compression: int = 1) -> None:
    """Write an (H, W) bool occlusion mask as an 8-bit PNG (255 = occluded)."""
    m = np.asarray(occluded)
    if m.ndim != 2:
        raise ValueError(f"{path}: occlusion mask must be (H, W), got shape {m.shape}")
    save_png(path, m.astype(bool).astype(np.uint8) * 255, compression)


def load_occlusion(path: str | Path) -> np.ndarray:
    """(H, W) bool occlusion mask from :func:`save_occlusion`'s PNG (values 0 / 255 only)."""
    return png_values_to_occlusion(load_png(path), str(path))


def png_values_to_occlusion(m: np.ndarray, where: str) -> np.ndarray:
    """An occlusion PNG's pixels as an (H, W) bool mask; ValueError naming ``where`` unless 8-bit
    grey with values 0 / 255."""
    if m.dtype != np.uint8 or m.ndim != 2:
        raise ValueError(f"{where}: occlusion mask must be an 8-bit grey PNG, got {m.dtype} {m.shape}")
    if not np.isin(m, (0, 255)).all():
        raise ValueError(f"{where}: occlusion mask values must be 0 or 255")
    return m == 255
