"""Multi-scale deformable attention against an explicit per-point bilinear loop."""

from __future__ import annotations

import math

import pytest
import torch

from lvs6d.model.nets.deformable import MSDeformableAttention, ms_deform_sample


def _bilinear(img: torch.Tensor, x: float, y: float) -> torch.Tensor:
    """img (C, H, W) at normalised (x, y) (0 and 1 the edges, pixel centres at (i + 0.5) / W),
    zero outside, one pixel at a time."""
    C, H, W = img.shape
    px, py = x * W - 0.5, y * H - 0.5
    x0, y0 = math.floor(px), math.floor(py)
    out = torch.zeros(C, dtype=img.dtype)
    for dy in (0, 1):
        for dx in (0, 1):
            xi, yi = x0 + dx, y0 + dy
            w = (1 - abs(px - xi)) * (1 - abs(py - yi))
            if 0 <= xi < W and 0 <= yi < H:
                out += w * img[:, yi, xi]
    return out


def _reference(values, locations, weights):
    B, N, h, L, K, _ = locations.shape
    C_h = values[0].shape[2]
    out = torch.zeros(B, N, h * C_h, dtype=values[0].dtype)
    for b in range(B):
        for n in range(N):
            for hd in range(h):
                acc = torch.zeros(C_h, dtype=values[0].dtype)
                for lv in range(L):
                    for k in range(K):
                        x, y = locations[b, n, hd, lv, k].tolist()
                        acc += weights[b, n, hd, lv, k] * _bilinear(values[lv][b, hd], x, y)
                out[b, n, hd * C_h:(hd + 1) * C_h] = acc
    return out


def test_sampling_equals_the_explicit_bilinear_loop():
    g = torch.Generator().manual_seed(0)
    B, N, h, C_h, K = 2, 5, 3, 4, 3
    sizes = [(6, 9), (3, 5), (2, 2)]
    values = [torch.randn(B, h, C_h, H, W, generator=g, dtype=torch.float64) for H, W in sizes]
    # locations partly outside [0, 1]: the zero padding must match too
    locations = torch.rand(B, N, h, len(sizes), K, 2, generator=g, dtype=torch.float64) * 1.4 - 0.2
    weights = torch.rand(B, N, h, len(sizes), K, generator=g, dtype=torch.float64)
    got = ms_deform_sample(values, locations, weights)
    want = _reference(values, locations, weights)
    assert got.shape == (B, N, h * C_h)
    assert torch.allclose(got, want, atol=1e-10)


def test_module_weights_sum_to_one_and_offsets_move_the_samples():
    torch.manual_seed(0)
    att = MSDeformableAttention(dim=8, heads=2, levels=2, anchors=3, points=2).double()
    q = torch.randn(1, 4, 8, dtype=torch.float64)
    # a constant value map: with weights summing to 1 per head, the output before the output
    # projection is the projected constant wherever the samples land inside the maps
    maps = [torch.ones(1, 8, 7, 7, dtype=torch.float64), torch.ones(1, 8, 4, 4, dtype=torch.float64)]
    refs = torch.full((1, 4, 2, 3, 2), 0.5, dtype=torch.float64)
    att.out = torch.nn.Identity()
    with torch.no_grad():
        att.offsets.bias.zero_()
        out = att(q, refs, maps)
        want = att.value(torch.ones(1, 1, 8, dtype=torch.float64))
    assert torch.allclose(out, want.expand_as(out), atol=1e-12)
    # the gradient reaches the offsets (sampling locations) through grid_sample
    att.offsets.bias.data.normal_()
    grad_maps = [torch.randn(1, 8, 7, 7, dtype=torch.float64), torch.randn(1, 8, 4, 4, dtype=torch.float64)]
    att(q, refs, grad_maps).sum().backward()
    assert att.offsets.bias.grad.abs().sum() > 0


def test_wrong_level_count_is_named():
    att = MSDeformableAttention(dim=8, heads=2, levels=2, anchors=1, points=1)
    with pytest.raises(ValueError, match="2 levels x 1 anchors, got 1 maps"):
        att(torch.randn(1, 3, 8), torch.rand(1, 3, 2, 1, 2), [torch.randn(1, 8, 4, 4)])
