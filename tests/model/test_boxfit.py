"""Support-plane box fitting: the plane, one box on synthetic stereo points, the mesh mapped onto
its box, the category prior from a dataset and from an untrusted checkpoint, then block matching on a
rendered pair giving blob-shaped predictions the boxes of their objects."""

from __future__ import annotations

import numpy as np
import pytest

from lvs6d.boxes3d import Box3D, box_from_points, build_box
from lvs6d.eval.boxes import iou_3d
from lvs6d.model.infer.boxfit import (
    BoxFitParams,
    SupportPlane,
    build_box_fitter,
    extent_prior_of,
    fit_box,
    fit_boxes,
    fit_support_plane,
    mesh_onto_box,
    plane_supports,
)
from lvs6d.model.infer.detections import PredictedObject
from lvs6d.model.nets.classifier import check_extent_prior


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    S = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * S + (1 - np.cos(angle)) * S @ S


# A table 1.2 m ahead of a camera looking down at it 40 degrees (OpenCV axes: the world's up is
# -y and towards the camera): its axes in the camera frame.
R_CAM_FROM_TABLE = _rotation([1, 0, 0], np.radians(130))   # table z (up) -> camera
TABLE_NORMAL = R_CAM_FROM_TABLE[:, 2]
TABLE_POINT = np.array([0.0, 0.1, 1.2])


def _table_points(rng, n=4000, noise_m=0.002):
    xy = rng.uniform(-0.5, 0.5, (n, 2))
    p = TABLE_POINT + xy @ R_CAM_FROM_TABLE[:, :2].T
    return p + rng.normal(0, noise_m, (n, 3))


def _box_points(rng, centre_table, size, yaw, n=3000, noise_m=0.001):
    """Points on the five faces (no bottom) of a box standing on the table (table frame -> camera)."""
    R = R_CAM_FROM_TABLE @ _rotation([0, 0, 1], yaw)
    u = rng.uniform(-0.5, 0.5, (n, 3)) * size
    face = rng.integers(0, 5, n)           # 0..3: the sides, 4: the top
    for k in range(4):
        axis, sign = k // 2, 1 if k % 2 else -1
        u[face == k, axis] = sign * size[axis] / 2
    u[face == 4, 2] = size[2] / 2
    c = TABLE_POINT + R_CAM_FROM_TABLE @ (np.asarray(centre_table, float) + [0, 0, size[2] / 2])
    return c + u @ R.T + rng.normal(0, noise_m, (n, 3)), c, R


def test_support_plane_is_found_under_objects_and_outliers():
    rng = np.random.default_rng(0)
    box_pts, _, _ = _box_points(rng, [0.05, 0.0, 0.0], np.array([0.3, 0.2, 0.15]), 0.4)
    far = rng.uniform([-1, -1, 2], [1, 1, 3], (1500, 3))                   # a background wall
    plane = fit_support_plane(np.concatenate([_table_points(rng), box_pts, far]), np.random.default_rng(1))
    assert np.degrees(np.arccos(abs(plane.normal @ TABLE_NORMAL))) < 0.5
    assert plane.offset_m > 0 and plane.height_m(np.zeros((1, 3)))[0] > 0     # the camera is above it
    assert abs(plane.height_m(TABLE_POINT[None])[0]) < 0.003
    # the same points and seed: the same plane
    again = fit_support_plane(np.concatenate([_table_points(np.random.default_rng(0))]), np.random.default_rng(1))
    twice = fit_support_plane(np.concatenate([_table_points(np.random.default_rng(0))]), np.random.default_rng(1))
    assert np.array_equal(again.normal, twice.normal)
    assert fit_support_plane(np.zeros((2, 3)), np.random.default_rng(0)) is None


def test_a_face_turned_to_the_camera_is_passed_over_for_the_table():
    """A laptop's screen: more points than the table, on a plane whose normal points down the image."""
    rng = np.random.default_rng(2)
    R_screen = _rotation([1, 0, 0], np.radians(-140))        # its normal (0, 0.64, -0.77): down the image
    screen = np.array([0.0, -0.05, 1.0]) + rng.uniform(-0.3, 0.3, (6000, 2)) @ R_screen[:, :2].T
    plane = fit_support_plane(np.concatenate([_table_points(rng), screen]), np.random.default_rng(0))
    assert np.degrees(np.arccos(abs(plane.normal @ TABLE_NORMAL))) < 0.5
    # with nothing but the screen there is no support plane
    assert fit_support_plane(screen, np.random.default_rng(0)) is None


