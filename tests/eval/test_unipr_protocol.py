"""Protocol unipr = the authors' metric loop: hand-derived cases, then agreement with an
independent transcription of their loop (unipr_reference.py) on perturbed prediction sets.

Rules (github.com/xingyoujun/unipr at 9f17074; docs/evaluation.md has the list): a ground
truth is hit by the FIRST prediction in descending score order with |dc| <= 4 cm and
|ds| <= 4 cm, whatever its category (unipr.py:233-236); the hit is counted before the
prediction's grid is looked at, and an empty grid sends the loop on (237, 251-252); AP counts
camera-axis box IoU > 0.5 of the two grids (257-277); APE and CD (squared, x 100, metric.py)
are summed and divided by the hits, AP by the ground truths, max(1, .) each, with the objects
of a subset pooled (tools/test.py:259-290).
"""

from __future__ import annotations

import numpy as np
import pytest

from lvs6d.dataset.predictions import PredFrame, Predictions
from lvs6d.eval.ground_truth import load_ground_truth
from lvs6d.eval.occupancy import GRID_RESOLUTION, aabb_iou, squared_chamfer_x100
from lvs6d.eval.protocol_unipr import Tally, UniprCategoryResult, UniPREvaluator, build_unipr_evaluator, score_frame
from lvs6d.eval.summary import evaluate_predictions, summarise

from .synthetic import SPLIT, hand_built_frame, write_synthetic_dataset
from .unipr_cases import CASES, perturbed, reference_frames
from .unipr_reference import reference_metrics

# A 10 cm cube of ground truth as two opposite corner vertices (cm): its camera-axis box is
# [-5, 5] x [-5, 5] x [95, 105], volume 1000 cm^3.
GT_C = np.array([[0.0, 0.0, 100.0]])
GT_S = np.array([10.0])
CUBE = np.array([[-5.0, -5.0, 95.0], [5.0, 5.0, 105.0]])


def _run(pred_c, pred_s, pred_grids, gt_c=GT_C, gt_s=GT_S, gt_grids=(CUBE,)):
    return score_frame(np.asarray(gt_c, float), np.asarray(gt_s, float), lambda i: gt_grids[i],
                       np.asarray(pred_c, float), np.asarray(pred_s, float), lambda j: pred_grids[j])


def test_first_in_score_order_wins_over_a_better_one():
    # Visit order: a decoy 3 cm off, then the exact prediction. The decoy is within the limits,
    # so it is taken: position error 3 cm. Its grid is the cube moved 3 cm along x:
    # [-2, 8] x [-5, 5] x [95, 105]; overlap 7 x 10 x 10 = 700, union 1000 + 1000 - 700 = 1300,
    # IoU 7/13 = 0.538 > 0.5. Chamfer: each decoy corner is 3 cm from its cube corner, squared
    # 9 cm^2, both ways: 100 * (0.5 * 9 + 0.5 * 9) = 900.
    r, = _run([[3, 0, 100], [0, 0, 100]], [10, 10], [CUBE + [3, 0, 0], CUBE])
    assert (r.hits, r.scored) == (1, True)
    assert r.position_error_cm == pytest.approx(3.0)
    assert r.iou == pytest.approx(7 / 13)
    assert r.chamfer_x100 == pytest.approx(900.0)


def test_limits_are_inclusive():
    # |dc| = 4 and |ds| = 4 exactly: a hit (<=). 4.001 cm off: none.
    r, = _run([[4, 0, 100]], [14], [CUBE])
    assert (r.hits, r.position_error_cm) == (1, 4.0)
    r, = _run([[4.001, 0, 100]], [10], [CUBE])
    assert (r.hits, r.scored) == (0, False)
    r, = _run([[0, 0, 100]], [14.001], [CUBE])
    assert r.hits == 0


