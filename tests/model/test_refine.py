"""Stereo depth refinement: the geometry on a synthetic depth map, then real block matching on a
rendered pair moving misplaced ground-truth meshes back onto their objects."""

from __future__ import annotations

import numpy as np
import pytest

from lvs6d.model.infer.detections import PredictedObject
from lvs6d.model.infer.refine import (
    RefineParams,
    build_refiner,
    depth_shift_m,
    focus_range_m,
    measured_depth_m,
    mesh_depth,
    refine_objects,
)

K = np.array([[200.0, 0, 80], [0, 200.0, 60], [0, 0, 1]])


def _plane_vertices(z: float, half: float = 0.08, n: int = 40) -> np.ndarray:
    t = np.linspace(-half, half, n)
    x, y = np.meshgrid(t, t)
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)


def test_mesh_depth_keeps_the_nearest_vertex_per_pixel():
    near, far = _plane_vertices(0.9), _plane_vertices(1.2)
    px, z = mesh_depth(np.concatenate([far, near]), K, (120, 160))
    assert len(px) == len(np.unique(px)) and np.all(z == 0.9)       # the far plane is hidden behind


def test_depth_shift_is_the_median_difference_of_agreeing_pixels():
    measured = np.full((120, 160), 3.0)                               # background far away
    measured[30:90, 40:120] = 1.0                                     # the object's visible surface
    measured[30:40, 40:120] = np.nan                                  # no match there
    verts = _plane_vertices(0.95)
    assert depth_shift_m(measured, verts, K, radius_m=0.1) == pytest.approx(0.05)
    # a mesh over the background alone finds no surface within its radius: no shift
    assert depth_shift_m(np.full((120, 160), 3.0), verts, K, radius_m=0.1) is None
    # too few agreeing pixels
    assert depth_shift_m(measured, verts, K, 0.1, RefineParams(min_pixels=10 ** 6)) is None


def test_focus_range_spans_the_detections_spheres_with_the_margin():
    c, r = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.5]]), np.array([0.1, 0.2])
    p = RefineParams(focus_margin=0.25)
    near, far = focus_range_m(c, r, p)
    assert near == pytest.approx(0.9 * 0.75) and far == pytest.approx(1.7 * 1.25)
    assert focus_range_m(c, r, RefineParams(focus_margin=0)) == (0.25, 3.0)    # off: the whole range
    assert focus_range_m(np.zeros((0, 3)), np.zeros(0), p) == (0.25, 3.0)      # nothing detected
    assert focus_range_m(c * 3, r, p) == (pytest.approx(2.9 * 0.75), 3.0)      # clipped to z_max_m
    assert focus_range_m(np.array([[0.0, 0.0, np.nan]]), np.array([0.1]), p) == (0.25, 3.0)


def test_block_matching_moves_misplaced_meshes_back(tiny_dataset):
    """Ground-truth meshes of a rendered pair pushed 8 % farther along their rays (and scaled
    with it, so their projections are unchanged) come back within a fraction of the push."""
    from lvs6d.dataset.reader import iter_frames, load_dataset_meta
    from lvs6d.eval.ground_truth import ModelPoints, load_ground_truth

    meta = load_dataset_meta(tiny_dataset)
    gt = load_ground_truth(tiny_dataset, "train", min_visible_px=400)
    models = ModelPoints(tiny_dataset, 100, 0)
    ref, rec = next(iter(iter_frames(tiny_dataset, "train")))
    left, right = rec.rgb(ref.im_id, "left"), rec.rgb(ref.im_id, "right")
    Kf = rec.camera(ref.im_id, "left").K
    objs, truth = [], []
    for g in gt.frames[(ref.scene_id, ref.im_id)]:
        if g.ignore:
            continue
        v = models.posed_vertices_m(g)
        k = 1.08
        objs.append(PredictedObject(score=0.9, category=g.category, center_m=g.center_m * k, scale_m=0.1,
                                    R_cam_from_obj=None, latent=np.zeros(4, np.float32), vertices_m=v * k,
                                    faces=np.zeros((1, 3), np.int64)))
        truth.append(g.center_m)
    assert len(objs) >= 2
    out = refine_objects(objs, measured_depth_m(left, right, Kf, meta.baseline_m), Kf)
    # searching only the detections' depths (a third of the disparities here) moves them back as well
    p = RefineParams(focus_margin=0.3)
    near, far = focus_range_m(np.stack([o.center_m for o in objs]), np.array([o.scale_m for o in objs]), p)
    assert p.z_min_m < near < far < p.z_max_m
    focused = refine_objects(objs, measured_depth_m(left, right, Kf, meta.baseline_m, p, (near, far)), Kf)
    assert np.median([np.linalg.norm(o.center_m - t) for o, t in zip(focused, truth)]) < 0.3 * np.median(
        [np.linalg.norm(o.center_m - t) for o, t in zip(objs, truth)])
    before = [np.linalg.norm(o.center_m - t) for o, t in zip(objs, truth)]
    after = [np.linalg.norm(o.center_m - t) for o, t in zip(out, truth)]
    assert np.median(after) < 0.3 * np.median(before)
    # the projection of each centre is unchanged: it moved along its ray
    for o, r in zip(objs, out):
        assert np.allclose(o.center_m[:2] / o.center_m[2], r.center_m[:2] / r.center_m[2])
    assert build_refiner("none")(objs, None, Kf) == objs
    with pytest.raises(ValueError, match="refinement must be"):
        build_refiner("icp")
