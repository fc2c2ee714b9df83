"""Pre-norm transformer blocks: self-attention, cross-attention and the feed-forward MLP.

Attention runs through ``torch.nn.functional.scaled_dot_product_attention`` (the fused /
memory-efficient kernels on CPU and GPU), so the long token sets of the triplane fit.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class Attention(nn.Module):
    """Multi-head attention of queries (B, Nq, C) over keys/values (B, Nk, C)."""

    def __init__(self, *, dim: int, heads: int, kv_dim: int | None = None, dropout: float = 0.0) -> None:
        super().__init__()
        if dim % heads:
            raise ValueError(f"attention width {dim} does not divide by {heads} heads")
        self.heads = heads
        self.dropout = dropout
        kv_dim = kv_dim or dim
        self.q = nn.Linear(dim, dim)
        self.k = nn.Linear(kv_dim, dim)
        self.v = nn.Linear(kv_dim, dim)
        self.out = nn.Linear(dim, dim)

    def forward(self, q: torch.Tensor, k: torch.Tensor, v: torch.Tensor,
                key_padding_mask: torch.Tensor | None = None) -> torch.Tensor:
        """q (B, Nq, C), k / v (B, Nk, Ckv), key_padding_mask (B, Nk) bool True = ignore -> (B, Nq, C)."""
        B, Nq, C = q.shape
        h = self.heads
        qh = self.q(q).view(B, Nq, h, C // h).transpose(1, 2)            # (B, h, Nq, C/h)
        kh = self.k(k).view(B, k.shape[1], h, C // h).transpose(1, 2)    # (B, h, Nk, C/h)
        vh = self.v(v).view(B, v.shape[1], h, C // h).transpose(1, 2)    # (B, h, Nk, C/h)
        mask = None if key_padding_mask is None else ~key_padding_mask[:, None, None, :]
        o = F.scaled_dot_product_attention(qh, kh, vh, attn_mask=mask,
                                           dropout_p=self.dropout if self.training else 0.0)
        return self.out(o.transpose(1, 2).reshape(B, Nq, C))             # (B, Nq, C)


class FeedForward(nn.Module):
    """Pre-norm MLP with a residual: x + W2 gelu(W1 norm(x))."""

    def __init__(self, *, dim: int, hidden: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.net = nn.Sequential(nn.Linear(dim, hidden), nn.GELU(), nn.Dropout(dropout), nn.Linear(hidden, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, N, C) -> (B, N, C)."""
        return x + self.net(self.norm(x))


class SelfAttentionBlock(nn.Module):
    """x + attn(norm(x)), then the feed-forward block; ``pos`` is added to queries and keys."""

    def __init__(self, *, dim: int, heads: int, ffn_dim: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.attn = Attention(dim=dim, heads=heads, dropout=dropout)
        self.ffn = FeedForward(dim=dim, hidden=ffn_dim, dropout=dropout)

    def forward(self, x: torch.Tensor, pos: torch.Tensor | None = None) -> torch.Tensor:
        """x (B, N, C), pos (B or 1, N, C) -> (B, N, C)."""
        y = self.norm(x)
        qk = y if pos is None else y + pos
        return self.ffn(x + self.attn(qk, qk, y))


class CrossAttentionBlock(nn.Module):
    """x + attn(norm(x), norm(context)), then the feed-forward block."""

    def __init__(self, *, dim: int, heads: int, ffn_dim: int, context_dim: int | None = None,
                 dropout: float = 0.0) -> None:
        super().__init__()
        self.norm_q = nn.LayerNorm(dim)
        self.norm_kv = nn.LayerNorm(context_dim or dim)
        self.attn = Attention(dim=dim, heads=heads, kv_dim=context_dim, dropout=dropout)
        self.ffn = FeedForward(dim=dim, hidden=ffn_dim, dropout=dropout)

    def forward(self, x: torch.Tensor, context: torch.Tensor, query_pos: torch.Tensor | None = None,
                context_pos: torch.Tensor | None = None) -> torch.Tensor:
        """x (B, Nq, C), context (B, Nk, Ck) -> (B, Nq, C)."""
        q = self.norm_q(x)
        kv = self.norm_kv(context)
        k = kv if context_pos is None else kv + context_pos
        return self.ffn(x + self.attn(q if query_pos is None else q + query_pos, k, kv))
