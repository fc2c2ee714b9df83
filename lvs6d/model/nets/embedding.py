"""Positional embeddings: Fourier features of 3D points and sine encodings of plane coordinates."""

from __future__ import annotations

import math

import torch
from torch import nn


class PointEmbedding(nn.Module):
    """Fourier embedding of points, 3DShape2VecSet style, projected to ``width``.

    For each coordinate x: sin(2^k pi x), cos(2^k pi x) for k = 0 .. n_fourier - 1, plus x
    itself, i.e. 3 * (2 * n_fourier + 1) features, then a linear layer.
    """

    def __init__(self, *, width: int, n_fourier: int = 8) -> None:
        super().__init__()
        freqs = (2.0 ** torch.arange(n_fourier, dtype=torch.float32)) * math.pi  # (F,)
        self.register_buffer("freqs", freqs, persistent=False)
        self.proj = nn.Linear(3 * (2 * n_fourier + 1), width)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """points (..., 3) float, unit-ball frame -> (..., width)."""
        x = points[..., :, None] * self.freqs                     # (..., 3, F)
        x = torch.cat([x.sin(), x.cos()], dim=-1).flatten(-2)     # (..., 6F)
        return self.proj(torch.cat([x, points], dim=-1))          # (..., width)


def sine_encoding(coords: torch.Tensor, dim: int, temperature: float = 10000.0) -> torch.Tensor:
    """Sine / cosine encoding of normalised coordinates, DETR style.

    coords (..., k) float in [0, 1] -> (..., dim) with dim // k channels per coordinate
    (dim must divide by 2k; the last channels are zero if not).
    """
    k = coords.shape[-1]
    per = (dim // k) // 2 * 2
    i = torch.arange(per // 2, dtype=coords.dtype, device=coords.device)
    inv = temperature ** (-2.0 * i / per)                           # (per/2,)
    x = coords[..., None] * (2 * math.pi) * inv                     # (..., k, per/2)
    enc = torch.cat([x.sin(), x.cos()], dim=-1).flatten(-2)         # (..., k * per)
    if enc.shape[-1] < dim:
        enc = torch.nn.functional.pad(enc, (0, dim - enc.shape[-1]))
    return enc
