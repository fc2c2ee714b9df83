"""The Blender (Cycles) backend on tiny images: Cycles' own depth and object-index passes
against the geometric ground truth, the environment behind the surfaces, exposure against
pyrender, textures of a real scan, HDRI orientation, seeds, the worker's restarts and crashes.

Skipped when bpy (the ``blender`` extra) is not installed; nothing here imports bpy (the
backend runs it in a worker subprocess).
"""

from __future__ import annotations

import importlib.util
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from testdata import HDRI
from testdata import SCREWDRIVER as GSO_MODEL

from lvs6d.render.color import srgb_to_linear
from lvs6d.scene.data import Environment, Intrinsics, Light, Table

from .conftest import T_at, asset, assets_of, grey_environment, make_scene, up_camera

pytestmark = [pytest.mark.slow,   # Cycles renders in a worker process
              pytest.mark.skipif(importlib.util.find_spec("bpy") is None,
                                 reason="bpy is not installed (pip install 'lvs6d[blender]')")]

W, H = 96, 60


def _renderer(**kw):
    from lvs6d.render.blender_backend import BlenderRenderer
    from lvs6d.render.blender_payload import CyclesSettings
    settings = {"samples": 4, "adaptive_threshold": 0.0, "denoise": False, "threads": 2, "filter_px": 0.01}
    settings.update(kw.pop("settings", {}))
    return BlenderRenderer(settings=CyclesSettings(**settings), **kw)


@pytest.fixture(scope="module")
def blender():
    """Pixel-centre sampling (filter 0.01 px), 4 samples, no denoising: one worker for the module."""
    r = _renderer()
    yield r
    r.close()


