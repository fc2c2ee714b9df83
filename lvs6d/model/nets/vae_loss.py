"""The shape VAEs' loss terms: the Gaussian KL and the record of one step's losses."""

from __future__ import annotations

from dataclasses import dataclass

import torch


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
