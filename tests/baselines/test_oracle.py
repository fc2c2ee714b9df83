"""The oracle baseline reproduces the ground truth: values exactly, shapes within 1 mm."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from lvs6d.commands import baseline as baseline_cmd
from lvs6d.dataset.bop_io import load_json, load_ply
from lvs6d.dataset.predictions import load_predictions


def _split(root: Path) -> str:
    return next(p.name for p in sorted(root.iterdir()) if p.is_dir() and (p / "000000" / "_DONE").is_file())


def _run(root: Path, out: Path, **kw) -> dict:
    ns = argparse.Namespace(dir=str(root), method=kw.get("method", "oracle"), split=_split(root),
                            out=str(out), category_from_gt=kw.get("category_from_gt", False),
                            min_visib_px=kw.get("min_visib_px", 200), no_meshes=kw.get("no_meshes", False),
                            max_frames=None, quiet=True)
    assert baseline_cmd.run(ns) == 0
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def oracle_doc(tiny_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("oracle") / "oracle.json"
    return out, _run(tiny_dataset, out)


def test_format_fields(oracle_doc):
    _, doc = oracle_doc
    assert doc["format"] == "lvs6d-predictions" and doc["version"] == 1 and doc["method"] == "oracle"
    assert len(doc["frames"]) == 2
    for fr in doc["frames"]:
        for o in fr["objects"]:
            assert set(o) == {"score", "category", "center_m", "scale_m", "size_m", "R_cam_from_obj",
                              "mesh_path", "points_m", "latent"}
            assert o["score"] == 1.0 and len(o["R_cam_from_obj"]) == 9


def test_values_equal_ground_truth(oracle_doc, tiny_dataset):
    _, doc = oracle_doc
    n_pred = 0
    for fr in doc["frames"]:
        sdir = tiny_dataset / doc["split"] / f"{fr['scene_id']:06d}"
        gt = load_json(sdir / "scene_gt_lvs6d.json", keys_to_int=True)[fr["im_id"]]
        info = load_json(sdir / "scene_gt_info.json", keys_to_int=True)[fr["im_id"]]
        kept = [g for g, i in zip(gt, info) if i["px_count_visib"] >= 200]
        assert len(fr["objects"]) == len(kept)
        for o, g in zip(fr["objects"], kept):
            assert o["category"] == g["category"]
            np.testing.assert_allclose(o["center_m"], g["center_m"], rtol=0, atol=1e-12)  # metres
            np.testing.assert_allclose(o["R_cam_from_obj"], g["R_cam_from_obj"], rtol=0, atol=1e-12)
            np.testing.assert_allclose(o["size_m"], g["size_m"], rtol=0, atol=1e-12)  # metres
            assert o["scale_m"] == pytest.approx(g["scale_m"], abs=1e-12)
            n_pred += 1
    assert n_pred > 0


def test_meshes_match_models_posed_by_scene_gt(oracle_doc, tiny_dataset):
    """Chamfer (mean of both one-sided mean distances) < 1 mm against BOP's scene_gt poses."""
    out, doc = oracle_doc
    for fr in doc["frames"]:
        sdir = tiny_dataset / doc["split"] / f"{fr['scene_id']:06d}"
        bop = load_json(sdir / "scene_gt.json", keys_to_int=True)[fr["im_id"]]
        lv = load_json(sdir / "scene_gt_lvs6d.json", keys_to_int=True)[fr["im_id"]]
        for o in fr["objects"]:
            gt_id = next(i for i, g in enumerate(lv) if g["center_m"] == o["center_m"])
            b = bop[gt_id]
            model = load_ply(tiny_dataset / "models" / f"obj_{b['obj_id']:06d}.ply")
            R = np.asarray(b["cam_R_m2c"]).reshape(3, 3)
            ref_m = (np.asarray(model.vertices) @ R.T + np.asarray(b["cam_t_m2c"])) / 1000.0
            pred = trimesh.load(out.parent / o["mesh_path"], force="mesh", process=False)
            p = np.asarray(pred.vertices)
            cd = 0.5 * (cKDTree(ref_m).query(p)[0].mean() + cKDTree(p).query(ref_m)[0].mean())
            assert cd < 1e-3  # metres
            assert len(pred.faces) == len(model.faces)


def test_points_instead_of_meshes_and_no_filter(tiny_dataset, tmp_path):
    doc = _run(tiny_dataset, tmp_path / "o.json", no_meshes=True, min_visib_px=0)
    n_gt = sum(len(v) for v in load_json(tiny_dataset / doc["split"] / "000000" / "scene_gt_lvs6d.json").values())
    objs = [o for fr in doc["frames"] for o in fr["objects"]]
    assert len(objs) == n_gt  # nothing filtered with min_visib_px = 0
    assert all(o["mesh_path"] is None and len(o["points_m"]) > 0 for o in objs)
    assert not (tmp_path / "meshes").exists()


def test_files_read_back_with_the_eval_reader(oracle_doc):
    out, doc = oracle_doc
    preds = load_predictions(out)
    assert preds.method == "oracle" and len(preds.frames) == len(doc["frames"])
    o = preds.frames[0].objects[0]
    np.testing.assert_allclose(o.center_m, doc["frames"][0]["objects"][0]["center_m"], atol=0)
