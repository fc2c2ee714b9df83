"""What the shape VAEs share: the Gaussian KL, the record of one step's losses, and
:class:`OccupancyVAE`, the base class with the reparameterised draw, the forward pass and the loss.

A subclass (:class:`~lvs6d.model.nets.vae.ShapeVAE`, :class:`~lvs6d.model.nets.plane_vae.TriplaneShapeVAE`)
gives ``encode``, ``decode_tokens`` and ``query_tokens`` and sets ``kl_weight`` and ``near_weight``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn


def gaussian_kl(mean: torch.Tensor, logvar: torch.Tensor, mean_ref: torch.Tensor | None = None,
                logvar_ref: torch.Tensor | None = None, reduce: str = "sum") -> torch.Tensor:
    """KL(N(mean, e^logvar) || N(mean_ref, e^logvar_ref)) per row, over the last axis.

    (..., C) -> (...). Without a reference, the standard normal. ``reduce``: "sum" (the KL of
    the diagonal Gaussians) or "mean" (per dimension, what the losses here use).
    """
    if reduce not in ("sum", "mean"):
        raise ValueError(f"reduce must be 'sum' or 'mean', got {reduce!r}")
    if mean_ref is None:
        kl = 0.5 * (mean ** 2 + logvar.exp() - 1.0 - logvar)
    else:
        kl = 0.5 * (logvar_ref - logvar + (logvar.exp() + (mean - mean_ref) ** 2) / logvar_ref.exp() - 1.0)
    return kl.sum(-1) if reduce == "sum" else kl.mean(-1)


@dataclass(frozen=True)
class VAELosses:
    """Scalar losses of one VAE step (``total`` is what is minimised)."""

    total: torch.Tensor
    bce_uniform: torch.Tensor
    bce_near: torch.Tensor
    kl: torch.Tensor


class OccupancyVAE(nn.Module):
    """Base of the shape VAEs: ``encode(surface, generator) -> (mean, logvar)``, ``decode_tokens(latent)``
    and ``query_tokens(tokens, points) -> logits`` come from the subclass; ``kl_weight`` and
    ``near_weight`` are its attributes."""

    kl_weight: float
    near_weight: float

    def encode(self, surface_points: torch.Tensor,
               generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        raise NotImplementedError

    def decode_tokens(self, latent: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def query_tokens(self, tokens: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    @staticmethod
    def sample(mean: torch.Tensor, logvar: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Reparameterised draw from N(mean, e^logvar), the shape of ``mean``."""
        eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device="cpu").to(mean.device)
        return mean + (0.5 * logvar).exp() * eps

    def decode(self, latent: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """latent (B, C), query points (B, Q, 3) in the unit-ball frame -> occupancy logits (B, Q)."""
        return self.query_tokens(self.decode_tokens(latent), points)

    def forward(self, surface_points: torch.Tensor, query_points: torch.Tensor,
                generator: torch.Generator | None = None) -> dict:
        """surface (B, N, 3), queries (B, Q, 3) -> dict of ``mean``, ``logvar`` (B, C), ``logits`` (B, Q)."""
        mean, logvar = self.encode(surface_points, generator)
        z = self.sample(mean, logvar, generator) if self.training else mean
        return {"mean": mean, "logvar": logvar, "logits": self.decode(z, query_points)}

    def loss(self, out: dict, occupancy: torch.Tensor, n_uniform: int) -> VAELosses:
        """Losses of :meth:`forward`'s output; occupancy (B, Q) in {0, 1}, the first ``n_uniform``
        queries of each row uniform in the ball, the rest near the surface."""
        bce = F.binary_cross_entropy_with_logits(out["logits"], occupancy.float(), reduction="none")  # (B, Q)
        bce_u = bce[:, :n_uniform].mean()
        bce_n = bce[:, n_uniform:].mean() if bce.shape[1] > n_uniform else bce.new_zeros(())
        kl = gaussian_kl(out["mean"], out["logvar"], reduce="mean").mean()
        total = bce_u + self.near_weight * bce_n + self.kl_weight * kl
        return VAELosses(total=total, bce_uniform=bce_u, bce_near=bce_n, kl=kl)
