import json

import pytest

from lvs6d.eval.predictions import PredFrame, PredObject, Predictions, load_predictions, save_predictions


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
