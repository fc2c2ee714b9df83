"""Image backbone shared by both views: a small ViT with 14-pixel patches, or DINOv2.

The from-scratch ViT learns its own position embedding at a base grid and interpolates it
(bicubic) to other grids, so any image size that is a multiple of 14 works. Its 14-pixel tokens
come from one linear patch projection (``stem="patch"``, the plain ViT) or from a small
convolutional stem (``stem="conv"``: 3 x 3 stride-2 and 3 x 3 convolutions, then a 7 x 7
stride-7 projection; the same tokens, with the locality prior that Xiao et al. 2021, "Early
convolutions help transformers see better", found to make ViTs train faster and more stably). DINOv2 ViT-S/B
is built from a *local* checkpoint only (no download at run time): through ``torch.hub`` with a
local clone of facebookresearch/dinov2 when ``hub_dir`` is given, else through ``timm``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.attention import SelfAttentionBlock
from lvs6d.optional import optional_import

PATCH = 14
# ImageNet statistics (DINOv2 was trained with them; the from-scratch ViT uses them too).
MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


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


class DINOv2Backbone(nn.Module):
    """A DINOv2 ViT from a local checkpoint: (B, 3, H, W) in [0, 1] -> (B, C, H/14, W/14)."""

    def __init__(self, *, arch: str, checkpoint: str, hub_dir: str = "") -> None:
        super().__init__()
        if arch not in ("vits14", "vitb14"):
            raise ValueError(f"dinov2_arch must be vits14 or vitb14, got {arch!r}")
        if not checkpoint:
            raise ValueError("backbone 'dinov2' needs detector.backbone_checkpoint (a local .pth file)")
        state = torch.load(checkpoint, map_location="cpu", weights_only=True)
        if hub_dir:
            # A local clone of facebookresearch/dinov2: nothing is downloaded.
            self.net = torch.hub.load(hub_dir, f"dinov2_{arch}", source="local", pretrained=False)
        else:
            timm = optional_import("timm", purpose="backbone 'dinov2'",
                                   alternative="or set detector.backbone_hub_dir (a local dinov2 clone)")
            name = {"vits14": "vit_small_patch14_dinov2", "vitb14": "vit_base_patch14_dinov2"}[arch]
            self.net = timm.create_model(name, pretrained=False, num_classes=0, dynamic_img_size=True)
        matched = set(state) & set(self.net.state_dict())
        missing, unexpected = self.net.load_state_dict(state, strict=False)
        # A few keys may differ between the hub and timm layouts (e.g. mask_token); a file with
        # none of the model's keys, or lacking more than a few, is some other network.
        if not matched or len(missing) > 4:
            raise ValueError(f"{checkpoint}: does not fit dinov2_{arch} ({len(missing)} missing keys, "
                             f"e.g. {missing[0]})")
        self.out_dim = int(self.net.embed_dim)
        self._hub = bool(hub_dir)
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        B, _, H, W = images.shape
        x = (images - self.mean) / self.std
        if self._hub:
            tokens = self.net.forward_features(x)["x_norm_patchtokens"]          # (B, hw, C)
        else:
            tokens = self.net.forward_features(x)[:, self.net.num_prefix_tokens:]  # (B, hw, C)
        return tokens.transpose(1, 2).reshape(B, -1, H // PATCH, W // PATCH)


class Neck(nn.Module):
    """Backbone features (B, Cin, h, w) -> (B, dim, h, w): 1x1 projection, 3x3 conv, GroupNorm."""

    def __init__(self, *, in_dim: int, dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Conv2d(in_dim, dim, 1), nn.GroupNorm(8 if dim % 8 == 0 else 1, dim), nn.GELU(),
                                 nn.Conv2d(dim, dim, 3, padding=1), nn.GroupNorm(8 if dim % 8 == 0 else 1, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def build_backbone(cfg) -> nn.Module:
    """Factory from a :class:`~lvs6d.model.config.DetectorConfig`."""
    if cfg.backbone == "vit":
        h, w = cfg.input_hw
        return ViTBackbone(dim=cfg.vit_dim, depth=cfg.vit_depth, heads=cfg.vit_heads,
                           base_grid_hw=(h // PATCH, w // PATCH), stem=cfg.vit_stem)
    if cfg.backbone == "dinov2":
        return DINOv2Backbone(arch=cfg.dinov2_arch, checkpoint=cfg.backbone_checkpoint, hub_dir=cfg.backbone_hub_dir)
    raise ValueError(f"detector.backbone must be 'vit' or 'dinov2', got {cfg.backbone!r}")


def build_neck(cfg, in_dim: int) -> Neck:
    """Factory: the neck from the backbone width to ``cfg.dim``."""
    return Neck(in_dim=in_dim, dim=cfg.dim)
