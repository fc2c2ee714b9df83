"""The pyrender (OpenGL rasteriser) RGB backend.

What it draws:

- objects with their per-vertex colours (sRGB, decoded to linear) or UV texture, roughness and
  metalness through pyrender's ``MetallicRoughnessMaterial``; normals are smoothed within
  :data:`~lvs6d.render.shading.SMOOTH_ANGLE_DEG` and split at sharper creases
  (:func:`lvs6d.render.shading.smooth_geometry`, shared with the Blender backend);
- an object's own material (:class:`~lvs6d.scene.materials.MaterialSpec`) approximated: glass
  and clear plastic alpha blended at the spec's ``alpha`` in their tint (no refraction), metal
  in its F0 colour, a glaze as a lower roughness (``docs/rendering.md``, "Materials");
- the table as a textured box (:mod:`lvs6d.render.table`), top face at world z = 0;
- the scene's lights: "directional" as ``DirectionalLight`` (intensity = irradiance in W/m^2,
  casting shadow maps when ``shadows``) and "point" as ``PointLight`` (power P in W becomes the
  radiant intensity P / (4 pi) W/sr), colours decoded from sRGB;
- ambient light :func:`lvs6d.render.environment.ambient_rgb` and, where no surface is drawn,
  :func:`lvs6d.render.environment.background_srgb_uint8`, composited with pyrender's coverage
  (alpha: 0 or 1 on OSMesa, which has no multisampling; fractional at EGL's 4x multisampled
  edges, which are blended in linear RGB).

Colour: pyrender shades in linear RGB and writes pow(c, 1 / 2.2) to 8 bits; a 256-entry table
maps each such code to the sRGB code of the same linear value, so the PNGs are sRGB as the
dataset contract says.

Pixel centres: pyrender's ``IntrinsicsCamera`` builds the projection so that a camera point
lands at GL window x = fx X / Z + cx_gl and, once rows are in top-down order, at row coordinate
fy Y / Z + cy_gl; GL samples pixel i at window coordinate i + 0.5 on both axes. Passing
cx_gl = cx + 0.5, cy_gl = cy + 0.5 therefore samples pixel i at u = i, the OpenCV convention of
the dataset and of the ground-truth pass (``tests/render/test_pyrender_backend.py`` checks the
drawn pixels against the ground-truth mask of a box with edges at fractional pixels).

Speed (llvmpipe shades on the CPU; details and measurements in docs/rendering.md):
pyrender's ``Renderer`` runs through a subclass that sizes the shader's light arrays to the
scene's lights (pyrender's 26 directional slots made llvmpipe shade ~1.8x slower), compiles
``mesh.frag`` with the same 3 x 3 bilinear PCF fetching 16 texels instead of 36, draws front to
back with the table last, and redraws the shadow maps (pyrender's 2048 x 2048) only when the
scene content changes: they depend on no camera. One pyrender ``Scene`` per image size is kept.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from collections import OrderedDict
from collections.abc import Mapping

import numpy as np

from lvs6d.catalogue.base import ObjectAsset
from lvs6d.mesh_visual import decode_visual
from lvs6d.render.base import Renderer
from lvs6d.render.color import linear_to_srgb, linear_to_srgb_uint8, srgb_to_linear, to_uint8
from lvs6d.render.environment import ambient_rgb, background_srgb_uint8
from lvs6d.render.shading import SMOOTH_ANGLE_DEG, light_pose, smooth_geometry
from lvs6d.render.table import table_mesh, table_texture, table_uv
from lvs6d.scene.data import Intrinsics, Light, Scene, Table
from lvs6d.scene.materials import MaterialSpec

PYRENDER_GAMMA = 2.2        # pyrender's mesh.frag encodes with pow(c, 1 / 2.2)
MAX_CACHED_MESHES = 256     # pyrender meshes kept per viewport size (least recently used go)
TABLE_NODE = "table"        # pyrender node name of the table, drawn last
# OpenCV camera (x right, y down, z forward) -> OpenGL camera (x right, y up, z backward).
_CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])
# pyrender's 8-bit gamma-2.2 code -> the 8-bit sRGB code of the same linear value.
_GAMMA_TO_SRGB = to_uint8(linear_to_srgb((np.arange(256) / 255.0) ** PYRENDER_GAMMA))

# pyrender 0.1.45's PCF averages texture2DShadowLerp (4 texels, bilinear weights) at 3 x 3
# offsets one texel apart: a 4 x 4 texel footprint with weights (1 - f, 1, 1, f) / 3 per axis.
_PCF_REGEX = re.compile(r"float PCF\(sampler2D depths, vec2 size, vec2 uv, float compare\)\{\n"
                        r"(?:.*\n)*?.*texture2DShadowLerp\(depths, size, uv\+off, compare\);\n"
                        r"(?:.*\n)*?\}\n")
_LEAN_PCF = """float PCF(sampler2D depths, vec2 size, vec2 uv, float compare){
    vec2 st = uv * size - 0.5;
    vec2 f = fract(st);
    vec2 base = (floor(st) + 0.5) / size;
    vec4 wx = vec4(1.0 - f.x, 1.0, 1.0, f.x);
    vec4 wy = vec4(1.0 - f.y, 1.0, 1.0, f.y);
    float result = 0.0;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            result += wx[i] * wy[j] * texture2DCompare(depths, base + vec2(i - 1, j - 1) / size, compare);
    return result / 9.0;
}
"""


def _shader_dir(pyrender) -> str:
    """A directory with pyrender's shaders, :data:`_LEAN_PCF` in ``mesh.frag``: named by their
    hash and shared by the user's processes (files written atomically where missing)."""
    src = os.path.join(os.path.dirname(pyrender.__file__), "shaders")
    files = {}
    for name in sorted(os.listdir(src)):
        with open(os.path.join(src, name)) as f:
            files[name] = f.read()
    files["mesh.frag"], n = _PCF_REGEX.subn(lambda _: _LEAN_PCF, files["mesh.frag"])
    if n != 1:
        raise RuntimeError("pyrender's mesh.frag is not pyrender 0.1.45's: pip install pyrender==0.1.45")
    digest = hashlib.sha1(repr(sorted(files.items())).encode()).hexdigest()[:16]
    out = os.path.join(tempfile.gettempdir(), f"lvs6d-shaders-{os.getuid()}-{digest}")
    os.makedirs(out, exist_ok=True)
    for name, text in files.items():
        path = os.path.join(out, name)
        if not os.path.exists(path):
            fd, tmp = tempfile.mkstemp(dir=out)
            with os.fdopen(fd, "w") as f:
                f.write(text)
            os.replace(tmp, path)
    return out


