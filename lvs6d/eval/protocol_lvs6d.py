"""The lvs6d protocol: NOCS-style detection AP, APE, CD / F-Score, SPE and pose accuracy.

Per category: AP at 3D IoU 0.25 / 0.5 / 0.75 (:mod:`lvs6d.eval.detection`); the other metrics
are measured on the pairs matched at IoU 0.25 (:data:`MATCH_IOU`):

- ``APE_m`` / ``APE_cm``: mean |c_pred - c_gt| over matched pairs.
- ``CD_m``: mean Chamfer distance (not squared) over matched pairs with a reconstruction.
- ``F@1cm``: mean F-Score at 1 cm over the same pairs.
- ``SPE``: mean shape proportion error over matched pairs, from the predicted ``size_m`` when
  given, else from the reconstruction's extents.
- ``acc_5deg2cm`` ...: fraction of the (non-ignored) ground truth whose match has a rotation and
  passes the threshold; a category with no prediction at all scores 0 (its objects are
  failures); NaN everywhere only when no prediction of the file has a rotation.

Subsets and the overall row are means over categories (:meth:`LVS6DEvaluator.combine`).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, replace

import numpy as np

from lvs6d.boxes3d import build_box
from lvs6d.dataset.predictions import Predictions
from lvs6d.eval.detection import match_frame, voc_average_precision
from lvs6d.eval.evaluator import Evaluator
from lvs6d.eval.ground_truth import DEFAULT_MIN_VISIBLE_PX, DEFAULT_N_POINTS, DEFAULT_SEED, GroundTruth, ModelPoints
from lvs6d.eval.objects import ObjectOutcome, unscored
from lvs6d.eval.pose import POSE_THRESHOLDS, pose_hits
from lvs6d.eval.reconstruction import prediction_axes, prediction_box, prediction_points_m
from lvs6d.eval.shape import extents_m, shape_proportion_error, shape_scores
from lvs6d.eval.symmetry import SymmetryTable, build_symmetry_table, rotation_error_deg, symmetric_iou

AP_IOU_THRESHOLDS = (0.25, 0.5, 0.75)
MATCH_IOU = 0.25  # IoU at which APE, CD, SPE and pose accuracy are measured
METRICS = ("AP25", "AP50", "AP75", "APE_cm", "CD_m", "F@1cm", "SPE") + tuple(f"acc_{n}" for n, _, _ in POSE_THRESHOLDS)


@dataclass(frozen=True)
class CategoryResult:
    """Metrics of one category: ``metrics`` name -> value (NaN: not measurable) and counts;
    ``objects``: the :class:`~lvs6d.eval.objects.ObjectOutcome` of each of its ground truths
    that counts (matched at IoU :data:`MATCH_IOU` or missed)."""

    category: str
    metrics: dict
    n_gt: int
    n_pred: int
    n_matched: int
    objects: tuple = ()


class LVS6DEvaluator(Evaluator):
    """Scores a predictions file against one split's ground truth.

    Parameters
    ----------
    symmetry : SymmetryTable
        Category symmetry kinds.
    n_points : int
        Points sampled from meshes (ground truth and predicted) for the shape metrics.
    seed : int
        Seed of that sampling.
    fscore_threshold_m : float
        F-Score distance threshold, metres.
    """

    metrics = METRICS
    has_overall = True

    def __init__(self, *, symmetry: SymmetryTable, n_points: int = DEFAULT_N_POINTS, seed: int = DEFAULT_SEED,
                 fscore_threshold_m: float = 0.01, min_visible_px: int = DEFAULT_MIN_VISIBLE_PX):
        self.symmetry, self.n_points, self.seed = symmetry, n_points, seed
        self.fscore_threshold_m = fscore_threshold_m
        self.min_visible_px = int(min_visible_px)  # for the reports; the flag is GTObject.ignore

    def exclusion_texts(self) -> dict[str, str]:
        """Reason key -> the words the reports use."""
        return {"visib_left": f"ignored: < {self.min_visible_px} px visible (left)"}

    @staticmethod
    def gt_exclusion(g) -> str | None:
        """Why ``g`` is ignored ("visib_left"), or None when it counts."""
        return "visib_left" if g.ignore else None

    def evaluate(self, gt: GroundTruth, preds: Predictions) -> dict[str, CategoryResult]:
        """Per-category results for every category with at least one non-ignored ground truth."""
        models = ModelPoints(gt.root, self.n_points, self.seed)
        by_frame = {(f.scene_id, f.im_id): f.objects for f in preds.frames}
        det: defaultdict[str, dict[float, tuple[list, list]]] = defaultdict(
            lambda: {t: ([], []) for t in AP_IOU_THRESHOLDS})  # cat -> t -> (scores, tp)
        acc: defaultdict[str, defaultdict[str, list]] = defaultdict(lambda: defaultdict(list))  # cat -> metric -> values
        n_gt: defaultdict[str, int] = defaultdict(int)
        n_pred: defaultdict[str, int] = defaultdict(int)
        objects: defaultdict[str, list[ObjectOutcome]] = defaultdict(list)
        # Pose accuracy is measured when the method predicts rotations at all; then a category
        # without predictions scores 0, not NaN (a NaN would drop out of the means).
        has_R = any(o.R_cam_from_obj is not None for f in preds.frames for o in f.objects)
        for key, gts in gt.frames.items():
            objs = by_frame.get(key, ())
            for cat in sorted({g.category for g in gts} | {o.category for o in objs}):
                g_idx = [i for i, g in enumerate(gts) if g.category == cat]
                p_idx = [j for j, o in enumerate(objs) if o.category == cat]   # file order
                p_list = [objs[j] for j in p_idx]
                cat_gts = [gts[i] for i in g_idx]
                ignore = np.array([g.ignore for g in cat_gts], bool)
                n_gt[cat] += int((~ignore).sum())
                pts = [prediction_points_m(o, preds.base_dir, self.n_points, self.seed) for o in p_list]
                boxes = [prediction_box(o, p) for o, p in zip(p_list, pts)]
                kind = self.symmetry.kind(cat)
                iou = np.array([[symmetric_iou(b, build_box(g.center_m, g.size_m, g.R_cam_from_obj), kind)
                                 for g in cat_gts] for b in boxes]).reshape(len(p_list), len(cat_gts))
                scores = np.array([o.score for o in p_list], float)
                for t in AP_IOU_THRESHOLDS:
                    m = match_frame(iou, scores, ignore, t)
                    keep = ~m.pred_ignored
                    det[cat][t][0].extend(scores[keep])
                    det[cat][t][1].extend(m.gt_of_pred[keep] >= 0)
                    if t == MATCH_IOU:
                        n_pred[cat] += int(keep.sum())
                        for p, gl in enumerate(m.gt_of_pred):      # prediction order: the means' order
                            if gl < 0:
                                continue
                            g = cat_gts[gl]
                            pair = self._score_pair(acc[cat], p_list[p], pts[p], g, models, kind)
                            objects[cat].append(replace(
                                unscored(g, key[0], key[1], None), matched=True, pred_index=p_idx[p],
                                pred_score=float(p_list[p].score), pred_category=cat, iou=float(iou[p, gl]),
                                position_error_cm=100.0 * pair["APE_m"], cd_mm=_mm(pair.get("CD_m")),
                                fscore=pair.get("F@1cm")))
                        matched = set(int(gl) for gl in m.gt_of_pred if gl >= 0)
                        objects[cat].extend(unscored(g, key[0], key[1], None) for gl, g in enumerate(cat_gts)
                                            if not g.ignore and gl not in matched)
        return {cat: self._category_result(cat, det[cat], acc[cat], n_gt[cat], n_pred[cat], has_R,
                                           tuple(objects[cat]))
                for cat in sorted(n_gt) if n_gt[cat] > 0}

    def _score_pair(self, acc: dict, obj, pts, g, models: ModelPoints, kind: str) -> dict:
        """Append one matched pair's errors to ``acc`` (metric -> list); returns them (metric ->
        value, the shape metrics only where the prediction has points)."""
        out: dict[str, float] = {}
        err_m = float(np.linalg.norm(np.asarray(obj.center_m) - g.center_m))
        acc["APE_m"].append(err_m)
        out["APE_m"] = err_m
        R = None if obj.R_cam_from_obj is None else np.asarray(obj.R_cam_from_obj, float).reshape(3, 3)
        if pts is not None:
            s = shape_scores(pts, models.posed_points_m(g), self.fscore_threshold_m)
            acc["CD_m"].append(s.chamfer_m)
            acc["F@1cm"].append(s.fscore)
            out["CD_m"], out["F@1cm"] = float(s.chamfer_m), float(s.fscore)
        # SPE: the predicted size when given (a reconstruction's extents fall short of it),
        # along the prediction's box axes (prediction_axes: its object axes, else its
        # R_cam_from_box, else the camera axes; the axes prediction_box gives its size_m).
        axes = prediction_axes(obj)
        pred_ext: np.ndarray | None
        if obj.size_m is not None:
            pred_ext = np.asarray(obj.size_m, float)
        else:
            pred_ext = None if pts is None else extents_m(pts, axes, np.asarray(obj.center_m))
        if pred_ext is not None:
            # GT along the same axes: its exact model extents, or its posed mesh's extents.
            gt_ext = g.size_m if R is not None else extents_m(models.posed_vertices_m(g), axes, g.center_m)
            acc["SPE"].append(shape_proportion_error(pred_ext, gt_ext))
        if R is not None:
            hits = pose_hits(rotation_error_deg(R, g.R_cam_from_obj, kind), err_m)
            for name, ok in hits.items():
                acc[f"acc_{name}"].append(float(ok))
        return out

    @staticmethod
    def _category_result(cat, det, acc, n_gt, n_pred, has_R, objects: tuple = ()) -> CategoryResult:
        nan = float("nan")
        m = {f"AP{int(round(t * 100))}": voc_average_precision(np.array(det[t][0]), np.array(det[t][1], bool), n_gt)
             for t in AP_IOU_THRESHOLDS}
        ape = float(np.mean(acc["APE_m"])) if acc["APE_m"] else nan
        m.update({"APE_m": ape, "APE_cm": ape * 100.0})
        for k in ("CD_m", "F@1cm", "SPE"):
            m[k] = float(np.mean(acc[k])) if acc[k] else nan
        for name, _, _ in POSE_THRESHOLDS:  # denominator: all non-ignored ground truth
            m[f"acc_{name}"] = float(np.sum(acc[f"acc_{name}"])) / n_gt if has_R else nan
        return CategoryResult(cat, m, n_gt, n_pred, len(acc["APE_m"]), objects)

    @staticmethod
    def combine(results: list[CategoryResult]) -> dict:
        """A group's metrics: the mean of its categories' values (NaN values left out)."""
        out: dict[str, float] = {"n_categories": len(results)}
        for k in METRICS:
            vals = [r.metrics[k] for r in results if not math.isnan(r.metrics[k])]
            out[k] = float(np.mean(vals)) if vals else float("nan")
        return out


def _mm(v: float | None) -> float | None:
    return None if v is None else 1000.0 * v


def build_lvs6d_evaluator(*, symmetry_overrides: dict | None = None, n_points: int = DEFAULT_N_POINTS,
                          seed: int = DEFAULT_SEED, fscore_threshold_m: float = 0.01,
                          min_visible_px: int = DEFAULT_MIN_VISIBLE_PX, options=None) -> LVS6DEvaluator:
    """An :class:`LVS6DEvaluator` with the default symmetry table plus ``symmetry_overrides``;
    ``options`` (an ``Lvs6dProtocolOptions``, :mod:`lvs6d.config.evaluators`) sets the F-Score
    threshold instead of ``fscore_threshold_m``."""
    if options is not None:
        fscore_threshold_m = options.fscore_threshold_m
    return LVS6DEvaluator(symmetry=build_symmetry_table(symmetry_overrides), n_points=n_points, seed=seed,
                          fscore_threshold_m=fscore_threshold_m, min_visible_px=min_visible_px)
