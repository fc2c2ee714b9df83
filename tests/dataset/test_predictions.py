import json

import pytest

from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject, load_predictions, save_predictions


def _preds():
    o = PredObject(score=0.5, category="cup", center_m=(0.0, 0.1, 1.0), scale_m=0.05, size_m=(0.1, 0.1, 0.1),
                   R_cam_from_obj=(1, 0, 0, 0, 1, 0, 0, 0, 1), points_m=((0.0, 0.1, 1.0),), latent=(0.1, 0.2))
    return Predictions(method="m", dataset="d", split="test",
                       frames=(PredFrame(0, 1, (o, PredObject(0.1, "box", (0, 0, 1), 0.1))),))


def test_round_trip(tmp_path):
    p = tmp_path / "p.json"
    save_predictions(p, _preds())
    back = load_predictions(p)
    assert back == _preds()
    assert not list(tmp_path.glob(".*tmp"))


def test_bad_field_names_file_and_field(tmp_path):
    p = tmp_path / "p.json"
    save_predictions(p, _preds())
    d = json.loads(p.read_text())
    d["frames"][0]["objects"][1]["score"] = 1.5
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=r"p\.json: frames\[0\]\.objects\[1\]\.score"):
        load_predictions(p)
    d["frames"][0]["objects"][1]["score"] = 0.5
    d["frames"][0]["objects"][0]["R_cam_from_obj"] = [1, 0, 0]
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=r"objects\[0\]\.R_cam_from_obj"):
        load_predictions(p)
    d["format"] = "x"
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match="format"):
        load_predictions(p)


def test_box_axes_are_optional_checked_and_used_for_the_box(tmp_path):
    """R_cam_from_box: written only when set, refused when not a rotation, and the predicted box
    is the tightest box of that orientation around the reconstruction."""
    import numpy as np

    from lvs6d.boxes3d import axis_rotation
    from lvs6d.eval.reconstruction import prediction_box

    p = tmp_path / "p.json"
    save_predictions(p, _preds())
    assert "R_cam_from_box" not in p.read_text()          # files without it are unchanged
    R = axis_rotation(0.6, 2)
    pts = (np.array([[sx * 0.2, sy * 0.05, sz * 0.01] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) @ R.T
           + [0, 0, 1])
    o = PredObject(0.9, "knife", (0.0, 0.0, 1.0), 0.2, points_m=tuple(map(tuple, pts)),
                   R_cam_from_box=tuple(R.ravel()))
    save_predictions(p, Predictions("m", "d", "test", (PredFrame(0, 0, (o,)),)))
    back = load_predictions(p).frames[0].objects[0]
    assert back == o
    box = prediction_box(back, np.asarray(back.points_m))
    assert np.allclose(sorted(box.size_m), [0.02, 0.1, 0.4])       # not the camera AABB of a turned knife
    d = json.loads(p.read_text())
    d["frames"][0]["objects"][0]["R_cam_from_box"] = [2, 0, 0, 0, 1, 0, 0, 0, 1]
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=r"objects\[0\]\.R_cam_from_box: not a rotation"):
        load_predictions(p)
