"""Per-object outcomes (lvs6d.eval.objects): one row per ground-truth object, the prediction each
protocol matched to it and that pair's errors, which pool back into the protocol's own table."""

from __future__ import annotations

import csv
from dataclasses import replace

import numpy as np
import pytest

from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject, save_predictions
from lvs6d.eval.ground_truth import ModelPoints, load_ground_truth
from lvs6d.eval.objects import COLUMNS
from lvs6d.eval.protocol_unipr import UniPREvaluator
from lvs6d.eval.summary import SUBSETS, evaluate_predictions, summarise

from .synthetic import SPLIT, hand_built_frame, write_synthetic_dataset

N_POINTS = 600


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("syn"), np.random.default_rng(3), n_frames=10)


def _noisy(root, rng: np.random.Generator, shift_m: float = 0.02, drop: float = 0.3) -> Predictions:
    """Every ground truth's own points, shifted up to ``shift_m``, a share ``drop`` of them left out,
    plus one stray per frame; scores at random; the file order shuffled."""
    gt = load_ground_truth(root, SPLIT, 0)
    models = ModelPoints(root, N_POINTS, 0)
    frames = []
    for (sid, im), objs in gt.frames.items():
        out = []
        for g in objs:
            if rng.random() < drop:
                continue
            d = rng.uniform(-shift_m, shift_m, 3)
            out.append(PredObject(score=float(rng.random()), category=g.category, center_m=tuple(g.center_m + d),
                                  scale_m=float(g.scale_m), size_m=tuple(g.size_m),
                                  R_cam_from_obj=tuple(g.R_cam_from_obj.ravel()),
                                  points_m=tuple(map(tuple, models.posed_points_m(g) + d))))
        out.append(PredObject(score=0.99, category="cup", center_m=(0.0, 0.0, 3.0), scale_m=0.05))
        order = rng.permutation(len(out))
        frames.append(PredFrame(sid, im, tuple(out[i] for i in order)))
    return Predictions(method="noisy", dataset=str(root), split=SPLIT, frames=tuple(frames))


def test_every_ground_truth_has_one_outcome_and_they_pool_into_the_unipr_table(root):
    preds = _noisy(root, np.random.default_rng(0))
    s = evaluate_predictions(root, preds, split=SPLIT, protocol="unipr", n_points=N_POINTS, seed=0)
    gt = load_ground_truth(root, SPLIT, 200)
    keys = [o.key for o in s.objects]
    assert keys == sorted((sid, im, g.gt_id) for (sid, im), objs in gt.frames.items() for g in objs)
    by_frame = {(f.scene_id, f.im_id): f.objects for f in preds.frames}
    for sub in SUBSETS:
        rows = [o for o in s.objects if gt.categories.get(o.category) == sub and o.left_out is None]
        m = s.subsets[sub]
        assert len(rows) == m["n_gt"] and sum(o.hits for o in rows) == m["hits"]
        assert sum(o.matched and o.iou > 0.5 for o in rows) / max(1, len(rows)) == pytest.approx(m["AP"])
        assert sum(o.position_error_cm for o in rows if o.matched) / max(1, m["hits"]) == pytest.approx(m["APE_cm"])
        assert sum(o.chamfer_x100 for o in rows if o.matched) / max(1, m["hits"]) == pytest.approx(m["CD_x100"])
    for o in s.objects:
        if o.matched:     # the index points at the very prediction, in file order
            p = by_frame[(o.scene_id, o.im_id)][o.pred_index]
            assert p.score == o.pred_score and p.category == o.pred_category
            g = next(g for g in gt.frames[(o.scene_id, o.im_id)] if g.gt_id == o.gt_id)
            assert 100 * np.linalg.norm(np.asarray(p.center_m) - g.center_m) == pytest.approx(o.position_error_cm)
    left = {(o.category, o.left_out) for o in s.objects if o.left_out}
    assert ("bread", "category_dropped") in left and {r for _, r in left} >= {"visib_left", "visib_right"}
    assert not any(o.matched for o in s.objects if o.left_out)


