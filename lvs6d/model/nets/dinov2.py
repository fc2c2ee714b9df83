"""DINOv2 ViT-S/B with 14-pixel patches, in the project's own code, from a local checkpoint only.

:class:`DINOv2ViT` follows the official ``dinov2_vit{s,b}14[_reg4]_pretrain.pth`` key layout
(loaded with ``strict=True``): register tokens, layer scale, and the 37 x 37 pre-training
position embedding interpolated bicubically to the input grid. :class:`DINOv2Backbone` wraps it
(or ``torch.hub`` with a local clone of facebookresearch/dinov2 when ``hub_dir`` is given) and
returns the outputs of the requested blocks. Nothing is downloaded at run time.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.nets.constants import MEAN, PATCH, STD
from lvs6d.model.nets.pretrained import building_without_weights, load_state_file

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
            if net is None and not building_without_weights():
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
