"""lvs6d.color: the sRGB transfer functions (IEC 61966-2-1) the scene and the renderers share."""

from __future__ import annotations

import numpy as np

from lvs6d import color
from lvs6d.color import linear_to_srgb, linear_to_srgb_uint8, srgb_to_linear, to_uint8


def test_published_values_and_continuity_at_the_breakpoint():
    # sRGB 0.5 is linear 0.214 (the standard's curve); white and black are fixed points.
    assert np.allclose(srgb_to_linear([0.0, 0.5, 1.0]), [0.0, 0.21404, 1.0], atol=1e-5)
    # The linear and power segments meet at sRGB 0.04045 / linear 0.0031308, both ways.
    for eps in (-1e-6, 1e-6):
        assert abs(float(srgb_to_linear(np.float32(0.04045 + eps))) - 0.0031308) < 1e-5
        assert abs(float(linear_to_srgb(np.float32(0.0031308 + eps))) - 0.04045) < 1e-4


def test_uint8_input_is_scaled_and_out_of_range_is_clipped():
    codes = np.arange(256, dtype=np.uint8)
    assert np.array_equal(srgb_to_linear(codes), srgb_to_linear(codes.astype(np.float32) / 255.0))
    assert np.array_equal(linear_to_srgb([-0.5, 2.0]), linear_to_srgb([0.0, 1.0]))
    assert np.allclose(linear_to_srgb([0.0, 1.0]), [0.0, 1.0], atol=1e-6)
    assert to_uint8([-1.0, 0.5, 2.0]).tolist() == [0, 128, 255]


def test_fast_encoder_matches_the_exact_curve_within_one_code():
    x = np.random.default_rng(0).uniform(-0.1, 1.1, (64, 64, 3)).astype(np.float32)
    fast = linear_to_srgb_uint8(x)
    assert fast.dtype == np.uint8 and fast.shape == x.shape
    assert np.abs(fast.astype(int) - to_uint8(linear_to_srgb(x)).astype(int)).max() <= 1


def test_the_renderers_module_re_exports_the_same_functions():
    from lvs6d.render import color as render_color
    for name in ("linear_to_srgb", "linear_to_srgb_uint8", "srgb_to_linear", "to_uint8"):
        assert getattr(render_color, name) is getattr(color, name)
