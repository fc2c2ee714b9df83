"""Mesh extraction at a chosen iso-level of an analytic occupancy field."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lvs6d.model.mesh import build_mesh_extractor, extract_mesh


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
