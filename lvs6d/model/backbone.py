"""Image backbone shared by both views: a small ViT with 14-pixel patches, or DINOv2.

The from-scratch ViT learns its own position embedding at a base grid and interpolates it
(bicubic) to other grids, so any image size that is a multiple of 14 works. Its 14-pixel tokens
come from one linear patch projection (``stem="patch"``, the plain ViT) or from a small
convolutional stem (``stem="conv"``: 3 x 3 stride-2 and 3 x 3 convolutions, then a 7 x 7
stride-7 projection; the same tokens, with the locality prior that Xiao et al. 2021, "Early
convolutions help transformers see better", found to make ViTs train faster and more stably). DINOv2 ViT-S/B
is built from a *local* checkpoint only (no download at run time): by default in the project's own
ViT code (:class:`DINOv2ViT`, the official ``dinov2_vit{s,b}14[_reg4]_pretrain.pth`` key layout,
loaded with ``strict=True``, register tokens, layer scale, the 37 x 37 pre-training position
embedding interpolated bicubically to the input grid), or through ``torch.hub`` with a local
clone of facebookresearch/dinov2 when ``hub_dir`` is given. EfficientNet-Lite0 with ImageNet
weights lives in :mod:`lvs6d.model.efficientnet`.

A backbone returns one feature map (B, C, h, w), or, with several ``layers``, a list of them
(one per feature level, finest first). The neck maps each level to ``dim`` channels; several
levels travel packed as one tensor (:func:`pack_levels`, (B, dim, 1, sum h_l w_l), so that the
batch can still be split by slicing) with their sizes from :func:`feature_level_hw`.

A frozen backbone (``detector.backbone_frozen``) has no gradients and stays in eval mode
whatever ``train()`` says; GridMask (``detector.grid_mask``, Chen et al. 2020, as the authors
use it) blanks a random grid of square patches of the input images in training mode.
"""

from __future__ import annotations

import contextlib
import contextvars

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.attention import SelfAttentionBlock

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


def load_state_file(path: str, what: str) -> dict:
    """A state dict from ``path`` read with ``torch.load(weights_only=True)`` (tensors and plain
    data only: a pickle that would run code is refused); ValueError naming the file otherwise."""
    import pickle
    from pathlib import Path

    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: no such {what} weights file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        raise ValueError(f"{path}: refused as {what} weights: the file holds Python objects other than "
                         f"tensors, which could run code when loaded ({str(e).splitlines()[0][:160]})") from None
    except Exception as e:
        raise ValueError(f"{path}: not a readable {what} weights file ({type(e).__name__}: {e})") from None
    if isinstance(state, dict) and "model" in state and isinstance(state["model"], dict):
        state = state["model"]
    if not isinstance(state, dict) or not all(torch.is_tensor(v) for v in state.values()):
        raise ValueError(f"{path}: not a state dict (a mapping of names to tensors) of {what}")
    return state


_NO_PRETRAINED = contextvars.ContextVar("lvs6d_no_pretrained", default=False)


@contextlib.contextmanager
def without_pretrained_weights():
    """Build backbones without reading their pretrained weights files: for a model whose every
    weight comes from a checkpoint next (a ``paper`` checkpoint then predicts without the DINOv2
    .pth it was trained from)."""
    token = _NO_PRETRAINED.set(True)
    try:
        yield
    finally:
        _NO_PRETRAINED.reset(token)


def _building_on_meta() -> bool:
    """True inside ``with torch.device("meta")`` (shapes only) or :func:`without_pretrained_weights`:
    no weights to read."""
    return _NO_PRETRAINED.get() or torch.empty(0).device.type == "meta"


# DINOv2 ViTs with 14-pixel patches: (embed dim, depth, heads); all pre-trained at 518 px.
DINOV2_ARCHS = {"vits14": (384, 12, 6), "vitb14": (768, 12, 12)}
DINOV2_PRETRAIN_GRID = 37   # 518 px / 14


class LayerScale(nn.Module):
    """Per-channel scale ``gamma`` (C,) of a residual branch (CaiT; DINOv2's ``ls1`` / ``ls2``)."""

    def __init__(self, dim: int, init: float = 1e-5) -> None:
        super().__init__()
        self.gamma = nn.Parameter(torch.full((dim,), init))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gamma


