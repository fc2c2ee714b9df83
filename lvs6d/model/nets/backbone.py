"""Image backbone shared by both views: a small ViT with 14-pixel patches, or DINOv2.

The from-scratch ViT learns its own position embedding at a base grid and interpolates it
(bicubic) to other grids, so any image size that is a multiple of 14 works. Its 14-pixel tokens
come from one linear patch projection (``stem="patch"``, the plain ViT) or from a small
convolutional stem (``stem="conv"``: 3 x 3 stride-2 and 3 x 3 convolutions, then a 7 x 7
stride-7 projection; the same tokens, with the locality prior that Xiao et al. 2021, "Early
convolutions help transformers see better", found to make ViTs train faster and more stably). DINOv2 ViT-S/B
is built from a *local* checkpoint only (no download at run time): by default in the project's own
ViT code (:class:`lvs6d.model.nets.dinov2.DINOv2ViT`, the official ``dinov2_vit{s,b}14[_reg4]_pretrain.pth`` key layout,
loaded with ``strict=True``, register tokens, layer scale, the 37 x 37 pre-training position
embedding interpolated bicubically to the input grid), or through ``torch.hub`` with a local
clone of facebookresearch/dinov2 when ``hub_dir`` is given. EfficientNet-Lite0 with ImageNet
weights lives in :mod:`lvs6d.model.nets.efficientnet`.

A backbone returns one feature map (B, C, h, w), or, with several ``layers``, a list of them
(one per feature level, finest first). The neck maps each level to ``dim`` channels; several
levels travel packed as one tensor (:func:`pack_levels`, (B, dim, 1, sum h_l w_l), so that the
batch can still be split by slicing) with their sizes from :func:`feature_level_hw`.

A frozen backbone (``detector.backbone_frozen``) has no gradients and stays in eval mode
whatever ``train()`` says; GridMask (``detector.grid_mask``, Chen et al. 2020, as the authors
use it) blanks a random grid of square patches of the input images in training mode.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.nets.attention import SelfAttentionBlock
from lvs6d.model.nets.constants import MEAN, PATCH, STD
from lvs6d.model.nets.dinov2 import DINOv2Backbone
from lvs6d.model.nets.efficientnet import EFFICIENTNET_LITE0_CHANNELS, build_efficientnet_backbone


class ChannelNorm(nn.Module):
    """LayerNorm over the channels of each pixel: (B, C, H, W) -> (B, C, H, W)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(x.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)


