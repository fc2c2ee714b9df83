"""A render of the real GSO models over the real HDRI validates; the HDRI is the background;
textured models render textured and are written to models/ in mm."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from testdata import GSO, HDRI

from lvs6d.cli import main
from lvs6d.dataset.bop_io import load_depth, load_png

pytestmark = [
    pytest.mark.skipif(importlib.util.find_spec("pyrender") is None, reason="pyrender is not installed"),
]


def _render(out: Path, cache: Path, env_args: list[str]) -> int:
    return main(["render", "--out", str(out), "--scenes", "1", "--frames-per-scene", "2",
                 "--renderer", "pyrender", "--resolution", "160x100", "--quiet",
                 "--set", "objects.catalogue=gso", "--set", f"objects.gso.dir={GSO}",
                 "--set", f"objects.cache_dir={cache}", "--set", "scene.objects_min=5",
                 "--set", "scene.objects_max=6", "--set", "splits.unseen_fraction=0",
                 "--set", "camera.distance_m=[0.45,0.6]", *env_args])


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    base = tmp_path_factory.mktemp("gso_render")
    hdris = base / "hdris"
    hdris.mkdir()
    shutil.copy(HDRI, hdris / HDRI.name)
    (hdris / "corrupt.hdr").write_bytes(HDRI.read_bytes()[:200000])         # truncated copy
    hdr_args = ["--set", "render.environment=hdri", "--set", f"render.hdri_dir={hdris}",
                "--set", "splits.hdri_test_fraction=0"]
    assert _render(base / "hdri", base / "cache", hdr_args) == 0
    assert _render(base / "proc", base / "cache", []) == 0
    return base


def test_gso_render_over_an_hdri_validates(renders):
    assert main(["validate", str(renders / "hdri")]) == 0
    objects = json.loads((renders / "hdri" / "objects.json").read_text())
    assert len(objects) == 6 and {o["source"] for o in objects.values()} == {"gso"}
    for o in objects.values():
        assert 10 < max(o["size_mm"]) < 500 and o["source_path"].endswith("model.obj")


def test_models_are_written_in_mm_centred(renders):
    import trimesh
    objects = json.loads((renders / "hdri" / "objects.json").read_text())
    for obj_id, o in objects.items():
        m = trimesh.load(renders / "hdri" / "models" / f"obj_{int(obj_id):06d}.ply", process=False)
        assert np.allclose(m.extents, o["size_mm"], rtol=1e-4)
        assert np.allclose(m.bounds.mean(axis=0), 0.0, atol=1e-3)


def _frame(root: Path, im: int = 0):
    d = root / "train" / "000000"
    info = json.loads((root / "camera.json").read_text())
    return load_png(d / "rgb" / f"{im:06d}.png"), load_depth(d / "depth" / f"{im:06d}.png", info["depth_scale"]), d


def test_the_hdri_is_the_background_and_the_corrupt_one_is_skipped(renders):
    from lvs6d.render.environment import background_srgb_uint8
    from lvs6d.scene.data import Environment, Intrinsics
    scene_info = json.loads((renders / "hdri" / "train" / "000000" / "scene_info.json").read_text())
    env = scene_info["environment"]
    assert env["kind"] == "hdri" and env["hdri_path"].endswith(HDRI.name)
    rgb, depth, d = _frame(renders / "hdri")
    cam = json.loads((d / "scene_camera.json").read_text())["0"]
    K = np.array(cam["cam_K"]).reshape(3, 3)
    R_w2c = np.array(cam["cam_R_w2c"]).reshape(3, 3)
    t_w2c = np.array(cam["cam_t_w2c"]) / 1000.0
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R_w2c.T, -R_w2c.T @ t_w2c
    intr = Intrinsics(160, 100, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    bg = background_srgb_uint8(Environment.from_dict(env), T, intr)
    empty = depth == 0
    assert empty.sum() > 50                                         # some background in view
    diff = np.abs(rgb[empty].astype(int) - bg[empty].astype(int))
    assert np.median(diff) <= 1                                     # the pixels are the map's
    rgb_p, depth_p, _ = _frame(renders / "proc")
    both = empty & (depth_p == 0)
    if both.sum() > 50:                                             # and not the procedural sky
        assert np.abs(rgb[both].astype(int) - rgb_p[both].astype(int)).mean() > 5


def test_textured_objects_render_with_their_texture_colours(renders):
    # The red scissors: somewhere in the renders a pixel of its visible mask is clearly red.
    objects = json.loads((renders / "hdri" / "objects.json").read_text())
    red_id = next(int(k) for k, o in objects.items() if o["category"] == "scissors")
    d = renders / "hdri" / "train" / "000000"
    gt = json.loads((d / "scene_gt.json").read_text())
    reds = []
    for im, recs in gt.items():
        rgb = load_png(d / "rgb" / f"{int(im):06d}.png").astype(int)
        for gt_id, r in enumerate(recs):
            if r["obj_id"] == red_id:
                mask = load_png(d / "mask_visib" / f"{int(im):06d}_{gt_id:06d}.png") > 0
                if mask.sum() > 5:
                    px = rgb[mask]
                    reds.append(np.mean((px[:, 0] > px[:, 1] + 40) & (px[:, 0] > px[:, 2] + 40)))
    if not reds:
        pytest.skip("the scissors were not drawn visibly in this scene")
    assert max(reds) > 0.2


def test_textured_models_carry_their_texture_as_vertex_colours(renders):
    # The PLY of a textured scan holds the texture sampled at its vertices: not one flat colour.
    import trimesh
    objects = json.loads((renders / "hdri" / "objects.json").read_text())
    spreads = []
    for obj_id in objects:
        m = trimesh.load(renders / "hdri" / "models" / f"obj_{int(obj_id):06d}.ply", process=False)
        vc = np.asarray(m.visual.vertex_colors)[:, :3].astype(float)
        assert len(vc) == len(m.vertices)
        spreads.append(vc.std(axis=0).max())
    assert sum(s > 5.0 for s in spreads) >= len(spreads) - 1, spreads  # one model has no texture
