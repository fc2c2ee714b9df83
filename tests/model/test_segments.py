"""Stereo segments (lvs6d.model.infer.segments) on ray-cast depth maps of boxes on a table: a
detection off its object takes the object's own box, a duplicate does not, touching objects are
shared by the detectors' centres, an uncovered object becomes a new detection, and the later stages leave a
segmented object alone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import trimesh

from lvs6d.model.infer.boxfit import BoxFitParams, fit_boxes
from lvs6d.model.infer.detections import UNNAMED, PredictedObject
from lvs6d.model.infer.segments import SegmentParams, build_segmenter, segment_objects

W, H = 320, 240
K = np.array([[400.0, 0.0, 160.0], [0.0, 400.0, 120.0], [0.0, 0.0, 1.0]])


def _rotation_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


# The table 1.0 m ahead of a camera looking down at it 50 degrees: table frame (z up) -> camera.
R_CAM_FROM_TABLE = _rotation_x(np.radians(130))
TABLE_ORIGIN = np.array([0.0, 0.05, 1.0])


def _to_cam(points_table: np.ndarray) -> np.ndarray:
    return np.asarray(points_table, float) @ R_CAM_FROM_TABLE.T + TABLE_ORIGIN


def _box_on_table(centre_xy, size, yaw=0.0) -> trimesh.Trimesh:
    """A box standing on the table, camera frame, metres."""
    m = trimesh.creation.box(extents=size)
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:3, :3] = R_CAM_FROM_TABLE @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, 3] = _to_cam(np.array([[centre_xy[0], centre_xy[1], size[2] / 2]]))[0]
    m.apply_transform(T)
    return m


def _depth(boxes: list[trimesh.Trimesh], table: bool = True) -> np.ndarray:
    """(H, W) ray-cast depth (z, metres) of the boxes and a 1.2 m square table; NaN where nothing is hit."""
    parts = list(boxes)
    if table:
        top = trimesh.creation.box(extents=[1.2, 1.2, 0.02])
        T = np.eye(4)
        T[:3, :3] = R_CAM_FROM_TABLE
        T[:3, 3] = _to_cam(np.array([[0.0, 0.0, -0.01]]))[0]
        top.apply_transform(T)
        parts.append(top)
    scene = trimesh.util.concatenate(parts)
    v, u = np.mgrid[0:H, 0:W]
    dirs = np.stack([(u.ravel() - K[0, 2]) / K[0, 0], (v.ravel() - K[1, 2]) / K[1, 1], np.ones(u.size)], axis=1)
    locs, ray, _ = trimesh.ray.ray_triangle.RayMeshIntersector(scene).intersects_location(
        np.zeros_like(dirs), dirs, multiple_hits=False)
    z = np.full(H * W, np.nan)
    z[ray] = locs[:, 2]
    return z.reshape(H, W)


def _object(centre_m, radius_m, score=0.9) -> PredictedObject:
    """A detector's object: a sphere-ish mesh of the given centre and radius, camera frame."""
    ico = trimesh.creation.icosphere(subdivisions=1, radius=radius_m)
    return PredictedObject(score=score, category="box", center_m=np.asarray(centre_m, float), scale_m=float(radius_m),
                           R_cam_from_obj=None, latent=np.ones(4, np.float32),
                           vertices_m=np.asarray(ico.vertices) + centre_m, faces=np.asarray(ico.faces, np.int64))


def _true_centre(size, xy=(0.0, 0.0)):
    return _to_cam(np.array([[xy[0], xy[1], size[2] / 2]]))[0]


SIZE = np.array([0.12, 0.08, 0.10])            # metres
RADIUS = 0.5 * float(np.linalg.norm(SIZE))


@pytest.fixture(scope="module")
def one_box_depth():
    return _depth([_box_on_table((0.0, 0.0), SIZE, yaw=0.4)])


def test_a_detection_off_its_object_takes_the_objects_box(one_box_depth):
    truth = _true_centre(SIZE)
    off = truth + np.array([0.02, -0.015, 0.02])                # 3.2 cm off
    obj = _object(off, 0.8 * RADIUS)
    (seg,) = segment_objects([obj], one_box_depth, K)
    assert seg.segmented and not seg.completed
    assert np.linalg.norm(seg.center_m - truth) < 0.006     # metres: the visible box's centre
    assert sorted(seg.size_m) == pytest.approx(sorted(SIZE), abs=0.012)
    # the box's third axis is the table normal, its mesh rests on the table
    assert abs(float(seg.R_cam_from_box[:, 2] @ R_CAM_FROM_TABLE[:, 2])) > 0.999
    heights = (seg.vertices_m - TABLE_ORIGIN) @ R_CAM_FROM_TABLE[:, 2]
    assert heights.min() == pytest.approx(0.0, abs=0.004) and heights.max() == pytest.approx(SIZE[2], abs=0.004)
    assert seg.scale_m == pytest.approx(float(np.linalg.norm(seg.vertices_m - seg.center_m, axis=1).max()))
    assert seg.score == obj.score and seg.category == obj.category


def test_a_duplicate_keeps_its_own_box(one_box_depth):
    truth = _true_centre(SIZE)
    best, dup = _object(truth + 0.01, RADIUS, 0.9), _object(truth - 0.01, 1.1 * RADIUS, 0.5)
    a, b = segment_objects([best, dup], one_box_depth, K)
    assert a.segmented and not b.segmented
    np.testing.assert_array_equal(b.center_m, dup.center_m)


