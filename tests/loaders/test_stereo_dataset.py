"""StereoSceneDataset and collate_stereo on a tiny rendered dataset: properties that can fail."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

# after the importorskip on purpose: lvs6d.loaders imports torch
from lvs6d.dataset.bop_io import load_json, load_ply  # noqa: E402
from lvs6d.loaders import ItemContents, StereoSceneDataset, build_stereo_dataset, collate_stereo  # noqa: E402

NO_POINTS = ItemContents(with_shape_points=False)


def scene_json(root: Path, name: str) -> dict:
    return load_json(root / "train" / "000000" / name, keys_to_int=True)


def test_length_is_the_number_of_frames(tiny_dataset):
    gt = scene_json(tiny_dataset, "scene_gt.json")
    ds = StereoSceneDataset(tiny_dataset, min_visible_px=0)
    assert len(ds) == len(gt) == 2
    assert [ds.frame(i).im_id for i in range(len(ds))] == sorted(gt)


def test_item_shapes_and_dtypes(tiny_dataset):
    ds = build_stereo_dataset(tiny_dataset, contents=ItemContents(with_masks=True, with_depth=True),
                              min_visible_px=0, n_shape_points=512)
    it = ds[1]
    H, W = 200, 320
    for view in ("left", "right"):
        img = it[f"image_{view}"]
        assert img.shape == (3, H, W) and img.dtype == torch.float32
        assert 0.0 <= float(img.min()) and float(img.max()) <= 1.0 and float(img.std()) > 0.01
        assert it[f"depth_{view}"].shape == (1, H, W) and it[f"depth_{view}"].dtype == torch.float32
    assert it["K"].shape == (3, 3) and it["K"].dtype == torch.float32
    assert it["baseline_m"].shape == () and float(it["baseline_m"]) == pytest.approx(0.13)
    o = it["objects"]
    N = len(scene_json(tiny_dataset, "scene_gt.json")[1])
    expected = {"gt_id": ((N,), torch.int64), "obj_id": ((N,), torch.int64),
                "category_id": ((N,), torch.int64), "center_m": ((N, 3), torch.float32),
                "scale_m": ((N,), torch.float32), "R_cam_from_obj": ((N, 3, 3), torch.float32),
                "size_m": ((N, 3), torch.float32), "box_left_xyxy": ((N, 4), torch.float32),
                "box_right_xyxy": ((N, 4), torch.float32), "visible_right": ((N,), torch.bool),
                "mask_left": ((N, H, W), torch.bool), "mask_right": ((N, H, W), torch.bool),
                "shape_points": ((N, 512, 3), torch.float32)}
    for k, (shape, dtype) in expected.items():
        assert tuple(o[k].shape) == shape and o[k].dtype == dtype, k
    # Category ids are those of categories.json, by the frame's category names.
    cats = {c["name"]: c["id"] for c in json.loads((tiny_dataset / "categories.json").read_text())}
    names = [e["category"] for e in scene_json(tiny_dataset, "scene_gt_lvs6d.json")[1]]
    assert o["category_id"].tolist() == [cats[n] for n in names]
    # Masks are the PNGs, and each mask's box is the annotated box.
    for n in range(N):
        ys, xs = np.nonzero(o["mask_left"][n].numpy())
        box = o["box_left_xyxy"][n].numpy()
        assert [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1] == pytest.approx(box.tolist())
        assert int(o["mask_left"][n].sum()) == int(o["px_count_visib_left"][n])


@pytest.mark.parametrize("resize", [None, (100, 160), (150, 200), (300, 480)])
def test_projected_centre_lands_in_its_resized_box(tiny_dataset, resize):
    ds = StereoSceneDataset(tiny_dataset, resize=resize, min_visible_px=0, contents=NO_POINTS)
    checked = 0
    for i in range(len(ds)):
        it = ds[i]
        o = it["objects"]
        H, W = it["image_left"].shape[1:]
        for view, shift in (("left", 0.0), ("right", float(it["baseline_m"]))):
            c = o["center_m"].double() - torch.tensor([shift, 0.0, 0.0], dtype=torch.float64)
            uvw = c @ it["K"].double().T                                    # (N, 3)
            uv = (uvw[:, :2] / uvw[:, 2:]).numpy() + 0.5                    # OpenCV centre -> pixel edges
            boxes = o[f"box_{view}_xyxy"].numpy()
            full = (o[f"visib_fract_{view}"].numpy() > 0.999) & (uv[:, 0] > 0) & (uv[:, 0] < W) \
                & (uv[:, 1] > 0) & (uv[:, 1] < H)
            for n in np.flatnonzero(full):
                x0, y0, x1, y1 = boxes[n]
                assert x0 <= uv[n, 0] <= x1 and y0 <= uv[n, 1] <= y1, (view, n, uv[n], boxes[n])
                checked += 1
    assert checked >= 4
    if resize is not None:
        K0 = StereoSceneDataset(tiny_dataset, min_visible_px=0, contents=NO_POINTS)[0]["K"]
        K1 = ds[0]["K"]
        assert float(K1[0, 0]) == pytest.approx(float(K0[0, 0]) * resize[1] / 320, rel=1e-6)
        assert float(K1[1, 2]) == pytest.approx((float(K0[1, 2]) + 0.5) * resize[0] / 200 - 0.5, rel=1e-6)


def _chamfer(a: np.ndarray, b: np.ndarray) -> float:
    from scipy.spatial import cKDTree
    return 0.5 * (cKDTree(b).query(a)[0].mean() + cKDTree(a).query(b)[0].mean())


def test_shape_points_are_the_posed_model_surface(tiny_dataset):
    import trimesh

    ds = StereoSceneDataset(tiny_dataset, min_visible_px=0)
    it = ds[0]
    o = it["objects"]
    gt = scene_json(tiny_dataset, "scene_gt.json")[int(it["im_id"])]
    ratios = []
    for n in range(len(o["obj_id"])):
        pts = o["shape_points"][n].double().numpy()
        scale, centre = float(o["scale_m"][n]), o["center_m"][n].double().numpy()
        assert np.linalg.norm(pts, axis=1).max() <= 1.0 + 1e-4            # still normalised
        mesh = load_ply(tiny_dataset / "models" / f"obj_{int(o['obj_id'][n]):06d}.ply")
        surf_mm, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
        R = np.asarray(gt[n]["cam_R_m2c"]).reshape(3, 3)
        t = np.asarray(gt[n]["cam_t_m2c"])
        posed_m = (surf_mm @ R.T + t) / 1000.0                               # BOP pose, mm -> m
        good = _chamfer(pts * scale + centre, posed_m) / scale
        canon = pts @ o["R_cam_from_obj"][n].double().numpy()                # back to canonical: R^T p
        wrong = _chamfer(canon @ R * scale + centre, posed_m) / scale        # rotated by R^T instead
        assert good < 0.04, (n, good)  # two samplings of one surface: ~0.02
        ratios.append(wrong / good)
    assert max(ratios) > 3.0  # the check can tell a wrong rotation apart


def test_visibility_filter_drops_objects_below_the_threshold(tiny_dataset):
    info = scene_json(tiny_dataset, "scene_gt_info.json")
    counts = np.array([g["px_count_visib"] for im in sorted(info) for g in info[im]])
    threshold = int(np.median(counts))
    ds = StereoSceneDataset(tiny_dataset, min_visible_px=threshold, contents=NO_POINTS)
    kept_total = 0
    for i in range(len(ds)):
        o = ds[i]["objects"]
        im = ds.frame(i).im_id
        want = [n for n, g in enumerate(info[im]) if g["px_count_visib"] >= threshold]
        assert o["gt_id"].tolist() == want
        assert (o["px_count_visib_left"] >= threshold).all()
        kept_total += len(want)
    assert 0 < kept_total < len(counts)  # something kept, something dropped
    assert len(StereoSceneDataset(tiny_dataset, min_visible_px=10**9, contents=NO_POINTS)[0]
               ["objects"]["obj_id"]) == 0


def test_visible_in_both_also_filters_on_the_right_view(tiny_dataset):
    left, right = scene_json(tiny_dataset, "scene_gt_info.json"), scene_json(tiny_dataset, "scene_gt_info_right.json")
    px = {im: [(a["px_count_visib"], b["px_count_visib"]) for a, b in zip(left[im], right[im])] for im in left}
    # A threshold that an object passes on the left and fails on the right.
    threshold = min(r for pairs in px.values() for n_left, r in pairs if n_left > r) + 1
    kw = dict(min_visible_px=threshold, contents=NO_POINTS)
    default, both = StereoSceneDataset(tiny_dataset, **kw), StereoSceneDataset(tiny_dataset, visible_in="both", **kw)
    assert default.visible_in == "left"
    differs = 0
    for i in range(len(both)):
        im = both.frame(i).im_id
        o_left, o_both = default.item_arrays(i)["objects"], both.item_arrays(i)["objects"]
        assert o_left["gt_id"].tolist() == [n for n, (n_left, _) in enumerate(px[im]) if n_left >= threshold]
        assert o_both["gt_id"].tolist() == [n for n, (n_left, r) in enumerate(px[im]) if min(n_left, r) >= threshold]
        assert (o_both["px_count_visib_right"] >= threshold).all()
        differs += len(o_left["gt_id"]) - len(o_both["gt_id"])
    assert differs >= 1
    with pytest.raises(ValueError, match="visible_in"):
        StereoSceneDataset(tiny_dataset, visible_in="right", contents=NO_POINTS)


def _assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_same(a[k], b[k])
    elif isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_same(x, y)
    else:
        assert torch.equal(a, b)


def test_dataloader_workers_give_the_same_batch(tiny_dataset):
    from torch.utils.data import DataLoader

    ds = StereoSceneDataset(tiny_dataset, resize=(100, 160), contents=ItemContents(with_masks=True),
                            n_shape_points=256)
    b0 = next(iter(DataLoader(ds, batch_size=2, num_workers=0, collate_fn=collate_stereo)))
    b2 = next(iter(DataLoader(ds, batch_size=2, num_workers=2, collate_fn=collate_stereo)))
    _assert_same(b0, b2)
    assert b0["image_left"].shape == (2, 3, 100, 160)


def test_collate_keeps_varying_object_counts(tiny_dataset):
    ds = StereoSceneDataset(tiny_dataset, min_visible_px=0, n_shape_points=64)
    a, b = ds[0], ds[1]
    b["objects"] = {k: v[:2] for k, v in b["objects"].items()}
    empty = StereoSceneDataset(tiny_dataset, min_visible_px=10**9, n_shape_points=64)[0]
    batch = collate_stereo([a, b, empty])
    n_a = len(a["objects"]["obj_id"])
    assert batch["n_objects"].tolist() == [n_a, 2, 0]
    assert batch["K"].shape == (3, 3, 3) and batch["baseline_m"].shape == (3,)
    assert [o["shape_points"].shape[0] for o in batch["objects"]] == [n_a, 2, 0]
    assert batch["objects"][2]["box_left_xyxy"].shape == (0, 4)
    _assert_same(batch["objects"][0], a["objects"])


def test_missing_shapes_say_which_file_and_which_command(tiny_dataset, tmp_path):
    bare = tmp_path / "no_shapes"
    bare.mkdir()
    for entry in tiny_dataset.iterdir():
        if entry.name != "shapes":
            os.symlink(entry, bare / entry.name)
    with pytest.raises(FileNotFoundError, match=r"shapes.*lvs6d shapes.*with_shape_points=False"):
        StereoSceneDataset(bare)
    assert len(StereoSceneDataset(bare, contents=NO_POINTS)) == 2


@pytest.mark.slow
def test_import_is_light_and_missing_torch_names_the_extra(tiny_dataset, monkeypatch):
    import subprocess
    import sys

    code = ("import sys, lvs6d.loaders, lvs6d.export, lvs6d.commands.export; "
            "assert 'torch' not in sys.modules and 'pycocotools' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch now raises ImportError
    with pytest.raises(ImportError, match=r"lvs6d\[model\]"):
        StereoSceneDataset(tiny_dataset)


# -- stereo ground truth (output.stereo_gt) and camera effects (effects.enabled) -------------

STEREO = ItemContents(with_depth=True, with_stereo_gt=True, with_shape_points=False)


@pytest.fixture(scope="module")
def stereo_dataset(tmp_path_factory) -> Path:
    """The tiny dataset's preset rendered with disparity / occlusion and camera effects."""
    from lvs6d.cli import main

    root = tmp_path_factory.mktemp("stereo_gt") / "ds"
    assert main(["render", "--config", str(Path(__file__).resolve().parents[2] / "scenes" / "small.yaml"),
                 "--out", str(root), "--scenes", "1", "--quiet", "--set", "objects.instances_per_category=1",
                 "--set", "output.stereo_gt=true", "--set", "effects.enabled=true"]) == 0
    return root


