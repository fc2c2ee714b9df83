"""lvs6d.model.nets.plane_vae: the triplane VAE's shapes, its indifference to the point count, its
plane pooling, and that a few steps on one shape lower its loss."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from lvs6d.model.config import latent_size
from lvs6d.model.nets.plane_vae import TriplaneShapeVAE, pool_on_planes, sample_planes
from lvs6d.model.nets.vae import build_shape_vae
from lvs6d.model.presets import TINY

CFG = replace(TINY.vae, architecture="triplane", plane_res=16, plane_latent_res=4, plane_latent_channels=8)


def test_factory_builds_it_and_the_latent_has_three_planes():
    vae = build_shape_vae(CFG)
    assert isinstance(vae, TriplaneShapeVAE)
    assert vae.latent_dim == latent_size(CFG) == 3 * 8 * 4 * 4
    pts = torch.rand(2, 300, 3) * 2 - 1
    mean, logvar = vae.encode(pts)
    assert mean.shape == logvar.shape == (2, latent_size(CFG))
    tokens = vae.decode_tokens(mean)
    assert tokens.shape[0] == 2 and tokens.shape[-1] == 2 * CFG.plane_res
    assert vae.query_tokens(tokens, pts[:, :50]).shape == (2, 50)
    assert torch.allclose(vae.decode(mean, pts[:, :50]), vae.query_tokens(tokens, pts[:, :50]))


def test_the_encoder_averages_so_repeating_points_changes_nothing():
    vae = build_shape_vae(CFG).eval()
    pts = torch.rand(1, 200, 3) * 1.6 - 0.8
    a, _ = vae.encode(pts)
    b, _ = vae.encode(torch.cat([pts, pts, pts], 1)[:, torch.randperm(600)])
    assert torch.allclose(a, b, atol=1e-5)


def test_pooled_planes_read_back_at_the_points():
    # one feature per point, constant per cell: sampling the planes at a cell centre gives the sum
    # of the three planes' means there
    pts = torch.tensor([[[-0.9, -0.9, -0.9], [0.55, 0.3, -0.2]]])
    feats = torch.tensor([[[1.0], [2.0]]])
    planes = pool_on_planes(pts, feats, 4).reshape(1, 3, 4, 4)
    assert planes.sum() == pytest.approx(3 * (1.0 + 2.0))
    cell = (torch.floor((pts + 1) * 2) + 0.5) / 2 - 1      # the centres of the points' cells
    got = sample_planes(planes.reshape(1, 3, 4, 4), cell)
    assert torch.allclose(got[0, :, 0], torch.tensor([3.0, 6.0]))


def test_a_few_steps_fit_one_shape_better():
    torch.manual_seed(0)
    vae = build_shape_vae(replace(CFG, kl_weight=1e-4))
    opt = torch.optim.Adam(vae.parameters(), 3e-3)
    d = torch.randn(1, 1024, 3)
    surf = 0.6 * d / d.norm(dim=-1, keepdim=True)            # a ball of radius 0.6
    q = torch.rand(1, 1024, 3) * 2 - 1
    occ = (q.norm(dim=-1) < 0.6).float()
    losses = []
    for _ in range(60):
        out = vae(surf, q)
        L = vae.loss(out, occ, 1024)
        opt.zero_grad()
        L.total.backward()
        opt.step()
        losses.append(float(L.bce_uniform.detach()))
    assert losses[-1] < 0.5 * losses[0]
    vae.eval()
    pred = vae(surf, q)["logits"] > 0
    assert (pred == occ.bool()).float().mean() > 0.9
