"""The UniPR authors' metric loop (``--protocol unipr``), rule for rule.

Citations are file:line of github.com/xingyoujun/unipr at commit 9f17074 (docs/evaluation.md
lists every rule with its source and says which are bugs). In short:

- ground truth: an object is scored when it has >= ``min_visible_px`` (200) visible pixels in
  the left **and** the right view and its category is not ``bread``
  (``tools/data_converter/lvs6d_converter.py`` 124-137); the rest do not exist for the loop;
- per image, for each ground truth in file order, the predictions are visited in descending
  score order (their coder's ``topk``) and the first one with ``|dc| <= 4 cm`` and
  ``|ds| <= 4 cm`` is taken, whatever its category (``unipr.py`` 233-236; the model is
  class-agnostic); taking it counts a *hit* (237). If its decoded grid is empty the loop goes on
  to the next prediction, which can count another hit for the same ground truth (251-252, a
  bug kept here). Otherwise: IoU of the camera-axis boxes around the two decoded grids > 0.5
  counts for AP (257-277), the centre error and the squared Chamfer distance are added (278-279)
  and the loop stops (281). A prediction may serve any number of ground truths;
- per category and per Easy / Medium / Hard subset (objects pooled): AP = IoU hits / max(1, N),
  APE = sum of centre errors / max(1, hits), CD = sum of Chamfer distances / max(1, hits)
  (``tools/test.py`` 259-310); no overall row.

The grids are rebuilt from points, meshes or boxes (:mod:`lvs6d.eval.occupancy`).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from lvs6d.dataset.predictions import Predictions, PredObject
from lvs6d.eval.evaluator import Evaluator
from lvs6d.eval.ground_truth import DEFAULT_MIN_VISIBLE_PX, DEFAULT_N_POINTS, DEFAULT_SEED, GroundTruth, GTObject, ModelPoints
from lvs6d.eval.objects import ObjectOutcome, unscored
from lvs6d.eval.occupancy import (
    GRID_RESOLUTION,
    M_TO_CM,
    aabb_iou,
    occupancy_from_box,
    occupancy_from_points,
    occupied_vertices_cm,
    squared_chamfer_x100,
)
from lvs6d.eval.reconstruction import prediction_box, prediction_points_m

HIT_CENTER_CM = 4.0  # a hit: centre error <= 4 cm (unipr.py:236, inclusive)
HIT_SCALE_CM = 4.0  # ... and scale (sphere radius) error <= 4 cm (unipr.py:236, inclusive)
HIT_IOU = 0.5  # AP counts hits whose box IoU is strictly above this (unipr.py:276)
DROPPED_CATEGORIES = ("bread",)  # lvs6d_converter.py:124
METRICS = ("AP", "APE_cm", "CD_x100", "n_gt", "hits")

# Why a ground-truth object is not scored (the first reason that applies, in the converter's order).
EXCLUSIONS = ("category_dropped", "visib_left", "visib_right")


@dataclass(frozen=True)
class GTOutcome:
    """What the loop did with one ground-truth object.

    Attributes
    ----------
    hits : int
        Hits counted (0 or 1, more when in-limit predictions with empty grids come first).
    scored : bool
        A prediction with a non-empty grid was reached (the errors below are its).
    position_error_cm : float
        |c_gt - c_pred|, centimetres (0 when not scored).
    iou : float
        Box IoU of the two grids (NaN when not scored or when both boxes are flat).
    chamfer_x100 : float
        Squared Chamfer distance, cm^2 x 100 (0 when not scored).
    pred_rank : int
        The scored prediction's position in the loop's order (-1 when not scored).
    """

    hits: int
    scored: bool
    position_error_cm: float = 0.0
    iou: float = float("nan")
    chamfer_x100: float = 0.0
    pred_rank: int = -1


@dataclass(frozen=True)
class Tally:
    """Their counters of one category or subset (unipr.py:46-50): ``all``, ``hit``, ``iou``,
    ``ape`` (cm) and ``acd`` (cm^2 x 100)."""

    n_gt: int = 0
    hits: int = 0
    iou_hits: int = 0
    ape_sum_cm: float = 0.0
    acd_sum: float = 0.0

    def __add__(self, o: "Tally") -> "Tally":
        return Tally(self.n_gt + o.n_gt, self.hits + o.hits, self.iou_hits + o.iou_hits,
                     self.ape_sum_cm + o.ape_sum_cm, self.acd_sum + o.acd_sum)

    def add_outcome(self, r: GTOutcome) -> "Tally":
        return self + Tally(1, r.hits, int(r.scored and r.iou > HIT_IOU),
                            r.position_error_cm if r.scored else 0.0, r.chamfer_x100 if r.scored else 0.0)

    def metrics(self) -> dict:
        """Their summary formulas (tools/test.py:285-287): max(1, .) denominators, so a group
        without ground truth or without hits reads 0, not "not measured"."""
        return {"AP": self.iou_hits / max(1, self.n_gt), "APE_cm": self.ape_sum_cm / max(1, self.hits),
                "CD_x100": self.acd_sum / max(1, self.hits), "n_gt": self.n_gt, "hits": self.hits}


@dataclass(frozen=True)
class UniprCategoryResult:
    """One category: ``metrics`` (from ``tally``) and counts (``n_pred``: predictions named with
    this category, for information only; ``n_matched``: ground truths scored); ``objects``: the
    :class:`~lvs6d.eval.objects.ObjectOutcome` of each of its scored ground truths."""

    category: str
    metrics: dict
    n_gt: int
    n_pred: int
    n_matched: int
    tally: Tally
    objects: tuple = ()


def score_frame(gt_center_cm: np.ndarray, gt_scale_cm: np.ndarray, gt_grid_cm: Callable[[int], np.ndarray],
                pred_center_cm: np.ndarray, pred_scale_cm: np.ndarray,
                pred_grid_cm: Callable[[int], np.ndarray]) -> tuple[GTOutcome, ...]:
    """The loop of unipr.py:215-281 over one image.

    Parameters
    ----------
    gt_center_cm : (G, 3) float64
        Ground-truth centres, centimetres, left camera frame, in the loop's order.
    gt_scale_cm : (G,) float64
        Ground-truth scales (sphere radii), centimetres.
    gt_grid_cm : callable
        ``gt_grid_cm(i)`` -> (K, 3) float64 cm, the decoded grid of ground truth i (called only
        when a prediction needs it).
    pred_center_cm : (P, 3) float64; pred_scale_cm : (P,) float64
        Predictions in the order the loop visits them (descending score).
    pred_grid_cm : callable
        ``pred_grid_cm(j)`` -> (K, 3) float64 cm, possibly empty.
    """
    gc, gs = np.asarray(gt_center_cm, float).reshape(-1, 3), np.asarray(gt_scale_cm, float).reshape(-1)
    pc, ps = np.asarray(pred_center_cm, float).reshape(-1, 3), np.asarray(pred_scale_cm, float).reshape(-1)
    out = []
    for i in range(len(gc)):
        hits = 0
        outcome_fields: dict[str, Any] | None = None
        for j in range(len(pc)):
            pos_err = float(np.linalg.norm(gc[i] - pc[j]))
            if not (pos_err <= HIT_CENTER_CM and abs(gs[i] - ps[j]) <= HIT_SCALE_CM):
                continue
            hits += 1  # counted before the grid is looked at (unipr.py:237)
            pred = pred_grid_cm(j)
            if len(pred) == 0:
                continue  # unipr.py:251-252: the next prediction in limits may count again
            gt = gt_grid_cm(i)
            outcome_fields = {"scored": True, "position_error_cm": pos_err, "iou": aabb_iou(pred, gt),
                              "chamfer_x100": squared_chamfer_x100(pred, gt), "pred_rank": j}
            break
        out.append(GTOutcome(hits=hits, **(outcome_fields or {"scored": False})))
    return tuple(out)


class UniPREvaluator(Evaluator):
    """The authors' loop over a predictions file (see the module docstring).

    Parameters
    ----------
    n_points : int
        Surface samples of the ground-truth models and of predicted meshes (``points_m`` are
        used whole).
    seed : int
        Seed of that sampling (model ``obj_id`` uses ``seed + obj_id``).
    resolution : int
        Grid cells per axis.
    min_visible_px : int
        Ground truth needs at least this many visible pixels in each view.
    dropped_categories : tuple of str
        Categories left out of the ground truth.
    """

    metrics = METRICS
    has_overall = False  # tools/test.py writes the three subsets and the categories, no overall

    def __init__(self, *, n_points: int = DEFAULT_N_POINTS, seed: int = DEFAULT_SEED,
                 resolution: int = GRID_RESOLUTION, min_visible_px: int = DEFAULT_MIN_VISIBLE_PX,
                 dropped_categories: tuple[str, ...] = DROPPED_CATEGORIES):
        self.n_points, self.seed, self.resolution = int(n_points), int(seed), int(resolution)
        self.min_visible_px = int(min_visible_px)
        self.dropped_categories = tuple(dropped_categories)

    def exclusion_texts(self) -> dict[str, str]:
        """Reason key -> the words the reports use."""
        n = self.min_visible_px
        return {"category_dropped": f"left out: category {', '.join(self.dropped_categories)}",
                "visib_left": f"left out: < {n} px visible (left)",
                "visib_right": f"left out: < {n} px visible (right)"}

    def gt_exclusion(self, g: GTObject) -> str | None:
        """Why ``g`` is not scored (a key of :data:`EXCLUSIONS`), or None when it is."""
        if g.category in self.dropped_categories:
            return "category_dropped"
        if g.px_count_visib < self.min_visible_px:
            return "visib_left"
        if g.px_count_visib_right is None:
            raise ValueError("protocol unipr needs the right view's visible pixels "
                             "(scene_gt_info_right.json), which this dataset lacks")
        if g.px_count_visib_right < self.min_visible_px:
            return "visib_right"
        return None

    def _pred_grid_cm(self, o: PredObject, base_dir: str) -> np.ndarray:
        c, s = np.asarray(o.center_m, float), float(o.scale_m)
        if o.points_m is not None:
            occ = occupancy_from_points(np.asarray(o.points_m, float), c, s, self.resolution)
        else:
            pts = prediction_points_m(o, base_dir, self.n_points, self.seed)  # a mesh's samples, or None
            occ = occupancy_from_box(prediction_box(o, None), c, s, self.resolution) if pts is None \
                else occupancy_from_points(pts, c, s, self.resolution)
        return occupied_vertices_cm(occ, c, s)

    def _gt_grid_cm(self, g: GTObject, models: ModelPoints) -> np.ndarray:
        grid = occupied_vertices_cm(occupancy_from_points(models.posed_points_m(g), g.center_m, g.scale_m,
                                                          self.resolution), g.center_m, g.scale_m)
        if len(grid) == 0:  # their loop would fail here (np.amax of nothing, unipr.py:259)
            raise ValueError(f"ground truth obj_id {g.obj_id}: its samples decode to an empty grid")
        return grid

    def evaluate(self, gt: GroundTruth, preds: Predictions) -> dict[str, UniprCategoryResult]:
        """Per-category results for every category with at least one scored ground truth."""
        models = ModelPoints(gt.root, self.n_points, self.seed)
        by_frame = {(f.scene_id, f.im_id): f.objects for f in preds.frames}
        tallies: defaultdict[str, Tally] = defaultdict(Tally)
        n_pred: defaultdict[str, int] = defaultdict(int)
        n_matched: defaultdict[str, int] = defaultdict(int)
        objects: defaultdict[str, list[ObjectOutcome]] = defaultdict(list)
        for key, gts in gt.frames.items():
            kept = [g for g in gts if self.gt_exclusion(g) is None]
            objs = by_frame.get(key, ())
            for o in objs:
                n_pred[o.category] += 1
            order = sorted(range(len(objs)), key=lambda j: -objs[j].score)  # stable: ties keep file order
            ranked = [objs[j] for j in order]
            pred_cache: dict[int, np.ndarray] = {}
            gt_cache: dict[int, np.ndarray] = {}

            def pred_grid(j, ranked=ranked, cache=pred_cache):
                if j not in cache:
                    cache[j] = self._pred_grid_cm(ranked[j], preds.base_dir)
                return cache[j]

            def gt_grid(i, kept=kept, cache=gt_cache):
                if i not in cache:
                    cache[i] = self._gt_grid_cm(kept[i], models)
                return cache[i]

            outcomes = score_frame(
                np.array([M_TO_CM * g.center_m for g in kept]).reshape(-1, 3),
                np.array([M_TO_CM * g.scale_m for g in kept]),
                gt_grid,
                np.array([M_TO_CM * np.asarray(o.center_m, float) for o in ranked]).reshape(-1, 3),
                np.array([M_TO_CM * o.scale_m for o in ranked]),
                pred_grid)
            for g, r in zip(kept, outcomes):
                tallies[g.category] = tallies[g.category].add_outcome(r)
                n_matched[g.category] += int(r.scored)
                objects[g.category].append(_object_outcome(key, g, r, order, objs))
        return {c: UniprCategoryResult(c, t.metrics(), t.n_gt, n_pred[c], n_matched[c], t, tuple(objects[c]))
                for c, t in sorted(tallies.items())}

    @staticmethod
    def combine(results: list[UniprCategoryResult]) -> dict:
        """A subset's metrics: the objects of its categories pooled (tools/test.py:265-287)."""
        total = sum((r.tally for r in results), Tally())
        return {**total.metrics(), "n_categories": len(results)}


