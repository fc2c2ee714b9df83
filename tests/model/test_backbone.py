"""The project's DINOv2 ViT (official key layout, strict loading, registers, multi-layer
features, position-embedding interpolation), freezing and GridMask."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch
import torch.nn.functional as F

from lvs6d.model.nets import dinov2 as dn
from lvs6d.model.nets.backbone import build_backbone, feature_level_hw, grid_mask, pack_levels, unpack_levels
from lvs6d.model.nets.dinov2 import DINOv2Backbone, DINOv2ViT, build_dinov2_vit
from lvs6d.model.nets.pretrained import load_state_file


def official_layout(dim: int, depth: int, registers: int, grid: int = 37, patch: int = 14,
                    seed: int = 0) -> dict[str, torch.Tensor]:
    """A random state dict named and shaped as DINOv2's released checkpoints
    (dinov2/models/vision_transformer.py: DinoVisionTransformer with LayerScale blocks)."""
    g = torch.Generator().manual_seed(seed)

    def r(*shape):
        return torch.randn(*shape, generator=g) * 0.05

    sd = {"cls_token": r(1, 1, dim), "pos_embed": r(1, 1 + grid * grid, dim)}
    if registers:
        sd["register_tokens"] = r(1, registers, dim)
    sd.update({"mask_token": r(1, dim), "patch_embed.proj.weight": r(dim, 3, patch, patch),
               "patch_embed.proj.bias": r(dim)})
    for i in range(depth):
        p = f"blocks.{i}."
        sd.update({p + "norm1.weight": 1 + r(dim), p + "norm1.bias": r(dim),
                   p + "attn.qkv.weight": r(3 * dim, dim), p + "attn.qkv.bias": r(3 * dim),
                   p + "attn.proj.weight": r(dim, dim), p + "attn.proj.bias": r(dim),
                   p + "ls1.gamma": r(dim), p + "norm2.weight": 1 + r(dim), p + "norm2.bias": r(dim),
                   p + "mlp.fc1.weight": r(4 * dim, dim), p + "mlp.fc1.bias": r(4 * dim),
                   p + "mlp.fc2.weight": r(dim, 4 * dim), p + "mlp.fc2.bias": r(dim), p + "ls2.gamma": r(dim)})
    sd.update({"norm.weight": 1 + r(dim), "norm.bias": r(dim)})
    return sd


def test_vitb14_reg4_has_the_official_names_and_shapes():
    with torch.device("meta"):
        net = build_dinov2_vit("vitb14", registers=4)
    own = {k: tuple(v.shape) for k, v in net.state_dict().items()}
    # the layout, built without materialising 86 M random numbers
    want = {"cls_token": (1, 1, 768), "pos_embed": (1, 1370, 768), "register_tokens": (1, 4, 768),
            "mask_token": (1, 768), "patch_embed.proj.weight": (768, 3, 14, 14), "patch_embed.proj.bias": (768,),
            "norm.weight": (768,), "norm.bias": (768,)}
    for i in range(12):
        p = f"blocks.{i}."
        want.update({p + "norm1.weight": (768,), p + "norm1.bias": (768,), p + "attn.qkv.weight": (2304, 768),
                     p + "attn.qkv.bias": (2304,), p + "attn.proj.weight": (768, 768), p + "attn.proj.bias": (768,),
                     p + "ls1.gamma": (768,), p + "norm2.weight": (768,), p + "norm2.bias": (768,),
                     p + "mlp.fc1.weight": (3072, 768), p + "mlp.fc1.bias": (3072,),
                     p + "mlp.fc2.weight": (768, 3072), p + "mlp.fc2.bias": (768,), p + "ls2.gamma": (768,)})
    assert own == want
    assert sum(v.numel() for v in net.parameters()) == 86_583_552   # DINOv2 ViT-B/14 reg4: 86.6 M


def _small_backbone(tmp_path, monkeypatch, registers=2, layers=(1, 3)):
    monkeypatch.setitem(dn.DINOV2_ARCHS, "vits14", (32, 4, 2))
    sd = official_layout(32, 4, registers)
    path = tmp_path / "dinov2_small_reg.pth"
    torch.save(sd, path)
    return DINOv2Backbone(arch="vits14", checkpoint=str(path), registers=registers, layers=layers), sd


def test_a_state_dict_in_the_official_layout_loads_strictly_and_is_used(tmp_path, monkeypatch):
    net, sd = _small_backbone(tmp_path, monkeypatch)
    for k, v in net.net.state_dict().items():
        assert torch.equal(v, sd[k]), k
    x = torch.rand(2, 3, 42, 56)
    f1, f3 = net.eval()(x)
    assert f1.shape == f3.shape == (2, 32, 3, 4)
    # block 1's output by hand from the loaded tensors: patch embedding, cls + interpolated
    # positions, registers after cls, two pre-norm layer-scale blocks
    v = net.net
    t = F.conv2d((x - net.mean) / net.std, sd["patch_embed.proj.weight"], sd["patch_embed.proj.bias"], stride=14)
    t = t.flatten(2).transpose(1, 2)
    pos = sd["pos_embed"][:, 1:].reshape(1, 37, 37, 32).permute(0, 3, 1, 2)
    pos = F.interpolate(pos, size=(3, 4), mode="bicubic", align_corners=False, antialias=True)
    t = torch.cat([sd["cls_token"].expand(2, -1, -1) + sd["pos_embed"][:, :1], t + pos.flatten(2).transpose(1, 2)], 1)
    t = torch.cat([t[:, :1], sd["register_tokens"].expand(2, -1, -1), t[:, 1:]], 1)
    for i in range(2):
        t = v.blocks[i](t)
    assert torch.allclose(f1, t[:, 3:].transpose(1, 2).reshape(2, 32, 3, 4), atol=1e-5)
    # the features depend on the registers (they take part in attention; LayerNorm makes a mere
    # rescaling of them invisible, so they are replaced)
    v.register_tokens.data.copy_(torch.randn(v.register_tokens.shape, generator=torch.Generator().manual_seed(1)))
    assert (net(x)[1] - f3).abs().max() > 1e-3


def test_missing_unexpected_and_misshapen_keys_are_named(tmp_path, monkeypatch):
    monkeypatch.setitem(dn.DINOV2_ARCHS, "vits14", (32, 4, 2))
    sd = official_layout(32, 4, 0)          # no registers: the _reg model misses register_tokens
    sd["head.weight"] = torch.zeros(3)
    path = tmp_path / "plain.pth"
    torch.save(sd, path)
    with pytest.raises(ValueError, match=r"plain.pth: does not fit dinov2_vits14_reg4: 1 missing \(e.g. "
                                         r"register_tokens\), 1 unexpected \(e.g. head.weight\)"):
        DINOv2Backbone(arch="vits14", checkpoint=str(path), registers=4)
    sd = official_layout(32, 4, 4)
    sd["pos_embed"] = sd["pos_embed"][:, :100]
    torch.save(sd, path)
    with pytest.raises(ValueError, match=r"wrong shapes: pos_embed \(1, 100, 32\) != \(1, 1370, 32\)"):
        DINOv2Backbone(arch="vits14", checkpoint=str(path), registers=4)
    with pytest.raises(FileNotFoundError, match="nowhere.pth: no such"):
        DINOv2Backbone(arch="vits14", checkpoint=str(tmp_path / "nowhere.pth"), registers=4)
    with pytest.raises(ValueError, match="needs detector.backbone_checkpoint"):
        DINOv2Backbone(arch="vits14", checkpoint="", registers=4)


def test_a_pickle_that_would_run_code_is_refused(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("ran",))

    path = tmp_path / "evil.pth"
    torch.save({"cls_token": Evil()}, path)
    with pytest.raises(ValueError, match="evil.pth: refused"):
        load_state_file(str(path), "dinov2_vitb14")


def test_position_embedding_is_the_pretraining_grid_at_its_size_and_smooth_elsewhere():
    torch.manual_seed(0)
    v = DINOv2ViT(dim=8, depth=1, heads=2, grid=6)
    assert torch.equal(v.position_embedding(6, 6), v.pos_embed)
    # a linear ramp over the grid stays (nearly) a ramp when resized: bicubic, not nearest
    ramp = torch.linspace(-1, 1, 6)
    with torch.no_grad():
        v.pos_embed[0, 1:] = ramp.view(1, 6).expand(6, 6).reshape(36, 1).expand(36, 8)
    up = v.position_embedding(4, 9)[0, 1:, 0].view(4, 9)
    assert up.shape == (4, 9)
    assert torch.all(up[:, 1:] > up[:, :-1])                  # increases along x, like the ramp
    assert torch.allclose(up[0], up[3], atol=1e-6)            # constant along y


def test_frozen_backbone_has_no_gradients_and_stays_in_eval(test_cfg):
    d = replace(test_cfg.detector, backbone_frozen=True)
    net = build_backbone(d)
    net.train()
    assert not any(p.requires_grad for p in net.parameters())
    assert not net.net.training
    y = net(torch.rand(1, 3, 112, 168))
    assert not y.requires_grad


def test_grid_mask_blanks_squares_and_keeps_the_rest():
    img = torch.ones(2, 3, 40, 60)
    out = grid_mask(img, torch.Generator().manual_seed(3))
    blank = out[0, 0] == 0
    assert 0.05 < blank.float().mean() < 0.5
    assert torch.equal(out[0], out[1])                          # one mask per batch
    assert torch.equal(out[out != 0], img[out != 0])


def test_levels_pack_and_unpack_and_level_sizes_match_a_real_forward(test_cfg):
    a, b = torch.randn(2, 4, 3, 5), torch.randn(2, 4, 2, 3)
    back = unpack_levels(pack_levels([a, b]), [(3, 5), (2, 3)])
    assert torch.equal(back[0], a) and torch.equal(back[1], b)
    d = replace(test_cfg.detector, backbone="efficientnet_lite0", backbone_layers=(4, 10))
    pytest.importorskip("efficientnet_lite_pytorch")
    net = build_backbone(d).eval()
    feats = net(torch.rand(1, 3, *d.input_hw))
    assert [tuple(f.shape[-2:]) for f in feats] == feature_level_hw(d)
