"""Dense object proposals on the UV plane that initialise the decoder's queries (two-stage).

An option of the detector (``detector.query_init = "proposals"``; the paper's design, and the
default, is ``"learned"`` reference points). A small convolutional head on the triplane's UV
plane (B, C, tpv_v, tpv_u) predicts per cell: an objectness logit, the sub-cell offset of an
object centre's projection (in cells), and its normalised disparity. The heatmap is trained
CenterNet style (a Gaussian around each centre's cell, the penalty-reduced focal loss of
CornerNet), offsets and disparities with an L1 at the cells within ``radius`` (Chebyshev) of
each centre's cell (each cell to the nearest centre). ``radius`` 0 is CenterNet's centre cell
only; with 1, the default, a peak one cell off still regresses the true centre (on this CPU
the briefly trained heatmap often peaks next to it, and an untrained offset there is a whole
cell wrong). The ``n_queries`` best
local maxima (3 x 3 peaks first, then the other cells by score) become the first decoder
layer's reference points ``(u, v, d)`` (detached, as in Deformable DETR's two-stage variant),
and a projection of each cell's feature is added to the decoder's learned query of that rank.

Why: learned reference points learn slowly (DETR's known weakness); with them, the ``tiny``
preset still placed objects 11 px off in its 336-pixel-wide input after 28 minutes of CPU
training. Proposals start every query at a likely object instead of a fixed image point.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.nets.heads import plane_head

QUERY_INITS = ("learned", "proposals")


def _cell_centres(n: int, device) -> torch.Tensor:
    return torch.arange(n, dtype=torch.float32, device=device)


class UVProposals(nn.Module):
    """Proposal head over the UV plane; see the module docstring."""

    def __init__(self, *, dim: int, n_queries: int, tpv_u: int, tpv_v: int, radius: int = 1) -> None:
        super().__init__()
        if n_queries > tpv_u * tpv_v:
            raise ValueError(f"{n_queries} queries need at least as many UV cells (have {tpv_u} x {tpv_v})")
        if radius < 0:
            raise ValueError(f"detector.proposal_radius must be >= 0, got {radius}")
        self.n_queries = n_queries
        self.max_offset = radius + 0.5  # cells: a cell within radius of the centre's cell
        self.head = plane_head(dim, 4)
        # Focal prior: every cell starts at 1% objectness.
        nn.init.constant_(self.head[-1].bias, 0.0)
        with torch.no_grad():
            self.head[-1].bias[0] = -math.log((1 - 0.01) / 0.01)
        self.content = nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, dim))

    def forward(self, uv_plane: torch.Tensor) -> dict:
        """uv_plane (B, C, nv, nu) -> ``heat_logits`` (B, nv, nu), ``offset`` (B, 2, nv, nu) in cells
        (u, v), within +-(radius + 0.5), ``disp`` (B, nv, nu) normalised d in (0, 1)."""
        out = self.head(uv_plane)
        return {"heat_logits": out[:, 0], "offset": self.max_offset * out[:, 1:3].tanh(), "disp": out[:, 3].sigmoid()}

    def select(self, dense: dict, uv_plane: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The best cells of the dense outputs: (their projected features (B, Q, C), to add to the
        decoder's learned queries, and reference uvd (B, Q, 3) detached)."""
        B, C, nv, nu = uv_plane.shape
        with torch.no_grad():
            s = dense["heat_logits"].sigmoid()                                            # (B, nv, nu)
            peak = F.max_pool2d(s[:, None], 3, stride=1, padding=1)[:, 0] == s
            rank = torch.where(peak, s + 2.0, s).flatten(1)                               # peaks first
            idx = rank.topk(self.n_queries, dim=1).indices                                # (B, Q)
            iy, ix = idx // nu, idx % nu
            off = dense["offset"].flatten(2).gather(2, idx[:, None].expand(B, 2, -1))      # (B, 2, Q)
            d = dense["disp"].flatten(1).gather(1, idx)                                   # (B, Q)
            u = (ix.float() + 0.5 + off[:, 0]) / nu
            v = (iy.float() + 0.5 + off[:, 1]) / nv
            ref = torch.stack([u, v, d], -1).clamp(0.0, 1.0)                              # (B, Q, 3)
        feat = uv_plane.flatten(2).transpose(1, 2).gather(1, idx[..., None].expand(B, -1, C))  # (B, Q, C)
        return self.content(feat), ref


