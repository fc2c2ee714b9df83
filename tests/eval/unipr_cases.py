"""Perturbed prediction sets for the unipr comparison, and the reference oracle's view of them.

:func:`perturbed` builds a predictions file from ground truth by one named recipe (shifts,
scales, drops, false positives, duplicates, wrong categories, decoys, shapes left out);
:func:`reference_frames` turns a dataset folder and predictions into the plain arrays of
:mod:`unipr_reference`, reading the scene files itself (only the shape grids come
from ``lvs6d.eval.occupancy``, the part the oracle takes as input).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from lvs6d.boxes3d import build_box
from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject
from lvs6d.eval.ground_truth import GroundTruth, ModelPoints
from lvs6d.eval.occupancy import occupancy_from_box, occupancy_from_points, occupied_vertices_cm

from .unipr_reference import ReferenceFrame

CASES = ("exact", "shift_2cm", "shift_0_8cm", "scale_pm6cm", "drop_half", "false_positives", "duplicates",
         "wrong_category", "decoy_3cm", "empty_grid_decoy", "boxes_only", "sphere_only", "shrunk", "mixed")


def _unit(rng):
    d = rng.normal(size=3)
    return d / np.linalg.norm(d)


def _pred(g, pts_m, *, shift_m=np.zeros(3), scale_factor=1.0, score=1.0, category=None, shape="points",
          far=False) -> PredObject:
    """A prediction from ground truth ``g``: centre moved by ``shift_m``, sphere radius and shape
    scaled by ``scale_factor`` about the centre; ``shape`` "points", "box" or "none"; ``far``
    puts the points 5 radii away (off the grid: an empty decoded grid)."""
    c = g.center_m + shift_m
    s = g.scale_m * scale_factor
    pts = None
    if shape == "points":
        pts = c + scale_factor * (pts_m - g.center_m) + (5.0 * s * np.array([1.0, 0, 0]) if far else 0.0)
        pts = tuple(map(tuple, pts))
    size = tuple(scale_factor * g.size_m) if shape == "box" else None
    R = tuple(g.R_cam_from_obj.ravel()) if shape == "box" else None
    return PredObject(score=float(score), category=category or g.category, center_m=tuple(c), scale_m=float(s),
                      size_m=size, R_cam_from_obj=R, points_m=pts)


def perturbed(gt: GroundTruth, case: str, rng: np.random.Generator, n_points: int, seed: int) -> Predictions:
    """Predictions for every ground-truth object of ``gt`` (kept or not) by recipe ``case``."""
    models = ModelPoints(gt.root, n_points, seed)
    cats = sorted({g.category for objs in gt.frames.values() for g in objs})
    frames = []
    for (sid, im), objs in gt.frames.items():
        out = []
        for g in objs:
            pts = models.posed_points_m(g)
            score = rng.uniform(0.3, 1.0)
            if case == "exact":
                out.append(_pred(g, pts, score=score))
            elif case == "shift_2cm":
                out.append(_pred(g, pts, shift_m=0.02 * _unit(rng), score=score))
            elif case == "shift_0_8cm":
                out.append(_pred(g, pts, shift_m=rng.uniform(0, 0.08) * _unit(rng), score=score))
            elif case == "scale_pm6cm":
                f = max(0.2, 1.0 + rng.uniform(-0.06, 0.06) / g.scale_m)
                out.append(_pred(g, pts, scale_factor=f, score=score))
            elif case == "drop_half":
                if rng.random() < 0.5:
                    out.append(_pred(g, pts, score=score))
            elif case == "false_positives":
                out.append(_pred(g, pts, score=score))
            elif case == "duplicates":
                out += [_pred(g, pts, score=score), _pred(g, pts, shift_m=0.01 * _unit(rng), score=0.9 * score)]
            elif case == "wrong_category":
                out.append(_pred(g, pts, score=score, category=cats[(cats.index(g.category) + 1) % len(cats)]))
            elif case == "decoy_3cm":  # the better prediction first in the file, the decoy scored higher
                out += [_pred(g, pts, score=0.5), _pred(g, pts, shift_m=0.03 * _unit(rng), score=0.9)]
            elif case == "empty_grid_decoy":
                out += [_pred(g, pts, shift_m=0.01 * _unit(rng), score=0.95, far=True), _pred(g, pts, score=0.5)]
            elif case == "boxes_only":
                out.append(_pred(g, pts, shift_m=0.01 * _unit(rng), score=score, shape="box"))
            elif case == "sphere_only":
                out.append(_pred(g, pts, shift_m=0.01 * _unit(rng), score=score, shape="none"))
            elif case == "shrunk":
                out.append(_pred(g, pts, scale_factor=0.7, score=score))
            elif case == "mixed":
                r = rng.random()
                if r < 0.15:
                    continue
                out.append(_pred(g, pts, shift_m=rng.uniform(0, 0.05) * _unit(rng),
                                 scale_factor=rng.uniform(0.8, 1.2), score=score,
                                 shape=("points", "box", "none")[int(rng.integers(0, 3))]))
                if r > 0.7:
                    out.append(_pred(g, pts, shift_m=rng.uniform(0, 0.04) * _unit(rng), score=rng.uniform(0.3, 1.0),
                                     category=cats[int(rng.integers(0, len(cats)))], far=rng.random() < 0.3))
            else:
                raise ValueError(case)
        if case in ("false_positives", "mixed") and objs:  # strays near random objects and far away
            for _ in range(3):
                g = objs[int(rng.integers(0, len(objs)))]
                pts = models.posed_points_m(g)
                out.append(_pred(g, pts, shift_m=rng.uniform(0, 0.3) * _unit(rng),
                                 scale_factor=rng.uniform(0.5, 1.5), score=rng.uniform(0.3, 1.0)))
        frames.append(PredFrame(sid, im, tuple(out)))
    return Predictions(method=case, dataset=str(gt.root), split=gt.split, frames=tuple(frames))


def _grid_cm(points_m, center_m, scale_m, res) -> np.ndarray:
    c = np.asarray(center_m, float)
    return occupied_vertices_cm(occupancy_from_points(np.asarray(points_m, float), c, scale_m, res), c, scale_m)


def _pred_grid_cm(o: PredObject, res: int) -> np.ndarray:
    c = np.asarray(o.center_m, float)
    if o.points_m is not None:
        return _grid_cm(o.points_m, c, o.scale_m, res)
    size = o.size_m if o.size_m is not None else np.full(3, 2 * o.scale_m / np.sqrt(3))
    box = build_box(c, size, None if o.R_cam_from_obj is None else o.R_cam_from_obj)
    return occupied_vertices_cm(occupancy_from_box(box, c, o.scale_m, res), c, o.scale_m)


def reference_frames(root: Path, split: str, preds: Predictions, n_points: int, seed: int,
                     res: int) -> tuple[list[ReferenceFrame], dict]:
    """(frames, category -> subset) read from the dataset files for :func:`reference_metrics`."""
    root = Path(root)
    subset_of = {c["name"]: c.get("subset") for c in json.loads((root / "categories.json").read_text())}
    models = ModelPoints(root, n_points, seed)
    by_frame = {(f.scene_id, f.im_id): f.objects for f in preds.frames}
    frames = []
    for scene in sorted(p for p in (root / split).iterdir() if (p / "_DONE").is_file()):
        gt = json.loads((scene / "scene_gt_lvs6d.json").read_text())
        left = json.loads((scene / "scene_gt_info.json").read_text())
        right = json.loads((scene / "scene_gt_info_right.json").read_text())
        for im in sorted(gt, key=int):
            objs = gt[im]
            gpts = []
            for o in objs:
                R, c = np.asarray(o["R_cam_from_obj"], float).reshape(3, 3), np.asarray(o["center_m"], float)
                gpts.append(_grid_cm(models.model_points_m(o["obj_id"]) @ R.T + c, c, o["scale_m"], res))
            pr = by_frame.get((int(scene.name), int(im)), ())
            frames.append(ReferenceFrame(
                gt_center=np.array([100.0 * np.asarray(o["center_m"], float) for o in objs]).reshape(-1, 3),
                gt_scale=np.array([100.0 * o["scale_m"] for o in objs]),
                gt_category=[o["category"] for o in objs],
                gt_px_left=np.array([x["px_count_visib"] for x in left[im]]),
                gt_px_right=np.array([x["px_count_visib"] for x in right[im]]),
                gt_points=gpts,
                pred_center=np.array([100.0 * np.asarray(o.center_m, float) for o in pr]).reshape(-1, 3),
                pred_scale=np.array([100.0 * o.scale_m for o in pr]),
                pred_score=np.array([o.score for o in pr]),
                pred_points=[_pred_grid_cm(o, res) for o in pr]))
    return frames, subset_of
