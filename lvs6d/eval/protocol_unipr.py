"""Our reading of the UniPR authors' released protocol (``--protocol unipr``).

Per image and category, a non-ignored ground-truth object is a *hit* when some prediction has
|c_pred - c_gt| < 4 cm and |s_pred - s_gt| < 4 cm (s: bounding-sphere radius); the hit takes
the nearest such prediction (by centre; a prediction may serve several ground truths, as in a
per-ground-truth search). Per category:

- ``AP``: (hits whose oriented-box IoU > 0.5) / (number of ground truths) - a recall, not a
  precision-recall area;
- ``recall``: hits / ground truths;
- ``APE_cm``: mean centre error of the hits, centimetres;
- ``CD_x100``: mean over hits of 100 x Chamfer distance (not squared) between the *grid points*
  of the two shapes: both point sets are normalised into the ground truth's unit ball
  ((p - c_gt) / s_gt), snapped to a 32^3 grid over [-1, 1]^3, and the centres of the occupied
  cells are compared.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from lvs6d.eval.boxes import build_box
from lvs6d.eval.ground_truth import GroundTruth, ModelPoints
from lvs6d.eval.predictions import Predictions
from lvs6d.eval.protocol_lvs6d import CategoryResult
from lvs6d.eval.reconstruction import prediction_box, prediction_points_m
from lvs6d.eval.shape import shape_scores
from lvs6d.eval.symmetry import SymmetryTable, build_symmetry_table, symmetric_iou

HIT_CENTER_M = 0.04  # a hit: centre error below 4 cm (metres)
HIT_SCALE_M = 0.04  # ... and sphere-radius error below 4 cm (metres)
HIT_IOU = 0.5  # "AP" counts hits with IoU strictly above this
GRID_RES = 32  # cells per axis of the unit-ball grid
METRICS = ("AP", "recall", "APE_cm", "CD_x100")


def grid_points(points_m: np.ndarray, center_m: np.ndarray, scale_m: float, res: int = GRID_RES) -> np.ndarray:
    """(K, 3) float64, unit-ball units: centres of the occupied cells of a res^3 grid on [-1, 1]^3.

    Parameters
    ----------
    points_m : (N, 3) float64
        Points, metres, camera frame.
    center_m : (3,) float64; scale_m : float
        Normalisation: p -> (p - center_m) / scale_m.
    """
    q = (np.asarray(points_m, float) - center_m) / scale_m
    cell = np.clip(np.floor((q + 1.0) * 0.5 * res), 0, res - 1).astype(np.int64)
    occupied = np.unique(cell, axis=0)
    return (occupied + 0.5) * (2.0 / res) - 1.0


class UniPREvaluator:
    """Scores predictions with the UniPR-style hit protocol (see the module docstring)."""

    def __init__(self, *, symmetry: SymmetryTable, n_points: int = 10000, seed: int = 0):
        self.symmetry, self.n_points, self.seed = symmetry, n_points, seed

    def evaluate(self, gt: GroundTruth, preds: Predictions) -> dict[str, CategoryResult]:
        models = ModelPoints(gt.root, self.n_points, self.seed)
        by_frame = {(f.scene_id, f.im_id): f.objects for f in preds.frames}
        n_gt, n_pred = defaultdict(int), defaultdict(int)
        acc = defaultdict(lambda: defaultdict(list))
        for key, gts in gt.frames.items():
            objs = by_frame.get(key, ())
            for o in objs:
                n_pred[o.category] += 1
            for g in gts:
                if g.ignore:
                    continue
                n_gt[g.category] += 1
                cands = [o for o in objs if o.category == g.category
                         and np.linalg.norm(np.asarray(o.center_m) - g.center_m) < HIT_CENTER_M
                         and abs(o.scale_m - g.scale_m) < HIT_SCALE_M]
                if not cands:
                    continue
                o = min(cands, key=lambda c: np.linalg.norm(np.asarray(c.center_m) - g.center_m))
                a = acc[g.category]
                a["APE_m"].append(float(np.linalg.norm(np.asarray(o.center_m) - g.center_m)))
                pts = prediction_points_m(o, preds.base_dir, self.n_points, self.seed)
                iou = symmetric_iou(prediction_box(o, pts), build_box(g.center_m, g.size_m, g.R_cam_from_obj),
                                    self.symmetry.kind(g.category))
                a["iou_hit"].append(float(iou > HIT_IOU))
                if pts is not None:
                    gp = grid_points(models.posed_points_m(g), g.center_m, g.scale_m)
                    pp = grid_points(pts, g.center_m, g.scale_m)
                    a["CD_x100"].append(100.0 * shape_scores(pp, gp).chamfer_m)
        out = {}
        nan = float("nan")
        for cat in sorted(n_gt):
            a = acc[cat]
            ape = float(np.mean(a["APE_m"])) if a["APE_m"] else nan
            m = {"AP": float(np.sum(a["iou_hit"])) / n_gt[cat], "recall": len(a["APE_m"]) / n_gt[cat],
                 "APE_cm": 100.0 * ape, "CD_x100": float(np.mean(a["CD_x100"])) if a["CD_x100"] else nan}
            out[cat] = CategoryResult(cat, m, n_gt[cat], n_pred[cat], len(a["APE_m"]))
        return out


def build_unipr_evaluator(*, symmetry_overrides: dict | None = None, n_points: int = 10000,
                          seed: int = 0) -> UniPREvaluator:
    """A :class:`UniPREvaluator` with the default symmetry table plus ``symmetry_overrides``."""
    return UniPREvaluator(symmetry=build_symmetry_table(symmetry_overrides), n_points=n_points, seed=seed)
