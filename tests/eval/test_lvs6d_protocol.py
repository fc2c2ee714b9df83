"""The lvs6d protocol's four cases with exact values: (a) pose accuracy counts a category without
predictions as failures, (b) symmetric IoU over the continuous spin, (c) SPE from the predicted
size, (d) the --no-meshes oracle perfect on every metric."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lvs6d.boxes3d import axis_rotation, build_box
from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject
from lvs6d.eval.boxes import iou_3d
from lvs6d.eval.ground_truth import ModelPoints, load_ground_truth
from lvs6d.eval.summary import evaluate_predictions
from lvs6d.eval.symmetry import symmetric_iou

from .synthetic import SPLIT, write_synthetic_dataset

N_POINTS = 500


@pytest.fixture(scope="module")
def syn(tmp_path_factory):
    root = write_synthetic_dataset(tmp_path_factory.mktemp("syn"), np.random.default_rng(3), n_frames=4,
                                   objects_per_frame=4)
    return root, load_ground_truth(root, SPLIT, 200)


def _exact(gt, keep=lambda g: True, **change) -> Predictions:
    """A prediction equal to every ground truth that ``keep`` accepts (fields in ``change`` replaced
    by ``change[field](g)``)."""
    frames = []
    for (sid, im), objs in gt.frames.items():
        out = []
        for g in objs:
            if not keep(g):
                continue
            d = dict(score=1.0, category=g.category, center_m=tuple(g.center_m), scale_m=g.scale_m,
                     size_m=tuple(g.size_m), R_cam_from_obj=tuple(g.R_cam_from_obj.ravel()))
            d.update({k: f(g) for k, f in change.items()})
            out.append(PredObject(**d))
        frames.append(PredFrame(sid, im, tuple(out)))
    return Predictions("exact", str(gt.root), gt.split, tuple(frames))


def _eval(root, preds):
    return evaluate_predictions(root, preds, split=SPLIT, n_points=N_POINTS, seed=0)


def test_a_pose_accuracy_counts_categories_without_predictions(syn):
    root, gt = syn
    full = _eval(root, _exact(gt))
    cats = sorted(full.per_category)
    assert len(cats) >= 4
    assert all(full.per_category[c]["acc_5deg2cm"] == 1.0 for c in cats) and full.overall["acc_5deg2cm"] == 1.0
    # Predictions for the first half of the categories only: those score 1, the others 0
    # (their objects are failures; before, NaN dropped them from the mean, so the mean stayed 1).
    half = set(cats[: len(cats) // 2])
    part = _eval(root, _exact(gt, keep=lambda g: g.category in half))
    for c in cats:
        assert part.per_category[c]["acc_5deg2cm"] == (1.0 if c in half else 0.0), c
    assert part.overall["acc_5deg2cm"] == pytest.approx(len(half) / len(cats))
    # a method that predicts no rotation at all: not measured (NaN), not 0
    no_R = _eval(root, _exact(gt, R_cam_from_obj=lambda g: None))
    assert math.isnan(no_R.overall["acc_5deg2cm"])


def test_b_perfect_bowl_turned_45_degrees_scores_one():
    # a bowl: z-symmetric, square section (the 10-degree sampling scored it 0.923)
    gt = build_box([0.0, 0.0, 1.0], [0.16, 0.16, 0.07], axis_rotation(0.4, 0))
    pred = gt.rotated_about_own_axis(np.pi / 4, 2)
    assert iou_3d(pred, gt) < 0.85
    assert symmetric_iou(pred, gt, "z") == pytest.approx(1.0, abs=1e-9)
    # any spin, and a box whose section is not square (then only spins by 180 deg repeat it)
    box = build_box([0.0, 0.0, 1.0], [0.10, 0.06, 0.2], axis_rotation(0.3, 1))
    for deg in (37.3, 89.0, 123.4):
        assert symmetric_iou(box.rotated_about_own_axis(np.deg2rad(deg), 2), box, "z") == pytest.approx(1.0, abs=1e-9)
    # an offset prediction: the continuous optimum is at least the best of a fine sampling
    off = build_box([0.01, 0.0, 1.0], [0.09, 0.07, 0.2], box.R_cam_from_box @ axis_rotation(0.7, 2))
    fine = max(iou_3d(off, box.rotated_about_own_axis(t, 2)) for t in np.linspace(0, np.pi, 361))
    assert symmetric_iou(off, box, "z") >= fine - 1e-9


def test_b_spun_predictions_score_ap75_one_on_symmetric_categories(syn):
    root, gt = syn
    turn = axis_rotation(np.pi / 4, 2)
    # every box spun 45 deg about its own z: exact for the z-symmetric categories only
    s = _eval(root, _exact(gt, R_cam_from_obj=lambda g: tuple((g.R_cam_from_obj @ turn).ravel())))
    sym = [c for c in ("cup", "can") if c in s.per_category]  # "z" in the symmetry table
    assert sym
    for c in sym:
        assert s.per_category[c]["AP75"] == pytest.approx(1.0) and s.per_category[c]["acc_5deg2cm"] == 1.0, c
    assert s.per_category["box"]["acc_5deg2cm"] == 0.0


def test_c_spe_from_the_predicted_size(syn):
    root, gt = syn
    models = ModelPoints(root, N_POINTS, 0)
    # size 10 % too large along every axis, points exact: SPE 0.1 (from the size, not the points)
    s = _eval(root, _exact(gt, size_m=lambda g: tuple(1.1 * g.size_m),
                           points_m=lambda g: tuple(map(tuple, models.posed_points_m(g)))))
    for c, m in s.per_category.items():
        assert m["SPE"] == pytest.approx(0.1, abs=1e-12), c
    # without R: the size along the camera axes against the posed model's camera-axis extents
    s = _eval(root, _exact(gt, R_cam_from_obj=lambda g: None, size_m=lambda g: tuple(
        0.8 * np.ptp(models.posed_vertices_m(g), axis=0))))
    for c, m in s.per_category.items():
        assert m["SPE"] == pytest.approx(0.2, abs=1e-12), c
    # without R but with a box orientation (a fitted box): the size along the box's axes against
    # the posed model's extents along those axes; the object's own axes make it exact
    s = _eval(root, _exact(gt, R_cam_from_obj=lambda g: None, R_cam_from_box=lambda g: tuple(g.R_cam_from_obj.ravel()),
                           size_m=lambda g: tuple(0.9 * g.size_m)))
    for c, m in s.per_category.items():
        assert m["SPE"] == pytest.approx(0.1, abs=1e-6), c


@pytest.mark.slow
def test_d_no_meshes_oracle_is_perfect_on_every_metric(tiny_dataset, tmp_path):
    from lvs6d import cli

    pred = tmp_path / "oracle.json"
    assert cli.main(["baseline", str(tiny_dataset), "--method", "oracle", "--split", "train", "--out", str(pred),
                     "--no-meshes", "--quiet"]) == 0
    s = evaluate_predictions(tiny_dataset, pred, split="train")  # every default: 200 px, 10 000 points
    assert s.per_category
    for c, m in [*s.per_category.items(), ("overall", s.overall)]:
        for k in ("AP25", "AP50", "AP75", "F@1cm", "acc_5deg2cm", "acc_5deg5cm", "acc_10deg5cm", "acc_10deg10cm"):
            assert m[k] == 1.0, (c, k)
        for k in ("APE_cm", "CD_m", "SPE"):
            assert m[k] == 0.0, (c, k)
