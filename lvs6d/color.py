"""sRGB transfer functions (IEC 61966-2-1), shared by the scene samplers (HDRI band colours),
the environment, textures and backends: a neutral module, so scene sampling imports no renderer."""

from __future__ import annotations

import numpy as np


def srgb_to_linear(c) -> np.ndarray:
    """Decode sRGB to linear RGB.

    Parameters
    ----------
    c : (..., C) float array-like, 0..1 sRGB (or uint8 0..255, which is divided by 255)

    Returns
    -------
    (..., C) float32, linear, 0..1
    """
    c = np.asarray(c)
    c = c.astype(np.float32) / 255.0 if c.dtype == np.uint8 else c.astype(np.float32)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(c) -> np.ndarray:
    """Encode linear RGB as sRGB.

    Parameters
    ----------
    c : (..., C) float array-like, linear (clipped to 0..1 first)

    Returns
    -------
    (..., C) float32, sRGB, 0..1
    """
    c = np.clip(np.asarray(c, dtype=np.float32), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1.0 / 2.4) - 0.055).astype(np.float32)


def to_uint8(c) -> np.ndarray:
    """(..., C) 0..1 float -> (..., C) uint8, rounded to nearest."""
    return (np.clip(np.asarray(c, dtype=np.float32), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


_SRGB_LUT16: np.ndarray | None = None


def linear_to_srgb_uint8(c) -> np.ndarray:
    """Encode linear RGB straight to 8-bit sRGB through a 65536-entry table (fast).

    Parameters
    ----------
    c : (..., C) float, linear (clipped to 0..1)

    Returns
    -------
    (..., C) uint8, sRGB. Linear values are quantised to 1/65535 first, which moves no code by
    more than 0.05 of a step (the sRGB curve is steepest at 0: slope 12.92).
    """
    global _SRGB_LUT16
    if _SRGB_LUT16 is None:
        _SRGB_LUT16 = to_uint8(linear_to_srgb(np.arange(65536, dtype=np.float64) / 65535.0))
    c = np.clip(np.asarray(c, dtype=np.float32), 0.0, 1.0)
    return _SRGB_LUT16[(c * 65535.0 + 0.5).astype(np.uint16)]