def _lean_renderer(pyrender, width: int, height: int, shader_dir: str):
    """A ``pyrender.Renderer`` with the changes of the module docstring ("Speed")."""
    from pyrender.shader_program import ShaderProgramCache

    class LeanRenderer(pyrender.Renderer):
        light_counts = (1, 1, 1)     # (directional, spot, point) lights of the scene drawn

        def _compute_max_n_lights(self, flags):
            cap = super()._compute_max_n_lights(flags)
            return [max(1, min(c, n)) for c, n in zip(cap, self.light_counts)]  # GLSL: size >= 1

        def _sorted_mesh_nodes(self, scene):
            nodes = super()._sorted_mesh_nodes(scene)   # solid far to near, then transparent
            solid = [n for n in nodes if not n.mesh.is_transparent][::-1]
            solid.sort(key=lambda n: n.name == TABLE_NODE)                 # stable: table last
            return solid + [n for n in nodes if n.mesh.is_transparent]

        def draw(self, scene, flags, shadow_pass: bool):
            """``Renderer.render`` with the shadow passes optional (the maps are kept)."""
            self.light_counts = (len(scene.directional_light_nodes), len(scene.spot_light_nodes),
                                 len(scene.point_light_nodes))
            self._update_context(scene, flags)
            if shadow_pass:
                for ln in scene.directional_light_nodes:
                    self._shadow_mapping_pass(scene, ln, flags)
            return self._forward_pass(scene, flags)

    class StableKeyProgramCache(ShaderProgramCache):
        """pyrender keys its shader cache on ``OpenGL.contextdata.getContext()``, a ctypes
        pointer that compares by identity and is a new object on every call (OSMesa and EGL),
        so the cache never hit: every primitive drawn compiled a new program, which cost a
        compile per draw and leaked ~3 MB per render (llvmpipe's JIT code). This cache serves
        one renderer, i.e. one context, and keys on the shader files and defines alone."""

        def __init__(self, shader_dir=None):
            super().__init__(shader_dir=shader_dir)
            self._by_source: dict = {}

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
            key = (vertex_shader, fragment_shader, geometry_shader,
                   tuple(sorted((defines or {}).items())))
            prog = self._by_source.get(key)
            if prog is None:
                prog = super().get_program(vertex_shader, fragment_shader, geometry_shader, defines)
                self._by_source[key] = prog
            return prog

        def clear(self):
            self._by_source = {}
            super().clear()   # deletes every program it compiled, ours included

    r = LeanRenderer(width, height)
    r._program_cache = StableKeyProgramCache(shader_dir=shader_dir)
    return r