def test_plane_supports_objects_above_it_only():
    plane = SupportPlane(normal=TABLE_NORMAL, offset_m=float(-TABLE_NORMAL @ TABLE_POINT), n_inliers=100)
    above = TABLE_POINT + 0.05 * TABLE_NORMAL
    assert plane_supports(plane, np.stack([above, above]), np.array([0.05, 0.05]))
    behind = TABLE_POINT - 0.05 * TABLE_NORMAL    # a depth error puts a centre a little behind the table
    assert plane_supports(plane, np.stack([behind, above]), np.array([0.05, 0.05]))
    deep = TABLE_POINT - 0.5 * TABLE_NORMAL       # half a metre under it: a wall's objects, not the table's
    assert not plane_supports(plane, np.stack([deep, deep]), np.array([0.05, 0.05]))
    floating = TABLE_POINT + 1.0 * TABLE_NORMAL      # a metre up: not standing on this plane
    assert not plane_supports(plane, floating[None], np.array([0.05]))


@pytest.mark.parametrize("size, yaw", [((0.45, 0.14, 0.03), 0.5), ((0.3, 0.2, 0.02), 1.1), ((0.1, 0.06, 0.2), 0.2)])
def test_fit_box_recovers_a_box_standing_on_the_table(size, yaw):
    """A keyboard, a tray, an upright carton: the predicted sphere 1.5 cm off and 10 % large; the
    box comes back oriented, sized and resting on the plane."""
    rng = np.random.default_rng(3)
    size = np.array(size)
    pts, c_true, R_true = _box_points(rng, [0.0, 0.0, 0.0], size, yaw)
    plane = fit_support_plane(np.concatenate([_table_points(rng), pts]), np.random.default_rng(0))
    radius = 1.1 * np.linalg.norm(size) / 2
    prior = np.sort(size)[::-1] / (np.linalg.norm(size) / 2)
    c_pred = c_true + np.array([0.01, -0.008, 0.009])
    box = fit_box(np.concatenate([_table_points(rng), pts]), plane, c_pred, radius, prior)
    truth = build_box(c_true, size, R_true)
    fitted = build_box(box.center_m, box.size_m, box.R_cam_from_box)
    blob = build_box(c_pred, np.full(3, 2 * radius / np.sqrt(3)))        # what a round mesh gives
    assert iou_3d(fitted, truth) > max(0.5, iou_3d(blob, truth) + 0.15)
    assert np.degrees(np.arccos(abs(box.R_cam_from_box[:, 2] @ TABLE_NORMAL))) < 1.0     # third axis up
    assert abs(plane.height_m(box.center_m[None])[0] - box.size_m[2] / 2) < 1e-9           # resting on it
    assert np.isclose(np.linalg.det(box.R_cam_from_box), 1.0)
    # without points near the sphere there is nothing to fit
    assert fit_box(_table_points(rng), plane, c_pred, radius, prior) is None


def test_fit_box_leaves_an_object_on_another_object_where_it_is():
    rng = np.random.default_rng(4)
    size = np.array([0.1, 0.1, 0.1])
    pts, c_true, _ = _box_points(rng, [0.0, 0.0, 0.3], size, 0.0)     # 30 cm above the table
    plane = fit_support_plane(np.concatenate([_table_points(rng), pts]), np.random.default_rng(0))
    box = fit_box(pts, plane, c_true, 0.087, np.sort(size)[::-1] / 0.0866, BoxFitParams(max_lift_radii=1.0))
    assert np.allclose(box.center_m, c_true)


def test_mesh_onto_box_gives_the_mesh_that_box():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05).vertices + [0.1, 0.0, 1.0]
    R = _rotation([0.3, 1.0, 0.2], 0.7)
    box = Box3D(center_m=np.array([0.12, 0.01, 1.02]), R_cam_from_box=R, size_m=np.array([0.3, 0.1, 0.02]))
    v = mesh_onto_box(sphere, box)
    own = box_from_points(v, R)
    assert np.allclose(own.size_m, box.size_m, atol=1e-9) and np.allclose(own.center_m, box.center_m, atol=1e-9)


def test_extent_prior_of_a_dataset(tiny_dataset):
    from lvs6d.dataset.files import load_objects

    prior = extent_prior_of(tiny_dataset, "train")
    objects = load_objects(tiny_dataset)
    assert set(prior) == {o.category for o in objects.values() if o.split == "train"}
    for cat, e in prior.items():
        assert list(e) == sorted(e, reverse=True) and 0 < e[-1] and e[0] <= 2.0 + 1e-9
        one = [o for o in objects.values() if o.category == cat and o.split == "train"]
        if len(one) == 1:   # one instance: its own sorted extents over its radius
            assert np.allclose(e, np.sort(one[0].size_mm)[::-1] / one[0].sphere_radius_mm)
    assert check_extent_prior({c: list(e) for c, e in prior.items()}, "x").keys() == prior.keys()


