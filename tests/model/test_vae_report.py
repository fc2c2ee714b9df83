"""The VAE report: per-category IoU, the iso-level chosen from data, and the mesh fallback."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from lvs6d.model.infer.mesh import MIN_FRACTION, extract_mesh, fallback_level, occupancy_grid
from lvs6d.model.io.checkpoint import load_checkpoint, load_unipr, load_vae
from lvs6d.model.report.vae_report import ISO_LEVELS, _iou, evaluate_vae

pytest.importorskip("mcubes")


def test_iou_counts_the_overlap_of_the_thresholded_logits():
    logits = np.array([3.0, 1.0, -1.0, -3.0])
    labels = np.array([True, True, False, True])
    assert _iou(logits, labels, 0.0) == pytest.approx(2 / 3)          # {0,1} vs {0,1,3}
    assert _iou(logits, labels, -2.0) == pytest.approx(2 / 4)         # {0,1,2} vs {0,1,3}: 2 of 4
    assert _iou(logits, np.zeros(4, bool), 5.0) == 0.0                # nothing anywhere: 0, no division error


class _Field(torch.nn.Module):
    """A stand-in decoder whose logit field is a fixed function of the point: ``f(p) = a - |p - c|``."""

    def __init__(self, a: float, c=(0.2, 0.0, 0.0)):
        super().__init__()
        self.a, self.c = a, torch.tensor(c)

    def decode_tokens(self, latent):
        return latent[:, None, :]

    def query_tokens(self, tokens, pts):
        return self.a - (pts - self.c).norm(dim=-1)


def test_a_mesh_is_never_empty_and_keeps_its_level_when_it_can():
    # Max logit -1.5 < 0: nothing is inside at the configured level; the fallback keeps the 1 %
    # best cells, around the field's peak.
    vae = _Field(-1.5)
    z = torch.zeros(4)
    grid = occupancy_grid(vae, z, 24)
    level = fallback_level(grid, 0.0)
    inside = grid[grid > -20]
    assert level < 0 and np.mean(inside > level) == pytest.approx(MIN_FRACTION, abs=0.005)
    m = extract_mesh(vae, z, 24, 0.0)
    assert not m.empty and np.allclose(m.vertices.mean(0), [0.2, 0, 0], atol=0.1)
    # A field with a real inside keeps the configured level (radius 0.5 sphere at level 0).
    full = _Field(0.5)
    assert fallback_level(occupancy_grid(full, z, 24), 0.0) == 0.0
    r = np.linalg.norm(extract_mesh(full, z, 24, 0.0).vertices - [0.2, 0, 0], axis=1)
    assert np.allclose(r, 0.5, atol=2 * 2 / 23)


def test_train_vae_reports_per_category_and_stores_the_chosen_level(tmp_path, tiny_dataset, capsys):
    from lvs6d.cli import main

    from .test_predict_cli import _sets

    out = tmp_path / "vae"
    assert main(["train-vae", str(tiny_dataset), "--out", str(out), "--quiet", "--batch-size", "2"]
                + _sets("train_vae.steps", 3)) == 0
    text = capsys.readouterr().out
    report = json.loads((out / "vae_report.json").read_text())
    cats = {c["category"] for c in report["categories"]}
    from lvs6d.dataset.files import load_objects
    seen = {o.category for o in load_objects(tiny_dataset).values() if o.split == "train"}
    assert seen <= cats and all(f"| {c} |" in text for c in seen)
    by_level = {float(k): v for k, v in report["iou_by_level"].items()}
    assert set(by_level) == set(ISO_LEVELS) and report["iso_logit"] in ISO_LEVELS
    assert by_level[report["iso_logit"]] == max(by_level.values())      # the chosen level is the best one
    state = load_checkpoint(out / "checkpoint.pt")
    assert state["config"].mesh_iso_logit == report["iso_logit"]
    assert state["extra"]["iso_logit_from_data"] == report["iso_logit"]
    # the report is reproducible from the checkpoint
    vae, cfg, _ = load_vae(out / "checkpoint.pt")
    again = evaluate_vae(vae, cfg.vae, tiny_dataset)
    assert again.iso_logit == report["iso_logit"] and again.mean("seen") == pytest.approx(report["iou_seen"])
    # unseen shapes from another folder are named by that folder's objects.json (its obj_ids are its own)
    import shutil

    other = tmp_path / "other"
    shutil.copytree(tiny_dataset / "shapes", other / "shapes")
    table = json.loads((tiny_dataset / "objects.json").read_text())
    renamed = {k: {**v, "category": "other_" + v["category"], "split": "test"} for k, v in table.items()}
    (other / "objects.json").write_text(json.dumps(renamed))
    apart = evaluate_vae(vae, cfg.vae, tiny_dataset, unseen_dir=other)
    unseen_cats = {c.category for c in apart.categories if c.n_unseen}
    assert unseen_cats and all(c.startswith("other_") for c in unseen_cats)
    assert not any(c.category.startswith("other_") and c.n_seen for c in apart.categories)
    # the detector trained on this VAE extracts meshes at its level
    assert main(["train", str(tiny_dataset), "--vae", str(out / "checkpoint.pt"), "--out", str(tmp_path / "det"),
                 "--quiet", "--max-frames", "2"] + _sets("train.steps", 1)) == 0
    _, det_cfg, _ = load_unipr(tmp_path / "det" / "checkpoint.pt")
    assert det_cfg.mesh_iso_logit == report["iso_logit"]
