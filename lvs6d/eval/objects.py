"""Per-object outcomes of an evaluation: for each ground-truth object of the split, whether the
protocol scored it, the prediction it was matched to and that pair's errors.

A protocol's table pools objects into categories and subsets; this is the row-per-object view
under it (what pycocotools keeps as ``evalImgs``), for finding which objects a method misses,
which it places badly and which of its hits carry a mean. Each protocol fills the fields it
measures and leaves the others None:

- ``unipr``: ``matched`` when a prediction within 4 cm and 4 cm of scale was reached with a
  non-empty grid (the authors' *hit* whose errors count); ``hits`` their hit count (more than 1
  where in-limit predictions with empty grids came first); ``iou`` the grids' box IoU (AP counts
  ``iou > 0.5``), ``position_error_cm``, ``chamfer_x100`` (squared Chamfer, cm^2 x 100);
- ``lvs6d``: ``matched`` when a prediction of its category was matched to it at 3D IoU 0.25 (the
  pairs APE, CD and F-Score are averaged over); ``iou`` that pair's 3D box IoU,
  ``position_error_cm``, ``CD_mm``, ``F@1cm``.

``lvs6d eval --objects`` writes them as CSV (:func:`write_outcomes_csv`).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from lvs6d.atomic import atomic_write_bytes


@dataclass(frozen=True)
class ObjectOutcome:
    """One ground-truth object under one protocol.

    Attributes
    ----------
    scene_id, im_id : int
        Its frame.
    gt_id : int
        Its index in the frame's ``scene_gt.json`` list.
    obj_id : int
        Its model.
    category : str
        Its category.
    left_out : str or None
        Why the protocol does not score it (a key of its ``exclusion_texts()``); None when scored.
    matched : bool
        A prediction was matched to it (see the module docstring for what that means per protocol).
    pred_index : int
        The matched prediction's index in its frame's ``objects`` list of the predictions file
        (-1: none).
    pred_score : float or None; pred_category : str or None
        The matched prediction's score and category.
    hits : int or None
        unipr: the hits counted for it.
    iou : float or None
        The pair's box IoU (unipr: of the grids' camera-axis boxes; lvs6d: of the 3D boxes).
    position_error_cm : float or None
        |c_gt - c_pred|, centimetres.
    chamfer_x100 : float or None
        unipr: squared Chamfer distance of the grids, cm^2 x 100.
    cd_mm : float or None; fscore : float or None
        lvs6d: Chamfer distance (mm) and F-Score at the protocol's threshold, of the pair's points.
    """

    scene_id: int
    im_id: int
    gt_id: int
    obj_id: int
    category: str
    left_out: str | None = None
    matched: bool = False
    pred_index: int = -1
    pred_score: float | None = None
    pred_category: str | None = None
    hits: int | None = None
    iou: float | None = None
    position_error_cm: float | None = None
    chamfer_x100: float | None = None
    cd_mm: float | None = None
    fscore: float | None = None

    @property
    def key(self) -> tuple[int, int, int]:
        """(scene_id, im_id, gt_id): its place in the split."""
        return (self.scene_id, self.im_id, self.gt_id)


def unscored(g, scene_id: int, im_id: int, reason: str | None) -> ObjectOutcome:
    """The outcome of ground truth ``g`` (:class:`~lvs6d.eval.ground_truth.GTObject`) that no
    prediction was matched to (``reason``: why it is left out, None when it counts as missed)."""
    return ObjectOutcome(scene_id, im_id, int(g.gt_id), int(g.obj_id), str(g.category), left_out=reason)


COLUMNS = ("protocol", "method", "scene_id", "im_id", "gt_id", "obj_id", "category", "subset", "left_out", "matched",
           "pred_index", "pred_score", "pred_category", "hits", "iou", "position_error_cm", "chamfer_x100",
           "CD_mm", "F@1cm")


def _cell(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def outcome_rows(protocol: str, method: str, outcomes: Iterable[ObjectOutcome], subsets: dict) -> list[list[str]]:
    """CSV rows (:data:`COLUMNS`) of one method's outcomes under ``protocol``; ``subsets``: category -> subset or None."""
    return [[_cell(x) for x in (protocol, method, o.scene_id, o.im_id, o.gt_id, o.obj_id, o.category,
                                 subsets.get(o.category), o.left_out, o.matched, o.pred_index, o.pred_score,
                                 o.pred_category, o.hits, o.iou, o.position_error_cm, o.chamfer_x100, o.cd_mm,
                                 o.fscore)]
            for o in outcomes]


def write_outcomes_csv(path: str | Path, rows: list[list[str]]) -> None:
    """Write :func:`outcome_rows` rows under a header of :data:`COLUMNS`, atomically (a reader sees
    the old file or the whole new one)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    w.writerows(rows)
    atomic_write_bytes(Path(path), buf.getvalue().encode("utf-8"))
