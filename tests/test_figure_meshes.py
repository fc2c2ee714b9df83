"""scripts/figure_meshes.py: predictions that are the ground truth itself draw the same third
panel as the second (same meshes, the colour of the nearest ground-truth object); a score
threshold above every score leaves the dimmed image; a mesh path outside the predictions folder
is refused."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from lvs6d.dataset.files import load_model_m
from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject, save_predictions
from lvs6d.dataset.reader import load_scene_records

if importlib.util.find_spec("pyrender") is None:     # (not imported here: lvs6d picks the GL platform first)
    pytest.skip("pyrender is not installed", allow_module_level=True)
SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "figure_meshes.py"
LABEL_ROWS = 30   # the panels' captions


def _script():
    spec = importlib.util.spec_from_file_location("figure_meshes", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _oracle(root: Path, out: Path, mesh_dir: str = "meshes") -> Path:
    """A predictions file for train scene 0 pair 0 whose objects are the annotated ones, each
    mesh the ground-truth model at its pose (OBJ, metres, left camera frame)."""
    import trimesh

    rec = load_scene_records(root, "train", 0)
    objs = rec.objects(0)
    preds = []
    for n in range(len(objs)):
        m = load_model_m(root, int(objs.obj_id[n]))
        v = np.asarray(m.vertices_m, float) @ objs.R_cam_from_obj[n].T + objs.center_m[n]
        rel = f"{mesh_dir}/{n:03d}.obj"
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        trimesh.Trimesh(v, np.asarray(m.faces), process=False).export(out / rel)
        preds.append(PredObject(score=0.9, category=str(objs.category[n]), center_m=tuple(v.mean(axis=0)),
                                scale_m=float(np.linalg.norm(v - v.mean(axis=0), axis=1).max()), mesh_path=rel))
    path = out / "predictions.json"
    save_predictions(path, Predictions(method="oracle", dataset=str(root), split="train",
                                       frames=(PredFrame(scene_id=0, im_id=0, objects=tuple(preds)),)))
    return path


def test_ground_truth_as_predictions_draws_the_same_panel(tiny_dataset, tmp_path):
    fig_mod = _script()
    preds = _oracle(tiny_dataset, tmp_path)
    fig = fig_mod.figure(tiny_dataset, preds, "train", 0, 0, 0.0, 160, "")
    h, w3, _ = fig.shape
    assert w3 == 3 * 160 and h == 100                       # 320 x 200 at 160 px wide
    image, gt, pred = (fig[LABEL_ROWS:, k * 160:(k + 1) * 160] for k in range(3))
    assert np.array_equal(gt, pred)
    drawn = np.any(gt != (0.35 * image.astype(float)).astype(np.uint8), axis=2)
    assert drawn.mean() > 0.01                               # the objects are there


def test_threshold_above_every_score_leaves_the_dimmed_image(tiny_dataset, tmp_path):
    fig_mod = _script()
    preds = _oracle(tiny_dataset, tmp_path)
    fig = fig_mod.figure(tiny_dataset, preds, "train", 0, 0, 0.95, 160, "")
    image, pred = fig[LABEL_ROWS:, :160], fig[LABEL_ROWS:, 320:]
    assert np.array_equal(pred, np.clip(0.35 * image.astype(float), 0, 255).astype(np.uint8))


def test_a_mesh_path_outside_the_predictions_folder_is_refused(tiny_dataset, tmp_path):
    fig_mod = _script()
    inner = tmp_path / "inner"
    inner.mkdir()
    preds = _oracle(tiny_dataset, inner, mesh_dir="../outside")
    with pytest.raises(ValueError, match="mesh_path"):
        fig_mod.figure(tiny_dataset, preds, "train", 0, 0, 0.0, 160, "")
