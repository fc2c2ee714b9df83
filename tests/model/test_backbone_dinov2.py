"""The DINOv2 backbone option through torch.hub with a local repository, offline.

The real facebookresearch/dinov2 clone and its weights are not on this machine, so the hub
repository here is a stand-in with DINOv2's interface (``dinov2_vits14(pretrained=...)``, a
module with ``embed_dim`` and ``forward_features(x)["x_norm_patchtokens"]``, 14-pixel patches).
What is tested is lvs6d's side: loading through ``torch.hub`` from a local path without
downloading, reading a local checkpoint into it, the token-to-feature-map layout, and the
messages for a missing or mismatched checkpoint.
"""

from __future__ import annotations

import textwrap
from dataclasses import replace

import pytest
import torch

from lvs6d.model.nets.backbone import build_backbone
from lvs6d.model.nets.dinov2 import DINOv2Backbone

HUBCONF = textwrap.dedent('''
    import torch
    from torch import nn

    dependencies = ["torch"]


    class _StandIn(nn.Module):
        def __init__(self, embed_dim):
            super().__init__()
            self.embed_dim = embed_dim
            self.patch_embed = nn.Conv2d(3, embed_dim, 14, 14)
            self.norm = nn.LayerNorm(embed_dim)

        def forward_features(self, x):
            t = self.patch_embed(x).flatten(2).transpose(1, 2)
            return {"x_norm_patchtokens": self.norm(t), "x_norm_clstoken": t.mean(1)}


    def dinov2_vits14(pretrained=True, **kwargs):
        assert not pretrained, "lvs6d must not ask torch.hub for downloaded weights"
        return _StandIn(24)
''')


@pytest.fixture
def hub(tmp_path):
    repo = tmp_path / "dinov2"
    repo.mkdir()
    (repo / "hubconf.py").write_text(HUBCONF)
    return repo


def test_local_hub_checkpoint_is_loaded_and_gives_a_feature_map(hub, tmp_path, test_cfg):
    torch.manual_seed(0)
    ref = torch.hub.load(str(hub), "dinov2_vits14", source="local", pretrained=False)
    ckpt = tmp_path / "dinov2_vits14.pth"
    torch.save(ref.state_dict(), ckpt)
    d = replace(test_cfg.detector, backbone="dinov2", backbone_checkpoint=str(ckpt), backbone_hub_dir=str(hub))
    bb = build_backbone(d).eval()
    assert bb.out_dim == 24
    x = torch.rand(2, 3, 56, 84)
    y = bb(x)
    assert y.shape == (2, 24, 4, 6)
    # the checkpoint's weights, not a fresh initialisation: the same tokens as the reference
    with torch.no_grad():
        want = ref.forward_features((x - bb.mean) / bb.std)["x_norm_patchtokens"]
    assert torch.allclose(y.flatten(2).transpose(1, 2), want, atol=1e-6)


def test_missing_or_mismatched_checkpoint_is_named(hub, tmp_path):
    with pytest.raises(ValueError, match="needs detector.backbone_checkpoint"):
        DINOv2Backbone(arch="vits14", checkpoint="", hub_dir=str(hub))
    bad = tmp_path / "other.pth"
    torch.save({f"blocks.{i}.w": torch.zeros(1) for i in range(8)}, bad)
    with pytest.raises(ValueError, match="other.pth: does not fit dinov2_vits14"):
        DINOv2Backbone(arch="vits14", checkpoint=str(bad), hub_dir=str(hub))
    with pytest.raises(ValueError, match="vits14 or vitb14"):
        DINOv2Backbone(arch="vitg14", checkpoint=str(bad), hub_dir=str(hub))
