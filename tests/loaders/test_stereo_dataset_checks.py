"""StereoSceneDataset refuses careless numbers and images, naming the file: NaN or singular K,
NaN or singular poses, images of another size than camera.json (never silently resized)."""

from __future__ import annotations

import re

import pytest

pytest.importorskip("torch")

from reliability_cases import dataset  # the one-scene 160 x 100 dataset, rendered once
from reliability_cases import edit_json as _edit

from lvs6d.loaders import ItemContents, StereoSceneDataset

NO_POINTS = ItemContents(with_shape_points=False)


@pytest.fixture
def ds(tmp_path):
    return dataset(tmp_path)


def _item(root, **kw):
    return StereoSceneDataset(root, contents=kw.pop("contents", NO_POINTS), min_visible_px=0, **kw)[0]


def test_the_clean_dataset_serves_its_item(ds):
    it = _item(ds, contents=ItemContents(with_shape_points=False, with_masks=True, with_depth=True))
    assert tuple(it["image_left"].shape) == (3, 100, 160) and bool(it["K"].isfinite().all())


@pytest.mark.parametrize("cam_K, why", [
    ([float("nan"), 0, 80, 0, 120, 50, 0, 0, 1], "cam_K holds NaN or inf"),
    ([0.0] * 9, "cam_K focal lengths fx 0, fy 0 must be > 0 (a singular K)"),
])
def test_a_nan_or_singular_K_names_the_file(ds, cam_K, why):
    path = ds / "train" / "000000" / "scene_camera.json"
    _edit(path, lambda d: d["0"].__setitem__("cam_K", cam_K))
    with pytest.raises(ValueError, match=f"^{path}: image 0: {re.escape(why)}$"):
        _item(ds)


@pytest.mark.parametrize("key, value, why", [
    ("center_m", [float("nan"), 0.0, 1.0], "a NaN pose: center_m holds NaN or inf"),
    ("R_cam_from_obj", [float("nan")] + [0.0] * 8, "a NaN pose: R_cam_from_obj holds NaN or inf"),
    ("R_cam_from_obj", [0.0] * 9, "R_cam_from_obj is not a rotation (not orthonormal with determinant 1)"),
    ("scale_m", float("nan"), "scale_m nan must be a finite radius > 0"),
])
def test_a_bad_pose_names_the_file_and_object(ds, key, value, why):
    path = ds / "train" / "000000" / "scene_gt_lvs6d.json"
    _edit(path, lambda d: d["0"][1].__setitem__(key, value))
    with pytest.raises(ValueError, match=rf"^{path}: image 0: object 1 \(obj_id \d+\): {re.escape(why)}$"):
        _item(ds)


def test_camera_json_is_checked_when_the_dataset_is_opened(ds):
    _edit(ds / "camera.json", lambda d: d.__setitem__("fy", 0.0))
    with pytest.raises(ValueError, match=rf"^{ds / 'camera.json'}: K \(fx, fy, cx, cy\) focal lengths"):
        StereoSceneDataset(ds, contents=NO_POINTS)


@pytest.mark.parametrize("rel, contents", [
    ("rgb/000000.png", NO_POINTS),
    ("rgb_right/000000.png", NO_POINTS),
    ("depth/000000.png", ItemContents(with_shape_points=False, with_depth=True)),
    ("mask_visib_right/000000_000000.png", ItemContents(with_shape_points=False, with_masks=True)),
])
def test_an_image_of_another_size_is_refused_not_rescaled(ds, rel, contents):
    import cv2

    path = ds / "train" / "000000" / rel
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(path), cv2.resize(img, (320, 200), interpolation=cv2.INTER_NEAREST))
    with pytest.raises(ValueError, match=f"^{path}: 320 x 200 pixels, but camera.json says 160 x 100$"):
        _item(ds, contents=contents, resize=(50, 80))


def test_a_grey_rgb_is_refused(ds):
    import cv2

    path = ds / "train" / "000000" / "rgb" / "000000.png"
    cv2.imwrite(str(path), cv2.imread(str(path), cv2.IMREAD_GRAYSCALE))
    with pytest.raises(ValueError, match=f"^{path}: expected an 8-bit RGB image, got shape \\(100, 160\\) uint8$"):
        _item(ds)