def _nearest_indices(dst: int, src: int) -> tuple[np.ndarray, np.ndarray]:
    """The source pixel(s) whose centre is nearest each destination pixel centre under a
    centre-to-centre resize: two index arrays, different only where two centres tie."""
    c = (np.arange(dst) + 0.5) * src / dst               # destination centre, source pixel edges
    return np.minimum(np.floor(c).astype(int), src - 1), np.maximum(np.ceil(c).astype(int) - 1, 0)


def _resized_from(src: np.ndarray, dst: np.ndarray) -> bool:
    """Whether every pixel of ``dst`` is the value of one of its nearest ``src`` pixels."""
    rows, cols = _nearest_indices(dst.shape[0], src.shape[0]), _nearest_indices(dst.shape[1], src.shape[1])
    ok = np.zeros(dst.shape, bool)
    for r in rows:
        for c in cols:
            ok |= np.isclose(dst, src[np.ix_(r, c)], rtol=1e-6, atol=0) if dst.dtype != bool \
                else dst == src[np.ix_(r, c)]
    return bool(ok.all())


@pytest.mark.parametrize("resize", [None, (100, 160), (150, 200)])
def test_disparity_is_fx_times_baseline_over_depth_at_the_item_size(stereo_dataset, resize):
    ds = StereoSceneDataset(stereo_dataset, resize=resize, min_visible_px=0, contents=STEREO)
    native = StereoSceneDataset(stereo_dataset, min_visible_px=0, contents=STEREO)
    info = json.loads((stereo_dataset / "dataset_info.json").read_text())
    scale, depth_scale = float(info["disparity_scale"]), float(info["depth_scale"])
    H, W = resize or (200, 320)
    sx = W / 320
    for i in range(len(ds)):
        it, it0 = ds[i], native[i]
        fx_b = float(it["K"][0, 0]) * float(it["baseline_m"])
        for view in ("left", "right"):
            d, o = it[f"disparity_{view}"], it[f"occlusion_{view}"]
            assert d.shape == (1, H, W) and d.dtype == torch.float32
            assert o.shape == (1, H, W) and o.dtype == torch.bool
            d, o = d[0].double().numpy(), o[0].numpy()
            z = it[f"depth_{view}"][0].double().numpy()
            has = z > 0
            assert 0.2 < has.mean() and (d[~has] == 0).all() and not o[~has].any()
            expect = fx_b / z[has]
            # the PNG quanta: half a disparity step (scaled with the width), half a depth step
            tol = sx * 0.5 / scale + expect * (0.5e-3 * depth_scale) / z[has] + 1e-4
            assert (np.abs(d[has] - expect) <= tol).all(), np.abs(d[has] - expect).max()
            # Nearest neighbour on pixel centres, and the values scale with the width only.
            assert _resized_from(it0[f"disparity_{view}"][0].double().numpy() * sx, d)
            assert _resized_from(it0[f"occlusion_{view}"][0].numpy(), o)
            if resize is not None and H / 200 != sx:  # the check can tell width from height scaling
                assert not _resized_from(it0[f"disparity_{view}"][0].double().numpy() * (H / 200), d)


