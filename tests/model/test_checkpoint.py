"""Checkpoints: a round trip reproduces the outputs; resume continues the step count and the log."""

from __future__ import annotations

import csv

import pytest
import torch

from lvs6d.loaders.shape_dataset import shape_sample_paths
from lvs6d.model.io.checkpoint import load_checkpoint, load_unipr, load_vae, save_checkpoint
from lvs6d.model.nets.unipr import build_unipr
from lvs6d.model.train.engine import TrainRun, train_vae, warmup_cosine


def test_unipr_round_trip(tmp_path, test_cfg):
    torch.manual_seed(0)
    model = build_unipr(test_cfg).eval()
    H, W = test_cfg.detector.input_hw
    x = torch.rand(1, 3, H, W)
    K = torch.tensor([[[120.0, 0, W / 2], [0, 120.0, H / 2], [0, 0, 1]]])
    b = torch.tensor([0.13])
    path = save_checkpoint(tmp_path / "c.pt", kind="unipr", cfg=test_cfg, model=model, step=7,
                           extra={"category_names": {1: "mug"}})
    back, cfg, state = load_unipr(path)
    assert cfg == test_cfg and state["step"] == 7 and state["extra"]["category_names"] == {1: "mug"}
    with torch.no_grad():
        a, c = model(x, x, K, b)[-1], back(x, x, K, b)[-1]
    dense_a, dense_c = a.pop("dense", {}), c.pop("dense", {})
    assert all(torch.equal(a[k], c[k]) for k in a) and all(torch.equal(dense_a[k], dense_c[k]) for k in dense_a)
    vae, _, _ = load_vae(path)  # the VAE out of a detector checkpoint
    assert all(torch.equal(p, q) for p, q in zip(vae.parameters(), model.vae.parameters()))
    with pytest.raises(ValueError, match="a unipr checkpoint, expected a vae"):
        load_checkpoint(path, kind="vae")
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="bad.pt: not a readable checkpoint"):
        load_checkpoint(tmp_path / "bad.pt")


def test_a_pretrained_backbone_checkpoint_loads_without_its_weights_file(tmp_path, test_cfg):
    """Every weight, the frozen backbone's too, is in a checkpoint: loading one rebuilds the
    model without reading the backbone's pretrained file (here a path that does not exist)."""
    from dataclasses import replace

    pytest.importorskip("efficientnet_lite_pytorch")
    torch.manual_seed(0)
    det = replace(test_cfg.detector, backbone="efficientnet_lite0", backbone_frozen=True)
    cfg = replace(test_cfg, detector=det)
    model = build_unipr(cfg).eval()
    gone = replace(cfg, detector=replace(det, backbone_checkpoint=str(tmp_path / "moved-away.pth")))
    path = save_checkpoint(tmp_path / "c.pt", kind="unipr", cfg=gone, model=model, step=1)
    back, _, _ = load_unipr(path)
    assert all(torch.equal(p, q) for p, q in zip(back.state_dict().values(), model.state_dict().values()))
    with pytest.raises(FileNotFoundError, match="moved-away.pth: no such efficientnet-lite0 weights file"):
        build_unipr(gone)  # training from that config does need the file


@pytest.mark.slow
def test_vae_training_resumes(tmp_path, tiny_dataset, test_cfg):
    from dataclasses import replace

    cfg = replace(test_cfg, train_vae=replace(test_cfg.train_vae, steps=2, batch_size=2, log_every=1, checkpoint_every=1))
    out = tmp_path / "vae"
    r = train_vae(tiny_dataset, out, cfg, run=TrainRun(progress=None))
    assert r.steps == 2 and load_checkpoint(r.checkpoint)["step"] == 2
    w2 = load_checkpoint(r.checkpoint)["model"]
    r = train_vae(tiny_dataset, out, replace(cfg, train_vae=replace(cfg.train_vae, steps=4)),
                  run=TrainRun(resume=True, progress=None))
    state = load_checkpoint(r.checkpoint)
    assert r.steps == 4 and state["step"] == 4 and state["scheduler"]["last_epoch"] == 4
    assert any(not torch.equal(w2[k], state["model"][k]) for k in w2)
    rows = list(csv.DictReader(open(out / "log.csv")))
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4]
    assert all(float(r["loss"]) > 0 for r in rows)


def test_warmup_cosine():
    f = [warmup_cosine(s, warmup=10, total=110, min_ratio=0.1) for s in range(120)]
    assert f[0] == pytest.approx(0.1) and f[9] == pytest.approx(1.0) and f[10] == pytest.approx(1.0)
    assert f[60] == pytest.approx(0.55) and f[110] == pytest.approx(0.1) and f[119] == pytest.approx(0.1)
    assert all(a >= b for a, b in zip(f[10:], f[11:]))