def test_empty_grid_counts_a_hit_and_goes_on():
    # First in order: in the limits with an empty grid -> hit 1, nothing added, next. Second:
    # 2 cm off with the cube's grid -> hit 2, error 2 added. The ground truth has 2 hits, so
    # APE = 2 / 2 = 1 cm, half its true error (their bug), and AP = 1 / 1.
    r, = _run([[1, 0, 100], [0, 2, 100]], [10, 10], [np.zeros((0, 3)), CUBE])
    assert (r.hits, r.scored, r.position_error_cm) == (2, True, 2.0)
    m = Tally().add_outcome(r).metrics()
    assert m == {"AP": 1.0, "APE_cm": 1.0, "CD_x100": 0.0, "n_gt": 1, "hits": 2}


def test_one_prediction_serves_two_ground_truths():
    # Two ground truths 2 cm apart, one prediction between them: both are hit, 1 cm each.
    r = _run([[0, 1, 100]], [10], [CUBE], gt_c=[[0, 0, 100], [0, 2, 100]], gt_s=[10, 10], gt_grids=(CUBE, CUBE))
    assert [(x.hits, x.position_error_cm) for x in r] == [(1, 1.0), (1, 1.0)]


def test_iou_of_one_half_does_not_count_and_flat_boxes_are_nan():
    # Prediction box [-5, 5] x [-5, 5] x [95, 100]: inside the cube, 500 cm^3; union
    # 1000 + 500 - 500 = 1000, IoU 0.5, not > 0.5. Chamfer: (-5,-5,95) matches exactly;
    # (5,5,100) is 5 cm from (5,5,105): one-way means 25/2 both ways -> 100 * 12.5 = 1250.
    half = np.array([[-5.0, -5.0, 95.0], [5.0, 5.0, 100.0]])
    r, = _run([[0, 0, 100]], [10], [half])
    assert r.iou == pytest.approx(0.5) and r.chamfer_x100 == pytest.approx(1250.0)
    assert Tally().add_outcome(r).iou_hits == 0
    # Single-vertex grids: zero volume, union 0 -> NaN (their 0 / 0), never counted.
    assert np.isnan(aabb_iou(np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]])))
    assert squared_chamfer_x100(np.array([[0.0, 0, 0]]), np.array([[1.0, 2, 2]])) == pytest.approx(900.0)


def test_subsets_pool_objects_and_empty_groups_read_zero():
    # Category a: 1 ground truth, an IoU hit 1 cm off. Category b: 3 ground truths, no hit.
    # Pooled: AP = 1 / 4 (the mean over categories would be 0.5), APE = 1 / 1.
    a = Tally(n_gt=1, hits=1, iou_hits=1, ape_sum_cm=1.0, acd_sum=50.0)
    b = Tally(n_gt=3)
    res = [UniprCategoryResult("a", a.metrics(), 1, 1, 1, a), UniprCategoryResult("b", b.metrics(), 3, 0, 0, b)]
    m = UniPREvaluator.combine(res)
    assert (m["AP"], m["APE_cm"], m["CD_x100"], m["n_gt"], m["hits"]) == (0.25, 1.0, 50.0, 4, 1)
    # max(1, .): no ground truth -> AP 0, no hit -> APE 0 (not "not measured")
    assert UniPREvaluator.combine([])["AP"] == 0.0 and b.metrics()["APE_cm"] == 0.0


@pytest.fixture(scope="module")
def synthetic_root(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("syn"), np.random.default_rng(0), n_frames=8)