def test_the_lvs6d_outcomes_are_its_matches_at_iou_025(root):
    preds = _noisy(root, np.random.default_rng(1), shift_m=0.01)
    s = evaluate_predictions(root, preds, split=SPLIT, protocol="lvs6d", n_points=N_POINTS, seed=0)
    counted = [o for o in s.objects if o.left_out is None]
    assert {o.left_out for o in s.objects} <= {None, "visib_left"}
    for cat, m in s.per_category.items():
        rows = [o for o in counted if o.category == cat]
        hit = [o for o in rows if o.matched]
        assert len(rows) == m["n_gt"] and len(hit) == m["n_matched"]
        assert all(o.iou >= 0.25 and o.pred_category == cat for o in hit)
        if hit:
            assert np.mean([o.position_error_cm for o in hit]) == pytest.approx(m["APE_cm"])
            assert np.mean([o.cd_mm for o in hit]) == pytest.approx(1000 * m["CD_m"])
            assert np.mean([o.fscore for o in hit]) == pytest.approx(m["F@1cm"])
    assert any(o.matched for o in counted) and any(not o.matched for o in counted)   # the dropped ones
    by_frame = {(f.scene_id, f.im_id): f.objects for f in preds.frames}
    gt = load_ground_truth(root, SPLIT, 200)
    for o in counted:
        if o.matched:     # the file-order index of the very prediction
            p = by_frame[(o.scene_id, o.im_id)][o.pred_index]
            g = next(g for g in gt.frames[(o.scene_id, o.im_id)] if g.gt_id == o.gt_id)
            assert p.score == o.pred_score and p.category == o.category
            assert 100 * np.linalg.norm(np.asarray(p.center_m) - g.center_m) == pytest.approx(o.position_error_cm)


def test_a_hand_built_frame(root):
    """The cup is taken by a decoy 3 cm off that scores higher and comes last in the file; the
    spoon by its exact prediction; the others are left out, each with its reason."""
    gt, pred = hand_built_frame(root)
    objs = gt.frames[(0, 0)]
    p = Predictions("hand", "syn", SPLIT, (PredFrame(0, 0, tuple(
        [pred(g, 0.5, "whatever") for g in objs] + [pred(objs[0], 0.9, "cup", np.array([0.03, 0.0, 0.0]))])),))
    ev = UniPREvaluator(n_points=800, seed=0)
    out = {o.category: o for o in summarise(ev.evaluate(gt, p), gt, ev, "hand", "unipr").objects}
    assert out["cup"].matched and out["cup"].pred_index == 5 and out["cup"].pred_score == 0.9
    assert out["cup"].position_error_cm == pytest.approx(3.0)
    assert out["spoon"].matched and out["spoon"].pred_index == 4 and out["spoon"].chamfer_x100 == 0.0
    assert out["spoon"].iou == pytest.approx(1.0) and out["spoon"].hits == 1
    assert (out["bread"].left_out, out["can"].left_out, out["box"].left_out) == \
        ("category_dropped", "visib_right", "visib_left")


def test_eval_writes_them_as_csv(root, tmp_path):
    from lvs6d.cli import main

    preds = _noisy(root, np.random.default_rng(2))
    path = tmp_path / "p.json"
    save_predictions(path, preds)
    other = tmp_path / "q.json"
    save_predictions(other, replace(preds, method="again"))
    assert main(["eval", str(root), "--predictions", str(path), "--compare", str(other), "--split", SPLIT,
                 "--protocol", "unipr", "--objects", "--n-points", str(N_POINTS), "--out", str(tmp_path / "r")]) == 0
    with open(tmp_path / "r_objects.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == COLUMNS
    gt = load_ground_truth(root, SPLIT, 200)
    n = sum(len(v) for v in gt.frames.values())
    assert [r["method"] for r in rows] == ["noisy"] * n + ["again"] * n          # one block per method
    assert {r["protocol"] for r in rows} == {"unipr"}
    assert rows[:n] == [{**r, "method": "noisy"} for r in rows[n:]]           # the same predictions
    assert all(r["pred_index"] == "-1" and r["iou"] == "" for r in rows if r["matched"] == "0")
