"""Triplane (TPV) features in UVD space and their encoder.

Three planes of learned cell embeddings: UV (tpv_v x tpv_u), UD (tpv_d x tpv_u) and VD
(tpv_d x tpv_v), d being the normalised disparity (:mod:`lvs6d.model.nets.uvd`). Each encoder layer
runs

1. **stereo cross-attention**: every cell owns a pillar of reference points along its missing
   axis (a UV cell spans d, a UD cell spans v, a VD cell spans u); each point (u, v, d) is
   projected to the left image at (u, v) and to the right at (u - d, v), and the cell samples
   both feature maps around those projections with learned offsets and attention weights
   (deformable attention, in plain PyTorch through ``grid_sample``);
2. **cross-plane self-attention** over the cells of all three planes;
3. a feed-forward block.

The authors' release (the ``paper`` preset) makes both attentions deformable
(:mod:`lvs6d.model.nets.deformable`): with ``pillar_points_planes`` each plane has its own pillar
length (32 / 24 / 32 points for UV / UD / VD) and its own multi-scale deformable attention over
the feature levels of both views (levels = views x backbone scales, 1 sample per pillar point),
and with ``self_attention="deformable"`` the cross-plane attention is TPVFormer's cross-view
hybrid attention: each cell projects ``cross_view_points`` anchors along its missing axis onto
the three planes and samples each plane around them (the planes are the three levels).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.nets.attention import FeedForward, SelfAttentionBlock
from lvs6d.model.nets.backbone import feature_level_hw, unpack_levels
from lvs6d.model.nets.deformable import MSDeformableAttention
from lvs6d.model.nets.embedding import sine_encoding
from lvs6d.model.nets.uvd import right_view_u


def _centres(n: int) -> torch.Tensor:
    return (torch.arange(n, dtype=torch.float32) + 0.5) / n


def plane_layout(nu: int, nv: int, nd: int, n_pillar: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Cell coordinates and pillars of the three planes, in normalised (u, v, d).

    Returns
    -------
    cells : (N, 3) float32
        The cell centres: UV cells (row-major over v, u) with d = 0.5, UD cells (over d, u) with
        v = 0.5, VD cells (over d, v) with u = 0.5; N = nv nu + nd nu + nd nv.
    pillars : (N, P, 3) float32
        P reference points per cell, spread evenly along the cell's missing axis.
    """
    cu, cv, cd, cp = _centres(nu), _centres(nv), _centres(nd), _centres(n_pillar)
    half = torch.full((1,), 0.5)

    def grid(a, b):  # rows a, cols b -> (len(a) * len(b), 2)
        A, B_ = torch.meshgrid(a, b, indexing="ij")
        return torch.stack([A.flatten(), B_.flatten()], -1)

    vu, du, dv = grid(cv, cu), grid(cd, cu), grid(cd, cv)
    cells = torch.cat([torch.stack([vu[:, 1], vu[:, 0], half.expand(len(vu))], -1),
                       torch.stack([du[:, 1], half.expand(len(du)), du[:, 0]], -1),
                       torch.stack([half.expand(len(dv)), dv[:, 1], dv[:, 0]], -1)])
    n_uv, n_ud = len(vu), len(du)
    pillars = cells[:, None, :].repeat(1, n_pillar, 1)                             # (N, P, 3)
    pillars[:n_uv, :, 2] = cp                                                      # UV: along d
    pillars[n_uv:n_uv + n_ud, :, 1] = cp                                           # UD: along v
    pillars[n_uv + n_ud:, :, 0] = cp                                               # VD: along u
    return cells, pillars