def test_occlusion_agrees_with_a_left_right_check(stereo_dataset):
    ds = StereoSceneDataset(stereo_dataset, min_visible_px=0, contents=STEREO)
    occluded_total = 0
    for i in range(len(ds)):
        it = ds[i]
        disp = {v: it[f"disparity_{v}"][0].double().numpy() for v in ("left", "right")}
        for view, other, sign in (("left", "right", -1.0), ("right", "left", 1.0)):
            d, occ = disp[view], it[f"occlusion_{view}"][0].numpy()
            w = d.shape[1]
            x = np.arange(w)[None, :] + sign * d                     # match in the other view
            outside = (x < -0.5) | (x > w - 0.5)
            xi = np.clip(np.rint(x), 0, w - 1).astype(int)
            hidden = outside | (np.take_along_axis(disp[other], xi, axis=1) > d + 1.0)
            has = d > 0
            assert (occ == hidden)[has].mean() > 0.97, view
            assert occ[has & outside].mean() > 0.99                  # off the other image: occluded
            occluded_total += int(occ.sum())
            assert occ[has].mean() < 0.5                             # most of the surface is seen
    assert occluded_total > 0


def test_camera_effects_are_the_stored_records_and_collate_as_a_list(stereo_dataset):
    ds = StereoSceneDataset(stereo_dataset, resize=(100, 160), min_visible_px=0,
                            contents=ItemContents(with_stereo_gt=True, with_camera_effects=True,
                                                  with_shape_points=False))
    stored = json.loads((stereo_dataset / "train" / "000000" / "scene_camera_effects.json").read_text())
    items = [ds[i] for i in range(len(ds))]
    for it in items:
        assert it["camera_effects"] == stored[str(int(it["im_id"]))]
    assert items[0]["camera_effects"] != items[1]["camera_effects"]  # sampled per pair
    batch = collate_stereo(items)
    assert batch["camera_effects"] == [it["camera_effects"] for it in items]
    assert batch["disparity_left"].shape == (2, 1, 100, 160) and batch["occlusion_right"].dtype == torch.bool
    assert "camera_effects" not in StereoSceneDataset(stereo_dataset, contents=STEREO)[0]


def test_asking_for_stereo_gt_that_is_not_there_names_the_file_and_option(tiny_dataset):
    with pytest.raises(FileNotFoundError,
                       match=r"dataset_info\.json.*output\.stereo_gt=true.*with_stereo_gt=False"):
        StereoSceneDataset(tiny_dataset, contents=ItemContents(with_stereo_gt=True, with_shape_points=False))
    with pytest.raises(FileNotFoundError, match=r"scene_camera_effects\.json.*effects\.enabled=true"):
        StereoSceneDataset(tiny_dataset,
                           contents=ItemContents(with_camera_effects=True, with_shape_points=False))
    with pytest.raises(TypeError, match="ItemContents"):
        StereoSceneDataset(tiny_dataset, contents={"with_depth": True})
    assert "disparity_left" not in StereoSceneDataset(tiny_dataset, contents=NO_POINTS)[0]
