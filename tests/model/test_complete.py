"""lvs6d.model.infer.complete: each object gets its own block-matched points (not the table's, not
a neighbour's); an object the pair has no points of keeps what it had; the bundled completion
model turns a sphere's visible cap into a sphere where the points say, from a detection that is
off; the stage is in the pipeline between free_space and naming."""

from __future__ import annotations

import numpy as np
import pytest

from lvs6d.model.infer.boxfit import BoxFitParams, fit_support_plane, plane_points
from lvs6d.model.infer.complete import CompletionParams, complete_objects, object_points
from lvs6d.model.infer.detections import PredictedObject

K = np.array([[400.0, 0.0, 200.0], [0.0, 400.0, 125.0], [0.0, 0.0, 1.0]])
HW = (250, 400)
# a table seen from above and in front (camera frame, OpenCV: y down): normal . p + offset = 0
TABLE_N = np.array([0.0, -0.8, -0.6])
TABLE_OFF = 0.6
SPHERES = [(np.array([-0.06, 0.10, 0.85]), 0.05), (np.array([0.07, 0.07, 0.95]), 0.06)]


def _rays() -> np.ndarray:
    v, u = np.mgrid[0:HW[0], 0:HW[1]]
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(HW)], -1)   # (H, W, 3), z = 1


def _scene() -> np.ndarray:
    """(H, W) depth, metres: the table, with :data:`SPHERES` resting on it."""
    d = _rays()
    depth = -TABLE_OFF / (d @ TABLE_N)
    depth[depth <= 0] = np.nan
    for c, r in SPHERES:
        b = d @ c
        disc = b * b - (d * d).sum(-1) * (c @ c - r * r)
        t = (b - np.sqrt(np.maximum(disc, 0))) / (d * d).sum(-1)
        hit = (disc > 0) & (t > 0) & ~(t > depth)
        depth[hit] = t[hit]
    return depth


def _on_table(c: np.ndarray, r: float) -> np.ndarray:
    """The centre moved along the table's normal so that the sphere touches the table."""
    h = c @ TABLE_N + TABLE_OFF
    return c - (h - r) * TABLE_N


def _obj(c, r) -> PredictedObject:
    return PredictedObject(score=0.9, category="ball", center_m=np.asarray(c, float), scale_m=float(r),
                           R_cam_from_obj=None, latent=np.zeros(8, np.float32), vertices_m=np.zeros((0, 3)),
                           faces=np.zeros((0, 3), np.int64))


SPHERES = [(_on_table(c, r), r) for c, r in SPHERES]


def test_each_object_gets_its_own_points_and_not_the_tables():
    depth = _scene()
    rng = np.random.default_rng(0)
    plane = fit_support_plane(plane_points(depth, K, rng, BoxFitParams()), rng, BoxFitParams())
    assert plane is not None and abs(abs(plane.normal @ TABLE_N) - 1) < 1e-3
    centres = np.stack([c for c, _ in SPHERES])
    radii = np.array([r for _, r in SPHERES])
    pts = object_points(depth, K, centres, radii, CompletionParams(), plane, 0.004)
    for (c, r), p in zip(SPHERES, pts):
        assert len(p) > 500
        assert np.abs(np.linalg.norm(p - c, axis=1) - r).max() < 1e-6     # on its own sphere only
    # without the plane, the table under the spheres comes with them
    no_plane = object_points(depth, K, centres, radii, CompletionParams())
    assert all(len(a) > len(b) for a, b in zip(no_plane, pts))


def test_an_object_without_points_keeps_what_it_had():
    depth = np.full(HW, np.nan)
    o = _obj([0.0, 0.0, 1.0], 0.05)

    class Never:
        margin = 1.3

        def meshes(self, frames):
            raise AssertionError("nothing to complete")

    assert complete_objects([o], depth, K, Never()) == [o]


@pytest.fixture(scope="module")
def completer():
    from lvs6d.model.infer.complete import build_completer
    from lvs6d.model.io.bundled import build_bundled

    return build_completer(build_bundled("shape"))


