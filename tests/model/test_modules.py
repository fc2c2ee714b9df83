"""Shapes and properties through every module of lvs6d.model."""

from __future__ import annotations

import math

import pytest
import torch

from lvs6d.model.config import config_from_dict, config_to_dict
from lvs6d.model.nets.embedding import PointEmbedding, sine_encoding
from lvs6d.model.nets.heads import rotation_from_6d
from lvs6d.model.nets.triplane import plane_layout, sample_planes
from lvs6d.model.nets.unipr import build_unipr
from lvs6d.model.nets.uvd import camera_to_uvd, right_view_u, uvd_to_camera
from lvs6d.model.nets.vae import build_shape_vae, farthest_point_indices, gaussian_kl
from lvs6d.model.presets import PRESETS, build_preset


def _K(B, H, W, f=150.0):
    return torch.tensor([[f, 0, W / 2 - 3], [0, f * 1.01, H / 2 + 2], [0, 0, 1.0]]).repeat(B, 1, 1)


def test_presets_are_the_papers_and_round_trip():
    p = PRESETS["paper"].detector
    assert (p.n_queries, p.decoder_layers, p.encoder_layers, p.dim) == (150, 3, 3, 256)
    assert (p.tpv_u, p.tpv_v, p.tpv_d, p.input_hw) == (48, 32, 64, (560, 896))
    assert PRESETS["paper"].vae.latent_dim == 64 and PRESETS["paper"].vae.width == 256
    assert p.query_init == "learned" and PRESETS["tiny"].detector.query_init == "proposals"
    for cfg in PRESETS.values():
        assert config_from_dict(config_to_dict(cfg)) == cfg
        assert all(s % 14 == 0 for s in cfg.detector.input_hw)
    cfg = build_preset("tiny", ablations=("monocular", "canonical", "cube"))
    assert cfg.detector.monocular and not cfg.vae.pose_aware and cfg.vae.normalisation == "cube"
    with pytest.raises(ValueError, match="detector.nope: unknown key"):
        build_preset("tiny", overrides={"detector.nope": 1})


def test_point_embedding_has_the_fourier_frequencies():
    emb = PointEmbedding(width=16, n_fourier=8)
    assert emb.proj.in_features == 3 * (2 * 8 + 1)
    assert torch.allclose(emb.freqs, torch.tensor([2.0 ** k * math.pi for k in range(8)]))
    assert emb(torch.rand(2, 5, 3)).shape == (2, 5, 16)
    enc = sine_encoding(torch.rand(4, 7, 3), 64)
    assert enc.shape == (4, 7, 64) and enc.abs().max() <= 1.0


def test_farthest_points_spread_and_kl():
    pts = torch.randn(2, 500, 3)
    idx = farthest_point_indices(pts, 50)
    assert idx.shape == (2, 50) and all(len(set(r.tolist())) == 50 for r in idx)
    sub = torch.gather(pts, 1, idx[..., None].expand(-1, -1, 3))
    # FPS spreads: its min pairwise distance beats the first 50 points' (random) one.
    d_fps = torch.cdist(sub, sub) + torch.eye(50) * 1e9
    d_rnd = torch.cdist(pts[:, :50], pts[:, :50]) + torch.eye(50) * 1e9
    assert (d_fps.amin((1, 2)) > d_rnd.amin((1, 2))).all()
    m, lv = torch.randn(3, 8), torch.randn(3, 8) * 0.3
    assert torch.allclose(gaussian_kl(m, lv, m, lv), torch.zeros(3), atol=1e-6)
    assert torch.allclose(gaussian_kl(m, lv), gaussian_kl(m, lv, torch.zeros(3, 8), torch.zeros(3, 8)), atol=1e-5)
    assert torch.allclose(gaussian_kl(m, lv, reduce="mean"), gaussian_kl(m, lv) / 8, atol=1e-6)


def test_vae_shapes(test_cfg):
    vae = build_shape_vae(test_cfg.vae).eval()
    mean, logvar = vae.encode(torch.rand(3, 300, 3) * 2 - 1)
    assert mean.shape == logvar.shape == (3, test_cfg.vae.latent_dim)
    assert vae.decode(mean, torch.rand(3, 40, 3)).shape == (3, 40)
    out = vae(torch.rand(2, 300, 3), torch.rand(2, 40, 3))
    L = vae.loss(out, torch.randint(0, 2, (2, 40)), 20)
    assert torch.isfinite(L.total) and L.total > 0


def test_uvd_round_trip_and_right_view():
    B, H, W = 2, 112, 168
    K, base = _K(B, H, W), torch.tensor([0.13, 0.1])
    p = torch.tensor([[[0.1, -0.05, 0.9], [-0.2, 0.1, 1.7]]]).repeat(B, 1, 1)
    q = camera_to_uvd(p, K, base, (H, W), 0.25, 3.0)
    assert torch.allclose(uvd_to_camera(q, K, base, (H, W), 0.25, 3.0), p, atol=1e-5)
    # The right camera sits at +baseline along x: the point is at x - B there, same v.
    p_r = p - torch.stack([base, torch.zeros(B), torch.zeros(B)], -1)[:, None]
    u_r_px = K[:, 0, 0, None] * p_r[..., 0] / p_r[..., 2] + K[:, 0, 2, None]
    assert torch.allclose(right_view_u(q, K, base, W, 0.25, 3.0), (u_r_px + 0.5) / W, atol=1e-5)
    # d_n = 0 at z_max and 1 at z_min
    ends = camera_to_uvd(torch.tensor([[[0, 0, 3.0], [0, 0, 0.25]]]).repeat(B, 1, 1), K, base, (H, W), 0.25, 3.0)
    assert torch.allclose(ends[..., 2], torch.tensor([[0.0, 1.0]]).repeat(B, 1), atol=1e-5)