def test_vae_trains_on_the_seen_instances_only(tmp_path, tiny_dataset):
    import json
    import shutil

    files = sorted((tiny_dataset / "shapes").glob("obj_*.npz"))[:3]
    (tmp_path / "shapes").mkdir()
    for f in files:
        shutil.copy(f, tmp_path / "shapes" / f.name)
    ids = [int(f.stem.split("_")[1]) for f in files]
    with pytest.raises(ValueError, match="objects.json: cannot read the objects' splits"):
        shape_sample_paths(tmp_path, "train")
    table = {str(i): {"split": "test" if i == ids[1] else "train"} for i in ids}
    (tmp_path / "objects.json").write_text(json.dumps(table))
    assert [p.name for p in shape_sample_paths(tmp_path, "train")] == [files[0].name, files[2].name]
    assert [p.name for p in shape_sample_paths(tmp_path, "test")] == [files[1].name]
    assert len(shape_sample_paths(tmp_path, "all")) == 3
    (tmp_path / "objects.json").write_text(json.dumps({str(i): {"split": "train"} for i in ids}))
    with pytest.raises(ValueError, match="no shape samples of test objects"):
        shape_sample_paths(tmp_path, "test")


class _Payload:
    """Unpickling this object would run ``touch MARKER`` (what a crafted checkpoint does)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        import os
        return (os.system, (f"touch {self.marker}",))


def test_a_crafted_checkpoint_is_refused_without_running_its_payload(tmp_path, test_cfg, capsys):
    from lvs6d.cli import main
    marker = tmp_path / "payload_ran"
    model = build_unipr(test_cfg).eval()
    evil = tmp_path / "evil.pt"
    # A genuine checkpoint with one extra object whose unpickling runs a shell command.
    save_checkpoint(evil, kind="unipr", cfg=test_cfg, model=model, step=1, extra={"x": _Payload(marker)})
    with pytest.raises(ValueError, match="evil.pt: refused: the file holds Python objects"):
        load_checkpoint(evil)
    with pytest.raises(ValueError, match="refused"):
        load_unipr(evil)
    left, right = tmp_path / "l.png", tmp_path / "r.png"
    from PIL import Image
    Image.new("RGB", (64, 40)).save(left)
    Image.new("RGB", (64, 40), (40, 40, 40)).save(right)   # another picture: left == right is refused first
    rc = main(["predict", "--left", str(left), "--right", str(right), "--K", "50,0,32,0,50,20,0,0,1",
               "--baseline", "0.13", "--checkpoint", str(evil), "--out", str(tmp_path / "out")])
    assert rc == 2 and "refused" in capsys.readouterr().err
    assert not marker.exists(), "the checkpoint's payload ran"
    # The same object unpickled the unsafe way does run: the test's payload is real.
    torch.load(evil, weights_only=False)
    assert marker.exists()


def test_plain_numpy_arrays_of_older_checkpoints_load_but_object_arrays_do_not(tmp_path, test_cfg):
    import numpy as np
    model = build_unipr(test_cfg).eval()
    bank = {"latent": np.zeros((3, 4), np.float32), "category_id": np.arange(3, dtype=np.int64)}
    old = save_checkpoint(tmp_path / "old.pt", kind="unipr", cfg=test_cfg, model=model, step=1,
                          extra={"latent_bank": bank})
    back = load_checkpoint(old)["extra"]["latent_bank"]
    assert np.array_equal(back["category_id"], bank["category_id"]) and back["latent"].shape == (3, 4)
    marker = tmp_path / "payload_ran"
    objects = np.array([_Payload(marker)], dtype=object)
    bad = save_checkpoint(tmp_path / "obj.pt", kind="unipr", cfg=test_cfg, model=model, step=1,
                          extra={"latent_bank": {"latent": objects}})
    with pytest.raises(ValueError, match="refused"):
        load_checkpoint(bad)
    assert not marker.exists()


@pytest.mark.parametrize("key, value, message", [
    ("mesh_resolution", 5000, "mesh_resolution: 5000 is above the maximum 256"),
    ("detector.n_queries", 1e9, "detector.n_queries: 1000000000 is above the maximum 4096"),
])
def test_a_checkpoint_config_out_of_range_names_the_file_and_key_before_building(tmp_path, test_cfg, monkeypatch,
                                                                                 key, value, message):
    import lvs6d.model.io.checkpoint as checkpoint

    path = save_checkpoint(tmp_path / "c.pt", kind="unipr", cfg=test_cfg, model=build_unipr(test_cfg), step=1)
    state = torch.load(path, weights_only=True)
    *sections, last = key.split(".")
    node = state["config"]
    for s in sections:
        node = node[s]
    node[last] = value
    torch.save(state, tmp_path / "bad.pt")

    def no_build(*a, **kw):
        raise AssertionError("the model was built from an unchecked config")
    monkeypatch.setattr(checkpoint, "build_unipr", no_build)
    from lvs6d.config import ConfigError
    with pytest.raises(ConfigError, match=f"^{tmp_path / 'bad.pt'}: model config: {message}$"):
        load_unipr(tmp_path / "bad.pt")