def test_the_bundled_completer_finds_a_sphere_from_its_visible_cap(completer):
    depth = _scene()
    c, r = SPHERES[0]
    off = _obj(c + np.array([0.012, -0.008, 0.01]), 1.12 * r)       # a detection off by 0.35 radii, 12 % large
    out = complete_objects([off, _obj(*SPHERES[1])], depth, K, completer)
    done = out[0]
    assert len(done.faces) > 100
    assert np.linalg.norm(done.center_m - c) < 0.2 * r
    assert abs(done.scale_m / r - 1.0) < 0.2
    # the mesh is the sphere's: its vertices lie near the true surface
    d = np.abs(np.linalg.norm(done.vertices_m - c, axis=1) - r)
    assert np.median(d) < 0.1 * r
    # the returned sphere is the mesh's own (bounding-box centre, farthest vertex)
    lo, hi = done.vertices_m.min(0), done.vertices_m.max(0)
    assert np.allclose(done.center_m, 0.5 * (lo + hi))
    assert done.scale_m == pytest.approx(np.linalg.norm(done.vertices_m - done.center_m, axis=1).max())


def test_the_stage_sits_between_free_space_and_naming():
    from lvs6d.model.infer.postprocess import build_postprocess
    from lvs6d.model.infer.postprocess_config import STAGES, build_postprocess_config

    assert STAGES.index("free_space") < STAGES.index("complete") < STAGES.index("naming")
    cfg = build_postprocess_config(["postprocess.complete_passes=2", "postprocess.complete_min_points=10"])
    stage = {s.name: s for s in build_postprocess(cfg).stages}["complete"]
    assert stage.params() == {"complete_min_points": 10, "complete_window_radii": 1.1, "complete_max_points": 4096,
                              "complete_passes": 2, "complete_max_radius_change": 1.25, "complete_max_shift_radii": 1.0}


def test_the_box_fit_boxes_completed_objects_by_their_points_and_keeps_their_meshes():
    from dataclasses import replace

    from lvs6d.boxes3d import box_from_points
    from lvs6d.model.infer.boxfit import fit_boxes

    depth = _scene()
    prior = {"ball": np.array([1.0, 1.0, 1.0])}
    c, r = SPHERES[0]
    o = _obj(c, r)
    assert fit_boxes([o], depth, K, prior)[0].size_m is not None          # a detector's object is fitted
    # a completed object whose mesh is a sphere a little too big and 1 cm off where the points are
    u = np.random.default_rng(3).normal(size=(400, 3))
    sphere = u / np.linalg.norm(u, axis=1, keepdims=True)
    verts = c + np.array([0.01, 0.0, 0.0]) + 1.2 * r * sphere
    done = replace(o, completed=True, vertices_m=verts, faces=np.array([[0, 1, 2]]), center_m=c + [0.01, 0, 0],
                   scale_m=1.2 * r)
    got = fit_boxes([done], depth, K, prior)[0]
    np.testing.assert_array_equal(got.vertices_m, verts)                  # the completion's mesh is kept
    # the box is the points': its height from the table up to the sphere's top, about its diameter
    up = -TABLE_N / np.linalg.norm(TABLE_N)
    assert abs(float(np.asarray(got.R_cam_from_box)[:, 2] @ up)) > 0.99  # third axis along the table normal
    assert got.size_m[2] == pytest.approx(2 * r, rel=0.1)
    assert np.linalg.norm(got.center_m - c) < 0.3 * r                     # the box's centre, where the points are
    # the radius: the farthest mesh vertex from that centre
    assert got.scale_m == pytest.approx(float(np.linalg.norm(verts - got.center_m, axis=1).max()))
    assert fit_boxes([done], depth, K, prior, BoxFitParams(completed="mesh"))[0] is done   # left as it is
    mapped = fit_boxes([done], depth, K, prior, BoxFitParams(completed="fit"))[0]          # mapped onto its box
    own = box_from_points(mapped.vertices_m, np.asarray(mapped.R_cam_from_box))
    np.testing.assert_allclose(np.sort(own.size_m), np.sort(mapped.size_m), rtol=1e-6)
    with pytest.raises(ValueError, match="points"):
        BoxFitParams(completed="blob")
