"""The triplane shape VAE: local point features pooled on three planes, a convolutional bottleneck.

Where :class:`~lvs6d.model.nets.vae.ShapeVAE` squeezes an object into one vector, this VAE keeps
space in its latent, which is what lets a small model trained on a CPU reconstruct shapes it has
not seen (local features carry over between instances; docs/model.md, "The shape VAE"):

- **Encoder.** Each surface point (unit ball, the observation frame: pose-aware) is
  Fourier-embedded and passed through a small MLP; the features are averaged into the cells of
  three axis planes (xy, xz, yz; ``plane_res`` cells a side, ConvONet style), and a convolutional
  network with strided downsampling brings each plane to ``plane_latent_res`` cells, where a 1 x 1
  convolution gives the mean and log-variance of ``plane_latent_channels`` channels. The latent is
  those three planes, flattened: (B, 3 x C x r^2). Averaging makes the encoder indifferent to how
  many points it is given.
- **Decoder.** A convolutional network upsamples the latent planes to ``2 x plane_res`` cells; a
  query point's feature is the sum of the three planes' bilinear samples at its projections, and
  an MLP of it and the point's Fourier embedding gives the occupancy logit. The planes cover the
  cube [-1, 1]^3, so a shape may lie anywhere in the ball (the completion frame of
  :mod:`lvs6d.shapes.partial`, which is off-centre).
- **Loss.** As the vecset VAE's: BCE on uniform queries + ``near_weight`` x BCE on near-surface
  ones + ``kl_weight`` x the KL per latent number.

The three planes share their convolutions; a one-hot plane id is appended to the input of the
encoder's and the decoder's first convolution so that each can tell them apart. The interface
is :class:`~lvs6d.model.nets.vae_base.OccupancyVAE`'s, as the vecset VAE's (``encode``, ``sample``,
``decode_tokens``, ``query_tokens``, ``decode``, ``forward``, ``loss``): the mesh extraction, the
detector's targets and the reports take either.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.config import latent_size
from lvs6d.model.nets.embedding import PointEmbedding
from lvs6d.model.nets.vae_base import OccupancyVAE

# (first, second) coordinate of each plane; grid_sample reads (x = width, y = height).
PLANE_AXES = ((0, 1), (0, 2), (1, 2))


def pool_on_planes(points: torch.Tensor, feats: torch.Tensor, res: int) -> torch.Tensor:
    """Mean feature per plane cell.

    points (B, N, 3) in [-1, 1] (clamped), feats (B, N, C) -> (B * 3, C, res, res), planes in
    :data:`PLANE_AXES` order, row index the second coordinate (so ``grid_sample`` reads them back
    at the same place); empty cells are 0.
    """
    B, N, C = feats.shape
    ij = ((points.clamp(-1.0, 1.0 - 1e-6) + 1.0) * 0.5 * res).long()               # (B, N, 3)
    ones = feats.new_ones(B, N, 1)
    planes = []
    for a, b in PLANE_AXES:
        idx = ij[..., b] * res + ij[..., a]                                          # (B, N)
        total = feats.new_zeros(B, res * res, C).scatter_add_(1, idx[..., None].expand(-1, -1, C), feats)
        count = feats.new_zeros(B, res * res, 1).scatter_add_(1, idx[..., None], ones)
        planes.append((total / count.clamp(min=1.0)).transpose(1, 2).reshape(B, C, res, res))
    return torch.stack(planes, 1).reshape(B * 3, C, res, res)


def sample_planes(planes: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """planes (B, 3 * C, H, W), points (B, Q, 3) -> (B, Q, C): the sum of the bilinear samples."""
    B, Q, _ = points.shape
    C = planes.shape[1] // 3
    pl = planes.reshape(B * 3, C, planes.shape[-2], planes.shape[-1])
    uv = torch.stack([points[..., list(ax)] for ax in PLANE_AXES], 1).reshape(B * 3, Q, 1, 2)
    f = F.grid_sample(pl, uv, mode="bilinear", padding_mode="border", align_corners=False)  # (B*3, C, Q, 1)
    return f.view(B, 3, C, Q).sum(1).transpose(1, 2)


def _conv_block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, padding=1), nn.GroupNorm(8, c_out), nn.GELU(),
                         nn.Conv2d(c_out, c_out, 3, padding=1), nn.GELU())


class TriplaneShapeVAE(OccupancyVAE):
    """Triplane-latent shape VAE; see the module docstring."""

    def __init__(self, cfg) -> None:
        """``cfg``: a :class:`~lvs6d.model.config.ShapeVAEConfig` with ``architecture="triplane"``."""
        super().__init__()
        res, zres = cfg.plane_res, cfg.plane_latent_res
        if res % zres or (res // zres) & (res // zres - 1):
            raise ValueError(f"vae.plane_res / vae.plane_latent_res must be a power of 2, got {res} / {zres}")
        self.res, self.zres, self.zc = res, zres, cfg.plane_latent_channels
        self.latent_dim = latent_size(cfg)
        self.kl_weight = cfg.kl_weight
        self.near_weight = cfg.near_weight
        width = cfg.width
        self.embed = PointEmbedding(width=width, n_fourier=6)
        self.point_mlp = nn.Sequential(nn.GELU(), nn.Linear(width, width), nn.GELU(), nn.Linear(width, width))
        layers: list[nn.Module] = [_conv_block(width + 3, 64)]
        c, r = 64, res
        while r > zres:
            layers += [nn.Conv2d(c, c + 32, 2, stride=2), _conv_block(c + 32, c + 32)]
            c, r = c + 32, r // 2
        self.encoder = nn.Sequential(*layers)
        self.to_latent = nn.Conv2d(c, 2 * self.zc, 1)
        nn.init.zeros_(self.to_latent.weight)
        with torch.no_grad():
            self.to_latent.bias.zero_()
            self.to_latent.bias[self.zc:] = cfg.logvar_init
        layers = [nn.Conv2d(self.zc + 3, c, 3, padding=1), _conv_block(c, c)]
        r = zres
        while r < 2 * res:
            c_next = c - 32 if c > 64 else c // 2
            layers += [nn.ConvTranspose2d(c, c_next, 2, stride=2), _conv_block(c_next, c_next)]
            c, r = c_next, r * 2
        self.decoder = nn.Sequential(*layers)
        self.plane_channels = c
        hidden = 2 * width
        self.query_feature = nn.Linear(c, hidden)
        self.query_embed = PointEmbedding(width=hidden, n_fourier=cfg.n_fourier)
        self.to_logit = nn.Sequential(nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, hidden),
                                      nn.GELU(), nn.Linear(hidden, 1))
        self.register_buffer("plane_id", torch.eye(3).view(1, 3, 3, 1, 1), persistent=False)

    def _with_plane_id(self, x: torch.Tensor, B: int) -> torch.Tensor:
        """(B * 3, C, r, r) -> (B * 3, C + 3, r, r)."""
        r = x.shape[-1]
        return torch.cat([x, self.plane_id.expand(B, 3, 3, r, r).reshape(B * 3, 3, r, r)], 1)

    def encode(self, surface_points: torch.Tensor,
               generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """surface_points (B, N, 3) -> (mean, logvar), each (B, 3 x C x r^2); ``generator`` unused
        (the encoder is deterministic)."""
        B = surface_points.shape[0]
        feats = self.point_mlp(self.embed(surface_points))                           # (B, N, W)
        h = self.encoder(self._with_plane_id(pool_on_planes(surface_points, feats, self.res), B))
        z = self.to_latent(h)                                                        # (B*3, 2C, r, r)
        mean, logvar = z[:, :self.zc], z[:, self.zc:].clamp(-12.0, 6.0)
        return mean.reshape(B, -1), logvar.reshape(B, -1)

    def decode_tokens(self, latent: torch.Tensor) -> torch.Tensor:
        """latent (B, 3 x C x r^2) -> decoded planes (B, 3 x C', 2 plane_res, 2 plane_res), to reuse
        over many query chunks."""
        B = latent.shape[0]
        z = latent.reshape(B * 3, self.zc, self.zres, self.zres)
        planes = self.decoder(self._with_plane_id(z, B))
        return planes.reshape(B, 3 * self.plane_channels, planes.shape[-2], planes.shape[-1])

    def query_tokens(self, tokens: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """tokens from :meth:`decode_tokens` (B, ...), points (B, Q, 3) -> logits (B, Q)."""
        f = self.query_feature(sample_planes(tokens, points)) + self.query_embed(points)
        return self.to_logit(f)[..., 0]