def test_ground_truth_rules_sorting_and_counts(synthetic_root):
    """One hand-built frame: cup kept; bread dropped; can < 200 px right; box < 200 px left;
    spoon (no subset) kept. Every object has an exact prediction (score 0.5, category
    "whatever"); the cup also has a decoy 3 cm off scored 0.9, later in the file, which the
    loop visits first and takes: cup APE 3 cm, spoon APE 0."""
    gt, pred = hand_built_frame(synthetic_root)
    objs = gt.frames[(0, 0)]
    p = Predictions("hand", "syn", SPLIT, (PredFrame(0, 0, tuple(
        [pred(g, 0.5, "whatever") for g in objs] + [pred(objs[0], 0.9, "cup", np.array([0.03, 0.0, 0.0]))])),))
    ev = UniPREvaluator(n_points=800, seed=0)
    s = summarise(ev.evaluate(gt, p), gt, ev, "hand", "unipr")
    assert sorted(s.per_category) == ["cup", "spoon"]
    assert s.per_category["cup"]["APE_cm"] == pytest.approx(3.0) and s.per_category["cup"]["hits"] == 1
    assert s.per_category["spoon"]["APE_cm"] == 0.0 and s.per_category["spoon"]["AP"] == 1.0
    assert s.per_category["spoon"]["CD_x100"] == 0.0  # same samples, same grid
    # subsets: easy = the cup alone (the box is left out), medium and hard have no ground truth
    assert s.subsets["easy"]["n_gt"] == 1 and s.subsets["easy"]["APE_cm"] == pytest.approx(3.0)
    assert s.subsets["medium"]["n_gt"] == 0 and s.subsets["hard"]["n_gt"] == 0 and s.overall is None
    c = s.gt_counts
    assert c["subsets"]["easy"] == {"objects": 2, "kept": 1,
                                    "left_out": {"category_dropped": 0, "visib_left": 1, "visib_right": 0}}
    assert c["subsets"]["medium"]["left_out"]["visib_right"] == 1
    assert c["subsets"]["hard"]["left_out"]["category_dropped"] == 1
    assert c["subsets"]["none"]["kept"] == 1 and c["overall"]["objects"] == 5


def _compare(root, cases, n_points, seed, res, split=SPLIT, tol=0.01):
    """Both implementations on each case; asserts agreement per subset and returns the numbers."""
    gt = load_ground_truth(root, split, 200)
    out = {}
    for k, case in enumerate(cases):
        preds = perturbed(gt, case, np.random.default_rng(100 + k), n_points, seed)
        if res == GRID_RESOLUTION:  # the command's path
            s = evaluate_predictions(root, preds, split=split, protocol="unipr", n_points=n_points, seed=seed, gt=gt)
        else:
            ev = build_unipr_evaluator(n_points=n_points, seed=seed, resolution=res)
            s = summarise(ev.evaluate(gt, preds), gt, ev, case, "unipr")
        ref = reference_metrics(*reference_frames(root, split, preds, n_points, seed, res))
        for sub in ("easy", "medium", "hard"):
            a, b = s.subsets[sub], ref[sub]
            assert a["n_gt"] == b["all"] and a["hits"] == b["hit"], (case, sub)
            assert abs(a["AP"] - b["AP"]) <= tol and abs(a["APE_cm"] - b["APE"]) <= tol, (case, sub, a, b)
            assert a["CD_x100"] == pytest.approx(b["ACD"], rel=1e-6, abs=1e-6), (case, sub)
        out[case] = (s.subsets, ref)
    return out


def test_agrees_with_the_authors_loop(synthetic_root):
    # grid resolution 16 keeps this fast; the slow test below runs every case at their 32
    out = _compare(synthetic_root, ("decoy_3cm", "empty_grid_decoy", "wrong_category", "mixed"), 800, 0, 16)
    ev, _ = out["empty_grid_decoy"]
    assert ev["easy"]["hits"] > ev["easy"]["n_gt"]  # double-counted hits did occur
    ev, _ = out["decoy_3cm"]
    assert ev["easy"]["APE_cm"] > 2.5  # the decoys took the hits


@pytest.mark.slow
def test_agrees_with_the_authors_loop_every_case(tmp_path, tiny_dataset):
    root = write_synthetic_dataset(tmp_path / "syn", np.random.default_rng(7), n_frames=12)
    _compare(root, CASES, 1500, 0, GRID_RESOLUTION)
    # the rendered fixture with its real models, split into subsets
    import shutil

    from lvs6d import cli

    ds = tmp_path / "tiny"
    shutil.copytree(tiny_dataset, ds)
    assert cli.main(["split", str(ds), "--quiet"]) == 0
    _compare(ds, ("exact", "shift_2cm", "decoy_3cm", "empty_grid_decoy", "mixed"), 2000, 0, GRID_RESOLUTION,
             split="train")
