"""Run a protocol on a predictions file and summarise it per category, per subset and overall.

Each protocol's evaluator combines its categories into a subset's (or the overall) value: the
lvs6d protocol takes the mean of the per-category values (NaN left out), the unipr protocol
pools the objects as the authors do and has no overall row. The summary also counts, per
category and per subset, the ground-truth objects the protocol scores and why it leaves the
others out (:attr:`EvalSummary.gt_counts`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from lvs6d.config.evaluators import EVALUATORS
from lvs6d.dataset.predictions import Predictions, load_predictions
from lvs6d.eval.evaluator import CategoryScores, Evaluator
from lvs6d.eval.ground_truth import DEFAULT_MIN_VISIBLE_PX, DEFAULT_N_POINTS, DEFAULT_SEED, GroundTruth, load_ground_truth
from lvs6d.eval.objects import ObjectOutcome, unscored

SUBSETS = ("easy", "medium", "hard")
NO_SUBSET = "none"  # gt_counts key of the categories that are in no subset


@dataclass(frozen=True)
class EvalSummary:
    """The scores of one method.

    Attributes
    ----------
    method, protocol, split : str
    metrics : tuple of str
        Metric names, in display order.
    per_category : dict of str to dict
        Category -> {metric: value, "n_gt", "n_pred", "n_matched", "subset"}.
    subsets : dict of str to dict
        "easy" / "medium" / "hard" -> {metric: value, "n_categories"}.
    overall : dict or None
        {metric: value, "n_categories"}; None for a protocol without an overall row (unipr).
    gt_counts : dict
        Ground-truth bookkeeping: {"reasons": {key: words}, "per_category": {cat: COUNTS},
        "subsets": {"easy" | "medium" | "hard" | "none": COUNTS}, "overall": COUNTS} with
        COUNTS = {"objects": int, "kept": int, "left_out": {reason key: int}}.
    objects : tuple of ObjectOutcome
        One :class:`~lvs6d.eval.objects.ObjectOutcome` per ground-truth object of the split, by
        (scene, image, gt_id): those the protocol scores with their matches, the others with the
        reason they are left out (empty for a protocol that reports no per-object outcomes).
        Not part of :meth:`to_json`.
    """

    method: str
    protocol: str
    split: str
    metrics: tuple
    per_category: dict
    subsets: dict
    overall: dict | None
    gt_counts: dict
    objects: tuple = ()

    def to_json(self) -> dict:
        def clean(d):
            if d is None:
                return None
            return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}
        return {"method": self.method, "protocol": self.protocol, "split": self.split,
                "metrics": list(self.metrics),
                "per_category": {c: clean(v) for c, v in self.per_category.items()},
                "subsets": {s: clean(v) for s, v in self.subsets.items()}, "overall": clean(self.overall),
                "gt_counts": self.gt_counts}


def _empty_counts(reasons) -> dict:
    return {"objects": 0, "kept": 0, "left_out": {r: 0 for r in reasons}}


def count_ground_truth(gt: GroundTruth, evaluator) -> dict:
    """:attr:`EvalSummary.gt_counts` of ``gt`` under ``evaluator``'s ``gt_exclusion`` rule."""
    reasons = evaluator.exclusion_texts()
    per_cat: dict[str, dict] = {}
    for objs in gt.frames.values():
        for g in objs:
            c = per_cat.setdefault(g.category, _empty_counts(reasons))
            why = evaluator.gt_exclusion(g)
            c["objects"] += 1
            if why is None:
                c["kept"] += 1
            else:
                c["left_out"][why] += 1
    groups = {s: _empty_counts(reasons) for s in (*SUBSETS, NO_SUBSET)}
    overall = _empty_counts(reasons)
    for cat, c in per_cat.items():
        subset = gt.categories.get(cat)
        for dst in (groups[subset if subset in SUBSETS else NO_SUBSET], overall):
            dst["objects"] += c["objects"]
            dst["kept"] += c["kept"]
            for r, n in c["left_out"].items():
                dst["left_out"][r] += n
    return {"reasons": reasons, "per_category": dict(sorted(per_cat.items())), "subsets": groups,
            "overall": overall}


def summarise(results: Mapping[str, CategoryScores], gt: GroundTruth, evaluator, method: str, protocol: str) -> EvalSummary:
    """Aggregate per-category results (category -> result with ``metrics``, ``n_gt``, ``n_pred``,
    ``n_matched``) into an :class:`EvalSummary` with ``evaluator.combine``."""
    per_cat = {c: {**r.metrics, "n_gt": r.n_gt, "n_pred": r.n_pred, "n_matched": r.n_matched,
                   "subset": gt.categories.get(c)} for c, r in results.items()}
    subsets = {s: evaluator.combine([r for c, r in results.items() if gt.categories.get(c) == s]) for s in SUBSETS}
    overall = evaluator.combine(list(results.values())) if evaluator.has_overall else None
    return EvalSummary(method=method, protocol=protocol, split=gt.split, metrics=tuple(evaluator.metrics),
                       per_category=per_cat, subsets=subsets, overall=overall,
                       gt_counts=count_ground_truth(gt, evaluator), objects=object_outcomes(results, gt, evaluator))


