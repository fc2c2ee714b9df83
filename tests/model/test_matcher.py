"""Hungarian matching: batched equals per-image, empty targets, the obvious assignment."""

from __future__ import annotations

import pytest
import torch

from lvs6d.model.train.matcher import HungarianMatcher


def _matcher():
    return HungarianMatcher(cost_class=2.0, cost_l1=5.0, focal_alpha=0.25, focal_gamma=2.0)


def _pred(B, Q, g):
    return {"logits": torch.randn(B, Q, generator=g), "uvd": torch.rand(B, Q, 3, generator=g),
            "log_scale": torch.randn(B, Q, generator=g) * 0.3}


def _targets(sizes, g):
    return [{"uvd": torch.rand(n, 3, generator=g), "log_scale": torch.randn(n, generator=g) * 0.3} for n in sizes]


def test_batched_matching_equals_per_image():
    g = torch.Generator().manual_seed(0)
    sizes = [3, 0, 7, 1]
    pred, targets = _pred(4, 9, g), _targets(sizes, g)
    batched = _matcher()(pred, targets)
    for b, (qi, ti) in enumerate(batched):
        single = _matcher()({k: v[b:b + 1] for k, v in pred.items()}, [targets[b]])[0]
        assert torch.equal(qi, single[0]) and torch.equal(ti, single[1])
        assert len(qi) == min(9, sizes[b]) and len(set(qi.tolist())) == len(qi)


def test_empty_targets():
    g = torch.Generator().manual_seed(1)
    out = _matcher()(_pred(2, 5, g), _targets([0, 0], g))
    assert [len(q) for q, _ in out] == [0, 0]


def test_matching_finds_the_planted_queries():
    g = torch.Generator().manual_seed(2)
    pred = _pred(1, 12, g)
    targets = _targets([4], g)
    planted = torch.tensor([7, 2, 10, 0])
    pred["uvd"][0, planted] = targets[0]["uvd"]
    pred["log_scale"][0, planted] = targets[0]["log_scale"]
    qi, ti = _matcher()(pred, targets)[0]
    assert dict(zip(ti.tolist(), qi.tolist())) == dict(enumerate(planted.tolist()))


def test_pixel_box_space_scales_u_v_d_by_image_size_and_disparity_span():
    from lvs6d.model.train.matcher import box_scales

    K = torch.tensor([[600.0, 0, 400], [0, 600.0, 250], [0, 0, 1]])
    t = [{"uvd": torch.tensor([[0.5, 0.5, 0.5]]), "log_scale": torch.tensor([0.0]), "K": K,
          "baseline_m": torch.tensor(0.1)}]
    sc = box_scales(t, "pixels", (500, 800), (0.5, 2.0))
    assert torch.allclose(sc, torch.tensor([[800.0, 500.0, 600 * 0.1 * (1 / 0.5 - 1 / 2.0), 1.0]]))
    assert box_scales(t, "normalised", None, None) is None
    # the cost follows: a 0.01 error in u costs 8 pixels x cost_l1
    m = HungarianMatcher(cost_class=0.0, cost_l1=0.5, focal_alpha=0.25, focal_gamma=2.0, box_space="pixels",
                         image_hw=(500, 800), z_range_m=(0.5, 2.0))
    pred = {"logits": torch.zeros(1, 1), "uvd": torch.tensor([[[0.51, 0.5, 0.5]]]), "log_scale": torch.zeros(1, 1)}
    assert m.cost_matrix(pred, t)[0, 0, 0].item() == pytest.approx(0.5 * 8.0, rel=1e-4)