def look_at(eye, target) -> np.ndarray:
    """(4, 4) T_world_from_cam of an OpenCV camera at ``eye`` looking at ``target``, image
    rows running downwards in the world."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, eye
    return T


def table_scene(intr: Intrinsics):
    """A box, a sphere and a turned box on a wood table, seen from above at an angle."""
    R = trimesh.transformations.rotation_matrix(0.6, [0, 0, 1])[:3, :3]
    objs = [(1, asset(trimesh.creation.box((0.2, 0.15, 0.1)), "box"), T_at(0.0, 0.0, 0.05)),
            (2, asset(trimesh.creation.icosphere(3, 0.08), "ball", (40, 200, 30)), T_at(0.15, 0.1, 0.08)),
            (3, asset(trimesh.creation.box((0.08, 0.05, 0.12)), "post", (30, 60, 220)), T_at(-0.14, 0.12, 0.06, R))]
    table = Table((0.8, 0.6), 0.03, (0.6, 0.5, 0.4), "wood", 0.6, 0.02, 0.5, 20.0)
    env = Environment("procedural", (0.5, 0.6, 0.9), (0.9, 0.9, 0.85), (0.3, 0.25, 0.2),
                      sun_direction=(0.3, -0.4, 0.866), sun_rgb=(1.0, 0.95, 0.9))
    lights = (Light("directional", (1.0, 0.95, 0.9), 3.0, direction=(-0.3, 0.4, -0.866)),
              Light("point", (1.0, 0.9, 0.8), 5.0, position_m=(0.5, 0.5, 1.2)))
    T_cam = look_at([0.5, -0.4, 0.6], [0.05, 0.03, 0.03])
    return make_scene(objs, T_cam, table=table, environment=env, lights=lights, intr=intr), objs


def gt_labels(gt) -> np.ndarray:
    """(H, W) int: n + 1 where object n is visible, -1 the table, 0 nothing (the index pass's)."""
    lab = np.where(gt.depth_m > 0, -1, 0)
    for n, m in enumerate(gt.visible_masks):
        lab[m] = n + 1
    return lab


@pytest.mark.parametrize("view", ["left", "right"])
def test_depth_and_index_passes_agree_with_the_ground_truth(blender, gt_pass, view):
    # Principal point off the pixel grid: a half-pixel error in the lens shift moves every edge.
    intr = Intrinsics(W, H, 86.0, 86.0, 44.7, 32.7)
    scene, objs = table_scene(intr)
    T = scene.frames[0].T_world_from_cam(scene.rig, view)
    res = blender.render_passes(scene, assets_of(objs), T, intr)
    gt = gt_pass.view(scene, assets_of(objs), T, intr)
    lab = gt_labels(gt)
    assert set(np.unique(lab)) == {-1, 0, 1, 2, 3}          # every label is in view
    agree = res.object_index == lab
    assert agree.mean() >= 0.999, f"{(~agree).sum()} pixels disagree"   # measured: all agree
    both = agree & (lab != 0)
    err_mm = np.abs(res.depth_m - gt.depth_m)[both] * 1e3
    # Cycles traces float32 rays through the pixel centre: measured max 0.002 mm.
    assert np.percentile(err_mm, 99) < 0.01 and err_mm.max() < 0.1
    assert res.rgb.shape == (H, W, 3) and res.rgb.dtype == np.uint8
    assert res.rgb.std() > 10                                 # not blank


def test_the_default_pixel_filter_keeps_the_passes_at_pixel_centres(gt_pass):
    # Cycles' Blackman-Harris filter (1.5 px) anti-aliases the colour; its depth and index
    # passes still come from samples at the pixel centre's neighbourhood.
    intr = Intrinsics(W, H, 86.0, 86.0, 44.7, 32.7)
    scene, objs = table_scene(intr)
    T = scene.frames[0].T_world_from_left
    with _renderer(settings={"filter_px": 1.5}) as r:
        res = r.render_passes(scene, assets_of(objs), T, intr)
    gt = gt_pass.view(scene, assets_of(objs), T, intr)
    lab = gt_labels(gt)
    agree = res.object_index == lab
    assert agree.mean() >= 0.99                                # measured: all agree
    err_mm = np.abs(res.depth_m - gt.depth_m)[agree & (lab != 0)] * 1e3
    assert np.median(err_mm) < 0.05 and err_mm.max() < 1.0     # measured 0.005 / 0.064 mm


def test_non_square_pixels_silhouette_agrees(blender, gt_pass):
    # fy != fx goes through Blender's pixel aspect ratio (Blender 5.0.1 writes no multilayer
    # EXR then, so the check is the colour layer's coverage).
    intr = Intrinsics(W, H, 90.0, 90.0 * 1.13, 47.2, 28.6)
    objs = [(1, asset(trimesh.creation.icosphere(2, 0.05), "ball"), up_camera() @ T_at(-0.06, 0.01, 0.5)),
            (2, asset(trimesh.creation.box((0.07, 0.05, 0.04)), "box"), up_camera() @ T_at(0.07, -0.03, 0.6))]
    scene = make_scene(objs, up_camera(), intr=intr)
    res = blender.render_passes(scene, assets_of(objs), up_camera(), intr)
    assert res.depth_m is None and res.alpha is not None
    gt = gt_pass.view(scene, assets_of(objs), up_camera(), intr)
    silhouette = gt.depth_m > 0
    assert silhouette.sum() > 300
    assert ((res.alpha > 0.5) == silhouette).mean() >= 0.999


def test_background_is_the_environment_and_exposure_matches_pyrender(blender, gt_pass, gl_platform):
    from lvs6d.render.environment import background_srgb_uint8
    from lvs6d.render.pyrender_backend import PyrenderRenderer
    intr = Intrinsics(W, H, 86.0, 86.0, 44.7, 32.7)
    # A convex white box in a uniform world plus a sun: diffuse shading is albedo * (L +
    # E cos / pi) in both backends (Cycles' lamps are calibrated to pyrender's units; pyrender's
    # ambient is the world's mean radiance, which only a uniform world makes exact).
    env = Environment("procedural", (0.5, 0.45, 0.4), (0.5, 0.45, 0.4), (0.5, 0.45, 0.4),
                      sun_direction=(0.0, 0.0, -1.0), sun_rgb=(0.0, 0.0, 0.0))
    sun = Light("directional", (1.0, 1.0, 1.0), 2.0, direction=(0.3, -0.2, 1.0))
    objs = [(1, asset(trimesh.creation.box((0.1, 0.08, 0.06)), "box", (200, 200, 200), roughness=1.0),
             up_camera() @ T_at(0.0, 0.0, 0.5, trimesh.transformations.rotation_matrix(0.5, [1, 1, 0])[:3, :3]))]
    scene = make_scene(objs, up_camera(), intr=intr, environment=env, lights=(sun,))
    res = blender.render_passes(scene, assets_of(objs), up_camera(), intr)
    gt = gt_pass.view(scene, assets_of(objs), up_camera(), intr)
    with PyrenderRenderer(gl=gl_platform) as pr:
        ref = pr.render_view(scene, assets_of(objs), up_camera(), intr)
    obj = gt.visible_masks[0]
    inner = obj & np.roll(obj, 1, 0) & np.roll(obj, -1, 0) & np.roll(obj, 1, 1) & np.roll(obj, -1, 1)
    sky = (gt.depth_m == 0) & (res.alpha == 0)
    # The camera sees lvs6d's own background where nothing is drawn (a gradient with a sun
    # disc in the view: the sky of table_scene, seen from the camera of that scene).
    scene_t, objs_t = table_scene(intr)
    T_t = scene_t.frames[0].T_world_from_left
    res_t = blender.render_passes(scene_t, assets_of(objs_t), T_t, intr)
    sky_t = res_t.alpha == 0
    bg = background_srgb_uint8(scene_t.environment, T_t, intr).astype(int)
    assert sky_t.sum() > 200 and np.abs(res_t.rgb.astype(int) - bg)[sky_t].max() <= 1
    assert sky.sum() > 2000 and np.abs(res.rgb.astype(int) - background_srgb_uint8(env, up_camera(), intr))[sky].max() <= 1
    # Mean linear radiance of the box within 15 % (measured: Cycles 7 % brighter, the
    # Principled BSDF's specular layer reflecting the world; a unit error would be x pi).
    ours, theirs = srgb_to_linear(res.rgb)[inner].mean(0), srgb_to_linear(ref)[inner].mean(0)
    assert inner.sum() > 100
    np.testing.assert_allclose(ours, theirs, rtol=0.15)


def test_seed_changes_the_noise_and_the_same_seed_repeats(blender):
    intr = Intrinsics(W, H, 86.0, 86.0, 44.7, 32.7)
    scene, objs = table_scene(intr)
    T = scene.frames[0].T_world_from_left
    a = blender.render_passes(scene, assets_of(objs), T, intr, passes=False, seed=1).rgb
    b = blender.render_passes(scene, assets_of(objs), T, intr, passes=False, seed=1).rgb
    c = blender.render_passes(scene, assets_of(objs), T, intr, passes=False, seed=2).rgb
    np.testing.assert_array_equal(a, b)
    assert (a != c).any(axis=2).mean() > 0.2                  # 4 samples: noisy everywhere lit


def _scan_asset():
    """The GSO screwdriver as lvs6d assets arrive: trimesh TextureVisuals (uv + image), metres,
    origin at its AABB centre. Its mtl names texture.png, which lies in ../materials/textures."""
    from PIL import Image

    from lvs6d.catalogue.base import Material, ObjectAsset, ObjectKey
    mesh = trimesh.load(GSO_MODEL / "meshes" / "model.obj", force="mesh", process=False)
    image = Image.open(GSO_MODEL / "materials" / "textures" / "texture.png").convert("RGB")
    mesh.visual = trimesh.visual.TextureVisuals(uv=mesh.visual.uv, image=image)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return ObjectAsset(ObjectKey("gso", "screwdriver", GSO_MODEL.name), mesh, Material(roughness=0.6))


def test_uv_texture_of_a_real_scan_matches_pyrender(blender, gt_pass, gl_platform):
    from lvs6d.render.pyrender_backend import PyrenderRenderer
    a = _scan_asset()
    assert a.mesh.visual.kind == "texture"
    intr = Intrinsics(160, 100, 420.0, 420.0, 79.6, 50.2)
    Rz = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])[:3, :3]   # long side across
    objs = [(1, a, up_camera() @ T_at(0.0, 0.0, 0.25, Rz))]
    scene = make_scene(objs, up_camera(), intr=intr, environment=grey_environment(0.9),
                       lights=(Light("directional", (1, 1, 1), 2.0, direction=(0.0, 0.3, 1.0)),))
    with _renderer(settings={"samples": 16, "filter_px": 1.5}) as r:
        ours = r.render_view(scene, assets_of(objs), up_camera(), intr)
    with PyrenderRenderer(gl=gl_platform) as pr:
        theirs = pr.render_view(scene, assets_of(objs), up_camera(), intr)
    m = gt_pass.view(scene, assets_of(objs), up_camera(), intr).visible_masks[0]
    m = m & np.roll(m, 1, 0) & np.roll(m, -1, 0) & np.roll(m, 1, 1) & np.roll(m, -1, 1)
    assert m.sum() > 400
    # The texture's pattern lands on the same pixels: per-channel correlation over the scan
    # (a flipped or shifted UV mapping drops it to ~0; measured ~0.9).
    x, y = ours[m].astype(float), theirs[m].astype(float)
    corr = [np.corrcoef(x[:, c], y[:, c])[0, 1] for c in range(3)]
    assert min(corr) > 0.7, corr
    np.testing.assert_allclose(x.mean(0), y.mean(0), atol=25)   # sRGB codes