class StereoDeformableAttention(nn.Module):
    """Cells sample the left / right feature maps around their pillars' projections.

    Offsets are predicted per head, pillar point and sample, in feature-map cells, shared by
    both views (the same 3D point); the attention weights are per view and are normalised
    jointly over views, pillar points and samples.
    """

    def __init__(self, *, dim: int, heads: int, n_pillar: int, n_samples: int, n_views: int) -> None:
        super().__init__()
        self.heads, self.P, self.S, self.V = heads, n_pillar, n_samples, n_views
        self.offsets = nn.Linear(dim, heads * n_pillar * n_samples * 2)
        self.weights = nn.Linear(dim, heads * n_views * n_pillar * n_samples)
        self.value = nn.Linear(dim, dim)
        self.out = nn.Linear(dim, dim)
        nn.init.zeros_(self.offsets.weight)
        # Start with samples spread on a small ring around each projection.
        ang = torch.arange(heads * n_pillar * n_samples, dtype=torch.float32) * 2.399963
        nn.init.constant_(self.offsets.bias, 0.0)
        with torch.no_grad():
            self.offsets.bias.copy_(torch.stack([ang.cos(), ang.sin()], -1).flatten() * 0.5)
        nn.init.zeros_(self.weights.weight)
        nn.init.zeros_(self.weights.bias)

    def forward(self, query: torch.Tensor, ref_views: list[torch.Tensor], feats: list[torch.Tensor]) -> torch.Tensor:
        """query (B, N, C); ref_views: per view (B, N, P, 2) normalised (u, v) in [0, 1];
        feats: per view (B, C, h, w) -> (B, N, C)."""
        B, N, C = query.shape
        h, P, S, V = self.heads, self.P, self.S, len(feats)
        fh, fw = feats[0].shape[-2:]
        off = self.offsets(query).view(B, N, h, P, S, 2)
        off = off / torch.tensor([fw, fh], dtype=query.dtype, device=query.device)   # cells -> normalised
        w = self.weights(query).view(B, N, h, self.V, P * S)[:, :, :, :V]
        w = w.flatten(3).softmax(-1).view(B, N, h, V, P * S)                          # (B, N, h, V, P*S)
        out = query.new_zeros(B * h, C // h, N)
        for vi, (ref, feat) in enumerate(zip(ref_views, feats)):
            val = self.value(feat.flatten(2).transpose(1, 2))                          # (B, hw, C)
            val = val.view(B, fh * fw, h, C // h).permute(0, 2, 3, 1).reshape(B * h, C // h, fh, fw)
            loc = ref[:, :, None, :, None, :] + off                                    # (B, N, h, P, S, 2)
            grid = (2.0 * loc - 1.0).permute(0, 2, 1, 3, 4, 5).reshape(B * h, N, P * S, 2)
            sampled = F.grid_sample(val, grid, mode="bilinear", padding_mode="zeros",
                                    align_corners=False)                               # (B*h, C/h, N, P*S)
            wv = w[:, :, :, vi].permute(0, 2, 1, 3).reshape(B * h, 1, N, P * S)
            out = out + (sampled * wv).sum(-1)                                         # (B*h, C/h, N)
        out = out.view(B, h, C // h, N).permute(0, 3, 1, 2).reshape(B, N, C)
        return self.out(out)


class TriplaneEncoderLayer(nn.Module):
    """Stereo cross-attention, cross-plane self-attention, feed-forward."""

    def __init__(self, *, dim: int, heads: int, ffn_dim: int, n_pillar: int, n_samples: int, n_views: int,
                 dropout: float) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.stereo = StereoDeformableAttention(dim=dim, heads=heads, n_pillar=n_pillar, n_samples=n_samples,
                                                n_views=n_views)
        self.ffn1 = FeedForward(dim=dim, hidden=ffn_dim, dropout=dropout)
        self.cross_plane = SelfAttentionBlock(dim=dim, heads=heads, ffn_dim=ffn_dim, dropout=dropout)

    def forward(self, x, pos, ref_views, feats):
        """x (B, N, C), pos (1, N, C) -> (B, N, C)."""
        x = self.ffn1(x + self.stereo(self.norm(x) + pos, ref_views, feats))
        return self.cross_plane(x, pos)


def plane_pillars(nu: int, nv: int, nd: int, n_pillar: tuple[int, int, int]) -> list[torch.Tensor]:
    """Per plane (UV, UD, VD), its cells' pillars (N_p, P_p, 3) normalised (u, v, d), P_p points each."""
    out = []
    for p, n in enumerate(n_pillar):
        _, pillars = plane_layout(nu, nv, nd, n)
        n_uv, n_ud = nv * nu, nd * nu
        out.append([pillars[:n_uv], pillars[n_uv:n_uv + n_ud], pillars[n_uv + n_ud:]][p])
    return out


def cross_view_refs(nu: int, nv: int, nd: int, anchors: int) -> torch.Tensor:
    """(N, 3, A, 2): each cell's A anchors along its missing axis projected onto the UV (u, v),
    UD (u, d) and VD (v, d) planes, normalised (x, y) of each plane's map."""
    _, pillars = plane_layout(nu, nv, nd, anchors)                                   # (N, A, 3)
    return torch.stack([pillars[..., [0, 1]], pillars[..., [0, 2]], pillars[..., [1, 2]]], dim=1)


def tokens_to_planes(tokens: torch.Tensor, shape_uvd: tuple[int, int, int]) -> list[torch.Tensor]:
    """tokens (B, N, C) -> [UV (B, C, nv, nu), UD (B, C, nd, nu), VD (B, C, nd, nv)]."""
    nu, nv, nd = shape_uvd
    B, _, C = tokens.shape
    uv, ud, vd = tokens.split((nv * nu, nd * nu, nd * nv), dim=1)
    return [p.transpose(1, 2).reshape(B, C, r, c) for p, (r, c) in zip((uv, ud, vd), ((nv, nu), (nd, nu), (nd, nv)))]


class PlaneStereoAttention(nn.Module):
    """The stereo cross-attention with a pillar length and a deformable attention per plane.

    ``forward(query, refs, levels)``: query (B, N, C) of all cells; refs per plane
    (B, N_p, L, P_p, 2) normalised image (u, v) of its pillars in each level's view; levels: the
    L feature maps (B, C, h_l, w_l), left-view scales then right-view scales. One value
    projection is shared by the planes.
    """

    def __init__(self, *, dim: int, heads: int, pillars: tuple[int, int, int], samples: int, levels: int) -> None:
        super().__init__()
        self.value = nn.Linear(dim, dim)
        self.planes = nn.ModuleList(MSDeformableAttention(dim=dim, heads=heads, levels=levels, anchors=p,
                                                          points=samples, project_values=False) for p in pillars)

    def forward(self, query: torch.Tensor, refs: list[torch.Tensor], levels: list[torch.Tensor]) -> torch.Tensor:
        vals = [self.value(f.flatten(2).transpose(1, 2)).transpose(1, 2).reshape(f.shape) for f in levels]
        qs = query.split([r.shape[1] for r in refs], dim=1)
        return torch.cat([att(q, r, vals) for att, q, r in zip(self.planes, qs, refs)], dim=1)


class DeformableCrossPlane(nn.Module):
    """TPVFormer-style cross-plane attention: x + attn(norm(x)) sampling the three planes of
    norm(x) around each cell's anchors (:func:`cross_view_refs`), then a feed-forward block."""

    def __init__(self, *, dim: int, heads: int, ffn_dim: int, shape_uvd: tuple[int, int, int], anchors: int,
                 samples: int, dropout: float) -> None:
        super().__init__()
        self.shape_uvd = tuple(shape_uvd)
        self.register_buffer("refs", cross_view_refs(*shape_uvd, anchors), persistent=False)   # (N, 3, A, 2)
        self.norm = nn.LayerNorm(dim)
        self.attn = MSDeformableAttention(dim=dim, heads=heads, levels=3, anchors=anchors,
                                          points=max(1, samples // anchors))
        self.drop = nn.Dropout(dropout)
        self.ffn = FeedForward(dim=dim, hidden=ffn_dim, dropout=dropout)

    def forward(self, x: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
        """x (B, N, C), pos (1, N, C) -> (B, N, C)."""
        y = self.norm(x)
        refs = self.refs[None].expand(x.shape[0], -1, -1, -1, -1)
        return self.ffn(x + self.drop(self.attn(y + pos, refs, tokens_to_planes(y, self.shape_uvd))))


@dataclass(frozen=True)
class EncoderWidths:
    """Widths of the encoder layers: token width ``dim``, attention ``heads``, feed-forward hidden
    width ``ffn_dim``, ``dropout``."""

    dim: int
    heads: int
    ffn_dim: int
    dropout: float = 0.0


@dataclass(frozen=True)
class DeformableOptions:
    """The authors' encoder layer (module docstring): pillar points per plane (UV, UD, VD; empty:
    the single-scale stereo sampling), the cross-plane attention ("dense" or "deformable") with
    its anchors and samples, and the (h, w) of the packed feature levels
    (:func:`lvs6d.model.nets.backbone.pack_levels`; empty: one level)."""

    pillars_planes: tuple[int, ...] = ()
    self_attention: str = "dense"
    cross_view_points: int = 8
    cross_view_samples: int = 16
    level_hw: tuple[tuple[int, int], ...] = ()

    @property
    def enabled(self) -> bool:
        """Whether anything differs from the single-scale layer."""
        return bool(self.pillars_planes) or self.self_attention != "dense" or len(self.level_hw) > 1


class DeformableTriplaneEncoderLayer(nn.Module):
    """The authors' encoder layer: stereo sampling (per-plane deformable, or the single-scale
    :class:`StereoDeformableAttention`), then cross-plane attention (deformable or dense)."""

    def __init__(self, *, widths: EncoderWidths, options: DeformableOptions, n_pillar: int, n_samples: int,
                 n_views: int, shape_uvd: tuple[int, int, int]) -> None:
        super().__init__()
        dim, heads, ffn_dim, dropout = widths.dim, widths.heads, widths.ffn_dim, widths.dropout
        self.norm = nn.LayerNorm(dim)
        if options.pillars_planes:
            self.stereo = PlaneStereoAttention(dim=dim, heads=heads, pillars=tuple(options.pillars_planes),
                                               samples=n_samples, levels=n_views * max(1, len(options.level_hw)))
        else:
            self.stereo = StereoDeformableAttention(dim=dim, heads=heads, n_pillar=n_pillar, n_samples=n_samples,
                                                    n_views=n_views)
        self.drop = nn.Dropout(dropout)
        self.ffn1 = FeedForward(dim=dim, hidden=ffn_dim, dropout=dropout)
        if options.self_attention == "deformable":
            self.cross_plane = DeformableCrossPlane(dim=dim, heads=heads, ffn_dim=ffn_dim, shape_uvd=shape_uvd,
                                                    anchors=options.cross_view_points,
                                                    samples=options.cross_view_samples, dropout=dropout)
        else:
            self.cross_plane = SelfAttentionBlock(dim=dim, heads=heads, ffn_dim=ffn_dim, dropout=dropout)

    def forward(self, x, pos, ref_views, feats):
        """x (B, N, C), pos (1, N, C) -> (B, N, C)."""
        x = self.ffn1(x + self.drop(self.stereo(self.norm(x) + pos, ref_views, feats)))
        return self.cross_plane(x, pos)


@dataclass(frozen=True)
class TriplaneGrid:
    """The triplane's cells: ``tpv_u`` x ``tpv_v`` x ``tpv_d`` along image x, image y and
    disparity; ``pillar_points`` reference points per cell pillar; the disparity axis covers
    depths ``z_min_m`` .. ``z_max_m`` metres (largest .. smallest disparity)."""

    tpv_u: int
    tpv_v: int
    tpv_d: int
    pillar_points: int
    z_min_m: float
    z_max_m: float


class TriplaneEncoder(nn.Module):
    """Learned triplane cells refined from the stereo features; see the module docstring."""

    def __init__(self, *, grid: TriplaneGrid, widths: EncoderWidths, sample_points: int, layers: int,
                 monocular: bool, deformable: DeformableOptions = DeformableOptions()) -> None:
        """``deformable`` switches on the authors' layer (:class:`DeformableTriplaneEncoderLayer`);
        the default is the single-scale layer."""
        super().__init__()
        dim, heads, ffn_dim, dropout = widths.dim, widths.heads, widths.ffn_dim, widths.dropout
        tpv_u, tpv_v, tpv_d, pillar_points = grid.tpv_u, grid.tpv_v, grid.tpv_d, grid.pillar_points
        self.shape_uvd = (tpv_u, tpv_v, tpv_d)
        self.monocular = monocular
        self.z_range_m = (grid.z_min_m, grid.z_max_m)
        cells, pillars = plane_layout(tpv_u, tpv_v, tpv_d, pillar_points)
        self.register_buffer("cells", cells, persistent=False)                  # (N, 3)
        self.register_buffer("pillars", pillars, persistent=False)              # (N, P, 3)
        n_uv, n_ud = tpv_v * tpv_u, tpv_d * tpv_u
        self.splits = (n_uv, n_ud, tpv_d * tpv_v)
        self.embed = nn.Parameter(torch.randn(1, len(cells), dim) * 0.02)
        self.plane_embed = nn.Parameter(torch.randn(3, dim) * 0.02)
        plane_id = torch.cat([torch.full((n,), i) for i, n in enumerate(self.splits)])
        self.register_buffer("plane_id", plane_id, persistent=False)
        self.pos_proj = nn.Linear(dim, dim)
        self.pillars_planes = tuple(deformable.pillars_planes)
        self.level_hw = [tuple(hw) for hw in deformable.level_hw] or None
        n_views = 1 if monocular else 2
        if deformable.enabled:
            if len(deformable.level_hw) > 1 and not self.pillars_planes:
                raise ValueError("several feature levels need the per-plane deformable stereo attention "
                                 "(detector.pillar_points_planes)")
            for i, pillars in enumerate(plane_pillars(tpv_u, tpv_v, tpv_d, self.pillars_planes)
                                        if self.pillars_planes else []):
                self.register_buffer(f"pillars_{i}", pillars, persistent=False)
            self.layers = nn.ModuleList(DeformableTriplaneEncoderLayer(
                widths=widths, options=deformable, n_pillar=pillar_points, n_samples=sample_points, n_views=n_views,
                shape_uvd=self.shape_uvd) for _ in range(layers))
        else:
            self.layers = nn.ModuleList(TriplaneEncoderLayer(dim=dim, heads=heads, ffn_dim=ffn_dim,
                                                             n_pillar=pillar_points, n_samples=sample_points,
                                                             n_views=n_views, dropout=dropout) for _ in range(layers))
        self.norm = nn.LayerNorm(dim)

    def positional(self) -> torch.Tensor:
        """(1, N, C) encodings of the cells: sine of their two plane coordinates + plane embedding."""
        c = self.cells
        n_uv, n_ud, _ = self.splits
        coords2 = torch.cat([c[:n_uv][:, [0, 1]], c[n_uv:n_uv + n_ud][:, [0, 2]], c[n_uv + n_ud:][:, [1, 2]]])
        enc = sine_encoding(coords2, self.embed.shape[-1])
        return self.pos_proj(enc + self.plane_embed[self.plane_id])[None]

    def forward(self, feat_left: torch.Tensor, feat_right: torch.Tensor | None, K: torch.Tensor,
                baseline_m: torch.Tensor, image_hw: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
        """feat (B, C, h, w) per view, K (B, 3, 3) of the input images, baseline (B,) metres
        -> (tokens (B, N, C), pos (1, N, C))."""
        B = feat_left.shape[0]
        if self.pillars_planes:
            refs, feats = self._plane_refs(feat_left, feat_right, K, baseline_m, image_hw)
            pos = self.positional()
            x = self.embed.expand(B, -1, -1)
            for layer in self.layers:
                x = layer(x, pos, refs, feats)
            return self.norm(x), pos
        pill = self.pillars[None].expand(B, -1, -1, -1)                          # (B, N, P, 3)
        refs = [pill[..., :2]]
        feats = [feat_left]
        if not self.monocular:
            u_r = right_view_u(pill, K, baseline_m, image_hw[1], *self.z_range_m)  # (B, N, P)
            refs.append(torch.stack([u_r, pill[..., 1]], -1))
            feats.append(feat_right)
        pos = self.positional()
        x = self.embed.expand(B, -1, -1)
        for layer in self.layers:
            x = layer(x, pos, refs, feats)
        return self.norm(x), pos

    def _plane_refs(self, feat_left, feat_right, K, baseline_m, image_hw):
        """Per plane (B, N_p, L, P_p, 2) pillar projections for each level, and the L level maps."""
        B = feat_left.shape[0]
        hw = self.level_hw or [tuple(feat_left.shape[-2:])]
        views = [unpack_levels(feat_left, hw)]
        if not self.monocular:
            views.append(unpack_levels(feat_right, hw))
        refs = []
        for i in range(3):
            pill = getattr(self, f"pillars_{i}")[None].expand(B, -1, -1, -1)               # (B, N_p, P_p, 3)
            per_view = [pill[..., :2]]
            if not self.monocular:
                u_r = right_view_u(pill, K, baseline_m, image_hw[1], *self.z_range_m)      # (B, N_p, P_p)
                per_view.append(torch.stack([u_r, pill[..., 1]], -1))
            refs.append(torch.stack([r for r in per_view for _ in hw], dim=2))              # (B, N_p, L, P_p, 2)
        return refs, [f for levels in views for f in levels]

    def planes(self, tokens: torch.Tensor) -> list[torch.Tensor]:
        """tokens (B, N, C) -> [UV (B, C, tpv_v, tpv_u), UD (B, C, tpv_d, tpv_u), VD (B, C, tpv_d, tpv_v)]."""
        nu, nv, nd = self.shape_uvd
        uv, ud, vd = tokens.split(self.splits, dim=1)
        B, _, C = tokens.shape
        return [p.transpose(1, 2).reshape(B, C, r, c) for p, (r, c) in zip((uv, ud, vd), ((nv, nu), (nd, nu), (nd, nv)))]


def sample_planes(planes: list[torch.Tensor], uvd: torch.Tensor) -> torch.Tensor:
    """Triplane features at points: planes from :meth:`TriplaneEncoder.planes`, uvd (B, Q, 3)
    normalised -> (B, Q, C), the sum of the bilinear samples of the three planes."""
    u, v, d = (2.0 * uvd - 1.0).unbind(-1)
    out = 0
    for plane, (x, y) in zip(planes, ((u, v), (u, d), (v, d))):
        grid = torch.stack([x, y], -1)[:, :, None, :]                             # (B, Q, 1, 2)
        out = out + F.grid_sample(plane, grid, mode="bilinear", padding_mode="border",
                                  align_corners=False)[..., 0].transpose(1, 2)    # (B, Q, C)
    return out


def build_triplane_encoder(cfg) -> TriplaneEncoder:
    """Factory from a :class:`~lvs6d.model.config.DetectorConfig`."""
    grid = TriplaneGrid(tpv_u=cfg.tpv_u, tpv_v=cfg.tpv_v, tpv_d=cfg.tpv_d, pillar_points=cfg.pillar_points,
                        z_min_m=cfg.z_min_m, z_max_m=cfg.z_max_m)
    deformable = DeformableOptions()
    if cfg.pillar_points_planes or cfg.tpv_self_attention != "dense" or len(cfg.backbone_layers) > 1:
        deformable = DeformableOptions(pillars_planes=tuple(cfg.pillar_points_planes),
                                       self_attention=cfg.tpv_self_attention, cross_view_points=cfg.cross_view_points,
                                       cross_view_samples=cfg.cross_view_samples,
                                       level_hw=tuple(feature_level_hw(cfg)))
    widths = EncoderWidths(dim=cfg.dim, heads=cfg.heads, ffn_dim=cfg.ffn_dim, dropout=cfg.dropout)
    return TriplaneEncoder(grid=grid, widths=widths, sample_points=cfg.sample_points, layers=cfg.encoder_layers,
                           monocular=cfg.monocular, deformable=deformable)