def _object_outcome(key: tuple[int, int], g: GTObject, r: GTOutcome, order: list[int], objs) -> ObjectOutcome:
    """The per-object record of ground truth ``g`` of frame ``key`` (``order``: file index of each
    prediction in the loop's order; ``objs``: the frame's predictions in file order)."""
    base = unscored(g, *key, None)
    if not r.scored:
        return replace(base, hits=r.hits)
    j = order[r.pred_rank]
    return replace(base, matched=True, pred_index=j, pred_score=float(objs[j].score), pred_category=objs[j].category,
                   hits=r.hits, iou=r.iou, position_error_cm=r.position_error_cm, chamfer_x100=r.chamfer_x100)


def build_unipr_evaluator(*, n_points: int = DEFAULT_N_POINTS, seed: int = DEFAULT_SEED,
                          resolution: int = GRID_RESOLUTION, min_visible_px: int = DEFAULT_MIN_VISIBLE_PX,
                          dropped_categories: tuple[str, ...] = DROPPED_CATEGORIES, options=None) -> UniPREvaluator:
    """A :class:`UniPREvaluator` (the protocol has no options: ``options`` is None)."""
    return UniPREvaluator(n_points=n_points, seed=seed, resolution=resolution, min_visible_px=min_visible_px,
                          dropped_categories=dropped_categories)
