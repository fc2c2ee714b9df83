"""lvs6d.mesh_visual: each appearance of a trimesh mesh decoded into plain arrays."""

import numpy as np
import trimesh
from PIL import Image

from lvs6d.mesh_visual import decode_visual, vertex_colors_srgb


def _textured(image: Image.Image | None, uv: bool = True) -> trimesh.Trimesh:
    box = trimesh.creation.box()
    rng = np.random.default_rng(0)
    box.visual = trimesh.visual.TextureVisuals(uv=rng.random((len(box.vertices), 2)) if uv else None,
                                               image=image)
    return box


def test_geometry_only_decodes_as_none():
    box = trimesh.creation.box()
    v = decode_visual(box)
    assert v.kind == "none" and v.uv is None and v.texture_srgb is None and v.vertex_colors_srgba is None
    assert vertex_colors_srgb(box) is None


def test_vertex_colours_keep_their_srgb_values_and_alpha():
    box = trimesh.creation.box()
    rgba = np.random.default_rng(1).integers(0, 256, (len(box.vertices), 4), dtype=np.uint8)
    box.visual = trimesh.visual.ColorVisuals(box, vertex_colors=rgba)
    v = decode_visual(box)
    assert v.kind == "vertex" and v.vertex_colors_srgba.dtype == np.uint8
    assert np.array_equal(v.vertex_colors_srgba, rgba) and v.uv is None
    assert np.array_equal(vertex_colors_srgb(box), rgba[:, :3])


def test_texture_gives_float32_uv_and_an_rgb_uint8_image():
    rgba = np.zeros((4, 6, 4), np.uint8)
    rgba[..., 0], rgba[..., 3] = np.arange(6, dtype=np.uint8) * 40, 128
    mesh = _textured(Image.fromarray(rgba, "RGBA"))
    v = decode_visual(mesh)
    assert v.kind == "texture" and v.vertex_colors_srgba is None
    assert v.uv.dtype == np.float32 and v.uv.shape == (len(mesh.vertices), 2)
    assert np.allclose(v.uv, mesh.visual.uv)
    assert v.texture_srgb.shape == (4, 6, 3) and v.texture_srgb.dtype == np.uint8
    assert v.texture_srgb.flags.c_contiguous and np.array_equal(v.texture_srgb, rgba[..., :3])


def test_texture_without_image_or_uv_is_none():
    img = Image.fromarray(np.zeros((2, 2, 3), np.uint8))
    no_image = _textured(img)
    no_image.visual.material.image = None      # trimesh puts a default image in a new material
    assert no_image.visual.kind == "texture" and decode_visual(no_image).kind == "none"
    assert decode_visual(_textured(img, uv=False)).kind == "none"


def test_texture_sampled_per_vertex_is_the_texture_colour():
    img = np.zeros((4, 4, 3), np.uint8)
    img[...] = (10, 200, 30)
    mesh = _textured(Image.fromarray(img))
    assert np.array_equal(vertex_colors_srgb(mesh), np.tile([[10, 200, 30]], (len(mesh.vertices), 1)))
