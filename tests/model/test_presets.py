"""The ``paper`` preset is the authors' release; it builds, and a reduced copy of its structure runs."""

from __future__ import annotations

import json

import pytest
import torch

from lvs6d.model.nets import dinov2 as dn
from lvs6d.model.presets import build_preset
from lvs6d.model.report.summary import describe_config, part_parameters

# From the authors' release (github xingyoujun/unipr, projects/configs/unipr/unipr_dinov2_uvd.py,
# uniprhead.py, models_ae.py, inference.py): queries, layers, VAE latent, optimiser, loss weights.
AUTHORS = {"num_queries": 150, "encoder_layers": 3, "decoder_layers": 3, "latent_dim": 64, "lr": 2e-4,
           "weight_decay": 0.01, "grad_clip": 35.0, "epochs": 24, "w_cls": 4.0, "w_l1": 0.06, "w_kl": 0.001,
           "w_occ": 20.0, "backbone_frozen": True}


def _describe(capsys, *args) -> tuple[int, str, str]:
    from lvs6d.cli import main

    rc = main(["describe", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_describe_json_of_paper_matches_the_authors_values(capsys):
    rc, out, _ = _describe(capsys, "--preset", "paper", "--json")
    assert rc == 0
    rep = json.loads(out)
    assert {k: rep[k] for k in AUTHORS} == AUTHORS
    # and the rest of the table in docs/model.md
    assert rep["backbone"] == "dinov2_vitb14_reg4" and rep["backbone_layers"] == [8, 11]
    assert rep["pillar_points"] == [32, 24, 32] and rep["feature_levels"] == 2
    assert rep["tpv_self_attention"] == "deformable" and rep["encoder_ffn_dim"] == 512
    assert rep["decoder_cross"] == "deformable" and rep["decoder_ffn_dim"] == 2048 and not rep["decoder_refine"]
    assert rep["cost_class"] == 4.0 and rep["cost_l1"] == 0.06 and rep["box_space"] == "pixels"
    assert rep["vae_blocks"] == 24 and rep["mesh_iso_logit"] == -2.0 and rep["grid_mask"] > 0
    # disparities 64 .. 256 px at the 896-px input of the default rig (fx 1437.195 px at 1920, B 0.13 m)
    fb = 1437.195 * 896 / 1920 * 0.13
    assert rep["depth_range_m"] == pytest.approx([fb / 256, fb / 64], abs=1e-4)
    assert rep["parts"]["backbone"] == {"trainable": 0, "frozen": 86_583_552}


def test_describe_table_and_set_overrides(capsys):
    rc, out, _ = _describe(capsys, "--preset", "tiny", "--set", "detector.n_queries=7")
    assert rc == 0 and "backbone" in out
    row = next(line for line in out.splitlines() if "num_queries" in line)
    assert row.split()[-1] == "7"
    rc, _, err = _describe(capsys, "--preset", "tiny", "--set", "detector.n_queries=0")
    assert rc == 2 and "detector.n_queries" in err


def test_tiny_counts_are_the_built_models():
    from lvs6d.model.nets.unipr import build_unipr

    cfg = build_preset("tiny", overrides={"detector.backbone": "vit", "detector.backbone_layers": [],
                                          "detector.backbone_frozen": False})
    counts = part_parameters(cfg)
    m = build_unipr(cfg)
    assert counts["backbone"]["trainable"] == sum(p.numel() for p in m.backbone.parameters())
    assert sum(v["trainable"] for v in counts.values()) == sum(p.numel() for p in m.detector_parameters())
    assert counts["vae"]["trainable"] == 0


# A reduced copy of the paper's structure: every switch as in the preset, small widths.
REDUCED = {"detector.input_hw": [112, 168], "detector.dim": 32, "detector.heads": 2, "detector.ffn_dim": 64,
           "detector.decoder_ffn_dim": 96, "detector.tpv_u": 12, "detector.tpv_v": 8, "detector.tpv_d": 12,
           "detector.pillar_points_planes": [6, 4, 6], "detector.n_queries": 10, "vae.width": 32, "vae.heads": 2,
           "vae.decoder_depth": 2, "vae.n_latent_tokens": 8, "vae.n_subsample": 64, "loss.n_occ_queries": 32}


def test_reduced_paper_structure_trains_one_step_on_cpu(tmp_path, monkeypatch):
    from lvs6d.model.nets.unipr import build_unipr
    from lvs6d.model.train.criterion import build_criterion
    from tests.model.test_backbone import official_layout

    monkeypatch.setitem(dn.DINOV2_ARCHS, "vitb14", (32, 12, 2))
    path = tmp_path / "dinov2_reduced_reg4.pth"
    torch.save(official_layout(32, 12, 4), path)
    cfg = build_preset("paper", overrides={**REDUCED, "detector.backbone_checkpoint": str(path)})
    torch.manual_seed(0)
    model = build_unipr(cfg)
    assert sum(p.numel() for p in model.backbone.parameters() if p.requires_grad) == 0
    H, W = cfg.detector.input_hw
    K = torch.tensor([[[120.0, 0, W / 2], [0, 120.0, H / 2], [0, 0, 1]]])
    x = torch.rand(1, 3, H, W)
    model.train()
    layers = model(x, x.flip(-1), K, torch.tensor([0.13]))
    assert len(layers) == 3 and layers[-1]["uvd"].shape == (1, 10, 3)
    # no refinement: every layer starts from the same reference points
    assert torch.equal(layers[0]["ref"], layers[2]["ref"])
    targets = [{"uvd": torch.tensor([[0.4, 0.5, 0.5]]), "log_scale": torch.tensor([0.2]),
                "latent_mean": torch.zeros(1, 64), "latent_logvar": torch.zeros(1, 64),
                "occ_points": torch.rand(1, 32, 3) * 2 - 1, "occ_labels": (torch.rand(1, 32) > 0.5).float(),
                "K": K[0], "baseline_m": torch.tensor(0.13)}]
    losses = build_criterion(cfg, model.vae)(layers, targets, torch.Generator().manual_seed(0))
    losses["loss"].backward()
    grads = {n for n, p in model.named_parameters() if p.grad is not None and p.grad.abs().sum() > 0}
    assert any(n.startswith("triplane.layers.0.stereo.planes.1.") for n in grads)   # the UD plane's attention
    assert any(n.startswith("triplane.layers.0.cross_plane.attn.") for n in grads)
    assert any(n.startswith("decoder.layers.2.cross.") for n in grads)
    assert not any(n.startswith("backbone.") for n in grads)


def test_paper_builds_at_full_size_on_the_meta_device():
    rep = describe_config(build_preset("paper"))
    parts = rep["parts"]
    assert parts["vae"]["frozen"] > 25e6 and rep["vae_blocks"] == 24
    assert 15e6 < rep["detector_trainable"] < 60e6