class ViTBackbone(nn.Module):
    """Plain ViT, patch 14: images (B, 3, H, W) in [0, 1] -> features (B, dim, H/14, W/14)."""

    def __init__(self, *, dim: int, depth: int, heads: int, base_grid_hw: tuple[int, int], stem: str = "patch") -> None:
        super().__init__()
        self.out_dim = dim
        if stem == "patch":
            self.patch = nn.Conv2d(3, dim, kernel_size=PATCH, stride=PATCH)
        elif stem == "conv":
            c1, c2 = max(dim // 4, 8), max(dim // 2, 8)
            self.patch = nn.Sequential(
                nn.Conv2d(3, c1, 3, stride=2, padding=1), ChannelNorm(c1), nn.GELU(),            # /2
                nn.Conv2d(c1, c2, 3, padding=1), ChannelNorm(c2), nn.GELU(),
                nn.Conv2d(c2, dim, kernel_size=PATCH // 2, stride=PATCH // 2))                 # /14
        else:
            raise ValueError(f"detector.vit_stem must be 'patch' or 'conv', got {stem!r}")
        self.base_grid_hw = tuple(base_grid_hw)
        self.pos = nn.Parameter(torch.randn(1, dim, *base_grid_hw) * 0.02)
        self.blocks = nn.ModuleList(SelfAttentionBlock(dim=dim, heads=heads, ffn_dim=4 * dim) for _ in range(depth))
        self.norm = nn.LayerNorm(dim)
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """images (B, 3, H, W), H and W multiples of 14 -> (B, dim, H/14, W/14)."""
        B, _, H, W = images.shape
        if H % PATCH or W % PATCH:
            raise ValueError(f"image size {H}x{W} is not a multiple of the patch size {PATCH}")
        x = self.patch((images - self.mean) / self.std)                            # (B, C, h, w)
        h, w = x.shape[-2:]
        pos = self.pos if (h, w) == self.base_grid_hw else F.interpolate(
            self.pos, size=(h, w), mode="bicubic", align_corners=False)
        x = (x + pos).flatten(2).transpose(1, 2)                                   # (B, hw, C)
        for blk in self.blocks:
            x = blk(x)
        return self.norm(x).transpose(1, 2).reshape(B, -1, h, w)                   # (B, C, h, w)


class FrozenBackbone(nn.Module):
    """``net`` without gradients and always in eval mode (its BatchNorm statistics and dropout
    stay as pre-trained); same inputs and outputs as ``net``."""

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net
        self.out_dim = net.out_dim
        for p in self.net.parameters():
            p.requires_grad_(False)
        self.net.eval()

    def train(self, mode: bool = True):
        super().train(mode)
        self.net.eval()
        return self

    def forward(self, images: torch.Tensor):
        with torch.no_grad():
            return self.net(images)


def grid_mask(images: torch.Tensor, generator: torch.Generator, *, ratio: float = 0.5,
              d_range: tuple[int, int] = (2, 0)) -> torch.Tensor:
    """GridMask (Chen et al. 2020): images (B, 3, H, W) with a random square grid blanked.

    The grid period d is drawn from [d_range[0], d_range[1] or min(H, W)) pixels, each cell's
    blanked square is ``ratio`` x d on a side, the grid is shifted randomly and rotated not at
    all; one mask per batch (the same for both views of a stereo pair, so the pair stays a pair).
    """
    B, _, H, W = images.shape
    hi = d_range[1] or min(H, W)
    d = int(torch.randint(max(d_range[0], 2), max(hi, 3), (1,), generator=generator))
    side = max(1, int(d * ratio))
    oy, ox = (int(torch.randint(0, d, (1,), generator=generator)) for _ in range(2))
    ys = (torch.arange(H, device=images.device) + oy) % d < side
    xs = (torch.arange(W, device=images.device) + ox) % d < side
    keep = ~(ys[:, None] & xs[None, :])                                               # (H, W)
    return images * keep.to(images.dtype)


class GridMaskBackbone(nn.Module):
    """``net`` with GridMask on its input images, with probability ``p`` per batch in training mode."""

    def __init__(self, net: nn.Module, p: float, seed: int = 0) -> None:
        super().__init__()
        self.net, self.p, self.out_dim = net, p, net.out_dim
        self.generator = torch.Generator().manual_seed(seed)

    def forward(self, images: torch.Tensor):
        if self.training and float(torch.rand((), generator=self.generator)) < self.p:
            images = grid_mask(images, self.generator)
        return self.net(images)


def pack_levels(levels: list[torch.Tensor]) -> torch.Tensor:
    """Feature levels [(B, C, h_l, w_l)] -> (B, C, 1, sum h_l w_l), splittable along the batch."""
    return torch.cat([f.flatten(2) for f in levels], dim=2)[:, :, None]


def unpack_levels(packed: torch.Tensor, level_hw: list[tuple[int, int]]) -> list[torch.Tensor]:
    """The inverse of :func:`pack_levels` given the levels' (h, w)."""
    B, C = packed.shape[:2]
    flat = packed.reshape(B, C, -1).split([h * w for h, w in level_hw], dim=2)
    return [f.reshape(B, C, h, w) for f, (h, w) in zip(flat, level_hw)]


class Neck(nn.Module):
    """Backbone features (B, Cin, h, w) -> (B, dim, h, w): 1x1 projection, 3x3 conv, GroupNorm."""

    def __init__(self, *, in_dim: int, dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Conv2d(in_dim, dim, 1), nn.GroupNorm(8 if dim % 8 == 0 else 1, dim), nn.GELU(),
                                 nn.Conv2d(dim, dim, 3, padding=1), nn.GroupNorm(8 if dim % 8 == 0 else 1, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class MultiLevelNeck(nn.Module):
    """Several backbone levels [(B, Cin_l, h_l, w_l)] -> packed (B, dim, 1, sum h_l w_l)
    (:func:`pack_levels`): a :class:`Neck` per level; with ``downsample``, level l > 0 first goes
    through l stride-2 3 x 3 convolutions (the authors' second DINOv2 level: block 11 at
    stride 28), so that plain ViT layers become a pyramid."""

    def __init__(self, *, in_dims: list[int], dim: int, downsample: bool) -> None:
        super().__init__()
        self.down = nn.ModuleList(
            nn.Sequential(*[nn.Conv2d(c, c, 3, stride=2, padding=1) for _ in range(i if downsample else 0)])
            for i, c in enumerate(in_dims))
        self.levels = nn.ModuleList(Neck(in_dim=c, dim=dim) for c in in_dims)

    def forward(self, feats: list[torch.Tensor]) -> torch.Tensor:
        return pack_levels([neck(down(f)) for f, down, neck in zip(feats, self.down, self.levels)])


def _base(cfg):
    """The backbone network of ``cfg`` before the freezing / GridMask wrappers."""
    if cfg.backbone == "vit":
        h, w = cfg.input_hw
        if cfg.backbone_layers:
            raise ValueError("detector.backbone_layers is for backbone 'dinov2' or 'efficientnet_lite0'")
        return ViTBackbone(dim=cfg.vit_dim, depth=cfg.vit_depth, heads=cfg.vit_heads,
                           base_grid_hw=(h // PATCH, w // PATCH), stem=cfg.vit_stem)
    if cfg.backbone == "dinov2":
        return DINOv2Backbone(arch=cfg.dinov2_arch, checkpoint=cfg.backbone_checkpoint, hub_dir=cfg.backbone_hub_dir,
                              registers=cfg.dinov2_registers, layers=tuple(cfg.backbone_layers))
    if cfg.backbone == "efficientnet_lite0":
        return build_efficientnet_backbone(cfg)
    raise ValueError(f"detector.backbone must be 'vit', 'dinov2' or 'efficientnet_lite0', got {cfg.backbone!r}")


def level_dims(backbone: nn.Module) -> list[int]:
    """Channels of each feature level the backbone returns."""
    dims = getattr(backbone, "level_dims", None)
    return list(dims) if dims else [backbone.out_dim]


def build_backbone(cfg) -> nn.Module:
    """Factory from a :class:`~lvs6d.model.config.DetectorConfig`: the backbone, frozen
    (``backbone_frozen``) and with GridMask (``grid_mask`` > 0) when asked."""
    net = _base(cfg)
    n_levels = max(1, len(cfg.backbone_layers))
    if not hasattr(net, "level_dims"):
        net.level_dims = [net.out_dim] * n_levels
    dims = net.level_dims
    if cfg.backbone_frozen:
        net = FrozenBackbone(net)
        net.level_dims = dims
    if cfg.grid_mask > 0:
        net = GridMaskBackbone(net, cfg.grid_mask)
        net.level_dims = dims
    return net


def build_neck(cfg, in_dim: int) -> nn.Module:
    """Factory: the neck from the backbone width to ``cfg.dim`` (one level), or a
    :class:`MultiLevelNeck` when ``cfg.backbone_layers`` names several blocks."""
    if len(cfg.backbone_layers) <= 1:
        return Neck(in_dim=in_dim, dim=cfg.dim)
    if cfg.backbone == "efficientnet_lite0":
        in_dims = [EFFICIENTNET_LITE0_CHANNELS[i] for i in cfg.backbone_layers]
    else:
        in_dims = [in_dim] * len(cfg.backbone_layers)
    return MultiLevelNeck(in_dims=in_dims, dim=cfg.dim, downsample=cfg.backbone != "efficientnet_lite0")


def feature_level_hw(cfg) -> list[tuple[int, int]]:
    """(h, w) of each level the neck of ``cfg`` packs, by a shape-only (meta device) forward."""
    with torch.device("meta"):
        net = _base(cfg)
        neck = build_neck(cfg, net.out_dim)
        feats = net(torch.zeros(1, 3, *cfg.input_hw))
    feats = feats if isinstance(feats, list) else [feats]
    if isinstance(neck, MultiLevelNeck):
        feats = [down(f) for f, down in zip(feats, neck.down)]
    return [tuple(f.shape[-2:]) for f in feats]
