"""Hungarian matching: batched equals per-image, empty targets, the obvious assignment."""

from __future__ import annotations

import torch

from lvs6d.model.matcher import HungarianMatcher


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
