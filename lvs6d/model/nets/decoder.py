"""The DETR decoder: object queries with learned 3D reference points in UVD space.

Each layer: self-attention among the queries, cross-attention to all triplane cells, the
triplane features sampled at the query's reference point (added), a feed-forward block; the
position head then refines the reference point (iterative refinement as in Deformable DETR,
but additive, ``uvd = ref + delta``, rather than in logit space: a sigmoid saturates for a
query far from every object, which then never recovers once matched; the next layer's reference
is ``uvd`` detached and clamped to [0, 1]). Every layer's output goes to
the shared prediction heads (:mod:`lvs6d.model.nets.heads`), which gives the auxiliary losses.

The authors' release (the ``paper`` preset): ``cross="deformable"`` replaces the dense
cross-attention and the added plane sample by a deformable cross-attention on the three planes
(each query's reference point projected onto UV, UD and VD, ``points`` samples per head and
plane; :mod:`lvs6d.model.nets.deformable`), and ``refine=False`` keeps every layer's reference
points at the initial ones (each layer's ``uvd`` is still ``ref + delta``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from lvs6d.model.nets.attention import CrossAttentionBlock, FeedForward, SelfAttentionBlock
from lvs6d.model.nets.deformable import MSDeformableAttention
from lvs6d.model.nets.embedding import sine_encoding
from lvs6d.model.nets.triplane import sample_planes
from lvs6d.model.nets.uvd import inverse_sigmoid


class DecoderLayer(nn.Module):
    def __init__(self, *, dim: int, heads: int, ffn_dim: int, dropout: float) -> None:
        super().__init__()
        self.self_attn = SelfAttentionBlock(dim=dim, heads=heads, ffn_dim=ffn_dim, dropout=dropout)
        self.point = nn.Linear(dim, dim)
        self.cross = CrossAttentionBlock(dim=dim, heads=heads, ffn_dim=ffn_dim, dropout=dropout)

    def forward(self, q, query_pos, tokens, token_pos, planes, ref):
        """q (B, Q, C), query_pos (B, Q, C), tokens (B, N, C), token_pos (1, N, C), ref (B, Q, 3)."""
        q = self.self_attn(q, query_pos)
        q = q + self.point(sample_planes(planes, ref))                              # (B, Q, C)
        return self.cross(q, tokens, query_pos=query_pos, context_pos=token_pos)


def plane_refs(uvd: torch.Tensor) -> torch.Tensor:
    """uvd (B, Q, 3) normalised -> (B, Q, 3, 1, 2) its projections onto the UV (u, v), UD (u, d)
    and VD (v, d) planes, the normalised (x, y) of each plane's map."""
    return torch.stack([uvd[..., [0, 1]], uvd[..., [0, 2]], uvd[..., [1, 2]]], dim=2)[:, :, :, None]


class DeformableDecoderLayer(nn.Module):
    """Self-attention among the queries, deformable cross-attention to the three planes, FFN."""

    def __init__(self, *, dim: int, heads: int, ffn_dim: int, points: int, dropout: float) -> None:
        super().__init__()
        self.self_attn = SelfAttentionBlock(dim=dim, heads=heads, ffn_dim=ffn_dim, dropout=dropout)
        self.norm = nn.LayerNorm(dim)
        self.cross = MSDeformableAttention(dim=dim, heads=heads, levels=3, anchors=1, points=points)
        self.drop = nn.Dropout(dropout)
        self.ffn = FeedForward(dim=dim, hidden=ffn_dim, dropout=dropout)

    def forward(self, q, query_pos, tokens, token_pos, planes, ref):
        """q (B, Q, C), query_pos (B, Q, C), planes (UV, UD, VD) maps, ref (B, Q, 3) -> (B, Q, C)."""
        q = self.self_attn(q, query_pos)
        q = q + self.drop(self.cross(self.norm(q) + query_pos, plane_refs(ref), planes))
        return self.ffn(q)


@dataclass(frozen=True)
class DecoderOptions:
    """The cross-attention ("dense" over all cells, or "deformable" on the three planes with
    ``points`` samples per head and plane) and whether the reference points are refined layer
    by layer (``refine``)."""

    cross: str = "dense"
    points: int = 4
    refine: bool = True


class UVDDecoder(nn.Module):
    """Object queries -> per-layer query features and reference points."""

    def __init__(self, *, dim: int, heads: int, ffn_dim: int, layers: int, n_queries: int, dropout: float,
                 options: DecoderOptions = DecoderOptions()) -> None:
        super().__init__()
        self.query = nn.Parameter(torch.randn(1, n_queries, dim) * 0.02)
        # Learned reference points, spread over the image and the disparity range at start.
        self.ref_logit = nn.Parameter(inverse_sigmoid(torch.rand(n_queries, 3, generator=torch.Generator().manual_seed(0))
                                                      * 0.8 + 0.1))
        self.pos_mlp = nn.Sequential(nn.Linear(dim, dim), nn.GELU(), nn.Linear(dim, dim))
        cross = options.cross
        if cross == "deformable":
            self.layers = nn.ModuleList(DeformableDecoderLayer(dim=dim, heads=heads, ffn_dim=ffn_dim,
                                                               points=options.points, dropout=dropout)
                                        for _ in range(layers))
        elif cross == "dense":
            self.layers = nn.ModuleList(DecoderLayer(dim=dim, heads=heads, ffn_dim=ffn_dim, dropout=dropout)
                                        for _ in range(layers))
        else:
            raise ValueError(f"detector.decoder_cross must be 'dense' or 'deformable', got {cross!r}")
        self.refine = options.refine
        self.norm = nn.LayerNorm(dim)
        self.dim = dim

    def forward(self, tokens: torch.Tensor, token_pos: torch.Tensor, planes: list[torch.Tensor], refine,
                init: tuple[torch.Tensor, torch.Tensor] | None = None) -> list[dict]:
        """tokens (B, N, C), token_pos (1, N, C), planes (UV, UD, VD); ``refine(h) -> delta (B, Q, 3)``,
        the position head; ``init``: (content (B, Q, C) added to the learned queries, reference
        points (B, Q, 3) replacing the learned ones) from the proposals. Returns per layer ``{"hidden": (B, Q, C),
        "ref": (B, Q, 3) before, "uvd": (B, Q, 3) refined}``."""
        B = tokens.shape[0]
        q = self.query.expand(B, -1, -1)
        if init is None:
            ref = self.ref_logit.sigmoid()[None].expand(B, -1, -1)                 # (B, Q, 3)
        else:
            q, ref = q + init[0], init[1]
        out = []
        for layer in self.layers:
            query_pos = self.pos_mlp(sine_encoding(ref, self.dim))                  # (B, Q, C)
            q = layer(q, query_pos, tokens, token_pos, planes, ref)
            h = self.norm(q)
            uvd = ref + refine(h)                                                   # (B, Q, 3)
            out.append({"hidden": h, "ref": ref, "uvd": uvd})
            if self.refine:
                ref = uvd.detach().clamp(0.0, 1.0)
        return out


def build_decoder(cfg) -> UVDDecoder:
    """Factory from a :class:`~lvs6d.model.config.DetectorConfig`."""
    return UVDDecoder(dim=cfg.dim, heads=cfg.heads, ffn_dim=cfg.decoder_ffn_dim or cfg.ffn_dim,
                      layers=cfg.decoder_layers, n_queries=cfg.n_queries, dropout=cfg.dropout,
                      options=DecoderOptions(cross=cfg.decoder_cross, points=cfg.decoder_points,
                                             refine=cfg.decoder_refine))