class _DINOv2Attention(nn.Module):
    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, N, C) -> (B, N, C)."""
        B, N, C = x.shape
        q, k, v = self.qkv(x).view(B, N, 3, self.heads, C // self.heads).permute(2, 0, 3, 1, 4)
        o = F.scaled_dot_product_attention(q, k, v)                                  # (B, h, N, C/h)
        return self.proj(o.transpose(1, 2).reshape(B, N, C))


class _DINOv2Mlp(nn.Module):
    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(F.gelu(self.fc1(x)))


class DINOv2Block(nn.Module):
    """Pre-norm block with layer scale: x + ls1(attn(norm1(x))), then x + ls2(mlp(norm2(x)))."""

    def __init__(self, dim: int, heads: int, mlp_ratio: float = 4.0) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=1e-6)
        self.attn = _DINOv2Attention(dim, heads)
        self.ls1 = LayerScale(dim)
        self.norm2 = nn.LayerNorm(dim, eps=1e-6)
        self.mlp = _DINOv2Mlp(dim, int(dim * mlp_ratio))
        self.ls2 = LayerScale(dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.ls1(self.attn(self.norm1(x)))
        return x + self.ls2(self.mlp(self.norm2(x)))


class _PatchEmbed(nn.Module):
    def __init__(self, dim: int, patch: int) -> None:
        super().__init__()
        self.proj = nn.Conv2d(3, dim, kernel_size=patch, stride=patch)


class DINOv2ViT(nn.Module):
    """DINOv2's ViT in the official state-dict layout (``cls_token``, ``register_tokens``,
    ``pos_embed``, ``mask_token``, ``patch_embed.proj``, ``blocks.N.{norm1, attn.qkv, attn.proj,
    ls1.gamma, norm2, mlp.fc1, mlp.fc2, ls2.gamma}``, ``norm``): normalised images (B, 3, H, W),
    H and W multiples of the patch -> per requested block, patch tokens (B, dim, H/p, W/p).

    Tokens are [cls, registers, patches]; the position embedding (cls + ``grid`` x ``grid``
    patches) is added before the registers are inserted and is interpolated bicubically (with
    antialiasing, as the authors' DINOv2 runs it) from the pre-training grid to the input grid.
    """

    def __init__(self, *, dim: int, depth: int, heads: int, registers: int = 0, patch: int = PATCH,
                 grid: int = DINOV2_PRETRAIN_GRID, mlp_ratio: float = 4.0) -> None:
        super().__init__()
        if dim % heads:
            raise ValueError(f"DINOv2 width {dim} does not divide by {heads} heads")
        self.patch, self.grid, self.embed_dim, self.num_registers = patch, grid, dim, registers
        self.cls_token = nn.Parameter(torch.zeros(1, 1, dim))
        self.pos_embed = nn.Parameter(torch.randn(1, 1 + grid * grid, dim) * 0.02)
        self.register_tokens = nn.Parameter(torch.zeros(1, registers, dim)) if registers else None
        self.mask_token = nn.Parameter(torch.zeros(1, dim))   # DINOv2's masked-patch token (unused here)
        self.patch_embed = _PatchEmbed(dim, patch)
        self.blocks = nn.ModuleList(DINOv2Block(dim, heads, mlp_ratio) for _ in range(depth))
        self.norm = nn.LayerNorm(dim, eps=1e-6)

    def position_embedding(self, h: int, w: int) -> torch.Tensor:
        """(1, 1 + h w, dim): the cls position and the patch grid resized to h x w (bicubic)."""
        cls_pos, patch_pos = self.pos_embed[:, :1], self.pos_embed[:, 1:]
        if (h, w) != (self.grid, self.grid):
            g = patch_pos.reshape(1, self.grid, self.grid, -1).permute(0, 3, 1, 2)       # (1, C, g, g)
            g = F.interpolate(g.float(), size=(h, w), mode="bicubic", align_corners=False, antialias=True)
            patch_pos = g.to(self.pos_embed.dtype).flatten(2).transpose(1, 2)             # (1, hw, C)
        return torch.cat([cls_pos, patch_pos], dim=1)

    def forward_layers(self, x: torch.Tensor, layers: tuple[int, ...], norm: bool = False) -> list[torch.Tensor]:
        """x (B, 3, H, W) normalised -> [(B, dim, H/p, W/p) after block i for i in layers]
        (without the final LayerNorm unless ``norm``, as the authors read blocks 8 and 11)."""
        B, _, H, W = x.shape
        if H % self.patch or W % self.patch:
            raise ValueError(f"image size {H}x{W} is not a multiple of the patch size {self.patch}")
        h, w = H // self.patch, W // self.patch
        t = self.patch_embed.proj(x).flatten(2).transpose(1, 2)                           # (B, hw, C)
        t = torch.cat([self.cls_token.expand(B, -1, -1), t], dim=1) + self.position_embedding(h, w)
        if self.register_tokens is not None:
            t = torch.cat([t[:, :1], self.register_tokens.expand(B, -1, -1), t[:, 1:]], dim=1)
        skip = 1 + self.num_registers
        bad = [i for i in layers if not 0 <= i < len(self.blocks)]
        if bad:
            raise ValueError(f"detector.backbone_layers: {bad} outside the {len(self.blocks)} DINOv2 blocks")
        out = {}
        for i, blk in enumerate(self.blocks):
            t = blk(t)
            if i in layers:
                y = self.norm(t) if norm else t
                out[i] = y[:, skip:].transpose(1, 2).reshape(B, -1, h, w)
            if len(out) == len(set(layers)):
                break
        return [out[i] for i in layers]


def build_dinov2_vit(arch: str, registers: int = 0) -> DINOv2ViT:
    """Factory: DINOv2 ViT-S/14 or ViT-B/14 (``arch`` "vits14" / "vitb14") with ``registers`` tokens."""
    if arch not in DINOV2_ARCHS:
        raise ValueError(f"dinov2_arch must be vits14 or vitb14, got {arch!r}")
    dim, depth, heads = DINOV2_ARCHS[arch]
    return DINOv2ViT(dim=dim, depth=depth, heads=heads, registers=registers)


class DINOv2Backbone(nn.Module):
    """A DINOv2 ViT from a local checkpoint: (B, 3, H, W) in [0, 1] -> (B, C, H/14, W/14), or
    one such map per entry of ``layers`` (a list)."""

    def __init__(self, *, arch: str, checkpoint: str, hub_dir: str = "", registers: int = 0,
                 layers: tuple[int, ...] = (), net: nn.Module | None = None) -> None:
        super().__init__()
        if arch not in DINOV2_ARCHS:
            raise ValueError(f"dinov2_arch must be vits14 or vitb14, got {arch!r}")
        self.layers = tuple(layers)
        self._hub = bool(hub_dir)
        if hub_dir:
            if not checkpoint:
                raise ValueError("backbone 'dinov2' needs detector.backbone_checkpoint (a local .pth file)")
            if layers:
                raise ValueError("detector.backbone_layers needs the project's DINOv2 (no backbone_hub_dir)")
            state = load_state_file(checkpoint, f"dinov2_{arch}")
            # A local clone of facebookresearch/dinov2: nothing is downloaded.
            self.net = torch.hub.load(hub_dir, f"dinov2_{arch}", source="local", pretrained=False)
            matched = set(state) & set(self.net.state_dict())
            missing, _ = self.net.load_state_dict(state, strict=False)
            # A few keys may differ between hub versions (e.g. mask_token); a file with none of
            # the model's keys, or lacking more than a few, is some other network.
            if not matched or len(missing) > 4:
                raise ValueError(f"{checkpoint}: does not fit dinov2_{arch} ({len(missing)} missing keys, "
                                 f"e.g. {missing[0]})")
        else:
            self.net = net if net is not None else build_dinov2_vit(arch, registers)
            if net is None and not _building_on_meta():
                if not checkpoint:
                    raise ValueError("backbone 'dinov2' needs detector.backbone_checkpoint (a local .pth file, "
                                     f"e.g. the official dinov2_{arch}{'_reg4' if registers else ''}_pretrain.pth)")
                self.load_official(checkpoint, f"dinov2_{arch}" + (f"_reg{registers}" if registers else ""))
        self.out_dim = int(self.net.embed_dim)
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1), persistent=False)

    def load_official(self, checkpoint: str, name: str) -> None:
        """Load an official DINOv2 state dict with ``strict=True``; ValueError naming the file and
        the first missing / unexpected / misshapen keys."""
        state = load_state_file(checkpoint, name)
        own = self.net.state_dict()
        missing = [k for k in own if k not in state]
        unexpected = [k for k in state if k not in own]
        shape = [f"{k} {tuple(state[k].shape)} != {tuple(own[k].shape)}" for k in own
                 if k in state and state[k].shape != own[k].shape]
        if missing or unexpected or shape:
            parts = [f"{len(missing)} missing (e.g. {', '.join(missing[:3])})" if missing else "",
                     f"{len(unexpected)} unexpected (e.g. {', '.join(unexpected[:3])})" if unexpected else "",
                     f"wrong shapes: {'; '.join(shape[:3])}" if shape else ""]
            raise ValueError(f"{checkpoint}: does not fit {name}: " + ", ".join(p for p in parts if p))
        self.net.load_state_dict(state, strict=True)

    def forward(self, images: torch.Tensor):
        B, _, H, W = images.shape
        x = (images - self.mean) / self.std
        if self._hub:
            tokens = self.net.forward_features(x)["x_norm_patchtokens"]          # (B, hw, C)
            return tokens.transpose(1, 2).reshape(B, -1, H // PATCH, W // PATCH)
        if self.layers:
            return self.net.forward_layers(x, self.layers)
        return self.net.forward_layers(x, (len(self.net.blocks) - 1,), norm=True)[0]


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
        from lvs6d.model.efficientnet import build_efficientnet_backbone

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
        from lvs6d.model.efficientnet import EFFICIENTNET_LITE0_CHANNELS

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