def _equirect_lookup(img: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Bilinear lookup of an equirectangular map (Blender's convention: centre column +x,
    quarter column +y, top row +z) along (N, 3) unit directions of the map frame."""
    h, w = img.shape[:2]
    u = 0.5 - np.arctan2(d[:, 1], d[:, 0]) / (2 * np.pi)
    v = 0.5 - np.arcsin(np.clip(d[:, 2], -1, 1)) / np.pi           # 0 at the top row
    x, y = u * w - 0.5, np.clip(v * h - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    y1 = np.minimum(y0 + 1, h - 1)
    def px(yy, xx):
        return img[yy, xx % w]                                        # wraps in longitude
    return ((1 - fy) * ((1 - fx) * px(y0, x0) + fx * px(y0, x0 + 1))
            + fy * ((1 - fx) * px(y1, x0) + fx * px(y1, x0 + 1)))


def test_hdri_world_follows_the_map_convention_and_yaw(blender):
    import cv2

    from lvs6d.render.color import linear_to_srgb_uint8
    hdr = cv2.imread(str(HDRI), cv2.IMREAD_UNCHANGED)[:, :, ::-1].astype(np.float32)   # RGB linear
    intr = Intrinsics(W, H, 60.0, 60.0, 47.5, 29.5)
    # 1 m above the small table, towards +y and a little upwards: only the world is in view.
    T = look_at([0.0, 0.0, 1.0], [0.3, 1.0, 1.25])
    for yaw in (0.0, 127.0):
        env = Environment("hdri", (0.5,) * 3, (0.5,) * 3, (0.5,) * 3, (0.0, 0.0, 1.0), (1.0,) * 3,
                          strength=1.7, yaw_deg=yaw, hdri_path=str(HDRI))
        scene = make_scene([], T, intr=intr, environment=env)
        rgb = blender.render_passes(scene, {}, T, intr, passes=False).rgb
        # Expected: the map at R_z(-yaw) d for each pixel-centre ray d, times the strength.
        uu, vv = np.meshgrid(np.arange(W), np.arange(H))
        rays = np.stack([(uu - intr.cx) / intr.fx, (vv - intr.cy) / intr.fy, np.ones_like(uu, float)], -1)
        d = rays.reshape(-1, 3) @ T[:3, :3].T
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        c, s = np.cos(np.deg2rad(-yaw)), np.sin(np.deg2rad(-yaw))
        d_map = d @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
        want = linear_to_srgb_uint8(_equirect_lookup(hdr, d_map) * 1.7).reshape(H, W, 3).astype(int)
        diff = np.abs(rgb.astype(int) - want)
        assert np.median(diff) <= 1 and np.percentile(diff, 99) <= 4, (yaw, np.percentile(diff, [50, 99]))
        assert want.std() > 5                                 # the view is not a flat wall


def test_a_missing_hdri_file_is_named(blender, tmp_path):
    from lvs6d.render.blender_process import BlenderWorkerError
    intr = Intrinsics(W, H, 60.0, 60.0, 47.5, 29.5)
    env = Environment("hdri", (0.5,) * 3, (0.5,) * 3, (0.5,) * 3, (0.0, 0.0, 1.0), (1.0,) * 3,
                      hdri_path=str(tmp_path / "nowhere.hdr"))
    scene = make_scene([], up_camera(), intr=intr, environment=env)
    with pytest.raises(BlenderWorkerError, match="nowhere.hdr: HDRI file of the environment not found"):
        blender.render_view(scene, {}, up_camera(), intr)


def _tiny_scenes(n: int, intr: Intrinsics):
    out = []
    for i in range(n):
        objs = [(1, asset(trimesh.creation.icosphere(1, 0.05 + 0.01 * i), f"ball{i}"), up_camera() @ T_at(0.0, 0.0, 0.5))]
        s = make_scene(objs, up_camera(), intr=intr)
        out.append((s, assets_of(objs)))
    return out


def test_one_build_per_scene_and_the_worker_restarts_every_k_scenes():
    intr = Intrinsics(32, 20, 30.0, 30.0, 15.5, 9.5)
    with _renderer(restart_every=2, settings={"samples": 1}) as r:
        pids = []
        for scene, assets in _tiny_scenes(3, intr):
            for _ in range(2):                                  # two frames of one scene build
                pair = r.render_pair(scene, 0, assets)
                assert pair.left.shape == pair.right.shape == (20, 32, 3)
            pids.append(r.worker_pid)
        assert r.scene_builds == 3 and r.worker_starts == 2
        assert pids[0] == pids[1] != pids[2]
        assert len(r.worker_rss_mb) == 3 + 6 and min(r.worker_rss_mb) > 50   # MB, per request


def test_a_killed_worker_is_a_clear_error_not_a_hang():
    from lvs6d.render.blender_process import BlenderWorkerError
    intr = Intrinsics(W, H, 86.0, 86.0, 44.7, 32.7)
    (scene, assets), = _tiny_scenes(1, intr)
    r = _renderer(settings={"samples": 100000})                # minutes per view: killed first
    errors = []

    def work():
        try:
            r.render_pair(scene, 0, assets)
        except BlenderWorkerError as e:
            errors.append(str(e))

    t = threading.Thread(target=work)
    t.start()
    deadline = time.monotonic() + 60
    while (r.worker_pid is None or r.scene_builds == 0) and time.monotonic() < deadline:
        time.sleep(0.1)                                        # until the render request is out
    os.kill(r.worker_pid, signal.SIGKILL)
    t.join(timeout=30)
    assert not t.is_alive(), "the renderer hung on a dead worker"
    assert errors and "killed by signal SIGKILL" in errors[0] and "rendering 2 view(s)" in errors[0]
    assert r.worker_pid is None
    r.close()
    kept = errors[0].split("kept as ", 1)[1].split(")", 1)[0]      # the log, kept for the user
    assert os.path.isfile(kept)
    os.unlink(kept)


def test_a_worker_that_stops_answering_is_killed_after_the_timeout():
    from lvs6d.render.blender_process import BlenderWorkerError
    intr = Intrinsics(W, H, 86.0, 86.0, 44.7, 32.7)
    (scene, assets), = _tiny_scenes(1, intr)
    with _renderer(settings={"samples": 100000}, timeout_s=3.0) as r:
        with pytest.raises(BlenderWorkerError, match="gave no answer in 3 s") as err:
            r.render_pair(scene, 0, assets)
        assert r.worker_pid is None
    os.unlink(str(err.value).split("kept as ", 1)[1].split(")", 1)[0])


def test_render_and_validate_through_the_cli(tmp_path):
    import json

    from lvs6d.cli import main
    from lvs6d.dataset.bop_io import load_png
    small = str(Path(__file__).resolve().parents[2] / "scenes" / "small.yaml")
    args = ["--config", small, "--scenes", "1", "--frames-per-scene", "2", "--resolution", "128x80",
            "--quiet", "--set", "render.renderer=blender", "--set", "render.blender.samples=4",
            "--set", "render.blender.threads=2", "--set", "objects.instances_per_category=1"]
    out0, out1 = tmp_path / "seed0", tmp_path / "seed1"
    assert main(["render", "--out", str(out0), "--seed", "0", *args]) == 0      # OIDN on (default)
    assert main(["validate", str(out0)]) == 0
    info = json.loads((out0 / "dataset_info.json").read_text())
    assert info["renderer"] == "blender"
    scene = out0 / "train" / "000000"
    for im in (0, 1):
        left, right = (load_png(scene / d / f"{im:06d}.png") for d in ("rgb", "rgb_right"))
        assert left.shape == right.shape == (80, 128, 3)
        assert left.std() > 10 and right.std() > 10            # not blank
        assert (left != right).any(axis=2).mean() > 0.3       # two viewpoints
    assert main(["render", "--out", str(out1), "--seed", "1", *args, "--frames-per-scene", "1",
                 "--set", "render.blender.denoise=false"]) == 0
    a, b = (load_png(o / "train" / "000000" / "rgb" / "000000.png") for o in (out0, out1))
    assert (a != b).any(axis=2).mean() > 0.5                  # another scene, other noise


def test_the_worker_exits_and_cleans_up_when_lvs6d_goes_away():
    from lvs6d.render.blender_payload import CyclesSettings
    from lvs6d.render.blender_process import build_worker_process
    w = build_worker_process(CyclesSettings(threads=1))
    assert w.info["device"] == "CPU" and w.info["blender"].startswith("5.0")
    w.conn.close()                                  # as if this process had died
    assert w.proc.wait(timeout=60) == 0
    assert not os.path.exists(w.tmp_dir)            # its EXR folder and log are gone
    w.close()


def test_glass_refracts_what_is_behind_it_and_metal_mirrors(blender):
    """A glass sphere in front of a half-red, half-blue wall shows the wall through it, flipped
    left-right by refraction (a ball lens inverts the image); the same sphere opaque shows its
    own grey. A polished metal sphere reflects the environment, not its vertex colour."""
    import dataclasses

    from lvs6d.scene.materials import MaterialSpec, sample_metal

    intr = Intrinsics(W, H, 90.0, 90.0, (W - 1) / 2, (H - 1) / 2)
    half = trimesh.creation.box((0.6, 1.2, 0.01))
    ball = asset(trimesh.creation.icosphere(4, 0.06), "ball", (128, 128, 128))
    objs = [(1, ball, up_camera() @ T_at(0.0, 0.0, 0.45)),
            (2, asset(half, "red", (220, 30, 30)), up_camera() @ T_at(-0.3, 0.0, 0.8)),
            (3, asset(half, "blue", (30, 30, 220)), up_camera() @ T_at(0.3, 0.0, 0.8))]
    lights = (Light("point", (1.0, 1.0, 1.0), 30.0, position_m=(0.0, 0.0, 1.0)),)
    scene = make_scene(objs, up_camera(), lights=lights, intr=intr)
    assets = assets_of(objs)

    def render(material):
        s = dataclasses.replace(scene, objects=(dataclasses.replace(scene.objects[0], material=material),
                                                *scene.objects[1:]))
        return srgb_to_linear(blender.render_view(s, assets, up_camera(), intr))

    glass = MaterialSpec(kind="glass", roughness=0.0, transmission=1.0, ior=1.5, alpha=0.2, name="clear_glass")
    opaque, seen_through = render(None), render(glass)
    shiny = render(sample_metal(np.random.default_rng(3)))
    # pixels of the ball left and right of its centre (radius 0.06 m at 0.45 m: 12 px)
    cy, cx = int(round(intr.cy)), int(round(intr.cx))
    left, right = seen_through[cy - 2:cy + 3, cx - 7:cx - 3].mean((0, 1)), seen_through[cy - 2:cy + 3, cx + 4:cx + 8].mean((0, 1))
    assert abs(opaque[cy, cx - 5, 0] - opaque[cy, cx - 5, 2]) < 0.05      # grey when opaque
    # through the ball lens the red left half of the wall appears on the right and vice versa
    assert right[0] > 1.5 * right[2] and left[2] > 1.5 * left[0], (left, right)
    assert np.abs(shiny[cy - 3:cy + 4, cx - 3:cx + 4] - opaque[cy - 3:cy + 4, cx - 3:cx + 4]).mean() > 0.02
