"""The reconstruction score on real catalogue meshes: a category the shape VAE reconstructs worse
scores harder, the VAE trains on the seen instances only, the scores are deterministic for a seed,
a checkpoint is read safely, and ``lvs6d split --score reconstruction`` writes them."""

from __future__ import annotations

import json
import pickle
import shutil

import numpy as np
import pytest
import torch

from lvs6d.catalogue.procedural import ProceduralCatalogue
from lvs6d.cli import main
from lvs6d.model.config import ModelConfig
from lvs6d.model.io.checkpoint import save_checkpoint
from lvs6d.model.report.split_vae import (
    build_reconstructor,
    choose_iso_logit,
    item_errors,
    load_split_vae,
    split_vae_config,
    train_split_vae,
)
from lvs6d.splits.assign import assign_subsets
from lvs6d.splits.instances import instance_split
from lvs6d.splits.reconstruction import ItemError, catalogue_items, items_to_score, score_reconstruction

CATEGORIES = ("ball", "box", "fork")
STEPS = 40          # a few seconds on one core; enough to tell a ball from a fork


@pytest.fixture(scope="module")
def items():
    """3 instances each of three procedural categories; 1 unseen per category (~1 s)."""
    cat = ProceduralCatalogue(seed=0, instances_per_category=3, categories=CATEGORIES)
    return catalogue_items(cat, instance_split(cat.keys(), unseen_fraction=0.2, seed=0), seed=0)


@pytest.fixture(scope="module")
def errors(items):
    return build_reconstructor(seed=0, steps=STEPS)(items)


def test_items_are_the_catalogue_with_its_instance_split(items):
    assert len(items) == 9 and {it.category for it in items} == set(CATEGORIES)
    assert sum(not it.seen for it in items) == 3
    scored = items_to_score(items)
    assert sorted(it.category for it in scored) == sorted(CATEGORIES) and not any(it.seen for it in scored)
    assert all(len(it.samples.surface_points) == 2048 and it.samples.n_uniform == 4096 for it in items)


def test_the_worse_reconstructed_category_scores_harder(errors):
    assert len(errors) == 3 and not any(e.seen for e in errors)
    by = {e.category: e for e in errors}
    # Measured, not assumed: the VAE reconstructs the fork's unseen instance worse than the ball's.
    assert by["fork"].chamfer > by["ball"].chamfer and by["fork"].iou < by["ball"].iou, by
    for metric, difficulty in (("chamfer", lambda c: by[c].chamfer), ("iou", lambda c: 1.0 - by[c].iou)):
        cats = score_reconstruction(errors, metric=metric)
        assert sorted(cats, key=lambda c: cats[c].score) == sorted(cats, key=difficulty)
        assert cats["fork"].score > cats["ball"].score
        assert min(v.score for v in cats.values()) == 0.0 and max(v.score for v in cats.values()) == 1.0
        assert cats["ball"].measures["chamfer"] == by["ball"].chamfer and cats["ball"].measures["scored_on_seen"] == 0.0


def test_deterministic_for_a_seed(items, errors):
    again = build_reconstructor(seed=0, steps=STEPS)(items)
    assert again == errors                                       # bit for bit
    other = build_reconstructor(seed=1, steps=STEPS)(items)
    assert other != errors                                       # the seed is used...
    by = {e.category: e for e in other}
    assert by["fork"].chamfer > by["ball"].chamfer               # ...and the order holds


def test_training_reads_the_seen_instances_only(items):
    seen = [it for it in items if it.seen]
    a = train_split_vae(items, seed=3, steps=3).state_dict()
    b = train_split_vae(seen, seed=3, steps=3).state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_a_vae_checkpoint_gives_the_same_errors_as_its_vae(items, tmp_path):
    cfg = split_vae_config()
    vae = train_split_vae(items, seed=0, steps=5, cfg=cfg)
    iso = choose_iso_logit(vae, cfg, [it for it in items if it.seen], seed=0)
    path = save_checkpoint(tmp_path / "vae.pt", kind="vae", cfg=ModelConfig(vae=cfg, mesh_iso_logit=iso),
                           model=vae, step=5)
    got = build_reconstructor(seed=0, checkpoint=str(path))(items)
    assert got == item_errors(vae, cfg, items_to_score(items), seed=0, iso_logit=iso)


class _Payload:
    def __reduce__(self):
        return (print, ("this ran",))


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_a_checkpoint_with_code_in_it_is_refused(tmp_path):
    bad = tmp_path / "bad.pt"
    torch.save({"format": "lvs6d-unipr-checkpoint", "kind": "vae", "x": _Payload()}, bad)
    with pytest.raises(ValueError, match="refused"):
        load_split_vae(bad)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(pickle.dumps([1, 2]) + b"\0" * 8)
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        load_split_vae(junk)


def test_the_bundled_vae_loads_at_its_own_level():
    vae, cfg, iso, info = load_split_vae("bundled")
    assert cfg.normalisation == "sphere" and cfg.pose_aware
    assert iso == -1.0 and info["vae"] == "bundled" and len(info["sha256"]) == 64


def test_scores_follow_the_errors_given():
    errs = [ItemError("a/x/0", "x", False, 0.05, 0.9), ItemError("a/y/0", "y", False, 0.20, 0.1),
            ItemError("a/y/1", "y", False, 0.30, 0.3), ItemError("a/z/0", "z", True, 0.10, 0.5)]
    cats = score_reconstruction(errs, metric="chamfer")
    assert cats["y"].measures["chamfer"] == pytest.approx(0.25) and cats["y"].measures["iou"] == pytest.approx(0.2)
    assert [cats[c].score for c in "xzy"] == pytest.approx([0.0, 0.25, 1.0])
    assert cats["z"].measures["scored_on_seen"] == 1.0 and cats["y"].n_instances == 2
    iou = score_reconstruction(errs, metric="iou")
    assert [iou[c].score for c in "xzy"] == pytest.approx([0.0, 0.4 / 0.7, 1.0])   # 1 - IoU: 0.1, 0.5, 0.8
    assert assign_subsets({c: v.score for c, v in iou.items()}, method="tertiles", easy_max_score=0.33,
                          hard_min_score=0.66) == {"x": "easy", "y": "hard", "z": "medium"}
    with pytest.raises(ValueError, match="metric"):
        score_reconstruction(errs, metric="f-score")


def test_split_command_scores_by_reconstruction(tiny_dataset, tmp_path, capsys):
    root = tmp_path / "ds"
    shutil.copytree(tiny_dataset, root)
    assert main(["split", str(root), "--score", "reconstruction", "--metric", "iou", "--vae-steps", "10",
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "by reconstruction" in out
    rec = json.loads((root / "splits" / "categories.json").read_text())
    s = rec["settings"]
    assert s["score"] == "reconstruction" and s["reconstruction_metric"] == "iou"
    assert s["vae"]["vae"] == "trained" and s["vae"]["steps"] == 10 and "seen instances" in s["vae"]["iso_logit_from"]
    cats = rec["categories"]
    assert cats and all({"chamfer", "iou"} <= set(c["measures"]) for c in cats.values())
    scores = np.array([c["score"] for c in cats.values()])
    assert scores.min() == 0.0 and scores.max() == 1.0
    # --vae belongs to the reconstruction score
    assert main(["split", str(root), "--vae", "bundled", "--score", "complexity", "--dry-run", "--quiet"]) == 2
    assert "--vae" in capsys.readouterr().err
