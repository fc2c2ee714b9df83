"""The UniPR export: layout, fields, units (cm), quaternion convention, pairing of views, and
what UniPR's converter makes of it (``unipr_converter.py``, a transcription of its arithmetic)."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

pytest.importorskip("pycocotools")
from export_cli import run_export
from pycocotools.coco import COCO
from unipr_converter import NoPairError, convert_split

from lvs6d.dataset.bop_io import load_json, load_png


@pytest.fixture(scope="module")
def unipr_dir(tiny_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("unipr")
    assert run_export([str(tiny_dataset), "--format", "unipr", "--out", str(out), "--voxels"]) == 0
    return out


def R_from_wxyz(q) -> np.ndarray:
    """Hamilton unit quaternion (w, x, y, z) -> rotation, as pyquaternion's rotation_matrix."""
    w, x, y, z = np.asarray(q, np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def load_dict_npz(path, key):
    with np.load(path, allow_pickle=True) as z:   # as UniPR's converter reads it
        return z[key].item()


def test_layout(unipr_dir):
    for view in ("left", "right"):
        assert (unipr_dir / "lvs6d_train" / f"s3d_data_{view}" / "coco_annotations.json").is_file()
    for name in ("category_info.json", "lvs6d_scale.npz", "lvs6d_pc_center.npz"):
        assert (unipr_dir / name).is_file()


def test_images_cameras_and_units(tiny_dataset, unipr_dir):
    sdir = tiny_dataset / "train" / "000000"
    for view, sfx in (("left", ""), ("right", "_right")):
        vdir = unipr_dir / "lvs6d_train" / f"s3d_data_{view}"
        coco = COCO(str(vdir / "coco_annotations.json"))
        cams = load_json(sdir / f"scene_camera{sfx}.json", keys_to_int=True)
        assert sorted(coco.imgs) == list(range(len(cams)))            # ids 0..N-1, as indexed
        for img in coco.imgs.values():
            cam = cams[img["im_id"]]
            assert img["cam_K"] == pytest.approx(cam["cam_K"])
            assert img["cam_R_w2c"] == pytest.approx(cam["cam_R_w2c"])
            # mm -> cm; the right one with the converter's y shift added back (next test).
            shift = [0.0, 13.0, 0.0] if view == "right" else [0.0, 0.0, 0.0]
            assert img["cam_t_w2c"] == pytest.approx(np.asarray(cam["cam_t_w2c"]) / 10.0 + shift)
            assert img["interocular_distance"] == pytest.approx(13.0)                    # 0.13 m
            assert "date_captured" in img
            src = sdir / f"rgb{sfx}" / f"{img['im_id']:06d}.png"
            dst = vdir / img["file_name"]
            assert os.path.samefile(src, dst)                          # default: hard link


def load_docs(split_dir):
    return [json.loads((split_dir / f"s3d_data_{v}" / "coco_annotations.json").read_text())
            for v in ("left", "right")]


def test_after_the_converter_the_right_camera_is_at_plus_baseline_along_left_x(tiny_dataset, unipr_dir):
    sdir = tiny_dataset / "train" / "000000"
    cams = {v: load_json(sdir / f"scene_camera{s}.json", keys_to_int=True)
            for v, s in (("left", ""), ("right", "_right"))}
    left_doc, right_doc = load_docs(unipr_dir / "lvs6d_train")
    converted = convert_split(left_doc, right_doc)
    assert len(converted) == len(left_doc["images"]) == 2
    for c in converted:
        im_id = left_doc["images"][c.image_id]["im_id"]
        # The converter's cameras are the dataset's (BOP cam_t_w2c, mm -> cm) ...
        assert c.cam_t_w2c_left_cm == pytest.approx(np.asarray(cams["left"][im_id]["cam_t_w2c"]) / 10.0)
        assert c.cam_t_w2c_right_cm == pytest.approx(np.asarray(cams["right"][im_id]["cam_t_w2c"]) / 10.0)
        # ... so the right camera centre C = -R^T t sits at +baseline along the left camera's x.
        centre = {v: -getattr(c, f"cam_R_w2c_{v}").T @ getattr(c, f"cam_t_w2c_{v}_cm") for v in ("left", "right")}
        # to the written precision (docs/format.md: rotations 9 decimals, translations 1e-6 mm):
        # a ~100 cm centre through a rotation rounded to 1e-9 moves by ~1e-7 cm
        assert c.cam_R_w2c_left @ (centre["right"] - centre["left"]) == pytest.approx([13.0, 0.0, 0.0], abs=1e-6)
        assert c.cam_t_w2c_right_cm - c.cam_t_w2c_left_cm == pytest.approx([-13.0, 0.0, 0.0], abs=1e-6)
        assert c.interocular_cm == pytest.approx(13.0)


def frame_max_pair_px(tiny_dataset) -> dict[int, int]:
    """im_id -> the most visible pixels any object has in both views (min of the two)."""
    sdir = tiny_dataset / "train" / "000000"
    info = [load_json(sdir / f"scene_gt_info{s}.json", keys_to_int=True) for s in ("", "_right")]
    return {im: max(min(a["px_count_visib"], b["px_count_visib"]) for a, b in zip(info[0][im], info[1][im]))
            for im in info[0]}


def test_frames_without_an_object_in_both_views_are_left_out(tiny_dataset, tmp_path, capsys):
    best = frame_max_pair_px(tiny_dataset)
    threshold = min(best.values()) + 1          # the frame with the least visible pair has none
    assert threshold <= max(best.values())      # and another frame keeps one
    want = sorted(im for im, px in best.items() if px >= threshold)
    out = tmp_path / "u"
    assert run_export([str(tiny_dataset), "--format", "unipr", "--out", str(out), "--copy",
                       "--min-visible-px", str(threshold)]) == 0
    printed = capsys.readouterr().out
    n_out = len(best) - len(want)
    assert f"{n_out} of {len(best)} stereo pairs left out" in printed and f"({n_out} left out)" in printed
    left_doc, right_doc = load_docs(out / "lvs6d_train")
    for doc in (left_doc, right_doc):
        assert [im["id"] for im in doc["images"]] == list(range(len(want)))      # still 0 .. N-1
        assert [im["im_id"] for im in doc["images"]] == want
    converted = convert_split(left_doc, right_doc)                              # no NoPairError
    assert len(converted) == len(want) and all(c.paired_names for c in converted)
    # Written with no annotation (as the export did before), such a pair stops the converter.
    with_empty = [{**d, "images": d["images"] + [{**d["images"][0], "id": len(want)}]} for d in (left_doc, right_doc)]
    with pytest.raises(NoPairError):
        convert_split(*with_empty)


def test_report_counts_the_frames_left_out(tiny_dataset, tmp_path):
    from lvs6d.export.unipr import export_unipr

    best = frame_max_pair_px(tiny_dataset)
    rep = export_unipr(tiny_dataset, tmp_path / "all", link="copy")
    assert rep.n_frames_left_out == 0 and rep.n_images == len(best)
    rep = export_unipr(tiny_dataset, tmp_path / "none", link="copy", min_visible_px=max(best.values()) + 1)
    assert rep.n_frames_left_out == len(best) and rep.n_images == 0
    assert rep.n_annotations == {"left": 0, "right": 0}


def test_the_converter_keeps_what_stereo_dataset_keeps_with_visible_in_both(tiny_dataset, unipr_dir):
    pytest.importorskip("torch")
    from lvs6d.loaders import ItemContents, StereoSceneDataset

    left_doc, right_doc = load_docs(unipr_dir / "lvs6d_train")
    converted = convert_split(left_doc, right_doc)
    ds = StereoSceneDataset(tiny_dataset, min_visible_px=200, visible_in="both",
                            contents=ItemContents(with_shape_points=False))
    by_frame = {(ds.frame(i).scene_id, ds.frame(i).im_id): ds.item_arrays(i)["objects"] for i in range(len(ds))}
    anns = {a["id"]: a for a in left_doc["annotations"]}
    n_kept = 0
    for c in converted:
        img = left_doc["images"][c.image_id]
        o = by_frame[(img["scene_id"], img["im_id"])]
        assert [anns[i]["gt_id"] for i in c.kept_ann_ids] == o["gt_id"].tolist()
        assert c.centers_cm == pytest.approx(o["center_m"] * 100.0)
        n_kept += len(c.kept_ann_ids)
    assert n_kept >= 3


def test_annotations_fields_units_and_quaternions(tiny_dataset, unipr_dir):
    sdir = tiny_dataset / "train" / "000000"
    lv = load_json(sdir / "scene_gt_lvs6d.json", keys_to_int=True)
    cats = {c["name"]: c["id"] for c in json.loads((tiny_dataset / "categories.json").read_text())}
    docs = {v: json.loads((unipr_dir / f"lvs6d_train/s3d_data_{v}/coco_annotations.json").read_text())
            for v in ("left", "right")}
    by_img = {v: {} for v in docs}
    for v, d in docs.items():
        for a in d["annotations"]:
            by_img[v].setdefault(a["image_id"], []).append(a)
    n_checked = 0
    for img in docs["left"]["images"]:
        left, right = by_img["left"].get(img["id"], []), by_img["right"].get(img["id"], [])
        # Same objects, same order, same ids in both views (the converter pairs by position).
        assert [a["id"] for a in left] == [a["id"] for a in right]
        assert [a["object_name"] for a in left] == [a["object_name"] for a in right]
        for a, b in zip(left, right):
            e = lv[img["im_id"]][a["gt_id"]]
            assert a["category_id"] == cats[e["category"]]
            assert a["center"] == pytest.approx(np.asarray(e["center_m"]) * 100.0)      # cm, left cam
            assert np.asarray(a["center"]) - np.asarray(b["center"]) == pytest.approx([13.0, 0, 0])
            assert a["dimensions"] == pytest.approx(np.asarray(e["size_m"]) * 100.0)    # cm
            R = np.asarray(e["R_cam_from_obj"]).reshape(3, 3)
            for q in (a["orientation"], b["orientation"]):
                assert len(q) == 4 and q[0] >= 0
                assert R_from_wxyz(q) == pytest.approx(R, abs=1e-9)
            png = load_png(sdir / "mask_visib" / f"{img['im_id']:06d}_{a['gt_id']:06d}.png") > 0
            assert a["area"] == int(png.sum())
            n_checked += 1
    assert n_checked >= 5


def test_names_scales_and_categories_as_the_converter_reads_them(tiny_dataset, unipr_dir):
    objects = load_json(tiny_dataset / "objects.json", keys_to_int=True)
    scales = load_dict_npz(unipr_dir / "lvs6d_scale.npz", "scales")
    centers = load_dict_npz(unipr_dir / "lvs6d_pc_center.npz", "pc_centers")
    info = json.loads((unipr_dir / "category_info.json").read_text())
    name_to_idx = {v["category_name"]: int(k) for k, v in info.items()}
    assert set(scales) == set(centers) and len(scales) == len(objects)
    for v in ("left", "right"):
        d = json.loads((unipr_dir / f"lvs6d_train/s3d_data_{v}/coco_annotations.json").read_text())
        for a in d["annotations"]:
            name = a["object_name"]
            # The converter: letters/underscores up to the first digit, minus the separator.
            category = re.findall(r"^([a-zA-Z_]+)(?=\d)", name)[0][:-1]
            assert name_to_idx[category] == a["category_id"]
            o = objects[a["obj_id"]]
            assert o["category"] == category
            assert scales[name] == pytest.approx(o["sphere_radius_mm"] / 1000.0)     # metres
            assert scales[name] * 100 == pytest.approx(a["sphere_radius_cm"])
            assert np.allclose(centers[name], 0.0)  # converter's centre: center + pc_center * 100
    voxel = unipr_dir / "voxels" / f"voxel_{d['annotations'][0]['object_name']}.npz"
    with np.load(voxel) as z:
        assert z["vol_points"].shape[1] == 3 and len(z["vol_label"]) == len(z["vol_points"])


@pytest.mark.parametrize("flag, check", [("--copy", lambda s, d: not os.path.samefile(s, d)),
                                         ("--symlink", lambda s, d: os.path.islink(d) and os.path.samefile(s, d))])
def test_copy_and_symlink_modes(tiny_dataset, tmp_path, flag, check):
    out = tmp_path / "u"
    assert run_export([str(tiny_dataset), "--format", "unipr", "--out", str(out), flag]) == 0
    d = json.loads((out / "lvs6d_train/s3d_data_right/coco_annotations.json").read_text())
    img = d["images"][0]
    src = tiny_dataset / "train" / "000000" / "rgb_right" / f"{img['im_id']:06d}.png"
    dst = out / "lvs6d_train" / "s3d_data_right" / img["file_name"]
    assert check(src, dst)
    assert dst.read_bytes() == src.read_bytes()


def test_objects_are_exported_when_visible_in_both_views(tiny_dataset, tmp_path):
    from lvs6d.export.unipr import export_unipr

    sdir = tiny_dataset / "train" / "000000"
    info = {v: load_json(sdir / f"scene_gt_info{s}.json", keys_to_int=True) for v, s in (("left", ""), ("right", "_right"))}
    counts = [min(a["px_count_visib"], b["px_count_visib"])
              for im in info["left"] for a, b in zip(info["left"][im], info["right"][im])]
    threshold = int(np.median(counts))
    rep = export_unipr(tiny_dataset, tmp_path / "u", min_visible_px=threshold, link="copy")
    want = sum(c >= threshold for c in counts)
    assert rep.n_annotations == {"left": want, "right": want} and 0 < want < len(counts)
    d = json.loads((tmp_path / "u/lvs6d_train/s3d_data_left/coco_annotations.json").read_text())
    for a in d["annotations"]:
        im_id = d["images"][a["image_id"]]["im_id"]
        assert min(info[v][im_id][a["gt_id"]]["px_count_visib"] for v in info) >= threshold