def test_plane_layout_and_sampling():
    cells, pillars = plane_layout(4, 3, 5, 6)
    assert cells.shape == (12 + 20 + 15, 3) and pillars.shape == (47, 6, 3)
    assert ((pillars > 0) & (pillars < 1)).all()
    # UV pillars vary only in d, UD only in v, VD only in u
    for sl, axis in ((slice(0, 12), 2), (slice(12, 32), 1), (slice(32, 47), 0)):
        spread = pillars[sl].amax(1) - pillars[sl].amin(1)
        assert (spread[:, axis] > 0.5).all() and torch.allclose(spread[:, [a for a in range(3) if a != axis]], torch.zeros(1))
    # a plane holding its own coordinate samples it back at cell centres
    uv = cells[:12, :2].T.reshape(2, 3, 4)[None]       # UV plane: channel 0 = u, 1 = v
    got = sample_planes([uv, torch.zeros(1, 2, 5, 4), torch.zeros(1, 2, 5, 3)], cells[None, :12])
    assert torch.allclose(got[0], cells[:12, :2], atol=1e-6)


def test_rotation_6d_is_a_rotation():
    R = rotation_from_6d(torch.randn(10, 6))
    assert torch.allclose(R @ R.transpose(-1, -2), torch.eye(3).expand(10, 3, 3), atol=1e-5)
    assert torch.allclose(torch.linalg.det(R), torch.ones(10), atol=1e-5)


@pytest.mark.parametrize("monocular,query_init", [(False, "learned"), (False, "proposals"), (True, "proposals")])
def test_unipr_forward_shapes_and_monocular(test_cfg, monocular, query_init):
    from dataclasses import replace

    cfg = replace(test_cfg, detector=replace(test_cfg.detector, monocular=monocular, rotation_head=True,
                                             query_init=query_init))
    model = build_unipr(cfg).eval()
    H, W = cfg.detector.input_hw
    B, Q = 2, cfg.detector.n_queries
    g = torch.Generator().manual_seed(0)
    left, right = torch.rand(B, 3, H, W, generator=g), torch.rand(B, 3, H, W, generator=g)
    K, base = _K(B, H, W), torch.full((B,), 0.13)
    layers = model(left, right, K, base)
    assert len(layers) == cfg.detector.decoder_layers
    last = layers[-1]
    assert last["logits"].shape == (B, Q) and last["uvd"].shape == (B, Q, 3) and last["log_scale"].shape == (B, Q)
    assert last["latent_mean"].shape == (B, Q, cfg.vae.latent_dim) and last["rot6d"].shape == (B, Q, 6)
    d = cfg.detector
    if query_init == "proposals":
        assert last["dense"]["heat_logits"].shape == (B, d.tpv_v, d.tpv_u)
        assert last["dense"]["offset"].shape == (B, 2, d.tpv_v, d.tpv_u)
        # the first layer starts from the proposals' cells, not from the learned reference points
        assert not torch.allclose(layers[0]["ref"][0], model.decoder.ref_logit.sigmoid())
    else:
        assert "dense" not in last
        assert torch.allclose(layers[0]["ref"][0], model.decoder.ref_logit.sigmoid())
    det = model.postprocess(last, K, base)
    assert det.center_m.shape == (B, Q, 3) and det.R_cam_from_obj.shape == (B, Q, 3, 3)
    assert ((det.scores >= 0) & (det.scores <= 1)).all() and (det.scale_m > 0).all()
    with torch.no_grad():
        other = model(left, torch.rand(B, 3, H, W, generator=g), K, base)[-1]["latent_mean"]
    # the monocular model ignores the right view; the stereo one does not
    assert torch.equal(other, last["latent_mean"]) == monocular
    with pytest.raises(ValueError, match="this model takes"):
        model(left[..., :-14], right[..., :-14], K, base)


def test_frozen_vae_stays_in_eval(test_cfg):
    model = build_unipr(test_cfg)
    model.train()
    assert model.training and not model.vae.training
    assert not any(p.requires_grad for p in model.vae.parameters())
    assert len(model.detector_parameters()) == sum(1 for n, _ in model.named_parameters() if not n.startswith("vae."))


@pytest.mark.parametrize("stem", ["patch", "conv"])
def test_vit_stems_give_14_pixel_tokens_that_see_only_their_neighbourhood(stem):
    from lvs6d.model.nets.backbone import ViTBackbone

    torch.manual_seed(0)
    vit = ViTBackbone(dim=32, depth=0, heads=2, base_grid_hw=(4, 6), stem=stem).eval()
    x = torch.rand(2, 3, 56, 84)
    y = vit(x)
    assert y.shape == (2, 32, 4, 6)
    # with no transformer blocks, a token sees its own 14 x 14 patch (the conv stem: a few pixels
    # of the neighbouring patches too), nothing farther
    x2 = x.clone()
    x2[:, :, 14:28, 14:28] = torch.rand(2, 3, 14, 14)
    changed = (vit(x2) - y).abs().amax(dim=(0, 1)) > 1e-6
    assert changed[1, 1] and not changed[3:].any() and not changed[:, 3:].any()
    if stem == "patch":
        assert int(changed.sum()) == 1
    with pytest.raises(ValueError, match="vit_stem"):
        ViTBackbone(dim=32, depth=0, heads=2, base_grid_hw=(4, 6), stem="nope")
