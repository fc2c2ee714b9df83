"""Oracle predictions built from the ground truth score perfectly; shifted centres do not."""

import json
import math

import numpy as np
import pytest

from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject, save_predictions
from lvs6d.eval.ground_truth import ModelPoints, load_ground_truth
from lvs6d.eval.summary import evaluate_predictions

SPLIT = "train"  # the tiny fixture renders one train scene
N_POINTS = 1000
SEED = 0


def _oracle(root, shift_m: float = 0.0, mesh_free: bool = False) -> Predictions:
    gt = load_ground_truth(root, SPLIT, 0)
    models = ModelPoints(root, N_POINTS, SEED)
    rng = np.random.default_rng(1)
    frames = []
    for (sid, im), objs in gt.frames.items():
        out = []
        for g in objs:
            d = rng.normal(size=3)
            c = g.center_m + shift_m * d / np.linalg.norm(d)
            pts = None if mesh_free else tuple(map(tuple, models.posed_points_m(g)))
            out.append(PredObject(score=1.0, category=g.category, center_m=tuple(c), scale_m=g.scale_m,
                                  size_m=tuple(g.size_m), R_cam_from_obj=tuple(g.R_cam_from_obj.ravel()),
                                  points_m=pts))
        frames.append(PredFrame(sid, im, tuple(out)))
    return Predictions(method="oracle", dataset=str(root), split=SPLIT, frames=tuple(frames))


def _finite(v):
    return v is not None and not (isinstance(v, float) and math.isnan(v))


def test_oracle_is_perfect(tiny_dataset):
    s = evaluate_predictions(tiny_dataset, _oracle(tiny_dataset), split=SPLIT, min_visible_px=0,
                             n_points=N_POINTS, seed=SEED)
    assert s.per_category
    for cat, m in s.per_category.items():
        for k in ("AP25", "AP50", "AP75", "acc_5deg2cm", "acc_5deg5cm", "acc_10deg5cm", "acc_10deg10cm", "F@1cm"):
            assert m[k] == pytest.approx(1.0), (cat, k)
        assert m["APE_m"] == pytest.approx(0.0, abs=1e-12)
        assert m["CD_m"] == pytest.approx(0.0, abs=1e-12)
        assert m["SPE"] == 0.0  # from the predicted size, which is exact
    assert s.overall["AP50"] == pytest.approx(1.0)


def test_shifted_centres(tiny_dataset):
    s = evaluate_predictions(tiny_dataset, _oracle(tiny_dataset, 0.03, mesh_free=True), split=SPLIT,
                             min_visible_px=0, n_points=N_POINTS, seed=SEED)
    apes = [m["APE_m"] for m in s.per_category.values() if _finite(m["APE_m"])]
    assert apes and np.allclose(apes, 0.03)
    assert s.overall["APE_cm"] == pytest.approx(3.0)
    for m in s.per_category.values():
        assert m["acc_5deg2cm"] == 0.0
    assert s.overall["AP75"] < 1.0


def test_min_visible_px_ignores(tiny_dataset):
    gt0 = load_ground_truth(tiny_dataset, SPLIT, 0)
    gt_hi = load_ground_truth(tiny_dataset, SPLIT, 10 ** 9)
    assert not any(g.ignore for objs in gt0.frames.values() for g in objs)
    assert all(g.ignore for objs in gt_hi.frames.values() for g in objs)


def test_unipr_oracle(tiny_dataset):
    s = evaluate_predictions(tiny_dataset, _oracle(tiny_dataset), split=SPLIT, protocol="unipr",
                             min_visible_px=0, n_points=N_POINTS, seed=SEED)
    assert s.per_category and s.overall is None
    for m in s.per_category.values():
        assert m["AP"] == 1.0 and m["hits"] == m["n_gt"]
        assert m["APE_cm"] == 0.0 and m["CD_x100"] == 0.0


def test_cli(tiny_dataset, tmp_path):
    from lvs6d import cli

    p, q = tmp_path / "oracle.json", tmp_path / "shifted.json"
    save_predictions(p, _oracle(tiny_dataset))
    shifted = _oracle(tiny_dataset, 0.03, mesh_free=True)
    save_predictions(q, Predictions("shifted", shifted.dataset, SPLIT, shifted.frames))
    args = ["eval", str(tiny_dataset), "--predictions", str(p), "--split", SPLIT, "--compare", str(q),
            "--min-visible-px", "0", "--n-points", str(N_POINTS), "--per-category", "--out", str(tmp_path / "r")]
    assert cli.main(args) == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    assert [m["method"] for m in rep["methods"]] == ["oracle", "shifted"]
    assert rep["methods"][0]["overall"]["AP50"] == pytest.approx(1.0)
    md = (tmp_path / "r.md").read_text()
    assert "| Overall | oracle |" in md and "shifted" in md
    # the ground truth each group keeps, and why not the rest
    assert "## Ground truth scored" in md and "| All | 10 | 10 | 0 |" in md
    assert rep["methods"][0]["gt_counts"]["overall"] == {"objects": 10, "kept": 10, "left_out": {"visib_left": 0}}


def test_cli_unipr_reports_ground_truth_left_out(tiny_dataset, tmp_path, capsys):
    from lvs6d import cli

    p = tmp_path / "oracle.json"
    save_predictions(p, _oracle(tiny_dataset))
    assert cli.main(["eval", str(tiny_dataset), "--predictions", str(p), "--split", SPLIT, "--protocol", "unipr",
                     "--n-points", str(N_POINTS), "--per-category", "--out", str(tmp_path / "u")]) == 0
    printed = capsys.readouterr().out
    assert "ground truth scored" in printed and "< 200 px visible (right)" in printed
    md = (tmp_path / "u.md").read_text()
    assert "Overall" not in md  # the authors write no overall row
    counts = json.loads((tmp_path / "u.json").read_text())["methods"][0]["gt_counts"]
    gt = load_ground_truth(tiny_dataset, SPLIT, 0)
    low = sum(min(g.px_count_visib, g.px_count_visib_right) < 200 for objs in gt.frames.values() for g in objs)
    assert low > 0 and counts["overall"]["objects"] - counts["overall"]["kept"] == low


def test_commands_end_to_end_with_meshes_and_subsets(tiny_dataset, tmp_path):
    """split -> baseline oracle (mesh_path predictions) -> eval: perfect, with subset rows."""
    import shutil

    from lvs6d import cli

    root = tmp_path / "ds"
    shutil.copytree(tiny_dataset, root)
    assert cli.main(["split", str(root), "--quiet"]) == 0
    pred = tmp_path / "oracle.json"
    assert cli.main(["baseline", str(root), "--method", "oracle", "--split", SPLIT, "--out", str(pred),
                     "--min-visib-px", "0", "--quiet"]) == 0
    saved = json.loads(pred.read_text())
    assert all(o["mesh_path"] and o["points_m"] is None for f in saved["frames"] for o in f["objects"])
    s = evaluate_predictions(root, pred, split=SPLIT, min_visible_px=0, n_points=5000, seed=SEED)
    subsets = {c["subset"] for c in json.loads((root / "categories.json").read_text())
               if c["name"] in s.per_category}
    assert subsets and None not in subsets
    for sub in subsets:
        assert s.subsets[sub]["AP50"] == pytest.approx(1.0)
        # metres: two independent 5000-point samplings of one surface (~0.5 * sqrt(area / N) apart)
        assert s.subsets[sub]["CD_m"] < 2e-3
    assert s.overall["APE_cm"] == pytest.approx(0.0, abs=1e-7)
