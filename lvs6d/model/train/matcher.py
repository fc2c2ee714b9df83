"""Hungarian matching of queries to ground-truth objects (scipy's ``linear_sum_assignment``).

Cost = ``cost_class`` x focal confidence cost (Deformable DETR's: the focal loss of calling the
query positive minus that of calling it negative) + ``cost_l1`` x L1 distance between the
predicted and the ground-truth (u_n, v_n, d_n, log s). The cost of a whole batch is computed in
one go and split per image; each image is then matched on its own block, so batched matching
equals per-image matching (tested).

With ``box_space="pixels"`` (the authors' release) the L1 compares (u, v) in input-image pixels
and d in disparity pixels (:func:`box_scales`: the normalised values times W, H and the
disparity span fx B (1 / z_min - 1 / z_max) of each image), log s unscaled; "normalised"
compares the [0, 1] values.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment
from torch import nn


def box_vector(uvd: torch.Tensor, log_scale: torch.Tensor) -> torch.Tensor:
    """uvd (..., 3), log_scale (...) -> (..., 4) the vector the L1 cost and loss compare."""
    return torch.cat([uvd, log_scale[..., None]], dim=-1)


def box_scales(targets: list[dict], box_space: str, image_hw: tuple[int, int] | None,
               z_range_m: tuple[float, float] | None) -> torch.Tensor | None:
    """(B, 4) per-image factors from normalised (u, v, d, log s) to the L1's space: None for
    "normalised"; for "pixels" (W, H, fx B (1 / z_min - 1 / z_max), 1), fx and B from each
    target's ``K`` (3, 3) and ``baseline_m``."""
    if box_space == "normalised":
        return None
    if box_space != "pixels":
        raise ValueError(f"loss.box_space must be 'normalised' or 'pixels', got {box_space!r}")
    if image_hw is None or z_range_m is None:
        raise ValueError("loss.box_space 'pixels' needs the input size and the depth range")
    H, W = image_hw
    rows = []
    for t in targets:
        span = float(t["K"][0, 0]) * float(t["baseline_m"]) * (1.0 / z_range_m[0] - 1.0 / z_range_m[1])
        rows.append([float(W), float(H), span, 1.0])
    return torch.tensor(rows, dtype=torch.float32)


class HungarianMatcher(nn.Module):
    def __init__(self, *, cost_class: float, cost_l1: float, focal_alpha: float, focal_gamma: float,
                 box_space: str = "normalised", image_hw: tuple[int, int] | None = None,
                 z_range_m: tuple[float, float] | None = None) -> None:
        super().__init__()
        self.cost_class, self.cost_l1 = cost_class, cost_l1
        self.alpha, self.gamma = focal_alpha, focal_gamma
        self.box_space, self.image_hw, self.z_range_m = box_space, image_hw, z_range_m
        box_scales([], box_space, image_hw, z_range_m)  # checks the settings

    @torch.no_grad()
    def cost_matrix(self, pred: dict, targets: list[dict]) -> torch.Tensor:
        """(B, Q, sum N) matching cost of every query against every target of the batch.

        pred: ``logits`` (B, Q), ``uvd`` (B, Q, 3), ``log_scale`` (B, Q); targets: per image
        ``uvd`` (N, 3), ``log_scale`` (N,).
        """
        B, Q = pred["logits"].shape
        p = pred["logits"].flatten().sigmoid()                                     # (BQ,)
        neg = (1 - self.alpha) * p ** self.gamma * -(1 - p + 1e-8).log()
        pos = self.alpha * (1 - p) ** self.gamma * -(p + 1e-8).log()
        c_cls = (pos - neg)[:, None]                                               # (BQ, 1)
        scales = box_scales(targets, self.box_space, self.image_hw, self.z_range_m)   # (B, 4) or None
        if scales is None:
            tgt = torch.cat([box_vector(t["uvd"], t["log_scale"]) for t in targets])   # (sumN, 4)
            out = box_vector(pred["uvd"], pred["log_scale"]).flatten(0, 1)             # (BQ, 4)
        else:
            sc = scales.to(pred["uvd"].device)
            tgt = torch.cat([box_vector(t["uvd"], t["log_scale"]) * sc[b] for b, t in enumerate(targets)])
            out = (box_vector(pred["uvd"], pred["log_scale"]) * sc[:, None]).flatten(0, 1)
        c_l1 = torch.cdist(out.float(), tgt.float(), p=1)                          # (BQ, sumN)
        return (self.cost_class * c_cls + self.cost_l1 * c_l1).view(B, Q, -1).cpu()

    @torch.no_grad()
    def forward(self, pred: dict, targets: list[dict]) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Per image (query indices (n,), target indices (n,)) int64, n = min(Q, N_b)."""
        sizes = [len(t["uvd"]) for t in targets]
        if sum(sizes) == 0:
            e = torch.zeros(0, dtype=torch.int64)
            return [(e, e) for _ in targets]
        C = self.cost_matrix(pred, targets)
        out = []
        for b, block in enumerate(C.split(sizes, dim=-1)):
            i, j = linear_sum_assignment(block[b].numpy()) if sizes[b] else (np.zeros(0), np.zeros(0))
            out.append((torch.as_tensor(i, dtype=torch.int64), torch.as_tensor(j, dtype=torch.int64)))
        return out


def build_matcher(cfg, detector=None) -> HungarianMatcher:
    """Factory from a :class:`~lvs6d.model.config.LossConfig` (and, for ``box_space`` "pixels",
    the :class:`~lvs6d.model.config.DetectorConfig` with the input size and depth range)."""
    space = getattr(cfg, "box_space", "normalised")
    hw = tuple(detector.input_hw) if detector is not None else None
    z = (detector.z_min_m, detector.z_max_m) if detector is not None else None
    return HungarianMatcher(cost_class=cfg.cost_class, cost_l1=cfg.cost_l1, focal_alpha=cfg.focal_alpha,
                            focal_gamma=cfg.focal_gamma, box_space=space, image_hw=hw, z_range_m=z)
