"""Names and paths from data never lead outside their folder: the checks themselves, and the
places that read such names (category tables, dataset folders, exports, predictions)."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from lvs6d.cli import main
from lvs6d.untrusted import UnsafeNameError, check_name, is_safe_name, path_under

ESCAPE = "../../../../esc/evil"


@pytest.mark.parametrize("name", ["mug", "cheese_wedge", "Action-Figure.v2", "a" * 128, "0001"])
def test_plain_names_are_safe(name):
    assert is_safe_name(name) and check_name(name, "here") == name


@pytest.mark.parametrize("name", [ESCAPE, "a/b", "..", "x..y", ".hidden", "", "a b", "a\\b", "a" * 129,
                                  "caf\u00e9/..", None, 3, "a\nb"])
def test_anything_else_is_refused_naming_where(name):
    assert not is_safe_name(name)
    with pytest.raises(UnsafeNameError, match="objects.json: category"):
        check_name(name, "objects.json: category")


def test_path_under_keeps_inside_and_refuses_escapes(tmp_path):
    (tmp_path / "root" / "sub").mkdir(parents=True)
    root = tmp_path / "root"
    assert path_under(root, "sub/m.obj", "w") == (root / "sub" / "m.obj").resolve()
    assert path_under(root, "sub/../m.obj", "w") == (root / "m.obj").resolve()
    for bad in ("../outside.obj", "sub/../../outside.obj", "/etc/passwd", str(tmp_path / "x.obj")):
        with pytest.raises(UnsafeNameError, match="mesh_path"):
            path_under(root, bad, "mesh_path")
    (root / "link").symlink_to(tmp_path)  # a link inside that points outside
    with pytest.raises(UnsafeNameError, match="leads outside"):
        path_under(root, "link/x.obj", "mesh_path")


def test_a_category_table_with_a_path_as_category_is_refused(tmp_path):
    from lvs6d.catalogue.categories import build_category_table
    table = tmp_path / "table.yaml"
    table.write_text(f"models:\n  Some_Model: \"{ESCAPE}\"\n")
    with pytest.raises(UnsafeNameError, match=r"table.yaml: models.Some_Model: '\.\./"):
        build_category_table(table)
    table.write_text(f"keywords:\n  - [mug, \"{ESCAPE}\"]\n")
    with pytest.raises(UnsafeNameError, match=r"table.yaml: keywords\[0\]"):
        build_category_table(table)


def _tampered(tiny_dataset: Path, dst: Path) -> Path:
    """A copy of the tiny dataset whose first category is renamed to a path."""
    shutil.copytree(tiny_dataset, dst, ignore=shutil.ignore_patterns(".fixture_ready"))
    cats = json.loads((dst / "categories.json").read_text())
    objects = json.loads((dst / "objects.json").read_text())
    old = cats[0]["name"]
    cats[0]["name"] = ESCAPE
    for o in objects.values():
        if o["category"] == old:
            o["category"] = ESCAPE
    (dst / "categories.json").write_text(json.dumps(cats))
    (dst / "objects.json").write_text(json.dumps(objects))
    return dst


def test_a_dataset_with_a_path_as_category_is_refused_and_writes_nothing_outside(tiny_dataset, tmp_path, capsys):
    ds = _tampered(tiny_dataset, tmp_path / "a" / "b" / "c" / "d" / "ds")
    out = tmp_path / "a" / "b" / "c" / "d" / "out"
    before = sorted(p for p in tmp_path.rglob("*"))
    assert main(["export", str(ds), "--format", "unipr", "--voxels", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "categories.json: category name" in err and "not a safe name" in err
    after = sorted(p for p in tmp_path.rglob("*"))
    escaped = [p for p in after if p not in before and out not in p.parents and p != out]
    assert not escaped and not (tmp_path / "esc").exists(), escaped
    assert main(["validate", str(ds)]) == 1
    shown = capsys.readouterr()
    assert "is not a safe name" in shown.out + shown.err


def _oracle_file(root: Path, path: Path, split: str = "train", **change) -> Path:
    from lvs6d.eval.ground_truth import load_ground_truth
    gt = load_ground_truth(root, "train", 0)
    frames = []
    for (sid, im), objs in gt.frames.items():
        frames.append({"scene_id": sid, "im_id": im, "objects": [
            {"score": 1.0, "category": g.category, "center_m": list(g.center_m), "scale_m": g.scale_m,
             "size_m": list(g.size_m), "R_cam_from_obj": list(np.ravel(g.R_cam_from_obj)), **change}
            for g in objs]})
    path.write_text(json.dumps({"format": "lvs6d-predictions", "version": 1, "method": "m",
                                "dataset": str(root), "split": split, "frames": frames}))
    return path


@pytest.mark.parametrize("change, message", [
    ({"mesh_path": "../../../../etc/passwd"}, "mesh_path of a prediction: '../../../../etc/passwd' leads outside"),
    ({"mesh_path": "/etc/passwd"}, "mesh_path of a prediction: '/etc/passwd' is an absolute path"),
    ({"R_cam_from_obj": [2.0, 0, 0, 0, 2.0, 0, 0, 0, 2.0]}, r"R_cam_from_obj: not a rotation"),
    ({"R_cam_from_obj": [0.0] * 9}, r"R_cam_from_obj: not a rotation"),
    ({"R_cam_from_obj": [-1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]}, r"R_cam_from_obj: not a rotation .*det = -1"),
    ({"scale_m": 0.0}, r"scale_m: the bounding-sphere radius must be positive"),
])
def test_eval_refuses_bad_predictions_naming_the_field(tiny_dataset, tmp_path, capsys, change, message):
    preds = _oracle_file(tiny_dataset, tmp_path / "p.json", **change)
    assert main(["eval", str(tiny_dataset), "--predictions", str(preds), "--split", "train"]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err


def test_eval_refuses_another_split_and_unknown_frames(tiny_dataset, tmp_path, capsys):
    preds = _oracle_file(tiny_dataset, tmp_path / "p.json", split="test")
    assert main(["eval", str(tiny_dataset), "--predictions", str(preds), "--split", "train"]) == 2
    assert "predictions for split 'test', but split 'train' is evaluated" in capsys.readouterr().err
    data = json.loads(_oracle_file(tiny_dataset, tmp_path / "q.json").read_text())
    data["frames"].append({"scene_id": 7, "im_id": 0, "objects": []})
    (tmp_path / "q.json").write_text(json.dumps(data))
    assert main(["eval", str(tiny_dataset), "--predictions", str(tmp_path / "q.json"), "--split", "train"]) == 2
    assert "1 predicted frames are not complete frames" in capsys.readouterr().err
    # the unchanged file still evaluates
    assert main(["eval", str(tiny_dataset), "--predictions", str(_oracle_file(tiny_dataset, tmp_path / "r.json")),
                 "--split", "train", "--min-visible-px", "0"]) == 0


def test_a_scanned_asset_whose_folder_name_is_not_a_safe_name_is_skipped(tmp_path):
    from testdata import GSO

    from lvs6d.catalogue import build_catalogue, catalogue_problems
    from lvs6d.config import ObjectsConfig
    src = GSO / "Magnifying_Glassassrt" / "meshes" / "model.obj"
    for cat in ("magnifier", "magnifier $(touch x)"):
        d = tmp_path / "meshes" / cat / "glass_1"
        d.mkdir(parents=True)
        shutil.copyfile(src, d / "model.obj")
    cat = build_catalogue(ObjectsConfig.of(catalogue="folder", folder={"dir": str(tmp_path / "meshes")},
                                        cache_dir=str(tmp_path / "cache")))
    assert [k.category for k in cat.keys()] == ["magnifier"]
    problems = [str(p) for p in catalogue_problems(cat)]
    assert any("unsafe category 'magnifier $(touch x)'" in p for p in problems), problems
