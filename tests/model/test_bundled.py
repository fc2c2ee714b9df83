"""Packed checkpoints (what ships in lvs6d/model/weights/) and the bundled-weights lookup."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from lvs6d.model.io.bundled import FILES, bundled_checkpoint, write_manifest
from lvs6d.model.io.checkpoint import load_checkpoint, load_unipr, pack_checkpoint, save_checkpoint
from lvs6d.model.nets.unipr import build_unipr


@pytest.fixture
def efficientnet_checkpoint(tmp_path, test_cfg):
    pytest.importorskip("efficientnet_lite_pytorch")
    torch.manual_seed(0)
    det = replace(test_cfg.detector, backbone="efficientnet_lite0", backbone_frozen=True, backbone_layers=(10,))
    cfg = replace(test_cfg, detector=det)
    model = build_unipr(cfg).eval()
    opt = torch.optim.AdamW(model.detector_parameters(), lr=1e-3)
    path = save_checkpoint(tmp_path / "full.pt", kind="unipr", cfg=cfg, model=model, step=3, optimizer=opt,
                           extra={"category_names": {1: "mug"}})
    return path, model, cfg


def _outputs(model, cfg):
    H, W = cfg.detector.input_hw
    x = torch.rand(1, 3, H, W, generator=torch.Generator().manual_seed(1))
    K = torch.tensor([[[120.0, 0, W / 2], [0, 120.0, H / 2], [0, 0, 1]]])
    with torch.no_grad():
        out = model(x, x.flip(-1), K, torch.tensor([0.13]))[-1]
    out.pop("dense", None)
    return out


def test_a_packed_checkpoint_predicts_what_the_full_one_does(tmp_path, efficientnet_checkpoint):
    full, model, cfg = efficientnet_checkpoint
    packed = pack_checkpoint(full, tmp_path / "packed.pt")
    # the frozen backbone and the optimiser state are left out: a fraction of the size
    assert packed.stat().st_size < 0.5 * full.stat().st_size
    state = load_checkpoint(packed)
    assert state["optimizer"] is None and not any(k.startswith("backbone.") for k in state["model"])
    assert state["extra"]["category_names"] == {1: "mug"}
    back, back_cfg, _ = load_unipr(packed)      # the backbone comes from the installed package
    assert back_cfg == cfg
    a, b = _outputs(model, cfg), _outputs(back, cfg)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_packed_checkpoint_refuses_a_different_backbone(tmp_path, efficientnet_checkpoint):
    full, _, _ = efficientnet_checkpoint
    packed = pack_checkpoint(full, tmp_path / "packed.pt")
    raw = torch.load(packed, weights_only=True)
    raw["extra"]["omitted_weights"]["digest"] = "0" * 64     # trained with other backbone weights
    torch.save(raw, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="other.pt: the installed pretrained backbone differs"):
        load_unipr(tmp_path / "other.pt")
    raw = torch.load(packed, weights_only=True)
    raw["model"]["heads.extra.weight"] = torch.zeros(1)       # a key the model does not have
    torch.save(raw, tmp_path / "extra_key.pt")
    with pytest.raises(ValueError, match="extra_key.pt: the weights do not fit"):
        load_unipr(tmp_path / "extra_key.pt")


def test_bundled_lookup_checks_the_manifest(tmp_path):
    name = FILES["detector"]
    assert bundled_checkpoint("detector", tmp_path) is None              # nothing shipped here
    (tmp_path / name).write_bytes(b"weights")
    with pytest.raises(ValueError, match="not listed in"):
        bundled_checkpoint("detector", tmp_path)
    write_manifest(tmp_path)
    assert bundled_checkpoint("detector", tmp_path) == tmp_path / name
    (tmp_path / name).write_bytes(b"weightz")                            # damaged after install
    with pytest.raises(ValueError, match="damaged install"):
        bundled_checkpoint("detector", tmp_path)
    with pytest.raises(ValueError, match="role must be one of"):
        bundled_checkpoint("nope", tmp_path)