def test_touching_objects_share_their_component_by_the_detectors_centres():
    size = np.array([0.08, 0.08, 0.10])
    depth = _depth([_box_on_table((-0.04, 0.0), size), _box_on_table((0.04, 0.0), size)])   # faces touching
    r = 0.5 * float(np.linalg.norm(size))
    # the detector's centres a centimetre off each object's, both the same way across the gap
    off = np.array([0.0, 0.01, 0.01])
    objs = [_object(_true_centre(size, (-0.04, 0.0)) + off, r), _object(_true_centre(size, (0.04, 0.0)) + off, r, 0.8)]
    out = segment_objects(objs, depth, K)
    assert all(o.segmented for o in out)
    for o, xy in zip(out, [(-0.04, 0.0), (0.04, 0.0)]):
        assert np.linalg.norm(o.center_m - _true_centre(size, xy)) < 0.008
        assert o.scale_m < 0.8 * np.sqrt(2) * 0.08 * 2        # one box's hull, not both
    # not split: the one component is two objects' and neither detection's, so both are left alone
    kept = segment_objects(objs, depth, K, SegmentParams(split_shared=False))
    assert not any(o.segmented for o in kept)
    for o, before in zip(kept, objs):
        np.testing.assert_array_equal(o.center_m, before.center_m)


def test_apart_objects_are_each_segmented():
    size = np.array([0.08, 0.08, 0.10])
    depth = _depth([_box_on_table((-0.1, 0.0), size), _box_on_table((0.1, 0.0), size)])
    r = 0.5 * float(np.linalg.norm(size))
    out = segment_objects([_object(_true_centre(size, (-0.1, 0.0)) + 0.01, r),
                           _object(_true_centre(size, (0.1, 0.0)) - 0.01, r, 0.8)], depth, K)
    assert all(o.segmented for o in out)
    for o, xy in zip(out, [(-0.1, 0.0), (0.1, 0.0)]):
        assert np.linalg.norm(o.center_m - _true_centre(size, xy)) < 0.006


def test_an_uncovered_object_becomes_a_new_detection_only_when_asked():
    size = np.array([0.08, 0.08, 0.10])
    depth = _depth([_box_on_table((-0.1, 0.0), size), _box_on_table((0.12, 0.05), size)])
    r = 0.5 * float(np.linalg.norm(size))
    known = _object(_true_centre(size, (-0.1, 0.0)), r)
    assert len(segment_objects([known], depth, K)) == 1          # new_score 0: nothing added
    out = segment_objects([known], depth, K, SegmentParams(new_score=0.5))
    assert len(out) == 2
    new = out[1]
    assert new.segmented and new.category == UNNAMED and 0.0 < new.score < 0.5
    assert np.linalg.norm(new.center_m - _true_centre(size, (0.12, 0.05))) < 0.006
    assert new.latent.shape == known.latent.shape and not new.latent.any()
    assert [o.score for o in out] == sorted((o.score for o in out), reverse=True)


def test_without_a_table_nothing_changes():
    depth = _depth([_box_on_table((0.0, 0.0), SIZE)], table=False)
    obj = _object(_true_centre(SIZE) + 0.01, RADIUS)
    (out,) = segment_objects([obj], depth, K)
    assert out is obj
    assert segment_objects([], depth, K) == []


def test_a_component_too_unlike_the_detection_is_not_taken(one_box_depth):
    obj = _object(_true_centre(SIZE), 4.0 * RADIUS)     # the component's radius a quarter of it
    (out,) = segment_objects([obj], one_box_depth, K)
    assert not out.segmented


def test_the_box_fit_leaves_a_segmented_object_alone(one_box_depth):
    (seg,) = build_segmenter()([_object(_true_centre(SIZE), RADIUS)], one_box_depth, K)
    assert seg.segmented
    prior = {"box": np.array([1.2, 0.9, 0.6])}
    (fitted,) = fit_boxes([seg], one_box_depth, K, prior, BoxFitParams())
    assert fitted is seg
    (plain,) = fit_boxes([replace(seg, segmented=False)], one_box_depth, K, prior, BoxFitParams())
    assert not np.array_equal(plain.size_m, seg.size_m)      # the fit would have changed it


def test_the_stage_is_switched_by_its_mode(one_box_depth):
    from lvs6d.model.infer.detections import Detections, StereoPair
    from lvs6d.model.infer.naming import CategoryNamer
    from lvs6d.model.infer.postprocess import PostprocessContext, build_postprocess
    from lvs6d.model.infer.postprocess_config import STAGES, PostprocessConfig

    rgb = np.zeros((H, W, 3), np.uint8)
    obj = _object(_true_centre(SIZE) + 0.01, RADIUS)
    runs = {}
    for mode in ("auto", "off"):
        cfg = replace(PostprocessConfig(**{s: "off" for s in STAGES}), segments=mode)
        ctx = PostprocessContext(pair=StereoPair(rgb, rgb, K, 0.13), vae=None, model_cfg=None,
                                 namer=CategoryNamer({}))
        ctx.depth_m = one_box_depth                 # the pair's block matching, given
        runs[mode] = list(build_postprocess(cfg)(Detections((obj,)), ctx))
    assert runs["auto"][0].segmented and np.linalg.norm(runs["auto"][0].center_m - _true_centre(SIZE)) < 0.006
    assert runs["off"][0] is obj


def test_a_component_far_off_the_detection_is_not_taken(one_box_depth):
    off = np.array([0.3 * RADIUS, 0.0, 0.0])
    obj = _object(_true_centre(SIZE) + off, RADIUS)
    (near,) = segment_objects([obj], one_box_depth, K)
    assert near.segmented and np.linalg.norm(near.center_m - obj.center_m) > 0.2 * RADIUS
    (kept,) = segment_objects([obj], one_box_depth, K, SegmentParams(max_shift_radii=0.2))
    assert not kept.segmented
