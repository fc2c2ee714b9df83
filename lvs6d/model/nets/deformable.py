"""Multi-scale deformable attention (Zhu et al. 2021, "Deformable DETR") in plain PyTorch.

Each query attends to a few points of several feature maps ("levels"): per head h, level l,
anchor a (a reference point of the query in that level, e.g. one point of a triplane cell's
pillar) and sample k, it predicts a 2D offset (in cells of level l) from the anchor and an
attention weight; the weights are normalised by a softmax over all (level, anchor, sample)
triples of the head; the output is the weighted sum of the value maps sampled bilinearly at
the offset locations (zero outside the map). The sampling is ``torch.nn.functional.grid_sample``
(``align_corners=False``, so a normalised coordinate 0 / 1 is a map's edge, as in
:mod:`lvs6d.model.nets.uvd`), which runs on any device: no custom CUDA kernel. A test compares it
with an explicit per-point bilinear loop.

Locations and reference points are normalised (x, y) in [0, 1] of each level, x along the
width.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def ms_deform_sample(values: list[torch.Tensor], locations: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """The weighted bilinear sampling of multi-scale deformable attention.

    Parameters
    ----------
    values : per level l, (B, heads, C_h, H_l, W_l) value maps (already projected, split by head).
    locations : (B, N, heads, L, K, 2) normalised (x, y) sampling locations, [0, 1] inside a map.
    weights : (B, N, heads, L, K) attention weights.

    Returns
    -------
    (B, N, heads * C_h): per query, the heads' weighted sums, concatenated head by head.
    """
    B, N, h, L, K, _ = locations.shape
    C_h = values[0].shape[2]
    out = locations.new_zeros(B * h, C_h, N)
    grid_all = 2.0 * locations - 1.0
    for lvl, val in enumerate(values):
        Hl, Wl = val.shape[-2:]
        grid = grid_all[:, :, :, lvl].permute(0, 2, 1, 3, 4).reshape(B * h, N, K, 2)
        sampled = F.grid_sample(val.reshape(B * h, C_h, Hl, Wl), grid, mode="bilinear", padding_mode="zeros",
                                align_corners=False)                                  # (B*h, C_h, N, K)
        w = weights[:, :, :, lvl].permute(0, 2, 1, 3).reshape(B * h, 1, N, K)
        out = out + (sampled * w).sum(-1)
    return out.view(B, h, C_h, N).permute(0, 3, 1, 2).reshape(B, N, h * C_h)


class MSDeformableAttention(nn.Module):
    """Queries (B, N, C) attend to ``levels`` maps around ``anchors`` reference points each.

    ``forward(query, refs, values)``: refs (B, N, L, A, 2) normalised per level; values per level
    (B, C, H_l, W_l) raw maps (projected here unless ``project_values`` is False, then they must
    already be projected). ``points`` samples per head, level and anchor.
    """

    def __init__(self, *, dim: int, heads: int, levels: int, anchors: int, points: int,
                 project_values: bool = True) -> None:
        super().__init__()
        if dim % heads:
            raise ValueError(f"deformable attention width {dim} does not divide by {heads} heads")
        self.dim, self.heads, self.L, self.A, self.K = dim, heads, levels, anchors, points
        self.offsets = nn.Linear(dim, heads * levels * anchors * points * 2)
        self.weights = nn.Linear(dim, heads * levels * anchors * points)
        self.value = nn.Linear(dim, dim) if project_values else None
        self.out = nn.Linear(dim, dim)
        # Deformable DETR's start: no dependence on the query; head i's samples point along
        # direction 2 pi i / heads, the k-th sample k + 1 cells out; uniform weights.
        nn.init.zeros_(self.offsets.weight)
        theta = torch.arange(heads, dtype=torch.float32) * (2.0 * math.pi / heads)
        d = torch.stack([theta.cos(), theta.sin()], -1)
        d = d / d.abs().max(-1, keepdim=True).values                                    # (heads, 2)
        bias = d[:, None, None, None, :] * torch.arange(1, points + 1, dtype=torch.float32)[:, None]
        with torch.no_grad():
            self.offsets.bias.copy_(bias.expand(heads, levels, anchors, points, 2).flatten())
        nn.init.zeros_(self.weights.weight)
        nn.init.zeros_(self.weights.bias)

    def project(self, values: list[torch.Tensor]) -> list[torch.Tensor]:
        """Raw maps (B, C, H, W) -> projected, split by head (B, heads, C/heads, H, W)."""
        out = []
        for v in values:
            B, C, H, W = v.shape
            if self.value is not None:
                v = self.value(v.flatten(2).transpose(1, 2)).transpose(1, 2)
            out.append(v.reshape(B, self.heads, C // self.heads, H, W))
        return out

    def forward(self, query: torch.Tensor, refs: torch.Tensor, values: list[torch.Tensor]) -> torch.Tensor:
        """query (B, N, C), refs (B, N, L, A, 2), values per level (B, C, H_l, W_l) -> (B, N, C)."""
        B, N, _ = query.shape
        h, L, A, K = self.heads, self.L, self.A, self.K
        if len(values) != L or refs.shape[2] != L or refs.shape[3] != A:
            raise ValueError(f"deformable attention built for {L} levels x {A} anchors, got {len(values)} maps "
                             f"and refs {tuple(refs.shape)}")
        sizes = torch.tensor([[v.shape[-1], v.shape[-2]] for v in values], dtype=query.dtype,
                             device=query.device)                                       # (L, 2) = (W, H)
        off = self.offsets(query).view(B, N, h, L, A, K, 2) / sizes[:, None, None, :]   # cells -> normalised
        loc = refs[:, :, None, :, :, None, :] + off                                     # (B, N, h, L, A, K, 2)
        w = self.weights(query).view(B, N, h, L * A * K).softmax(-1).view(B, N, h, L, A * K)
        out = ms_deform_sample(self.project(values), loc.reshape(B, N, h, L, A * K, 2), w)
        return self.out(out)
