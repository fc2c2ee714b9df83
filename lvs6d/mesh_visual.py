"""A trimesh mesh's appearance, decoded once into plain arrays.

trimesh keeps a mesh's appearance in ``mesh.visual``: a :class:`trimesh.visual.TextureVisuals`
(per-vertex UVs and a PIL image on its material), a :class:`trimesh.visual.ColorVisuals` (colours
per vertex) or nothing. The renderers, the asset cache and the dataset's model writer all need
the same answer to "which appearance, as which arrays", so :func:`decode_visual` is the one place
that asks trimesh. Colours stay sRGB as stored; converting to linear is the renderer's business
(:mod:`lvs6d.color`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The appearances a mesh can have.
VISUAL_KINDS = ("texture", "vertex", "none")


@dataclass(frozen=True, eq=False)
class MeshVisual:
    """The appearance of a mesh with V vertices.

    Attributes
    ----------
    kind : {"texture", "vertex", "none"}
        "texture" when the mesh has UVs and an image, "vertex" with per-vertex colours, else "none".
    uv : (V, 2) float32 or None
        Texture coordinates per vertex (OpenGL convention: v = 0 at the image's bottom row).
    texture_srgb : (H, W, 3) uint8 or None
        The texture image, sRGB, C-contiguous (an alpha channel is dropped).
    vertex_colors_srgba : (V, 4) uint8 or None
        Per-vertex colours, sRGB with alpha, as stored.
    """

    kind: str
    uv: np.ndarray | None = None
    texture_srgb: np.ndarray | None = None
    vertex_colors_srgba: np.ndarray | None = None


def decode_visual(mesh) -> MeshVisual:
    """The :class:`MeshVisual` of a trimesh mesh (a texture without UVs or image counts as none)."""
    visual = getattr(mesh, "visual", None)
    kind = getattr(visual, "kind", None)
    if kind == "texture":
        uv = getattr(visual, "uv", None)
        image = getattr(getattr(visual, "material", None), "image", None)
        if uv is None or image is None:
            return MeshVisual("none")
        texture = np.ascontiguousarray(np.asarray(image.convert("RGB")), dtype=np.uint8)
        return MeshVisual("texture", uv=np.asarray(uv, dtype=np.float32), texture_srgb=texture)
    if kind == "vertex":
        return MeshVisual("vertex", vertex_colors_srgba=np.asarray(visual.vertex_colors, dtype=np.uint8))
    return MeshVisual("none")


def vertex_colors_srgb(mesh) -> np.ndarray | None:
    """(V, 3) uint8 sRGB colour per vertex: its vertex colours, or its texture sampled at each
    vertex's UV (trimesh's sampling); None without appearance or when the texture cannot be
    sampled."""
    decoded = decode_visual(mesh)
    if decoded.kind == "vertex":
        return decoded.vertex_colors_srgba[:, :3]
    # Any texture visual, with or without its image: trimesh decides what it samples.
    if getattr(mesh.visual, "kind", None) == "texture":
        try:
            return np.asarray(mesh.visual.to_color().vertex_colors, dtype=np.uint8)[:, :3]
        except Exception:  # noqa: BLE001 - a texture that cannot be sampled: geometry only
            return None
    return None
