"""The COCO export is readable by pycocotools and its masks are the dataset's PNGs."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("pycocotools")
from export_cli import run_export
from pycocotools.coco import COCO

from lvs6d.dataset.bop_io import load_json, load_png


@pytest.fixture(scope="module")
def coco_dir(tiny_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("coco")
    assert run_export([str(tiny_dataset), "--format", "coco", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("view", ["left", "right"])
def test_pycocotools_reads_it_and_masks_equal_the_pngs(tiny_dataset, coco_dir, view):
    sfx = "" if view == "left" else "_right"
    coco = COCO(str(coco_dir / f"coco_train_{view}.json"))
    info = load_json(tiny_dataset / "train" / "000000" / f"scene_gt_info{sfx}.json", keys_to_int=True)
    lv = load_json(tiny_dataset / "train" / "000000" / "scene_gt_lvs6d.json", keys_to_int=True)
    cats = {c["name"]: c["id"] for c in json.loads((tiny_dataset / "categories.json").read_text())}
    assert sorted(coco.getCatIds()) == sorted(cats.values())
    img_ids = sorted(coco.getImgIds())
    assert len(img_ids) == len(info)
    n_checked = 0
    for img_id in img_ids:
        img = coco.loadImgs(img_id)[0]
        assert (tiny_dataset / img["file_name"]).is_file()           # relative to the dataset
        assert img["file_name"].startswith(f"train/000000/rgb{sfx}/")
        im_id = img["im_id"]
        anns = coco.loadAnns(coco.getAnnIds(imgIds=img_id))
        visible = [n for n, g in enumerate(info[im_id]) if g["px_count_visib"] > 0]
        assert [a["gt_id"] for a in anns] == visible
        for a in anns:
            n = a["gt_id"]
            png = load_png(tiny_dataset / "train" / "000000" / f"mask_visib{sfx}"
                           / f"{im_id:06d}_{n:06d}.png") > 0
            m = coco.annToMask(a)
            assert m.shape == (img["height"], img["width"]) and m.dtype == np.uint8
            assert np.array_equal(m.astype(bool), png)
            assert isinstance(a["segmentation"]["counts"], str)
            assert a["area"] == int(png.sum()) == info[im_id][n]["px_count_visib"]
            x, y, w, h = info[im_id][n]["bbox_visib"]                       # BOP: w = x_max - x_min
            assert a["bbox"] == [x, y, w + 1, h + 1]
            assert a["iscrowd"] == 0
            assert a["category_id"] == cats[lv[im_id][n]["category"]]
            assert a["id"] in coco.getAnnIds(catIds=[a["category_id"]])
            n_checked += 1
    assert n_checked >= 5


def test_left_and_right_share_image_ids(coco_dir):
    left = json.loads((coco_dir / "coco_train_left.json").read_text())
    right = json.loads((coco_dir / "coco_train_right.json").read_text())
    def pairs(d):
        return [(i["id"], i["scene_id"], i["im_id"]) for i in d["images"]]

    assert pairs(left) == pairs(right)
    assert min(i["id"] for i in left["images"]) == 1


def test_min_visible_px_filters_per_view(tiny_dataset, tmp_path):
    from lvs6d.export.coco import build_coco

    info = load_json(tiny_dataset / "train" / "000000" / "scene_gt_info.json", keys_to_int=True)
    threshold = int(np.median([g["px_count_visib"] for im in info.values() for g in im]))
    left = build_coco(tiny_dataset, min_visible_px=threshold)["left"]
    want = sum(g["px_count_visib"] >= threshold for im in info.values() for g in im)
    assert len(left["annotations"]) == want
    with pytest.raises(ValueError):
        build_coco(tiny_dataset, min_visible_px=0)


def test_wired_into_the_cli(tiny_dataset, tmp_path):
    from lvs6d import cli

    assert "export" in cli.COMMANDS
    assert cli.main(["export", str(tiny_dataset), "--format", "coco", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "coco_train_left.json").is_file()
    assert cli.main(["export", str(tiny_dataset), "--format", "coco", "--split", "nope",
                     "--out", str(tmp_path)]) == 2   # a clear error, not a traceback


def test_missing_pycocotools_says_what_to_install(tiny_dataset, tmp_path, monkeypatch):
    import sys

    from export_cli import run_export as run

    monkeypatch.setitem(sys.modules, "pycocotools.mask", None)
    from lvs6d.export.rle import mask_utils
    with pytest.raises(ImportError, match="pip install pycocotools"):
        mask_utils()
    assert run([str(tiny_dataset), "--format", "coco", "--out", str(tmp_path)]) == 2
