"""Image quality against a reference: PSNR and SSIM of 8-bit images.

Used by ``benchmarks/cycles_quality.py`` to rank Cycles settings by how close a render comes
to a converged reference. Both metrics compare images of the same shape; colour images are
compared per channel and averaged.

- PSNR (dB) = 10 log10(peak^2 / MSE), MSE over every pixel and channel; identical images
  give +inf.
- SSIM: the structural similarity of Wang, Bovik, Sheikh and Simoncelli (IEEE TIP 2004) with
  its usual constants (K1 = 0.01, K2 = 0.03) and an 11-tap Gaussian window of sigma 1.5 px,
  local statistics by separable filtering (scipy.ndimage), averaged over the pixels whose
  window lies inside the image (a 5-pixel border is left out).
"""

from __future__ import annotations

import numpy as np

SSIM_SIGMA_PX = 1.5     # Gaussian window, pixels
SSIM_TRUNCATE = 3.5     # window radius in sigmas: 5 px, an 11-tap window
_K1, _K2 = 0.01, 0.03


def _pair(a: np.ndarray, b: np.ndarray, what: str, stack: bool = False) -> tuple[np.ndarray, np.ndarray]:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        raise ValueError(f"{what}: images differ in shape, {a.shape} against {b.shape}")
    if (a.ndim < 2 or (a.ndim > 3 and not stack)) or a.size == 0:
        raise ValueError(f"{what}: expected an (H, W) or (H, W, C) image{' or a stack (N, H, W, C)' if stack else ''}, "
                         f"got shape {a.shape}")
    return a.astype(np.float64), b.astype(np.float64)


def mse(image: np.ndarray, reference: np.ndarray) -> float:
    """Mean squared difference over all pixels and channels (image units squared); images
    (H, W), (H, W, C) or stacks of them (N, H, W, C), pooled."""
    a, b = _pair(image, reference, "mse", stack=True)
    return float(np.mean((a - b) ** 2))


def psnr(image: np.ndarray, reference: np.ndarray, peak: float = 255.0) -> float:
    """Peak signal-to-noise ratio in dB of ``image`` against ``reference`` (same shape, see
    :func:`mse`);
    ``peak`` is the largest value (255 for uint8). +inf for identical images."""
    e = mse(image, reference)
    return float("inf") if e == 0.0 else float(10.0 * np.log10(peak * peak / e))


def ssim(image: np.ndarray, reference: np.ndarray, peak: float = 255.0) -> float:
    """Mean SSIM (-1..1, 1 = identical) of ``image`` against ``reference``: (H, W) or
    (H, W, C), the channels' mean for colour. The image must be at least 11 x 11 pixels."""
    from scipy.ndimage import gaussian_filter

    a, b = _pair(image, reference, "ssim")
    if a.ndim == 2:
        a, b = a[..., None], b[..., None]
    r = int(SSIM_TRUNCATE * SSIM_SIGMA_PX + 0.5)
    if min(a.shape[:2]) < 2 * r + 1:
        raise ValueError(f"ssim: image {a.shape[1]} x {a.shape[0]} is smaller than the {2 * r + 1}-pixel window")
    c1, c2 = (_K1 * peak) ** 2, (_K2 * peak) ** 2
    out = []
    for ch in range(a.shape[2]):
        x, y = a[..., ch], b[..., ch]

        def blur(v):
            return gaussian_filter(v, SSIM_SIGMA_PX, truncate=SSIM_TRUNCATE, mode="reflect")

        mx, my = blur(x), blur(y)
        vx, vy, cxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
        s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
        out.append(float(np.mean(s[r:-r, r:-r])))
    return float(np.mean(out))
