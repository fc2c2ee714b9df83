"""Texture seams of the real GSO scans: every face corner keeps the file's UV, the atlas
background takes its islands' colours, and minified samples (mip levels, a pyrender render)
keep the island colour at the seams."""

from __future__ import annotations

import importlib.util
import shutil

import numpy as np
import pytest
from testdata import GSO, UNTEXTURED

from lvs6d.catalogue.prepare import PrepareOptions, prepare_mesh, read_source_mesh
from lvs6d.catalogue.texture_seams import fill_uv_background, seam_mip_error, uv_island_mask

TEXTURED = sorted(p.parent.parent.name for p in GSO.glob("*/meshes/model.obj")
                  if p.parent.parent.name != UNTEXTURED)
HOLDER = "BIA_Cordon_Bleu_White_Porcelain_Utensil_Holder_900028"   # white islands on black
DARK = 30   # a texel whose R + G + B is below this (0..765) reads as black background


def _source(name: str):
    d = GSO / name
    return read_source_mesh(d / "meshes" / "model.obj", [d / "materials" / "textures"])


def _prepared(name: str, fill: bool):
    return prepare_mesh(_source(name), GSO / name, PrepareOptions(fill_texture_seams=fill)).mesh


def _file_corner_uv(obj_path) -> np.ndarray:
    """(F, 3, 2) float64: the ``vt`` of every face corner, as the OBJ file gives it."""
    vt, corners = [], []
    for line in obj_path.read_text().splitlines():
        if line.startswith("vt "):
            vt.append([float(x) for x in line.split()[1:3]])
        elif line.startswith("f "):
            corners.append([int(c.split("/")[1]) - 1 for c in line.split()[1:]])
    return np.asarray(vt)[np.asarray(corners)]


@pytest.mark.parametrize("name", TEXTURED)
def test_every_face_corner_keeps_the_uv_the_file_gives_it(name):
    # Before: trimesh's maintain_order kept one UV per file vertex; 1030 of the scissors'
    # 20448 corners sampled another island of the atlas.
    path = GSO / name / "meshes" / "model.obj"
    mesh = _source(name).mesh
    file_uv = _file_corner_uv(path)
    assert np.abs(np.asarray(mesh.visual.uv)[mesh.faces] - file_uv).max() < 1e-6
    header = int(next(ln for ln in path.read_text().splitlines() if ln.startswith("# Vertices:")).split()[-1])
    assert len(mesh.vertices) > header       # seam vertices split, one UV each


def test_background_takes_the_nearest_island_colour():
    src = _source(HOLDER).mesh
    image = np.asarray(src.visual.material.image)
    covered = uv_island_mask(src.visual.uv, src.faces, *image.shape[:2])
    filled = fill_uv_background(image, src.visual.uv, src.faces)
    assert filled.filled and np.array_equal(filled.covered, covered)
    assert np.array_equal(filled.image[covered], image[covered])        # the islands are untouched
    dark_before = (image.astype(int).sum(-1) < DARK)[~covered].mean()
    dark_after = (filled.image.astype(int).sum(-1) < DARK)[~covered].mean()
    dark_islands = (image.astype(int).sum(-1) < DARK)[covered].mean()
    print(f"dark background texels: {dark_before:.3f} before, {dark_after:.3f} after "
          f"(islands: {dark_islands:.3f})")
    assert dark_before > 0.5 and dark_after <= dark_islands + 0.01
    # Every background texel now holds a colour some island texel has.
    island_colours = {tuple(c) for c in image[covered]}
    assert all(tuple(c) in island_colours for c in filled.image[~covered][::97])


def test_the_catalogue_serves_the_filled_atlas_from_its_cache(tmp_path):
    from lvs6d.catalogue import build_catalogue
    from lvs6d.config import ObjectsConfig

    cfg = ObjectsConfig.of(catalogue="gso", gso={"dir": str(GSO)}, cache_dir=str(tmp_path / "cache"))
    for run in range(2):                                 # prepared, then read from the cache
        cat = build_catalogue(cfg)
        key = next(k for k in cat.keys() if k.instance == HOLDER)
        assert (cat.report.cached > 0) == (run == 1)
        m = cat.load(key).mesh
        image = np.asarray(m.visual.material.image)
        covered = uv_island_mask(m.visual.uv, m.faces, *image.shape[:2])
        assert (image.astype(int).sum(-1) < DARK)[~covered].mean() < 0.01


@pytest.mark.parametrize("name", TEXTURED)
def test_mip_levels_keep_the_island_colour_at_the_seams(name):
    errors = {}
    for fill in (False, True):
        m = _prepared(name, fill)
        image = np.asarray(m.visual.material.image)
        errors[fill] = seam_mip_error(image, uv_island_mask(m.visual.uv, m.faces, *image.shape[:2]), 4)
    print(f"{name}: seam error at mip levels 1-4 (8-bit): before {np.round(errors[False], 1)}, "
          f"after {np.round(errors[True], 1)}")
    assert errors[True][0] < 3.0                                   # 2x minified: the island colour
    assert (errors[True] < errors[False] / 3).all()               # before: 10 - 83 levels off