def proposal_targets(targets: list[dict], image_hw: tuple[int, int], nv: int, nu: int, radius: int = 1) -> dict:
    """Dense targets on the (nv, nu) UV grid from :func:`lvs6d.model.train.targets.build_targets`
    (``uvd``, ``center_m``, ``scale_m`` and ``K`` of each image, at the model input ``image_hw``).

    Returns ``heat`` (B, nv, nu) in [0, 1] (1 exactly at each centre's cell), ``mask`` (B, nv, nu)
    bool centre cells, ``reg_mask`` (B, nv, nu) bool the cells within ``radius`` of a centre's
    cell, ``offset`` (B, 2, nv, nu) from each such cell to its nearest centre, in cells, and
    ``disp`` (B, nv, nu) that centre's normalised disparity. The Gaussian's sigma is a third of
    the object's projected bounding-sphere radius, in cells (at least half a cell), as in CenterNet.
    """
    B = len(targets)
    H, W = image_hw
    device = targets[0]["uvd"].device
    heat = torch.zeros(B, nv, nu, device=device)
    mask = torch.zeros(B, nv, nu, dtype=torch.bool, device=device)
    reg_mask = torch.zeros(B, nv, nu, dtype=torch.bool, device=device)
    nearest = torch.full((B, nv, nu), float("inf"), device=device)  # squared cells to the cell's centre
    offset = torch.zeros(B, 2, nv, nu, device=device)
    disp = torch.zeros(B, nv, nu, device=device)
    ys, xs = _cell_centres(nv, device)[:, None], _cell_centres(nu, device)[None, :]
    for b, t in enumerate(targets):
        for k in range(len(t["uvd"])):
            cu, cv = t["uvd"][k, 0] * nu - 0.5, t["uvd"][k, 1] * nv - 0.5        # cell coordinates
            z = t["center_m"][k, 2].clamp(min=1e-3)
            r_cells = t["K"][0, 0] * t["scale_m"][k] / z * nu / W
            sigma = torch.clamp(r_cells / 3.0, min=0.5)
            g = torch.exp(-((xs - cu) ** 2 + (ys - cv) ** 2) / (2 * sigma ** 2))
            heat[b] = torch.maximum(heat[b], g)
            ix, iy = int(cu.round().clamp(0, nu - 1)), int(cv.round().clamp(0, nv - 1))
            heat[b, iy, ix] = 1.0
            mask[b, iy, ix] = True
            y0, y1, x0, x1 = max(iy - radius, 0), min(iy + radius, nv - 1) + 1, max(ix - radius, 0), min(ix + radius, nu - 1) + 1
            du, dv = cu - xs[:, x0:x1], cv - ys[y0:y1]                             # (1, w), (h, 1)
            dist = du ** 2 + dv ** 2                                               # (h, w)
            win = dist < nearest[b, y0:y1, x0:x1]
            nearest[b, y0:y1, x0:x1] = torch.where(win, dist, nearest[b, y0:y1, x0:x1])
            reg_mask[b, y0:y1, x0:x1] |= win
            offset[b, 0, y0:y1, x0:x1] = torch.where(win, du.expand_as(dist), offset[b, 0, y0:y1, x0:x1])
            offset[b, 1, y0:y1, x0:x1] = torch.where(win, dv.expand_as(dist), offset[b, 1, y0:y1, x0:x1])
            disp[b, y0:y1, x0:x1] = torch.where(win, t["uvd"][k, 2], disp[b, y0:y1, x0:x1])
    return {"heat": heat, "mask": mask, "reg_mask": reg_mask, "offset": offset, "disp": disp}


def proposal_losses(dense: dict, tgt: dict, num: float) -> dict[str, torch.Tensor]:
    """``loss_heat`` (penalty-reduced focal, alpha 2, beta 4), ``loss_offset`` and ``loss_disp``
    (L1 at the ``reg_mask`` cells), each summed and divided by ``num`` objects."""
    logit = dense["heat_logits"]
    p = logit.sigmoid().clamp(1e-4, 1 - 1e-4)
    pos = tgt["heat"] >= 1.0
    log_p, log_1p = F.logsigmoid(logit), F.logsigmoid(-logit)
    l_pos = -((1 - p) ** 2 * log_p)[pos].sum()
    l_neg = -((1 - tgt["heat"]) ** 4 * p ** 2 * log_1p)[~pos].sum()
    m = tgt["reg_mask"]
    l_off = (dense["offset"] - tgt["offset"]).abs().sum(1)[m].sum()
    l_disp = (dense["disp"] - tgt["disp"]).abs()[m].sum()
    return {"loss_heat": (l_pos + l_neg) / num, "loss_offset": l_off / num, "loss_disp": l_disp / num}


def build_proposals(cfg) -> UVProposals | None:
    """Factory from a :class:`~lvs6d.model.config.DetectorConfig`: None for learned queries."""
    if cfg.query_init not in QUERY_INITS:
        raise ValueError(f"detector.query_init must be one of {QUERY_INITS}, got {cfg.query_init!r}")
    if cfg.query_init == "learned":
        return None
    return UVProposals(dim=cfg.dim, n_queries=cfg.n_queries, tpv_u=cfg.tpv_u, tpv_v=cfg.tpv_v,
                       radius=cfg.proposal_radius)
