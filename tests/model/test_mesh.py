"""Mesh extraction at a chosen iso-level of an analytic occupancy field."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lvs6d.model.infer.mesh import build_mesh_extractor, extract_mesh


class Ball:
    """An occupancy field with logit 10 (0.5 - |p|): the surface at logit L is the sphere of
    radius 0.5 - L / 10. It has the two calls extract_mesh makes of a VAE."""

    def decode_tokens(self, latent):
        return latent[:, None]

    def query_tokens(self, tokens, points):
        return 10.0 * (0.5 - points.norm(dim=-1))


@pytest.mark.parametrize("iso, radius", [(0.0, 0.5), (-2.0, 0.7)])
def test_surface_sits_at_the_iso_logit(iso, radius):
    pytest.importorskip("mcubes")
    m = extract_mesh(Ball(), torch.zeros(4), resolution=41, iso_logit=iso)
    r = np.linalg.norm(m.vertices, axis=1)
    assert abs(np.median(r) - radius) < 0.01 and r.max() - r.min() < 0.03


def test_factory_passes_the_configs_level(test_cfg):
    pytest.importorskip("mcubes")
    from dataclasses import replace

    f = build_mesh_extractor(replace(test_cfg, mesh_resolution=33, mesh_iso_logit=-2.0))
    r = np.linalg.norm(f(Ball(), torch.zeros(4)).vertices, axis=1)
    assert abs(np.median(r) - 0.7) < 0.02


class Blobs:
    """Several balls of different radii and centres, one per latent (latent = (cx, cy, cz, r)):
    the surfaces of a batch of objects, some of them small (three grid steps across)."""

    def decode_tokens(self, latent):
        return latent[:, None]                                      # (B, 1, 4)

    def query_tokens(self, tokens, points):
        c, r = tokens[:, :, :3], tokens[:, :, 3]                    # (B, 1, 3), (B, 1)
        return 10.0 * (r - (points - c).norm(dim=-1))


LATENTS = torch.tensor([[0.0, 0.0, 0.0, 0.5], [0.2, -0.1, 0.3, 0.3], [-0.4, 0.4, 0.0, 0.08],
                        [0.5, 0.5, 0.5, 0.3], [0.0, 0.0, 0.0, 0.99]])


@pytest.mark.parametrize("resolution", [17, 24, 40])
def test_coarse_to_fine_gives_the_full_grid_s_meshes(resolution):
    pytest.importorskip("mcubes")
    from lvs6d.model.infer.mesh import extract_meshes

    fast = extract_meshes(Blobs(), LATENTS, resolution, 0.0)
    full = extract_meshes(Blobs(), LATENTS, resolution, 0.0, coarse_to_fine=False)
    for a, b in zip(fast, full):
        assert not b.empty and np.array_equal(a.faces, b.faces)
        np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-6)


def test_coarse_to_fine_on_the_bundled_model_s_latents():
    """The bundled VAE's own latents (its training set's): the same meshes as the full grid at
    the checkpoint's resolution and level, to float32 round-off of batched evaluation."""
    pytest.importorskip("mcubes")
    from lvs6d.model.infer.mesh import extract_meshes
    from lvs6d.model.io.bundled import build_bundled
    from lvs6d.model.io.checkpoint import load_unipr

    model, cfg, state = load_unipr(build_bundled("detector"))
    bank = torch.as_tensor(np.asarray(state["extra"]["latent_bank"]["latent"]), dtype=torch.float32)
    latents = bank[np.random.default_rng(0).choice(len(bank), 6, replace=False)]
    with torch.no_grad():
        fast = extract_meshes(model.vae, latents, cfg.mesh_resolution, float(cfg.mesh_iso_logit))
        full = extract_meshes(model.vae, latents, cfg.mesh_resolution, float(cfg.mesh_iso_logit), coarse_to_fine=False)
    for a, b in zip(fast, full):
        assert not b.empty and a.faces.shape == b.faces.shape
        np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-4)     # unit-ball units: 10 um at 10 cm
