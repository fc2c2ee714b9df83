"""The SGBM stereo baseline: depth against the rendered depth, clusters against GT centres."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from lvs6d.baselines.frames import iter_frames
from lvs6d.baselines.sgbm import build_sgbm
from lvs6d.stereo_depth import SgbmParams, disparity_range

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def stereo_640(tmp_path_factory) -> Path:
    """One scene, one 640 x 400 pair."""
    from lvs6d.cli import main
    root = tmp_path_factory.mktemp("sgbm") / "s640"
    assert main(["render", "--config", str(REPO / "scenes" / "small.yaml"), "--out", str(root),
                 "--scenes", "1", "--quiet", "--resolution", "640x400",
                 "--set", "objects.instances_per_category=1", "--set", "scene.frames_per_scene=1"]) == 0
    return root


def _split(root: Path) -> str:
    return next(p.name for p in sorted(root.iterdir()) if p.is_dir() and (p / "000000" / "_DONE").is_file())


def test_disparity_range_covers_depths():
    p = SgbmParams(z_min_m=0.4, z_max_m=3.0)
    d0, n = disparity_range(1437.195, 0.13, p)
    assert n % 16 == 0
    assert d0 <= 1437.195 * 0.13 / 3.0 and d0 + n >= 1437.195 * 0.13 / 0.4


def test_sgbm_depth_agrees_with_rendered_depth(stereo_640):
    fr = next(iter_frames(stereo_640, _split(stereo_640)))
    z = build_sgbm().depth_m(fr)
    g = fr.depth_m()
    valid = np.isfinite(z) & (g > 0)
    assert valid.mean() > 0.3  # measured 0.50 of all pixels
    err_mm = np.abs(z - g)[valid] * 1000.0
    assert np.median(err_mm) < 10.0  # mm; measured 3.1 mm at about 1 m, 640 x 400


def test_clusters_near_visible_objects(stereo_640, tmp_path):
    from lvs6d.cli import main
    out = tmp_path / "sgbm.json"
    assert main(["baseline", str(stereo_640), "--method", "sgbm", "--split", _split(stereo_640),
                 "--out", str(out), "--category-from-gt", "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert doc["method"] == "sgbm+gtcat"
    fr = next(iter_frames(stereo_640, _split(stereo_640)))
    objs = doc["frames"][0]["objects"]
    assert objs and all(0.0 <= o["score"] <= 1.0 for o in objs)
    centres = np.array([o["center_m"] for o in objs])  # (P, 3) metres, left camera
    vis = fr.visible_gt(200)
    hits, cat_ok = 0, 0
    for _, g in vis:
        d = np.linalg.norm(centres - np.asarray(g.center_m), axis=1)
        j = int(np.argmin(d))
        if d[j] < 0.05:  # metres; measured <= 1 cm for all 5 objects of this scene
            hits += 1
            cat_ok += objs[j]["category"] == g.category
    assert hits >= 0.5 * len(vis)
    assert cat_ok == hits
    for o in objs:  # hull meshes in the camera frame, around their box centre
        m = trimesh.load(out.parent / o["mesh_path"], force="mesh", process=False)
        assert np.linalg.norm(np.asarray(m.vertices) - o["center_m"], axis=1).max() <= o["scale_m"] + 1e-6
        R = np.asarray(o["R_cam_from_obj"]).reshape(3, 3)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)


def test_unknown_category_without_gt(stereo_640, tmp_path):
    sgbm = build_sgbm(write_meshes=False)
    fr = next(iter_frames(stereo_640, _split(stereo_640)))
    objs = sgbm.predict(fr, tmp_path, "meshes")
    assert objs and {o.category for o in objs} == {"unknown"} and all(o.mesh_path is None for o in objs)
