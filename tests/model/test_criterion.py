"""SetCriterion: finite losses with and without objects, gradients, the focal loss."""

from __future__ import annotations

import pytest
import torch

from lvs6d.model.nets.vae import build_shape_vae
from lvs6d.model.train.criterion import build_criterion, sigmoid_focal_loss


def _layers(cfg, B, g, rot=False):
    Q, C = cfg.detector.n_queries, cfg.vae.latent_dim
    out = []
    for _ in range(cfg.detector.decoder_layers):
        d = {"logits": torch.randn(B, Q, generator=g), "uvd": torch.rand(B, Q, 3, generator=g),
             "log_scale": torch.randn(B, Q, generator=g), "latent_mean": torch.randn(B, Q, C, generator=g),
             "latent_logvar": torch.randn(B, Q, C, generator=g) * 0.1}
        if rot:
            d["rot6d"] = torch.randn(B, Q, 6, generator=g)
        out.append({k: v.requires_grad_() for k, v in d.items()})
    return out


def _targets(cfg, sizes, g):
    C, n_occ = cfg.vae.latent_dim, 16
    return [{"uvd": torch.rand(n, 3, generator=g), "log_scale": torch.randn(n, generator=g),
             "latent_mean": torch.randn(n, C, generator=g), "latent_logvar": torch.zeros(n, C),
             "occ_points": torch.rand(n, n_occ, 3, generator=g) * 2 - 1,
             "occ_labels": (torch.rand(n, n_occ, generator=g) > 0.5).float(),
             "R_cam_from_obj": torch.eye(3).expand(n, 3, 3)} for n in sizes]


def test_losses_with_and_without_objects(test_cfg):
    g = torch.Generator().manual_seed(0)
    crit = build_criterion(test_cfg, build_shape_vae(test_cfg.vae).eval())
    for sizes in ([2, 0, 3], [0, 0, 0]):
        layers = _layers(test_cfg, 3, g, rot=True)
        out = crit(layers, _targets(test_cfg, sizes, g), torch.Generator().manual_seed(0))
        assert all(torch.isfinite(v) for v in out.values())
        terms = {"loss_focal", "loss_uvd", "loss_scale", "loss_kl", "loss_occ", "loss_rot"}
        assert terms <= set(out) and {f"{t}_0" for t in terms} <= set(out)  # aux losses of layer 0
        out["loss"].backward()
        assert layers[-1]["logits"].grad.abs().sum() > 0
        if sum(sizes) == 0:
            assert out["loss_uvd"] == 0 and out["loss_kl"] == 0 and out["loss_focal"] > 0
        else:
            assert layers[-1]["uvd"].grad.abs().sum() > 0 and layers[-1]["latent_mean"].grad.abs().sum() > 0


def test_focal_loss_down_weights_easy_examples():
    t = torch.tensor([1.0, 1.0, 0.0, 0.0])
    loss = sigmoid_focal_loss(torch.tensor([4.0, 0.0, -4.0, 0.0]), t, 0.25, 2.0)
    assert loss[0] < loss[1] / 100 and loss[2] < loss[3] / 100
    ce = torch.nn.functional.binary_cross_entropy_with_logits(torch.zeros(1), torch.ones(1))
    assert torch.allclose(loss[1], 0.25 * 0.25 * ce)  # alpha (1 - p)^2 CE at p = 0.5


def test_the_total_weighs_each_term_by_its_full_name(test_cfg):
    from dataclasses import replace

    from lvs6d.model.train.criterion import loss_weights

    L = replace(test_cfg.loss, w_class=3.0, w_uvd=0.5, w_kl=7.0, w_rot=0.25)
    cfg = replace(test_cfg, loss=L)
    crit = build_criterion(cfg, build_shape_vae(cfg.vae).eval())
    g = torch.Generator().manual_seed(1)
    out = crit(_layers(cfg, 2, g, rot=True), _targets(cfg, [2, 1], g), torch.Generator().manual_seed(0))
    terms = set(out) - {"loss"}
    # every term the criterion returned has its weight, under its own name (aux copies included)
    assert terms <= set(crit.weight_dict) and "loss_focal_0" in terms
    assert crit.weight_dict["loss_focal"] == crit.weight_dict["loss_focal_0"] == 3.0
    assert crit.weight_dict["loss_kl_0"] == 7.0 and crit.weight_dict["loss_rot"] == 0.25
    expected = sum(crit.weight_dict[k] * out[k] for k in out if k != "loss")
    assert torch.allclose(out["loss"], expected)
    assert not any(k.endswith("_1") for k in loss_weights(L, 2))          # 2 layers: one auxiliary copy
    assert not any(k.endswith("_0") for k in loss_weights(replace(L, aux_loss=False), 2))
    crit.weight_dict.pop("loss_uvd")
    with pytest.raises(KeyError, match="no weight for loss_uvd"):
        crit(_layers(cfg, 2, g, rot=True), _targets(cfg, [2, 1], g))