def object_outcomes(results: Mapping[str, CategoryScores], gt: GroundTruth, evaluator) -> tuple[ObjectOutcome, ...]:
    """Every ground-truth object's outcome, by (scene, image, gt_id): the results' own (a result's
    ``objects``, where its protocol gives them) and, for the objects none of them lists, an
    unmatched one with ``evaluator.gt_exclusion``'s reason. Empty when no result gives outcomes."""
    listed = {o.key: o for r in results.values() for o in getattr(r, "objects", ())}
    if not listed:
        return ()
    out = []
    for (scene_id, im_id), objs in gt.frames.items():
        for g in objs:
            o = listed.get((scene_id, im_id, g.gt_id))
            out.append(o if o is not None else unscored(g, scene_id, im_id, evaluator.gt_exclusion(g)))
    return tuple(sorted(out, key=lambda o: o.key))


def build_evaluator(protocol: str, *, min_visible_px: int = DEFAULT_MIN_VISIBLE_PX,
                    n_points: int = DEFAULT_N_POINTS, seed: int = DEFAULT_SEED, options=None) -> Evaluator:
    """The evaluator of ``protocol``, a name registered in
    :data:`lvs6d.config.evaluators.EVALUATORS` ("lvs6d", "unipr", ...); ``options`` its options
    section (None: the defaults)."""
    entry = EVALUATORS.get(protocol)
    if options is None and entry.options is not None:
        options = entry.options()
    ev = entry.load()(n_points=n_points, seed=seed, min_visible_px=min_visible_px, options=options)
    if not isinstance(ev, Evaluator):
        raise TypeError(f"--protocol {protocol}: its factory gave a {type(ev).__name__}, not an "
                        "lvs6d.eval.evaluator.Evaluator")
    ev.name = protocol
    return ev


def evaluate_predictions(root: str | Path, preds: Predictions | str | Path, *, split: str = "test",
                         protocol: str | Evaluator = "lvs6d", min_visible_px: int = DEFAULT_MIN_VISIBLE_PX,
                         n_points: int = DEFAULT_N_POINTS, seed: int = DEFAULT_SEED,
                         gt: GroundTruth | None = None) -> EvalSummary:
    """Score one predictions file (or loaded :class:`Predictions`) on a dataset split.

    Parameters
    ----------
    root : path
        Dataset folder.
    preds : Predictions or path
        The predictions.
    split : str
        Split evaluated.
    protocol : str or Evaluator
        A registered protocol: "lvs6d" (NOCS-style AP and friends), "unipr" (the authors'
        metric loop), ...; or one built by :func:`build_evaluator` (with its options; then
        ``n_points`` and ``seed`` are its own).
    min_visible_px : int
        Visibility threshold: lvs6d ignores ground truth with fewer visible pixels in the left
        view; unipr leaves out ground truth with fewer in the left or the right view.
    n_points, seed : int
        Surface sampling of the models and of predicted meshes.
    gt : GroundTruth or None
        Already loaded ground truth (to share it between methods); it must have been loaded
        with the same ``min_visible_px``.
    """
    ev = protocol if isinstance(protocol, Evaluator) else build_evaluator(
        protocol, min_visible_px=min_visible_px, n_points=n_points, seed=seed)
    source = "predictions"
    if not isinstance(preds, Predictions):
        source, preds = str(preds), load_predictions(preds)
    gt = gt or load_ground_truth(root, split, min_visible_px)
    check_predictions_match(preds, gt, source)
    return summarise(ev.evaluate(gt, preds), gt, ev, preds.method, ev.name)


def check_predictions_match(preds: Predictions, gt: GroundTruth, source: str = "predictions") -> None:
    """ValueError naming ``source`` when ``preds`` are not for ``gt``'s split: another split
    named in the file, or frames that the split does not have (they would be dropped unseen,
    lowering every score)."""
    if preds.split != gt.split:
        raise ValueError(f"{source}: predictions for split {preds.split!r}, but split {gt.split!r} is "
                         "evaluated (pass --split to match, or predict on this split)")
    unknown = [(f.scene_id, f.im_id) for f in preds.frames if (f.scene_id, f.im_id) not in gt.frames]
    if unknown:
        shown = ", ".join(f"scene {s} image {i}" for s, i in unknown[:3])
        more = f" and {len(unknown) - 3} more" if len(unknown) > 3 else ""
        raise ValueError(f"{source}: {len(unknown)} predicted frames are not complete frames of "
                         f"{gt.root}/{gt.split}: {shown}{more}")
