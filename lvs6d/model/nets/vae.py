"""The pose-aware shape VAE (3DShape2VecSet style, one latent per object).

Encoder: the object's surface points (unit ball, spherical voxel space, in its pose) are
Fourier-embedded; a subsample of them (farthest-point or random) cross-attends to all of them;
one learned object token attends to that set; two heads give the mean and log-variance of a
``latent_dim`` Gaussian. Decoder: the latent is expanded into ``n_latent_tokens`` point latents,
refined by self-attention, and embedded query points cross-attend to them; an MLP gives
occupancy logits. Loss: BCE on uniform queries + ``near_weight`` x BCE on near-surface ones +
``kl_weight`` x KL to N(0, I), the KL taken per latent dimension (the mean over the ``latent_dim``
dimensions, the convention of 3DShape2VecSet's KL term; summed over them, 1e-3 x KL outweighed
what the latent bought the reconstruction early on and the posterior collapsed to the prior).
The log-variance head starts at ``logvar_init`` (a narrow posterior), so the sampled latent
carries the encoder's signal from the first step instead of unit noise.
"""

from __future__ import annotations

import torch
from torch import nn

from lvs6d.model.nets.attention import CrossAttentionBlock, SelfAttentionBlock
from lvs6d.model.nets.embedding import PointEmbedding
from lvs6d.model.nets.plane_vae import TriplaneShapeVAE
from lvs6d.model.nets.vae_base import OccupancyVAE, VAELosses, gaussian_kl

__all__ = ["OccupancyVAE", "ShapeVAE", "TriplaneShapeVAE", "VAELosses", "build_shape_vae", "farthest_point_indices",
           "gaussian_kl"]


def farthest_point_indices(points: torch.Tensor, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Farthest-point sampling: points (B, N, 3) -> (B, n) int64 indices.

    Starts from a random point per row (``generator``; index 0 when None), then repeatedly takes
    the point farthest from those chosen.
    """
    B, N, _ = points.shape
    n = min(n, N)
    idx = torch.zeros(B, n, dtype=torch.long, device=points.device)
    if generator is not None:
        idx[:, 0] = torch.randint(0, N, (B,), generator=generator, device="cpu").to(points.device)
    dist = torch.full((B, N), float("inf"), device=points.device, dtype=points.dtype)
    rows = torch.arange(B, device=points.device)
    for i in range(1, n):
        last = points[rows, idx[:, i - 1]]                                   # (B, 3)
        dist = torch.minimum(dist, ((points - last[:, None]) ** 2).sum(-1))  # (B, N)
        idx[:, i] = dist.argmax(dim=1)
    return idx


class ShapeVAE(OccupancyVAE):
    """Shape VAE with one latent per object; see the module docstring."""

    def __init__(self, cfg) -> None:
        """``cfg``: a :class:`~lvs6d.model.config.ShapeVAEConfig` (the fields the network and its
        loss use: widths, tokens, depths, subsampling, the KL and near-surface weights)."""
        super().__init__()
        width, heads, latent_dim, n_latent_tokens = cfg.width, cfg.heads, cfg.latent_dim, cfg.n_latent_tokens
        if cfg.subsample not in ("fps", "random"):
            raise ValueError(f"subsample must be 'fps' or 'random', got {cfg.subsample!r}")
        self.n_subsample = cfg.n_subsample
        self.subsample = cfg.subsample
        self.latent_dim = latent_dim
        self.kl_weight = cfg.kl_weight
        self.near_weight = cfg.near_weight
        self.embed = PointEmbedding(width=width, n_fourier=cfg.n_fourier)
        self.encode_points = CrossAttentionBlock(dim=width, heads=heads, ffn_dim=4 * width)
        self.object_token = nn.Parameter(torch.randn(1, 1, width) * 0.02)
        self.encode_object = CrossAttentionBlock(dim=width, heads=heads, ffn_dim=4 * width)
        self.norm_latent = nn.LayerNorm(width)
        self.to_mean = nn.Linear(width, latent_dim)
        self.to_logvar = nn.Linear(width, latent_dim)
        nn.init.zeros_(self.to_logvar.weight)
        nn.init.constant_(self.to_logvar.bias, cfg.logvar_init)
        self.n_latent_tokens = n_latent_tokens
        self.expand = nn.Linear(latent_dim, n_latent_tokens * width)
        self.token_pos = nn.Parameter(torch.randn(1, n_latent_tokens, width) * 0.02)
        self.blocks = nn.ModuleList(SelfAttentionBlock(dim=width, heads=heads, ffn_dim=4 * width)
                                    for _ in range(cfg.decoder_depth))
        self.decode_queries = CrossAttentionBlock(dim=width, heads=heads, ffn_dim=4 * width)
        self.to_logit = nn.Sequential(nn.LayerNorm(width), nn.Linear(width, width), nn.GELU(), nn.Linear(width, 1))

    # -- encoder -----------------------------------------------------------------------------

    def encode(self, surface_points: torch.Tensor,
               generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """surface_points (B, N, 3), unit ball -> (mean, logvar), each (B, latent_dim).

        The subsample is farthest-point (deterministic without ``generator``) or random.
        """
        B, N, _ = surface_points.shape
        m = min(self.n_subsample, N)
        if self.subsample == "fps":
            idx = farthest_point_indices(surface_points.detach(), m, generator)       # (B, m)
        else:
            idx = torch.stack([torch.randperm(N, generator=generator)[:m] for _ in range(B)]).to(surface_points.device)
        sub = torch.gather(surface_points, 1, idx[..., None].expand(B, m, 3))         # (B, m, 3)
        tokens = self.encode_points(self.embed(sub), self.embed(surface_points))      # (B, m, W)
        obj = self.encode_object(self.object_token.expand(B, -1, -1), tokens)         # (B, 1, W)
        h = self.norm_latent(obj[:, 0])                                               # (B, W)
        return self.to_mean(h), self.to_logvar(h).clamp(-12.0, 6.0)

    # -- decoder -----------------------------------------------------------------------------

    def decode_tokens(self, latent: torch.Tensor) -> torch.Tensor:
        """latent (B, C) -> point latents (B, L, W), to reuse over many query chunks."""
        x = self.expand(latent).view(latent.shape[0], self.n_latent_tokens, -1) + self.token_pos  # (B, L, W)
        for blk in self.blocks:
            x = blk(x)
        return x

    def query_tokens(self, tokens: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """tokens (B, L, W) from :meth:`decode_tokens`, points (B, Q, 3) -> logits (B, Q)."""
        q = self.decode_queries(self.embed(points), tokens)                          # (B, Q, W)
        return self.to_logit(q)[..., 0]



def build_shape_vae(cfg) -> nn.Module:
    """Factory from a :class:`~lvs6d.model.config.ShapeVAEConfig`: this module's :class:`ShapeVAE`
    ("vecset") or :class:`~lvs6d.model.nets.plane_vae.TriplaneShapeVAE` ("triplane")."""
    if getattr(cfg, "architecture", "vecset") == "triplane":
        return TriplaneShapeVAE(cfg)
    return ShapeVAE(cfg)