@pytest.mark.parametrize("bad, words", [
    ([1, 2, 3], "mapping"),
    ({"plate": [0.2, 2.0, 2.0]}, "largest first"),
    ({"plate": [2.0, 2.0]}, "three numbers"),
    ({"plate": [2.0, 1.0, float("nan")]}, "three numbers"),
    ({"plate": [5.0, 1.0, 0.5]}, "three numbers"),
    ({"plate": [2.0, 1.0, -0.1]}, "three numbers"),
    ({"plate": [2.0, True, 0.5]}, "three numbers"),
    ({3: [2.0, 1.0, 0.5]}, "extent_prior"),
])
def test_check_extent_prior_refuses_bad_entries(bad, words):
    with pytest.raises(ValueError, match=words) as e:
        check_extent_prior(bad, "ckpt.pt: extra")
    assert "ckpt.pt" in str(e.value)


def test_build_box_fitter():
    objs = [object()]
    assert build_box_fitter("none")(objs, None, None, {}) == objs
    with pytest.raises(ValueError, match="box fit must be one of"):
        build_box_fitter("icp")


def test_block_matching_gives_blobs_the_boxes_of_their_objects(tiny_dataset):
    """Round meshes of the right radius, 1 cm off, at each object of a rendered pair: on the pair's
    block-matched depth the fitted boxes overlap the true boxes better than the blobs' boxes."""
    import trimesh

    from lvs6d.dataset.reader import iter_frames, load_dataset_meta
    from lvs6d.eval.ground_truth import load_ground_truth
    from lvs6d.model.infer.refine import measured_depth_m

    meta = load_dataset_meta(tiny_dataset)
    gt = load_ground_truth(tiny_dataset, "train", min_visible_px=400)
    prior = {c: np.asarray(e) for c, e in extent_prior_of(tiny_dataset, "train").items()}
    before, after = [], []
    for ref, rec in iter_frames(tiny_dataset, "train"):
        K = rec.camera(ref.im_id, "left").K
        depth = measured_depth_m(rec.rgb(ref.im_id, "left"), rec.rgb(ref.im_id, "right"), K, meta.baseline_m)
        gts = [g for g in gt.frames[(ref.scene_id, ref.im_id)] if not g.ignore]
        ball = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        objs = [PredictedObject(score=0.9, category=g.category, center_m=g.center_m + [0.01, 0, 0],
                                scale_m=float(g.scale_m), R_cam_from_obj=None, latent=np.zeros(4, np.float32),
                                vertices_m=g.center_m + [0.01, 0, 0] + g.scale_m * ball.vertices,
                                faces=np.asarray(ball.faces)) for g in gts]
        out = fit_boxes(objs, depth, K, prior)
        assert [o.category for o in out] == [o.category for o in objs]
        for g, o, f in zip(gts, objs, out):
            truth = build_box(g.center_m, g.size_m, g.R_cam_from_obj)
            before.append(iou_3d(box_from_points(o.vertices_m), truth))
            if f.R_cam_from_box is None:      # not fitted: unchanged
                assert f is o
                after.append(before[-1])
                continue
            after.append(iou_3d(build_box(f.center_m, f.size_m, f.R_cam_from_box), truth))
            # the mesh was mapped onto the box it reports
            assert np.allclose(box_from_points(f.vertices_m, f.R_cam_from_box).size_m, f.size_m, atol=1e-6)
    assert len(before) >= 3
    assert np.mean(after) > np.mean(before) + 0.05


def test_a_fitted_box_is_what_the_predictions_file_says(tmp_path):
    """The box the eval scores is the fitted one (size_m, R_cam_from_box), not the mesh's."""
    import trimesh

    from lvs6d.dataset.predictions import PredFrame, Predictions, load_predictions, save_predictions
    from lvs6d.eval.reconstruction import prediction_box, prediction_points_m
    from lvs6d.model.infer.outputs import frame_objects

    ball = trimesh.creation.icosphere(subdivisions=1, radius=0.05)
    R = _rotation([0, 0, 1], 0.3)
    o = PredictedObject(score=0.8, category="plate", center_m=np.array([0.0, 0.0, 1.0]), scale_m=0.1,
                        R_cam_from_obj=None, latent=np.zeros(4, np.float32), vertices_m=ball.vertices + [0, 0, 1.0],
                        faces=np.asarray(ball.faces), R_cam_from_box=R, size_m=np.array([0.2, 0.19, 0.02]))
    recs = frame_objects(tmp_path, [o], 0, 0)
    save_predictions(tmp_path / "p.json", Predictions(method="m", dataset="d", split="test",
                                                      frames=(PredFrame(scene_id=0, im_id=0, objects=tuple(recs)),)))
    back = load_predictions(tmp_path / "p.json").frames[0].objects[0]
    box = prediction_box(back, prediction_points_m(back, tmp_path, 100, 0))
    assert np.allclose(box.size_m, [0.2, 0.19, 0.02]) and np.allclose(box.R_cam_from_box, R)
    # moved and scaled (the stereo refinement), the box goes with the mesh
    moved = o.moved_to(np.array([0.0, 0.0, 1.1]), 0.11)
    assert np.allclose(moved.size_m, 1.1 * o.size_m)
