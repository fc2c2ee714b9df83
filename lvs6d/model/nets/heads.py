"""Prediction heads on the decoder's query features, shared by every decoder layer.

Confidence logit; (u, v, d) offset from the reference point (normalised units); log scale
(``log(scale_m / SCALE_REF_M)``); mean and log-variance of the shape latent; optionally a
continuous 6D rotation (Zhou et al. 2019: two columns, Gram-Schmidt). And the small
convolutional head that the dense options (proposals, dense disparity) put on a triplane plane.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.config import latent_size


def _mlp(dim: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(dim, dim), nn.GELU(), nn.Linear(dim, out))


def plane_head(dim: int, out_channels: int) -> nn.Sequential:
    """3 x 3 conv, GroupNorm, GELU, 1 x 1 conv: a plane (B, dim, h, w) -> (B, out_channels, h, w)."""
    return nn.Sequential(nn.Conv2d(dim, dim, 3, padding=1), nn.GroupNorm(8 if dim % 8 == 0 else 1, dim),
                         nn.GELU(), nn.Conv2d(dim, out_channels, 1))


def rotation_from_6d(x: torch.Tensor) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3) rotation whose first two columns are the Gram-Schmidt of x's halves."""
    a, b = x[..., :3], x[..., 3:]
    c1 = F.normalize(a, dim=-1)
    c2 = F.normalize(b - (c1 * b).sum(-1, keepdim=True) * c1, dim=-1)
    c3 = torch.cross(c1, c2, dim=-1)
    return torch.stack([c1, c2, c3], dim=-1)


class PredictionHeads(nn.Module):
    def __init__(self, *, dim: int, latent_dim: int, rotation: bool) -> None:
        super().__init__()
        self.score = nn.Linear(dim, 1)
        self.uvd = _mlp(dim, 3)
        self.log_scale = _mlp(dim, 1)
        self.latent = _mlp(dim, 2 * latent_dim)
        self.rotation = _mlp(dim, 6) if rotation else None
        # Focal-loss prior: start at 1% confidence (RetinaNet / Deformable DETR).
        nn.init.constant_(self.score.bias, -math.log((1 - 0.01) / 0.01))
        nn.init.zeros_(self.uvd[-1].weight)
        nn.init.zeros_(self.uvd[-1].bias)

    def delta_uvd(self, h: torch.Tensor) -> torch.Tensor:
        """(B, Q, C) -> (B, Q, 3) offset of the reference point, normalised (u, v, d)."""
        return self.uvd(h)

    def forward(self, h: torch.Tensor) -> dict:
        """h (B, Q, C) -> ``logits`` (B, Q), ``log_scale`` (B, Q), ``latent_mean`` / ``latent_logvar``
        (B, Q, C_kl), ``rot6d`` (B, Q, 6) (rotation head only)."""
        mean, logvar = self.latent(h).chunk(2, dim=-1)
        out = {"logits": self.score(h)[..., 0], "log_scale": self.log_scale(h)[..., 0],
               "latent_mean": mean, "latent_logvar": logvar.clamp(-12.0, 6.0)}
        if self.rotation is not None:
            out["rot6d"] = self.rotation(h)
        return out


def build_heads(cfg) -> PredictionHeads:
    """Factory from a :class:`~lvs6d.model.config.ModelConfig` (detector + VAE latent size)."""
    return PredictionHeads(dim=cfg.detector.dim, latent_dim=latent_size(cfg.vae), rotation=cfg.detector.rotation_head)
