"""The pyrender (OpenGL rasteriser) RGB backend.

What it draws:

- objects with their per-vertex colours (sRGB, decoded to linear) or UV texture, roughness and
  metalness through pyrender's ``MetallicRoughnessMaterial``; normals are smoothed within
  :data:`SMOOTH_ANGLE_DEG` and split at sharper creases;
- the table as a textured box (:mod:`lvs6d.render.table`), top face at world z = 0;
- the scene's lights: "directional" as ``DirectionalLight`` (intensity = irradiance in W/m^2,
  casting shadow maps when ``shadows``) and "point" as ``PointLight`` (power P in W becomes the
  radiant intensity P / (4 pi) W/sr), colours decoded from sRGB;
- ambient light :func:`lvs6d.render.environment.ambient_rgb` and, where no surface is drawn,
  the environment's background, composited with pyrender's coverage (alpha on EGL, where
  pyrender multisamples, so anti-aliased edges blend into it; depth > 0 on OSMesa).

Colour: pyrender shades in linear RGB and writes pow(c, 1 / 2.2) to 8 bits; that is decoded
back to linear (exactly its inverse), the environment is composited behind it in linear RGB
using pyrender's coverage, and the result is encoded with the real sRGB curve, so the PNGs are
sRGB as the dataset contract says.

Pixel centres: pyrender's ``IntrinsicsCamera`` builds the projection so that a camera point
lands at GL window x = fx X / Z + cx_gl and, once pyrender flips rows to top-down order, at
row coordinate fy Y / Z + cy_gl; GL samples pixel i at window coordinate i + 0.5 on both axes.
Passing cx_gl = cx + 0.5, cy_gl = cy + 0.5 therefore samples pixel i at u = i, the OpenCV
convention of the dataset and of the ground-truth pass. ``tests/render/test_pyrender_backend.py``
checks that the drawn pixels are exactly the ground-truth mask of a box whose edges sit at
fractional pixel positions (a half-pixel error either way changes that set).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping

import numpy as np

from lvs6d.catalogue.base import ObjectAsset
from lvs6d.render.base import Renderer
from lvs6d.render.color import linear_to_srgb_uint8, srgb_to_linear
from lvs6d.render.environment import ambient_rgb, background_image
from lvs6d.render.table import table_mesh, table_texture, table_uv
from lvs6d.scene.data import Intrinsics, Light, Scene, Table


SMOOTH_ANGLE_DEG = 30.0     # creases sharper than this keep hard (split) normals
PYRENDER_GAMMA = 2.2        # pyrender's mesh.frag encodes with pow(c, 1 / 2.2)
MAX_CACHED_MESHES = 256     # pyrender meshes kept per viewport size (least recently used go)
# OpenCV camera (x right, y down, z forward) -> OpenGL camera (x right, y up, z backward).
_CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


def _light_pose(direction) -> np.ndarray:
    """(4, 4) pose whose -z axis points along ``direction`` (world, from the light outwards)."""
    z = -np.asarray(direction, dtype=np.float64)
    z /= np.linalg.norm(z)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    return T


class _Viewport:
    """A pyrender OffscreenRenderer of one size with the meshes bound to its context."""

    def __init__(self, pyrender, width: int, height: int):
        self.renderer = pyrender.OffscreenRenderer(width, height)
        self.meshes: OrderedDict[int, tuple[object, object]] = OrderedDict()  # id -> (src, Mesh)
        self.table: tuple[Table, object] | None = None


class PyrenderRenderer(Renderer):
    """RGB through pyrender on a headless GL platform.

    Parameters
    ----------
    gl : str
        "auto" | "osmesa" | "egl"; see :mod:`lvs6d.render.gl_context`.
    near_m, far_m : float
        Clipping distances along the camera z, metres.
    shadows : bool
        Shadow maps for directional lights (pyrender has none for point lights).
    """

    name = "pyrender"

    def __init__(self, *, gl: str = "auto", near_m: float = 0.05, far_m: float = 10.0,
                 shadows: bool = True):
        from lvs6d.render.gl_context import import_pyrender
        self._pr = import_pyrender(gl)
        self.near_m, self.far_m, self.shadows = float(near_m), float(far_m), bool(shadows)
        self._viewports: dict[tuple[int, int], _Viewport] = {}

    # -- scene content ------------------------------------------------------------------------

    def _object_mesh(self, vp: _Viewport, asset: ObjectAsset):
        """The pyrender Mesh of ``asset``, built once per viewport (its GL context)."""
        key = id(asset)
        hit = vp.meshes.get(key)
        if hit is not None and hit[0] is asset:
            vp.meshes.move_to_end(key)
            return hit[1]
        pr = self._pr
        import trimesh
        m = trimesh.graph.smooth_shade(asset.mesh, angle=np.deg2rad(SMOOTH_ANGLE_DEG))
        mat = asset.material
        kind = getattr(m.visual, "kind", None)
        colors, texcoords, texture = None, None, None
        base = (*mat.base_color, 1.0)
        if kind == "texture" and getattr(m.visual, "uv", None) is not None \
                and getattr(m.visual.material, "image", None) is not None:
            texcoords = np.asarray(m.visual.uv, dtype=np.float32)
            img = np.asarray(m.visual.material.image.convert("RGB"))
            texture = pr.Texture(source=img, source_channels="RGB")
            base = (1.0, 1.0, 1.0, 1.0)
        elif kind == "vertex":
            vc = np.asarray(m.visual.vertex_colors)                       # (V, 4) uint8 sRGB
            colors = np.concatenate([srgb_to_linear(vc[:, :3]), np.ones((len(vc), 1), np.float32)], 1)
            base = (1.0, 1.0, 1.0, 1.0)   # pyrender multiplies lit colour by COLOR_0
        material = pr.MetallicRoughnessMaterial(
            baseColorFactor=base, baseColorTexture=texture, metallicFactor=float(mat.metallic),
            roughnessFactor=float(mat.roughness))
        prim = pr.Primitive(positions=np.asarray(m.vertices, dtype=np.float32),
                            normals=np.asarray(m.vertex_normals, dtype=np.float32),
                            texcoord_0=texcoords, color_0=colors,
                            indices=np.asarray(m.faces, dtype=np.uint32), material=material)
        mesh = pr.Mesh([prim])
        vp.meshes[key] = (asset, mesh)
        while len(vp.meshes) > MAX_CACHED_MESHES:
            vp.meshes.popitem(last=False)   # pyrender frees it once no scene holds it
        return mesh

    def _table_mesh(self, vp: _Viewport, table: Table):
        if vp.table is not None and vp.table[0] is table:
            return vp.table[1]
        pr = self._pr
        tm = table_mesh(table)
        normals = np.repeat(tm.face_normals[::2], 4, axis=0)              # 4 vertices per face
        tex = pr.Texture(source=np.array(table_texture(table)), source_channels="RGB")
        material = pr.MetallicRoughnessMaterial(baseColorFactor=(1.0, 1.0, 1.0, 1.0),
                                                baseColorTexture=tex, metallicFactor=0.0,
                                                roughnessFactor=float(table.roughness))
        prim = pr.Primitive(positions=tm.vertices.astype(np.float32), normals=normals.astype(np.float32),
                            texcoord_0=table_uv(table).astype(np.float32),
                            indices=tm.faces.astype(np.uint32), material=material)
        vp.table = (table, pr.Mesh([prim]))
        return vp.table[1]

    def _light_node(self, light: Light):
        pr = self._pr
        color = srgb_to_linear(light.color_rgb).astype(np.float64)
        if light.kind == "directional":
            return pr.Node(light=pr.DirectionalLight(color=color, intensity=float(light.intensity)),
                           matrix=_light_pose(light.direction))
        if light.kind == "point":
            T = np.eye(4)
            T[:3, 3] = light.position_m
            return pr.Node(light=pr.PointLight(color=color, intensity=float(light.intensity) / (4 * np.pi)),
                           matrix=T)
        raise ValueError(f"unknown light kind {light.kind!r} (expected 'directional' or 'point')")

    def _viewport(self, width: int, height: int) -> _Viewport:
        vp = self._viewports.get((width, height))
        if vp is None:
            vp = self._viewports[(width, height)] = _Viewport(self._pr, width, height)
        return vp

    # -- rendering ----------------------------------------------------------------------------

    def render_view(self, scene: Scene, assets: Mapping[int, ObjectAsset],
                    T_world_from_cam: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        """See :meth:`lvs6d.render.base.Renderer.render_view`: (H, W, 3) uint8 sRGB."""
        pr = self._pr
        W, H = intrinsics.width_px, intrinsics.height_px
        vp = self._viewport(W, H)
        missing = sorted({o.obj_id for o in scene.objects} - set(assets))
        if missing:
            raise KeyError(f"no asset given for obj_id(s) {missing}")
        prs = pr.Scene(bg_color=np.zeros(4), ambient_light=ambient_rgb(scene.environment))
        prs.add(self._table_mesh(vp, scene.table), pose=np.eye(4))
        for o in scene.objects:
            prs.add(self._object_mesh(vp, assets[o.obj_id]), pose=np.asarray(o.T_world_from_obj))
        for light in scene.lights:
            prs.add_node(self._light_node(light))
        # +0.5: pyrender places pixel i's centre at i + 0.5; the dataset at u = i (OpenCV).
        cam = pr.IntrinsicsCamera(fx=intrinsics.fx, fy=intrinsics.fy, cx=intrinsics.cx + 0.5,
                                  cy=intrinsics.cy + 0.5, znear=self.near_m, zfar=self.far_m)
        prs.add(cam, pose=np.asarray(T_world_from_cam, dtype=np.float64) @ _CV_TO_GL)
        flags = pr.RenderFlags.RGBA
        if self.shadows and any(l.kind == "directional" for l in scene.lights):
            flags |= pr.RenderFlags.SHADOWS_DIRECTIONAL
        color, depth = vp.renderer.render(prs, flags=flags)   # (H, W, 3|4) uint8, (H, W) m
        return self._composite(color, depth, background_image(scene.environment, T_world_from_cam,
                                                                intrinsics))

    @staticmethod
    def _composite(color: np.ndarray, depth: np.ndarray, bg_linear: np.ndarray) -> np.ndarray:
        """Put the environment behind pyrender's output, in linear RGB, and encode sRGB.

        Parameters
        ----------
        color : (H, W, 3) or (H, W, 4) uint8
            pyrender's output, gamma 2.2 encoded, black (alpha 0) where nothing was drawn. On
            EGL it comes from a 4x multisampled buffer with alpha = coverage, so edge colours
            are premultiplied by coverage; on OSMesa pyrender draws without multisampling and
            returns no alpha, and coverage is where its depth is nonzero.
        depth : (H, W) float32
            pyrender's depth, metres, 0 = nothing drawn.
        bg_linear : (H, W, 3) float32
            Environment radiance, linear RGB.

        Returns
        -------
        (H, W, 3) uint8 sRGB
        """
        decode = (np.arange(256, dtype=np.float32) / 255.0) ** PYRENDER_GAMMA   # 8-bit -> linear
        rgb = color[..., :3]
        lin = decode[rgb]                                                 # (H, W, 3) float32
        if color.shape[-1] == 4:
            alpha = color[..., 3].astype(np.float32) / 255.0              # (H, W) coverage
            edge = (alpha > 0.0) & (alpha < 1.0)
            if edge.any():   # un-premultiply in gamma space, decode, premultiply in linear
                a = alpha[edge][:, None]
                lin[edge] = a * np.clip(rgb[edge].astype(np.float32) / 255.0 / a, 0.0, 1.0) ** PYRENDER_GAMMA
        else:
            alpha = (depth > 0).astype(np.float32)
        out = lin + (1.0 - alpha[..., None]) * np.asarray(bg_linear, dtype=np.float32)
        return linear_to_srgb_uint8(out)

    def close(self) -> None:
        for vp in self._viewports.values():
            vp.renderer.delete()
        self._viewports.clear()


def build_pyrender_renderer(render_cfg, camera_cfg) -> PyrenderRenderer:
    """A :class:`PyrenderRenderer` from ``RenderConfig`` (gl) and ``CameraConfig`` (near, far)."""
    return PyrenderRenderer(gl=render_cfg.gl, near_m=camera_cfg.near_m, far_m=camera_cfg.far_m)