class _Viewport:
    """One image size: a GL context, a pyrender renderer, the meshes bound to that context and
    one pyrender Scene, whose content nodes change only when the scene content does."""

    def __init__(self, pyrender, gl: str, width: int, height: int, shader_dir: str):
        from lvs6d.render.gl_context import GLContext
        self.context = GLContext(gl, width_px=width, height_px=height)
        self.renderer = _lean_renderer(pyrender, width, height, shader_dir)
        self.scene = pyrender.Scene(bg_color=np.zeros(4))
        self.camera = self.scene.add(pyrender.IntrinsicsCamera(1.0, 1.0, 0.0, 0.0))
        self.meshes: OrderedDict[int, tuple[object, object]] = OrderedDict()  # id -> (src, Mesh)
        self.table: tuple[Table, object] | None = None
        self.content: tuple | None = None      # (table, ((asset, pose bytes), ...), lights)
        self.content_nodes: list = []
        self.version = 0                       # bumped when the content changes
        self.shadow_key: tuple | None = None   # (version, flags) of the shadow maps

    def delete(self) -> None:
        self.context.make_current()
        self.renderer.delete()
        self.context.delete()


def _same_content(a: tuple | None, b: tuple) -> bool:
    """Whether two (table, objects, lights) keys show the same thing (identity, pose bytes,
    material)."""
    return (a is not None and a[0] is b[0] and len(a[1]) == len(b[1]) and len(a[2]) == len(b[2])
            and all(x is y and p == q and m == n for (x, p, m), (y, q, n) in zip(a[1], b[1]))
            and all(x is y for x, y in zip(a[2], b[2])))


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
        self.gl = gl
        self.near_m, self.far_m, self.shadows = float(near_m), float(far_m), bool(shadows)
        self._viewports: dict[tuple[int, int], _Viewport] = {}
        self._shader_dir: str | None = None

    # -- scene content ------------------------------------------------------------------------

    def _object_mesh(self, vp: _Viewport, asset: ObjectAsset, spec: MaterialSpec | None = None):
        """The pyrender Mesh of ``asset`` shaded as ``spec`` (None: its own material), built once
        per viewport (its GL context) and material."""
        key = id(asset) if spec is None else (id(asset), spec)
        hit = vp.meshes.get(key)
        if hit is not None and hit[0] is asset:
            vp.meshes.move_to_end(key)
            return hit[1]
        pr, m, mat = self._pr, asset.mesh, asset.material
        src, faces, normals = smooth_geometry(m, np.deg2rad(SMOOTH_ANGLE_DEG))
        visual = decode_visual(m)
        colors, texcoords, texture = None, None, None
        base = (*mat.base_color, 1.0)
        if visual.kind == "texture":
            texcoords = visual.uv[src]
            texture = pr.Texture(source=visual.texture_srgb, source_channels="RGB")
            base = (1.0, 1.0, 1.0, 1.0)
        elif visual.kind == "vertex":
            vc = visual.vertex_colors_srgba[src]                          # (V', 4) uint8 sRGB
            colors = np.concatenate([srgb_to_linear(vc[:, :3]), np.ones((len(vc), 1), np.float32)], 1)
            base = (1.0, 1.0, 1.0, 1.0)   # pyrender multiplies lit colour by COLOR_0
        metallic, roughness, alpha_mode = float(mat.metallic), float(mat.roughness), None
        if spec is not None and spec.kind != "asset":
            # A rasteriser cannot refract: glass and clear plastic are alpha blended at
            # spec.alpha in their tint with a sharp specular; metal takes its F0 colour; a glaze's
            # clear coat becomes a lower roughness (docs/rendering.md, "Materials").
            metallic, roughness = float(spec.metallic), float(spec.roughness)
            if spec.kind == "ceramic":
                roughness = min(roughness, spec.coat_roughness + 0.15)
            colour = spec.tint_rgb if spec.transparent else spec.base_rgb
            if colour is not None:
                colors, texture, texcoords = None, None, None
                base = (*colour, 1.0)
            if spec.transparent:
                base, alpha_mode = (*base[:3], float(spec.alpha)), "BLEND"
        material = pr.MetallicRoughnessMaterial(
            baseColorFactor=base, baseColorTexture=texture, metallicFactor=metallic,
            roughnessFactor=roughness, alphaMode=alpha_mode)
        prim = pr.Primitive(positions=np.asarray(m.vertices, dtype=np.float32)[src],
                            normals=normals.astype(np.float32), texcoord_0=texcoords,
                            color_0=colors, indices=faces.astype(np.uint32), material=material)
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
                           matrix=light_pose(light.direction))
        if light.kind == "point":
            T = np.eye(4)
            T[:3, 3] = light.position_m
            return pr.Node(light=pr.PointLight(color=color, intensity=float(light.intensity) / (4 * np.pi)),
                           matrix=T)
        raise ValueError(f"unknown light kind {light.kind!r} (expected 'directional' or 'point')")

    def _viewport(self, width: int, height: int) -> _Viewport:
        vp = self._viewports.get((width, height))
        if vp is None:
            if self._shader_dir is None:
                self._shader_dir = _shader_dir(self._pr)
            vp = _Viewport(self._pr, self.gl, width, height, self._shader_dir)
            self._viewports[(width, height)] = vp
        return vp

    def _show(self, vp: _Viewport, scene: Scene, assets: Mapping[int, ObjectAsset]) -> None:
        """Make ``vp.scene`` hold the table, objects and lights of ``scene`` (no-op if it does)."""
        content = (scene.table,
                   tuple((assets[o.obj_id], np.asarray(o.T_world_from_obj, np.float64).tobytes(), o.material)
                         for o in scene.objects),
                   tuple(scene.lights))
        if _same_content(vp.content, content):
            return
        for node in vp.content_nodes:
            vp.scene.remove_node(node)
        vp.content, vp.content_nodes = None, []          # until the new content is complete
        nodes = [vp.scene.add(self._table_mesh(vp, scene.table), name=TABLE_NODE, pose=np.eye(4))]
        for o in scene.objects:
            nodes.append(vp.scene.add(self._object_mesh(vp, assets[o.obj_id], o.material),
                                      pose=np.asarray(o.T_world_from_obj, dtype=np.float64)))
        for light in scene.lights:
            nodes.append(self._light_node(light))
            vp.scene.add_node(nodes[-1])
        vp.content, vp.content_nodes, vp.version = content, nodes, vp.version + 1

    # -- rendering ----------------------------------------------------------------------------

    def render_view(self, scene: Scene, assets: Mapping[int, ObjectAsset],
                    T_world_from_cam: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        """See :meth:`lvs6d.render.base.Renderer.render_view`: (H, W, 3) uint8 sRGB."""
        pr = self._pr
        missing = sorted({o.obj_id for o in scene.objects} - set(assets))
        if missing:
            raise KeyError(f"no asset given for obj_id(s) {missing}")
        vp = self._viewport(intrinsics.width_px, intrinsics.height_px)
        vp.context.make_current()
        self._show(vp, scene, assets)
        vp.scene.ambient_light = ambient_rgb(scene.environment)
        cam = vp.camera.camera
        # +0.5: pyrender places pixel i's centre at i + 0.5; the dataset at u = i (OpenCV).
        cam.fx, cam.fy = intrinsics.fx, intrinsics.fy
        cam.cx, cam.cy = intrinsics.cx + 0.5, intrinsics.cy + 0.5
        cam.znear, cam.zfar = self.near_m, self.far_m
        vp.scene.set_pose(vp.camera, np.asarray(T_world_from_cam, dtype=np.float64) @ _CV_TO_GL)
        flags = pr.RenderFlags.RGBA
        if self.shadows and any(light.kind == "directional" for light in scene.lights):
            flags |= pr.RenderFlags.SHADOWS_DIRECTIONAL
        # The shadow maps depend on no camera: drawn once per content (and flags).
        stale = bool(flags & pr.RenderFlags.SHADOWS_DIRECTIONAL) and vp.shadow_key != (vp.version, flags)
        if vp.context.has_framebuffers:     # EGL: pyrender's 4x multisampled framebuffer
            color, _ = vp.renderer.draw(vp.scene, flags | pr.RenderFlags.OFFSCREEN, stale)
        else:                               # OSMesa: the context's own buffer
            vp.renderer.draw(vp.scene, flags, stale)
            color = vp.context.read_default_framebuffer()
        vp.shadow_key = (vp.version, flags)
        return self._composite(color, background_srgb_uint8(scene.environment, T_world_from_cam,
                                                              intrinsics))

    @staticmethod
    def _composite(color: np.ndarray, bg: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 sRGB: the environment ``bg`` ((H, W, 3) uint8 sRGB) behind ``color``.

        ``color`` is pyrender's (H, W, 4) uint8 output, rows top-down, gamma 2.2 encoded, alpha
        = coverage: 0 or 255 on OSMesa (no multisampling); on EGL (4x multisampled) edge pixels
        have fractional alpha and colours premultiplied by it.
        """
        import cv2
        color = np.ascontiguousarray(color)
        alpha = cv2.extractChannel(color, 3)                               # (H, W)
        fg = cv2.LUT(cv2.cvtColor(color, cv2.COLOR_RGBA2RGB), _GAMMA_TO_SRGB)   # (H, W, 3)
        out = np.array(bg, dtype=np.uint8, order="C")                      # a copy
        cv2.copyTo(fg, alpha, out)                                         # where alpha > 0
        partial = cv2.inRange(alpha, 1, 254)                               # partly covered
        if cv2.countNonZero(partial):   # un-premultiply in gamma, decode, blend in linear
            edge = np.flatnonzero(partial)
            a = alpha.reshape(-1)[edge, None].astype(np.float32) / 255.0   # (E, 1)
            rgb = color.reshape(-1, 4)[edge, :3].astype(np.float32) / 255.0
            lin = a * np.clip(rgb / a, 0.0, 1.0) ** PYRENDER_GAMMA
            lin += (1.0 - a) * srgb_to_linear(np.asarray(bg).reshape(-1, 3)[edge])
            out.reshape(-1, 3)[edge] = linear_to_srgb_uint8(lin)
        return out

    def close(self) -> None:
        for vp in self._viewports.values():
            vp.delete()
        self._viewports.clear()



def build_pyrender_renderer(render_cfg, camera_cfg) -> PyrenderRenderer:
    """Factory (registered as "pyrender"): the rasteriser on ``render.gl`` with the camera's
    near / far clipping."""
    return PyrenderRenderer(gl=render_cfg.gl, near_m=camera_cfg.near_m, far_m=camera_cfg.far_m)
