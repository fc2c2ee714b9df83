"""Fixtures of the model tests: a test-sized model configuration (smaller than ``tiny``)."""

from __future__ import annotations

import pytest

pytest.importorskip("torch")

# Widths small enough that a few hundred steps run in seconds on one contended core.
TEST_OVERRIDES = {
    "detector.input_hw": [112, 168], "detector.dim": 32, "detector.heads": 2, "detector.ffn_dim": 64,
    "detector.vit_dim": 32, "detector.vit_depth": 1, "detector.vit_heads": 2, "detector.tpv_u": 12,
    "detector.tpv_v": 8, "detector.tpv_d": 12, "detector.encoder_layers": 1, "detector.decoder_layers": 2,
    "detector.n_queries": 10, "vae.width": 32, "vae.heads": 2, "vae.decoder_depth": 1, "vae.n_latent_tokens": 8,
    "vae.n_subsample": 64, "vae.n_query": 512, "loss.n_occ_queries": 64, "mesh_resolution": 24,
    # the from-scratch ViT these settings were made for (tiny's default is the frozen EfficientNet-Lite0)
    "detector.backbone": "vit", "detector.backbone_layers": [], "detector.backbone_frozen": False,
}


@pytest.fixture
def test_cfg():
    from lvs6d.model.presets import build_preset

    return build_preset("tiny", overrides=TEST_OVERRIDES)


@pytest.fixture(autouse=True)
def _one_thread():
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)  # the suite shares 2 cores; determinism too
    yield
    torch.set_num_threads(n)
