"""Dense disparity supervision of the triplane's UV plane (an auxiliary task, off in ``paper``).

An option of the detector (``detector.dense_disparity``, on in ``tiny``). A small
convolutional head on the UV plane (B, C, tpv_v, tpv_u) predicts, per cell, the normalised
disparity ``d_n`` (:mod:`lvs6d.model.nets.uvd`) of the surface the left camera sees there; its
target is the rendered left depth map, turned into disparity (d = fx B / z) and averaged over
each cell's pixels. The loss is the L1 over the cells where most pixels have a surface inside
the detector's depth range (HDRI background, 0 in the depth map, is left out).

Why: the detection losses supervise the stereo cross-attention at a handful of object centres
per image; the depth map supervises it at every cell of the plane, which is what teaches the
from-scratch features to match the two views (the lesson of BEVDepth's explicit depth
supervision). It needs ``depth_left`` in the batch (``StereoSceneDataset(contents=ItemContents(with_depth=True))``);
at prediction the head is unused.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.nets.heads import plane_head
from lvs6d.model.nets.uvd import normalised_disparity


class DenseDisparityHead(nn.Module):
    """UV plane (B, C, nv, nu) -> normalised visible-surface disparity (B, nv, nu) in (0, 1)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.head = plane_head(dim, 1)

    def forward(self, uv_plane: torch.Tensor) -> torch.Tensor:
        return self.head(uv_plane)[:, 0].sigmoid()


def dense_disparity_targets(depth_m: torch.Tensor, K: torch.Tensor, baseline_m: torch.Tensor, nv: int, nu: int,
                            z_min_m: float, z_max_m: float, min_valid: float = 0.5) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-cell targets from left depth maps.

    depth_m (B, 1, H, W) metres at the model input (0: no surface); K (B, 3, 3) of those images;
    baseline (B,) m. Returns (disparity (B, nv, nu) normalised as in :mod:`lvs6d.model.nets.uvd`, the
    mean over the cell's valid pixels; valid (B, nv, nu) bool: at least ``min_valid`` of the
    cell's pixels have a surface in [z_min_m, z_max_m]).
    """
    z = depth_m[:, 0]
    ok = (z >= z_min_m) & (z <= z_max_m)
    d_n = normalised_disparity(z.clamp(min=1e-6), K, baseline_m, z_min_m, z_max_m).clamp(0.0, 1.0)
    okf = ok.float()[:, None]
    frac = F.adaptive_avg_pool2d(okf, (nv, nu))[:, 0]                                       # (B, nv, nu)
    total = F.adaptive_avg_pool2d(torch.where(ok, d_n, torch.zeros_like(d_n))[:, None], (nv, nu))[:, 0]
    disp = total / frac.clamp(min=1e-6)
    return disp, frac >= min_valid


def dense_disparity_loss(pred: torch.Tensor, target: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Mean L1 over the valid cells (0 when there are none): pred, target (B, nv, nu), valid bool."""
    if not valid.any():
        return pred.sum() * 0.0
    return (pred - target).abs()[valid].mean()


def build_dense_disparity(cfg) -> DenseDisparityHead | None:
    """Factory from a :class:`~lvs6d.model.config.DetectorConfig`: None when the option is off."""
    return DenseDisparityHead(cfg.dim) if cfg.dense_disparity else None
