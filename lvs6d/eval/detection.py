"""Greedy score-ordered matching and VOC all-point average precision (NOCS style).

Matching runs per image and per category: predictions in descending score order each take the
still-unmatched ground truth with the highest IoU, provided that IoU >= the threshold. A
prediction left unmatched that reaches the threshold with an *ignored* ground truth (too few
visible pixels) is dropped: neither a true nor a false positive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FrameMatch:
    """Matching of one image and one category at one threshold.

    Attributes
    ----------
    gt_of_pred : (P,) int64
        Index of the matched ground truth per prediction, -1 if none.
    pred_ignored : (P,) bool
        Predictions dropped because they match an ignored ground truth.
    """

    gt_of_pred: np.ndarray
    pred_ignored: np.ndarray


def match_frame(iou: np.ndarray, scores: np.ndarray, gt_ignore: np.ndarray, threshold: float) -> FrameMatch:
    """Greedy matching of one image's predictions to its ground truth.

    Parameters
    ----------
    iou : (P, G) float64
        IoU of prediction p with ground truth g (same category).
    scores : (P,) float64
        Prediction confidences.
    gt_ignore : (G,) bool
        Ground truth that neither counts as a miss nor as a match target.
    threshold : float
        Minimum IoU of a match (inclusive).
    """
    iou = np.asarray(iou, float).reshape(len(scores), len(gt_ignore))
    gt_ignore = np.asarray(gt_ignore, bool)
    gt_of_pred = np.full(len(scores), -1, np.int64)
    pred_ignored = np.zeros(len(scores), bool)
    taken = np.zeros(len(gt_ignore), bool)
    for p in np.argsort(-np.asarray(scores, float), kind="stable"):  # ties keep file order
        cand = np.where(~taken & ~gt_ignore & (iou[p] >= threshold))[0]
        if len(cand):
            g = cand[np.argmax(iou[p, cand])]
            gt_of_pred[p], taken[g] = g, True
        elif np.any(gt_ignore & (iou[p] >= threshold)):
            pred_ignored[p] = True
    return FrameMatch(gt_of_pred, pred_ignored)


def voc_average_precision(scores: np.ndarray, is_tp: np.ndarray, n_gt: int) -> float:
    """VOC all-point interpolated AP of one category.

    Parameters
    ----------
    scores : (P,) float64
        Confidences of every counted prediction of the category over all images.
    is_tp : (P,) bool
        True positives (the rest are false positives).
    n_gt : int
        Number of (non-ignored) ground-truth objects.

    Returns
    -------
    float
        sum_i (r_i - r_{i-1}) * max_{j >= i} p_j over the PR points sorted by descending score;
        NaN when ``n_gt`` is 0.
    """
    if n_gt == 0:
        return float("nan")
    order = np.argsort(-np.asarray(scores, float), kind="stable")
    tp = np.asarray(is_tp, bool)[order]
    ctp, cfp = np.cumsum(tp), np.cumsum(~tp)
    recall = ctp / n_gt
    precision = ctp / np.maximum(ctp + cfp, 1)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]  # precision envelope: max to the right
    steps = np.where(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[steps + 1] - mrec[steps]) * mpre[steps + 1]))
