"""The sRGB transfer functions for the renderers: re-exported from :mod:`lvs6d.color`, which
the scene samplers share (scene sampling imports no renderer package)."""

from __future__ import annotations

from lvs6d.color import linear_to_srgb, linear_to_srgb_uint8, srgb_to_linear, to_uint8

__all__ = ["linear_to_srgb", "linear_to_srgb_uint8", "srgb_to_linear", "to_uint8"]
