"""The trained weights that ship in lvs6d/model/weights/: present, within the size budget, and
`lvs6d predict` with no checkpoint finds the objects of a pair it never saw."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lvs6d.model.io.bundled import FILES, WEIGHTS_DIR, bundled_checkpoint, manifest

pytest.importorskip("mcubes")
pytest.importorskip("efficientnet_lite_pytorch")


def test_the_package_ships_a_detector_and_a_classifier_within_30_mb():
    paths = [bundled_checkpoint(role) for role in FILES]
    assert all(p is not None for p in paths), f"no bundled weights in {WEIGHTS_DIR}"
    assert sum(p.stat().st_size for p in paths) <= 30 * 1024 * 1024
    assert (WEIGHTS_DIR / "MODEL_CARD.md").is_file()
    assert set(manifest()["files"]) == set(FILES.values())


@pytest.fixture(scope="module")
def unseen_pair(tmp_path_factory):
    """Two pairs of unseen instances rendered at 480 x 300 with a seed no training used."""
    from lvs6d.cli import main

    root = tmp_path_factory.mktemp("unseen") / "data"
    assert main(["render", "--scenes", "1", "--frames-per-scene", "2", "--split", "test", "--resolution", "480x300",
                 "--renderer", "pyrender", "--seed", "424242", "--out", str(root), "--quiet"]) == 0
    return root


def test_predict_with_no_checkpoint_finds_the_objects(unseen_pair, tmp_path):
    from lvs6d.cli import main
    from lvs6d.dataset.predictions import load_predictions
    from lvs6d.eval.ground_truth import load_ground_truth

    assert main(["predict", "--dataset", str(unseen_pair), "--split", "test", "--out", str(tmp_path / "p"),
                 "--threads", "1"]) == 0
    preds = load_predictions(tmp_path / "p" / "predictions.json")
    gt = load_ground_truth(unseen_pair, "test")
    names = set(json.loads((WEIGHTS_DIR / "manifest.json").read_text()).get("categories", []))
    found = total = 0
    for f in preds.frames:
        objs = f.objects
        assert objs, "no detection in a frame"
        assert all(o.mesh_path for o in objs)                    # every detection has a mesh
        assert not names or {o.category for o in objs} <= names
        for g in gt.frames[(f.scene_id, f.im_id)]:
            if g.ignore:
                continue
            total += 1
            found += int(min(np.linalg.norm(np.asarray(o.center_m) - g.center_m) for o in objs) < 0.10)
    assert total >= 4 and found / total >= 0.5, f"{found} of {total} objects have a detection within 10 cm"


def test_bundled_boxes_are_fitted_on_the_table(unseen_pair, tmp_path):
    """The shipped classifier carries its categories' proportions: `predict` fits each named
    object's box on the support plane, and those boxes overlap the true ones better than the
    meshes' own boxes (`--box-fit none`) on this unseen pair (mean over the objects of the best
    3D IoU of any prediction). The detector's meshes, that is: the completed objects of the default
    keep their own meshes and boxes (tests/model/test_complete.py), and so do the segmented ones
    (tests/model/test_segments.py), so the completion and the segments are off here."""
    from lvs6d.boxes3d import build_box
    from lvs6d.cli import main
    from lvs6d.dataset.predictions import load_predictions
    from lvs6d.eval.boxes import iou_3d
    from lvs6d.eval.ground_truth import load_ground_truth
    from lvs6d.eval.reconstruction import prediction_box, prediction_points_m

    gt = load_ground_truth(unseen_pair, "test")
    runs, best = {}, {}
    for fit in ("plane", "none"):
        out = tmp_path / fit
        assert main(["predict", "--dataset", str(unseen_pair), "--split", "test", "--out", str(out),
                     "--threads", "1", "--box-fit", fit, "--set", "postprocess.complete=off",
                     "--set", "postprocess.segments=off"]) == 0
        runs[fit] = load_predictions(out / "predictions.json")
        ious = []
        for f in runs[fit].frames:
            boxes = [prediction_box(o, prediction_points_m(o, out, 2000, 0)) for o in f.objects]
            for g in gt.frames[(f.scene_id, f.im_id)]:
                if not g.ignore:
                    truth = build_box(g.center_m, g.size_m, g.R_cam_from_obj)
                    ious.append(max(iou_3d(b, truth) for b in boxes))
        best[fit] = float(np.mean(ious))
    fitted = [o for f in runs["plane"].frames for o in f.objects]
    assert sum(o.size_m is not None for o in fitted) >= len(fitted) // 2
    assert all(o.size_m is None for f in runs["none"].frames for o in f.objects)
    assert best["plane"] > best["none"] + 0.02, best