def test_uvs_across_the_atlas_edge_wrap_and_a_tiled_texture_is_left_alone():
    uv = np.array([[0.9, 0.5], [1.1, 0.5], [1.0, 0.7]])          # crosses u = 1 (GL_REPEAT)
    mask = uv_island_mask(uv, np.array([[0, 1, 2]]), 32, 32)
    cols = np.nonzero(mask.any(axis=0))[0]
    assert 0 in cols and 31 in cols and not mask[:, 8:24].any()
    tiled = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])        # a floor repeating 3 times
    assert uv_island_mask(tiled, np.array([[0, 1, 2]]), 32, 32) is None
    img = np.zeros((32, 32, 3), np.uint8)
    assert not fill_uv_background(img, tiled, np.array([[0, 1, 2]])).filled


@pytest.fixture(scope="module")
def gl_platform():
    if importlib.util.find_spec("pyrender") is None:
        pytest.skip("pyrender is not installed")
    from lvs6d.render.gl_context import GLPlatformError, select_platform
    try:
        return select_platform("auto")
    except GLPlatformError as exc:
        pytest.skip(f"no headless OpenGL platform starts: {exc}")


def _views(n: int):
    from scipy.spatial.transform import Rotation
    eulers = [(0, 0, 0), (90, 0, 0), (180, 0, 0), (270, 0, 0), (0, 90, 0), (0, -90, 0), (45, 30, 60)]
    return [Rotation.from_euler("xyz", e, degrees=True).as_matrix() for e in eulers[:n]]


@pytest.mark.slow
def test_minified_render_shows_no_dark_seams(gl_platform, tmp_path):
    """The utensil holder with its real atlas upsampled 4x (1024^2, as a high-resolution scan
    atlas: black background), drawn about 5x minified; the reference is the same view drawn 8x
    larger (mip level ~0) and box-averaged down."""
    from PIL import Image

    from lvs6d.catalogue.base import Material, ObjectAsset, ObjectKey
    from lvs6d.render.pyrender_backend import PyrenderRenderer
    from lvs6d.scene.data import Environment, Frame, Intrinsics, PlacedObject, Scene, StereoRig, Table

    d = GSO / HOLDER
    (tmp_path / "meshes").mkdir()
    for f in ("model.obj", "model.mtl"):
        shutil.copy(d / "meshes" / f, tmp_path / "meshes" / f)
    with Image.open(d / "materials" / "textures" / "texture.png") as im:
        big = im.convert("RGB").resize((4 * im.width, 4 * im.height), Image.BILINEAR)
    big.save(tmp_path / "meshes" / "texture.png")
    src = read_source_mesh(tmp_path / "meshes" / "model.obj")
    assets = {fill: ObjectAsset(ObjectKey("gso", "utensil_holder", HOLDER),
                                prepare_mesh(src, tmp_path, PrepareOptions(fill_texture_seams=fill)).mesh, Material())
              for fill in (False, True)}
    n, ss = 64, 8                                              # image size, supersampling factor
    f_px = n * 0.5 / float(assets[True].mesh.extents.max()) * 0.9   # the model fills ~90% at 0.5 m
    grey = (0.8, 0.8, 0.8)
    env = Environment("procedural", grey, grey, grey, sun_direction=(0.0, 0.0, 1.0), sun_rgb=(0.0, 0.0, 0.0))
    table = Table((0.2, 0.2), 0.02, (0.5, 0.5, 0.5), "laminate", 0.5, 0.05, 0.0, 0.0)   # behind the camera
    T_wc = np.eye(4)
    T_wc[2, 3] = 1.0

    def intr(size, f):
        return Intrinsics(size, size, f, f, size / 2 - 0.5, size / 2 - 0.5)

    diffs = {False: [], True: []}
    with PyrenderRenderer(gl=gl_platform, near_m=0.05, far_m=10.0) as r:
        for R in _views(4):
            T_co = np.eye(4)
            T_co[:3, :3], T_co[2, 3] = R, 0.5
            imgs = {}
            for fill, a in assets.items():
                scene = Scene(0, 0, StereoRig(intr(n, f_px), 0.1), table, env, (),
                              (PlacedObject(1, a.key, T_wc @ T_co),), (Frame(T_wc),))
                imgs[fill] = (r.render_view(scene, {1: a}, T_wc, intr(n, f_px)).astype(float),
                              r.render_view(scene, {1: a}, T_wc, intr(n * ss, f_px * ss)).astype(float))
            big = imgs[False][1]
            inside = (np.abs(big - big[0, 0]).max(-1) > 2).reshape(n, ss, n, ss).all(axis=(1, 3))
            reference = big.reshape(n, ss, n, ss, 3).mean(axis=(1, 3))
            for fill in (False, True):
                diffs[fill].append((imgs[fill][0] - reference)[inside].mean(-1))
    darker = {fill: float((np.concatenate(v) < -10).mean()) for fill, v in diffs.items()}
    print(f"object pixels > 10 levels darker than the reference: before {darker[False]:.4f}, "
          f"after {darker[True]:.4f}")
    assert darker[False] > 0.004         # the seams are there to be seen without the fill
    assert darker[True] < 0.001
