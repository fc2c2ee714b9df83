"""Stable poses never hang: trimesh's analysis redraws a centre of mass that fails its inside test
for ever (sigma 0), so a hull whose own hull has an inward sliver face must not reach it."""

import signal

import numpy as np
import pytest
import trimesh

from lvs6d.config import build_config
from lvs6d.scene import placement


def test_inside_test_is_strict():
    cube = trimesh.creation.box((0.1, 0.1, 0.1))
    assert placement.com_strictly_inside(cube, np.zeros(3))
    assert not placement.com_strictly_inside(cube, np.array([0.2, 0.0, 0.0]))
    assert not placement.com_strictly_inside(cube, np.array([0.05 + 1e-7, 0.0, 0.0]))   # just outside a face


def test_a_centre_that_fails_both_ways_gets_the_upright_pose(monkeypatch):
    monkeypatch.setattr(placement, "com_strictly_inside", lambda mesh, com: False)
    poses = placement._compute_stable_poses(trimesh.creation.box((0.1, 0.06, 0.03)))
    assert len(poses.transforms) == 1 and poses.probabilities.tolist() == [1.0]
    np.testing.assert_allclose(poses.transforms[0][:3, :3], np.eye(3))
    assert poses.transforms[0][2, 3] == pytest.approx(0.015, abs=1e-6)            # resting on z = 0


def _alarm(signum, frame):
    raise TimeoutError("stable poses did not return within 60 s")


def test_the_cheese_wedge_that_hung_render_gets_its_poses(monkeypatch):
    # procedural/cheese_wedge/0029 of catalogue seed 1 (40 per category): its hull's hull had an
    # inward sliver face, and `lvs6d render` waited on it for ever
    from lvs6d.catalogue import build_catalogue

    monkeypatch.setenv("LVS6D_CACHE_DIR", "off")
    cfg = build_config(None, {"objects": {"catalogue_seed": 1, "instances_per_category": 40,
                                          "categories": ["cheese_wedge"]}})
    cat = build_catalogue(cfg.objects)
    key = next(k for k in cat.keys() if str(k).endswith("cheese_wedge/0029"))
    mesh = cat.load(key).mesh
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        poses = placement._compute_stable_poses(mesh)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert len(poses.transforms) > 1                     # a wedge rests on its faces, not only upright
    assert poses.probabilities.sum() == pytest.approx(1.0)
    hull = mesh.convex_hull
    for T in poses.transforms:
        z = (hull.vertices @ T[:3, :3].T + T[:3, 3])[:, 2]
        assert abs(z.min()) < 1e-4                       # each pose stands on the table
