"""End to end through the CLI: train-vae, train, predict on a pair (and a 1920 x 1200 JPEG pair),
predict on a dataset split, and lvs6d eval reading the predictions."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from lvs6d.cli import main

from .conftest import TEST_OVERRIDES

pytest.importorskip("mcubes")  # the model extra's marching cubes


def _sets(section_steps: str, steps: int) -> list[str]:
    out = []
    for k, v in TEST_OVERRIDES.items():
        out += ["--set", f"{k}={json.dumps(v)}"]
    return out + ["--set", f"{section_steps}={steps}"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory, tiny_dataset):
    root = tiny_dataset
    out = tmp_path_factory.mktemp("model")
    assert main(["train-vae", str(root), "--out", str(out / "vae"), "--quiet", "--batch-size", "2"]
                + _sets("train_vae.steps", 3)) == 0
    # Learned queries: after 3 steps the proposal heatmap is nearly flat, and its discrete top-k
    # choice of cells can flip under the JPEG round trip below, which is not what that checks.
    assert main(["train", str(root), "--vae", str(out / "vae" / "checkpoint.pt"), "--out", str(out / "det"),
                 "--quiet", "--max-frames", "2", "--set", "detector.query_init=learned"]
                + _sets("train.steps", 3)) == 0
    return root, out


def test_cli_lists_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "train-vae" in text and "predict" in text and " train " in text


def test_missing_torch_names_the_extra(monkeypatch):
    from lvs6d.commands.train_vae import require_model_extra

    monkeypatch.setitem(sys.modules, "torch", None)  # import torch -> ImportError
    with pytest.raises(RuntimeError, match=r"pip install 'lvs6d\[model\]'"):
        require_model_extra("lvs6d train")


def test_predict_pair_and_full_size_jpeg(trained, tmp_path):
    import cv2

    from lvs6d.dataset.predictions import load_predictions

    root, out = trained
    ck = str(out / "det" / "checkpoint.pt")
    log = (out / "det" / "log.csv").read_text().splitlines()
    assert log[0].startswith("step,lr,grad_norm,loss_focal") and len(log) == 4
    scene = root / "train" / "000000"
    left, right = sorted((scene / "rgb").glob("*.png"))[0], sorted((scene / "rgb_right").glob("*.png"))[0]
    cam = json.loads((scene / "scene_camera.json").read_text())
    K = np.asarray(next(iter(cam.values()))["cam_K"], float).reshape(3, 3)
    k_arg = ",".join(f"{v:.6f}" for v in K.ravel())
    # (a 3-step model's detections float anywhere: the free-space check would drop most of them,
    # and this test is about --max-objects and the image sizes; tests/model/test_free_space.py has it)
    keep_all = ["--set", "postprocess.free_space=off"]
    assert main(["predict", "--left", str(left), "--right", str(right), "--K", k_arg, "--baseline", "0.13",
                 "--checkpoint", ck, "--out", str(tmp_path / "p"), "--score-threshold", "0", "--max-objects", "3",
                 *keep_all]) == 0
    preds = load_predictions(tmp_path / "p" / "predictions.json")
    objs = preds.frames[0].objects
    assert len(objs) == 3 and all(0 <= o.score <= 1 and o.scale_m > 0 and len(o.center_m) == 3 for o in objs)
    assert cv2.imread(str(tmp_path / "p" / "overlay.png")).shape[:2] == cv2.imread(str(left)).shape[:2]
    # the same pair as 1920 x 1200 JPEGs with the matching K
    L, R = cv2.imread(str(left)), cv2.imread(str(right))
    h, w = L.shape[:2]
    for name, img in (("l.jpg", L), ("r.jpg", R)):
        cv2.imwrite(str(tmp_path / name), cv2.resize(img, (1920, 1200), interpolation=cv2.INTER_LINEAR))
    sx, sy = 1920 / w, 1200 / h
    K_big = np.array([[K[0, 0] * sx, 0, (K[0, 2] + 0.5) * sx - 0.5], [0, K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5], [0, 0, 1]])
    assert main(["predict", "--left", str(tmp_path / "l.jpg"), "--right", str(tmp_path / "r.jpg"),
                 "--K", ",".join(f"{v:.6f}" for v in K_big.ravel()), "--baseline", "0.13", "--checkpoint", ck,
                 "--out", str(tmp_path / "big"), "--score-threshold", "0", "--max-objects", "3", *keep_all]) == 0
    big = load_predictions(tmp_path / "big" / "predictions.json").frames[0].objects
    assert cv2.imread(str(tmp_path / "big" / "overlay.png")).shape[:2] == (1200, 1920)
    # resizing with K is consistent: the same objects at (nearly) the same places
    small = np.array(sorted(o.center_m for o in objs))
    assert np.abs(np.array(sorted(o.center_m for o in big)) - small).max() < 0.05


def test_predict_dataset_then_eval(trained, tmp_path, capsys):
    root, out = trained
    ck = str(out / "det" / "checkpoint.pt")
    assert main(["predict", "--dataset", str(root), "--split", "train", "--checkpoint", ck, "--out",
                 str(tmp_path / "d"), "--score-threshold", "0", "--max-objects", "2", "--mesh-resolution", "16"]) == 0
    data = json.loads((tmp_path / "d" / "predictions.json").read_text())
    assert data["format"] == "lvs6d-predictions" and len(data["frames"]) == 2
    assert main(["eval", str(root), "--predictions", str(tmp_path / "d" / "predictions.json"), "--split", "train"]) == 0


def test_predict_bad_input(trained, tmp_path):
    _, out = trained
    ck = str(out / "det" / "checkpoint.pt")
    assert main(["predict", "--left", str(tmp_path / "none.png"), "--right", str(tmp_path / "none.png"),
                 "--K", "1,0,0,0,1,0,0,0,1", "--baseline", "0.1", "--checkpoint", ck, "--out", str(tmp_path / "x")]) == 2
    assert main(["predict", "--left", "a", "--right", "b", "--K", "1,2,3", "--baseline", "0.1", "--checkpoint", ck,
                 "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


def test_duplicates_are_suppressed_by_the_larger_radius():
    from lvs6d.model.infer.detections import suppress_duplicates

    # a large object (r 10 cm) found twice with small radii, 4 cm apart; a small object 12 cm away
    centres = np.array([[0.0, 0.0, 1.0], [0.04, 0.0, 1.0], [0.12, 0.0, 1.0], [0.0, 0.0, 1.0]])
    scales = np.array([0.10, 0.03, 0.02, 0.03])
    assert suppress_duplicates(centres, scales, [0, 1, 2], max_objects=10) == [0, 2]
    # by the smaller radius (3 cm) the second detection would have stayed: 4 cm > 0.5 * 3 cm
    assert suppress_duplicates(centres, np.array([0.03, 0.03, 0.02, 0.03]), [0, 1, 2], max_objects=10) == [0, 1, 2]
    # the score order decides which of two duplicates stays, and max_objects caps the list
    assert suppress_duplicates(centres, scales, [3, 0, 2], max_objects=10) == [3, 2]
    assert suppress_duplicates(centres, scales, [0, 2], max_objects=1) == [0]


@pytest.fixture(scope="module")
def classifier(trained, tmp_path_factory):
    root, _ = trained
    out = tmp_path_factory.mktemp("cls")
    assert main(["train-classifier", str(root), "--out", str(out), "--epochs", "3", "--quiet", "--threads", "1"]) == 0
    return out / "checkpoint.pt"


def test_predict_names_objects_with_the_classifier(trained, classifier, tmp_path, capsys):
    from lvs6d.dataset.predictions import load_predictions
    from lvs6d.model.io.checkpoint import load_classifier

    root, out = trained
    names = set(load_classifier(classifier)[2]["extra"]["category_names"].values())
    ck = str(out / "det" / "checkpoint.pt")
    scene = root / "train" / "000000"
    left, right = sorted((scene / "rgb").glob("*.png"))[0], sorted((scene / "rgb_right").glob("*.png"))[0]
    cam = json.loads((scene / "scene_camera.json").read_text())
    K = np.asarray(next(iter(cam.values()))["cam_K"], float).reshape(3, 3)
    common = ["--checkpoint", ck, "--score-threshold", "0", "--max-objects", "3", "--mesh-resolution", "16",
              "--set", "postprocess.free_space=off"]   # a 3-step model's detections float: keep them all
    pair = ["--left", str(left), "--right", str(right), "--K", ",".join(f"{v:.6f}" for v in K.ravel()),
            "--baseline", "0.13"]
    assert main(["predict", *pair, *common, "--out", str(tmp_path / "bank")]) == 0
    assert main(["predict", *pair, *common, "--out", str(tmp_path / "cls"), "--classifier", str(classifier),
                 "--box-refine", "none"]) == 0
    bank = load_predictions(tmp_path / "bank" / "predictions.json").frames[0].objects
    named = load_predictions(tmp_path / "cls" / "predictions.json").frames[0].objects
    assert len(named) == len(bank) == 3 and {o.category for o in named} <= names
    # the same detections, named; each score is objectness x its category's probability
    assert sorted(o.center_m for o in named) == sorted(o.center_m for o in bank)
    objectness = {o.center_m: o.score for o in bank}
    assert all(0 < o.score <= objectness[o.center_m] for o in named)
    assert [o.score for o in named] == sorted((o.score for o in named), reverse=True)
    # the classifier's box corrections (the default) move the objects across the image at their
    # own depth (without the stereo refinement, which would move them in depth)
    for kind in ("none", "head"):
        assert main(["predict", *pair, *common, "--out", str(tmp_path / kind), "--classifier", str(classifier),
                     "--refine", "none", "--box-refine", kind]) == 0
    fixed, moved = (sorted(load_predictions(tmp_path / k / "predictions.json").frames[0].objects,
                           key=lambda o: o.center_m[2]) for k in ("none", "head"))
    assert [o.center_m[2] for o in moved] == pytest.approx([o.center_m[2] for o in fixed], abs=1e-6)
    assert any(np.linalg.norm(np.subtract(a.center_m[:2], b.center_m[:2])) > 1e-4 for a, b in zip(fixed, moved))
    assert main(["predict", "--dataset", str(root), "--split", "train", *common, "--out", str(tmp_path / "d"),
                 "--classifier", str(classifier)]) == 0
    frames = load_predictions(tmp_path / "d" / "predictions.json").frames
    cats = [o.category for f in frames for o in f.objects]
    assert len(frames) == 2 and cats and set(cats) <= names


def test_train_classifier_and_predict_bad_input(trained, classifier, tmp_path, capsys):
    root, out = trained
    ck = str(out / "det" / "checkpoint.pt")
    assert main(["train-classifier", str(root), "--out", str(tmp_path / "c"), "--split", "nope"]) == 2
    assert "nope: no such split folder" in capsys.readouterr().err
    assert main(["train-classifier", str(root), "--out", str(tmp_path / "c"), "--epochs", "0"]) == 2
    assert not (tmp_path / "c").exists()
    assert main(["train-classifier", str(root), "--out", str(tmp_path / "c"), "--input-hw", "300"]) == 2
    assert "--input-hw '300': expected HxW" in capsys.readouterr().err and not (tmp_path / "c").exists()
    assert main(["train-classifier", str(root), "--out", str(tmp_path / "c"), "--copies", "0"]) == 2
    assert "--copies 0: must be 1-16" in capsys.readouterr().err and not (tmp_path / "c").exists()
    args = ["predict", "--dataset", str(root), "--checkpoint", ck, "--out", str(tmp_path / "x")]
    assert main(args + ["--classifier", str(classifier), "--clip-checkpoint", "c.pt"]) == 2
    assert "one of --classifier and --clip-checkpoint" in capsys.readouterr().err
    assert main(args + ["--classifier", ck]) == 2          # a detector checkpoint is no classifier
    assert "a unipr checkpoint, expected a classifier one" in capsys.readouterr().err


def test_train_classifier_prints_held_out_accuracy(trained, tmp_path, capsys):
    import re
    import shutil

    root, _ = trained
    copy = tmp_path / "ds"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("shapes"))   # no shape samples needed
    shutil.copytree(copy / "train", copy / "test")   # a "held-out" split of the training frames
    assert main(["train-classifier", str(copy), "--out", str(tmp_path / "c"), "--epochs", "6", "--quiet",
                 "--input-hw", "150x240"]) == 0
    text = capsys.readouterr().out
    m = re.search(r"test accuracy ([0-9.]+) on (\d+) objects \(most frequent category ([0-9.]+)\)", text)
    assert m, text
    # the same frames: the accuracy is the training accuracy, well above the majority share
    assert int(m.group(2)) >= 3 and float(m.group(1)) > float(m.group(3))
    from lvs6d.model.io.checkpoint import load_checkpoint

    extra = load_checkpoint(tmp_path / "c" / "checkpoint.pt")["extra"]
    assert abs(extra["accuracy"] - float(m.group(1))) < 1e-3 and extra["n_test"] == int(m.group(2))
    assert tuple(load_checkpoint(tmp_path / "c" / "checkpoint.pt")["config"]["input_hw"]) == (150, 240)   # predict resizes so


def test_predict_without_checkpoint_uses_the_bundled_weights(trained, classifier, tmp_path, monkeypatch, capsys):
    """No --checkpoint: the packed detector and classifier of the weights folder, named by the
    classifier; --names bank keeps the latent bank's names; a folder with no weights says so."""
    from lvs6d.dataset.predictions import load_predictions
    from lvs6d.model.io import bundled
    from lvs6d.model.io.checkpoint import load_classifier, pack_checkpoint

    root, out = trained
    weights = tmp_path / "weights"
    pack_checkpoint(out / "det" / "checkpoint.pt", weights / bundled.FILES["detector"])
    pack_checkpoint(classifier, weights / bundled.FILES["classifier"])
    bundled.write_manifest(weights)
    monkeypatch.setattr(bundled, "WEIGHTS_DIR", weights)
    common = ["--dataset", str(root), "--split", "train", "--score-threshold", "0", "--max-objects", "2",
              "--mesh-resolution", "16"]
    assert main(["predict", *common, "--out", str(tmp_path / "b")]) == 0
    assert main(["predict", *common, "--out", str(tmp_path / "c"), "--checkpoint", str(out / "det" / "checkpoint.pt"),
                 "--classifier", str(classifier)]) == 0
    a = load_predictions(tmp_path / "b" / "predictions.json").frames
    c = load_predictions(tmp_path / "c" / "predictions.json").frames
    # the packed pair predicts exactly what the training checkpoints predict
    assert [(o.category, o.center_m, o.score) for f in a for o in f.objects] == \
        [(o.category, o.center_m, o.score) for f in c for o in f.objects]
    names = set(load_classifier(classifier)[2]["extra"]["category_names"].values())
    assert {o.category for f in a for o in f.objects} <= names
    assert main(["predict", *common, "--out", str(tmp_path / "bank"), "--names", "bank"]) == 0
    (weights / bundled.FILES["detector"]).unlink()
    capsys.readouterr()
    assert main(["predict", *common, "--out", str(tmp_path / "none")]) == 2
    assert "ships no detector weights" in capsys.readouterr().err
