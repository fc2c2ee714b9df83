"""The Cycles scene inside the Blender worker process: built once per lvs6d scene, rendered
from any number of cameras.

Runs only in :mod:`lvs6d.render.blender_worker` (it imports ``bpy``, Blender as a Python
module, at construction). What it builds from a :class:`~lvs6d.render.blender_payload.ScenePayload`:

- objects: one Blender mesh per :class:`MeshPayload` (kept across scenes, least recently used
  dropped after :data:`MAX_CACHED_MESHES`), every face smooth-shaded on the crease-split
  vertices; a Principled BSDF whose base colour is the UV image texture, else the per-vertex
  linear colours (a ``FLOAT_COLOR`` point attribute), else the material's colour; roughness and
  metallic from the asset's :class:`~lvs6d.catalogue.base.Material`;
- the table: :func:`lvs6d.render.table.table_mesh` with its procedural tile
  (:func:`~lvs6d.render.table.table_texture`, repeated through :func:`~lvs6d.render.table.table_uv`);
- lights (procedural environments; an HDRI scene is lit by its map alone, its ``lights`` being
  the rasterisers' stand-in for the map's key light): "directional" as a sun lamp (irradiance ``intensity`` W/m^2, angular diameter that of
  the environment's sun disc), "point" as a point lamp of power ``intensity`` W with a small
  radius; both scaled by :data:`SUN_GAIN` / :data:`POINT_GAIN` so that a white diffuse surface
  gets the radiance the pyrender backend gives it (albedo E / pi);
- the world: "procedural" environments as an equirectangular float image of
  :func:`lvs6d.render.environment.radiance` without the sun (the key light is the sun; the sky
  depends on elevation only, so a :data:`SKY_ROWS`-row image is exact to interpolation), and
  the camera sees :func:`~lvs6d.render.environment.background_srgb_uint8` composited behind
  the surfaces (film transparent; the same pixels as the pyrender backend's background);
  "hdri" environments as an Environment Texture of ``hdri_path`` times ``strength``, turned by
  ``yaw_deg`` about z (a feature the map shows towards world direction d appears towards
  R_z(yaw) d; the map's centre column looks along +x, its quarter column along +y: Cycles'
  equirectangular convention), seen directly by the camera.

Cameras follow the dataset's K exactly: horizontal sensor fit, focal length fx in sensor units,
the principal point through lens shift (Blender's frame centre is the OpenCV point
((W - 1) / 2, (H - 1) / 2)), fy through the pixel aspect ratio, OpenCV axes turned to
Blender's (x right, y up, z backward) by diag(1, -1, -1). Cycles samples pixel i around
u = i + 0.5 in its own frame, which is u = i in OpenCV's: the depth and index passes agree with
the ground-truth pass at pixel centres (tests/render/test_blender_backend.py).

Images come back through an EXR file in a private temporary folder (``/dev/shm`` when present):
one RGBA layer normally, multilayer with depth and object index when passes are asked for.
They are read with the OpenImageIO module that ships inside the bpy wheel
(:mod:`lvs6d.render.blender_cycles`, which also holds the render settings and device choice).
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict

import numpy as np

from lvs6d.render.blender_payload import (
    CyclesSettings,
    MeshPayload,
    ScenePayload,
    ViewRequest,
    ViewResult,
)
from lvs6d.render.blender_cycles import configure_render, read_exr, select_device
from lvs6d.render.color import linear_to_srgb_uint8, srgb_to_linear
from lvs6d.scene.data import Environment, Intrinsics, Light, Table

MAX_CACHED_MESHES = 64        # Blender meshes kept for later scenes (the worker restarts anyway)
MAX_CACHED_HDRIS = 4          # HDRI images kept loaded for later scenes
TABLE_PASS_INDEX = 32767      # object index of the table (Blender's largest); objects are 1..N
SKY_ROWS = 1024               # elevation samples of the baked procedural sky (0.18 deg apart)
SENSOR_WIDTH_MM = 36.0        # any value works: the focal length is given in the same unit
POINT_RADIUS_M = 0.02         # point lamps are small spheres (soft shadow edges), metres
# Cycles' lamp units against the pyrender backend's (a white diffuse plane facing the lamp):
# pyrender shades it albedo * E / pi; Cycles' sun of strength S gives albedo * S / pi too, so the
# gain is 1; Cycles' point lamp of power P gives albedo * P / (4 pi^2 d^2) as well (measured:
# tests/render/test_blender_backend.py::test_lamp_units).
SUN_GAIN = 1.0
POINT_GAIN = 1.0
_BACKGROUND_DEPTH = 1e9       # Cycles writes ~1e10 where a camera ray hits nothing
# OpenCV camera (x right, y down, z forward) -> Blender camera (x right, y up, z backward).
_CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0, 1.0])


def _matrix(T):
    from mathutils import Matrix
    return Matrix(np.asarray(T, dtype=np.float64).tolist())


class BlenderScene:
    """The Cycles scene of the worker: settings once, then :meth:`build` per lvs6d scene and
    :meth:`render` per view.

    Parameters
    ----------
    settings : CyclesSettings
    tmp_dir : str
        Folder for the EXR files (private to this worker).
    """

    def __init__(self, settings: CyclesSettings, tmp_dir: str):
        import bpy
        self.bpy = bpy
        bpy.ops.wm.read_factory_settings(use_empty=True)
        self.scene = bpy.context.scene
        self.settings = settings
        self.tmp_dir = tmp_dir
        self.device = select_device(settings.device)
        configure_render(self.scene, settings, self.device)
        self.cameras = {}
        for name in ("left", "right"):
            cam = bpy.data.cameras.new(f"camera_{name}")
            cam.sensor_fit = "HORIZONTAL"
            cam.sensor_width = SENSOR_WIDTH_MM
            cam.clip_start, cam.clip_end = float(settings.near_m), float(settings.far_m)
            ob = bpy.data.objects.new(f"camera_{name}", cam)
            self.scene.collection.objects.link(ob)
            self.cameras[name] = ob
        self.world = bpy.data.worlds.new("world")
        self.scene.world = self.world
        self.meshes: OrderedDict[int, object] = OrderedDict()   # key -> bpy Mesh (with material)
        self.hdris: OrderedDict[str, object] = OrderedDict()    # path -> bpy Image
        self.objects: list = []          # bpy Objects of the current build (objects, table, lamps)
        self.owned: list = []            # datablocks of the current build, removed with it
        self.environment: Environment | None = None
        self.n_objects = 0
        self.passes: bool | None = None

    # -- datablocks ---------------------------------------------------------------------------

    def _image(self, name: str, pixels_srgb: np.ndarray):
        """A byte image (sRGB) from (h, w, 3) uint8 rows top-down."""
        h, w = pixels_srgb.shape[:2]
        img = self.bpy.data.images.new(name, w, h, alpha=False)
        rgba = np.ones((h, w, 4), dtype=np.float32)
        rgba[..., :3] = pixels_srgb[::-1, :, :3] / np.float32(255.0)   # Blender: bottom row first
        img.pixels.foreach_set(rgba.ravel())
        return img

    def _material(self, name: str, *, base_color, roughness: float, metallic: float,
                  image=None, color_attribute: str | None = None):
        mat = self.bpy.data.materials.new(name)
        if mat.node_tree is None:
            mat.use_nodes = True
        nodes, links = mat.node_tree.nodes, mat.node_tree.links
        bsdf = nodes["Principled BSDF"]
        bsdf.inputs["Base Color"].default_value = (*[float(c) for c in base_color], 1.0)
        bsdf.inputs["Roughness"].default_value = float(roughness)
        bsdf.inputs["Metallic"].default_value = float(metallic)
        if image is not None:
            tex = nodes.new("ShaderNodeTexImage")
            tex.image, tex.interpolation, tex.extension = image, "Linear", "REPEAT"
            links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
        elif color_attribute is not None:
            attr = nodes.new("ShaderNodeAttribute")
            attr.attribute_type, attr.attribute_name = "GEOMETRY", color_attribute
            links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
        return mat

    def _mesh(self, name: str, vertices: np.ndarray, faces: np.ndarray, *, uv_per_vertex=None,
              colors_linear=None, smooth: bool = True):
        me = self.bpy.data.meshes.new(name)
        me.from_pydata(np.asarray(vertices, dtype=np.float32), [], np.asarray(faces, dtype=np.int32))
        if smooth:
            me.polygons.foreach_set("use_smooth", np.ones(len(me.polygons), dtype=bool))
        if uv_per_vertex is not None:
            loop_vertex = np.empty(len(me.loops), dtype=np.int32)
            me.loops.foreach_get("vertex_index", loop_vertex)
            layer = me.uv_layers.new(name="UVMap")
            layer.data.foreach_set("uv", np.asarray(uv_per_vertex, np.float32)[loop_vertex].ravel())
        if colors_linear is not None:
            attr = me.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
            rgba = np.ones((len(colors_linear), 4), dtype=np.float32)
            rgba[:, :3] = colors_linear
            attr.data.foreach_set("color", rgba.ravel())
        me.update()
        return me

    def _object_mesh(self, key: int, mp: MeshPayload):
        image = self._image(f"texture_{key}", mp.texture_srgb) if mp.texture_srgb is not None else None
        me = self._mesh(f"mesh_{key}", mp.vertices, mp.faces,
                        uv_per_vertex=mp.uv if image is not None else None,
                        colors_linear=mp.colors_linear if image is None else None)
        me.materials.append(self._material(
            f"material_{key}", base_color=mp.base_color_linear, roughness=mp.roughness,
            metallic=mp.metallic, image=image,
            color_attribute="Col" if image is None and mp.colors_linear is not None else None))
        return me

    def _drop_mesh(self, me) -> None:
        data = self.bpy.data
        for mat in list(me.materials):
            if mat is None:
                continue
            for node in mat.node_tree.nodes:
                if node.bl_idname == "ShaderNodeTexImage" and node.image is not None:
                    data.images.remove(node.image)
            data.materials.remove(mat)
        data.meshes.remove(me)

    # -- the scene ----------------------------------------------------------------------------

    def _clear_build(self) -> None:
        data = self.bpy.data
        for ob in self.objects:
            data.objects.remove(ob, do_unlink=True)
        for block in self.owned:
            if isinstance(block, self.bpy.types.Mesh):
                self._drop_mesh(block)
            elif isinstance(block, self.bpy.types.Light):
                data.lights.remove(block)
            elif isinstance(block, self.bpy.types.Image):
                data.images.remove(block)
        self.objects, self.owned = [], []

    def _add_object(self, name: str, data_block, T_world_from_obj, pass_index: int = 0):
        ob = self.bpy.data.objects.new(name, data_block)
        ob.matrix_world = _matrix(T_world_from_obj)
        ob.pass_index = int(pass_index)
        self.scene.collection.objects.link(ob)
        self.objects.append(ob)
        return ob

    def _table(self, table: Table) -> None:
        from lvs6d.render.table import table_mesh, table_texture, table_uv
        tm = table_mesh(table)
        image = self._image("table_texture", np.asarray(table_texture(table)))
        me = self._mesh("table", tm.vertices, tm.faces, uv_per_vertex=table_uv(table), smooth=False)
        me.materials.append(self._material("table", base_color=(1.0, 1.0, 1.0), roughness=table.roughness,
                                           metallic=0.0, image=image))
        self.owned.append(me)
        self._add_object("table", me, np.eye(4), TABLE_PASS_INDEX)

    def _lights(self, lights: tuple[Light, ...]) -> None:
        from lvs6d.render.environment import SUN_RADIUS_DEG
        from lvs6d.render.shading import light_pose
        for n, light in enumerate(lights):
            color = tuple(float(c) for c in srgb_to_linear(light.color_rgb))
            if light.kind == "directional":
                lamp = self.bpy.data.lights.new(f"light_{n}", "SUN")
                lamp.energy = float(light.intensity) * SUN_GAIN
                lamp.angle = float(np.deg2rad(2.0 * SUN_RADIUS_DEG))
                T = light_pose(light.direction)          # its -z axis along the direction
            elif light.kind == "point":
                lamp = self.bpy.data.lights.new(f"light_{n}", "POINT")
                lamp.energy = float(light.intensity) * POINT_GAIN
                lamp.shadow_soft_size = POINT_RADIUS_M
                T = np.eye(4)
                T[:3, 3] = light.position_m
            else:
                raise ValueError(f"unknown light kind {light.kind!r} (expected 'directional' or 'point')")
            lamp.color = color
            self.owned.append(lamp)
            self._add_object(f"light_{n}", lamp, T)

    def _world(self, env: Environment) -> None:
        bpy = self.bpy
        nt = self.world.node_tree
        for node in list(nt.nodes):
            if node.bl_idname not in ("ShaderNodeBackground", "ShaderNodeOutputWorld"):
                nt.nodes.remove(node)
        bg = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBackground")
        out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputWorld")
        if not out.inputs["Surface"].is_linked:
            nt.links.new(bg.outputs["Background"], out.inputs["Surface"])
        tex = nt.nodes.new("ShaderNodeTexEnvironment")
        tex.interpolation = "Linear"
        nt.links.new(tex.outputs["Color"], bg.inputs["Color"])
        if env.kind == "procedural":
            from lvs6d.render.environment import radiance
            # Row j (bottom first) looks at elevation (j + 0.5) / SKY_ROWS * pi - pi / 2.
            elev = (np.arange(SKY_ROWS) + 0.5) / SKY_ROWS * np.pi - np.pi / 2
            dirs = np.stack([np.cos(elev), np.zeros_like(elev), np.sin(elev)], axis=1)
            rgb = radiance(env, dirs, sun=False)                      # (SKY_ROWS, 3) linear
            img = bpy.data.images.new("sky", 4, SKY_ROWS, alpha=False, float_buffer=True)
            img.colorspace_settings.name = "Linear Rec.709"
            rgba = np.ones((SKY_ROWS, 4, 4), dtype=np.float32)
            rgba[..., :3] = rgb[:, None, :]
            img.pixels.foreach_set(rgba.ravel())
            self.owned.append(img)
            tex.image = img
            bg.inputs["Strength"].default_value = 1.0     # env.strength is in the radiance
            self.scene.render.film_transparent = True     # the camera sees our background
        elif env.kind == "hdri":
            tex.image = self._hdri(env.hdri_path)
            coords = nt.nodes.new("ShaderNodeTexCoord")
            mapping = nt.nodes.new("ShaderNodeMapping")
            mapping.vector_type = "POINT"
            # The lookup direction turned by -yaw: what the map has at d shows at R_z(yaw) d.
            mapping.inputs["Rotation"].default_value = (0.0, 0.0, -float(np.deg2rad(env.yaw_deg)))
            nt.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
            nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
            bg.inputs["Strength"].default_value = float(env.strength)
            self.scene.render.film_transparent = False
        else:
            raise ValueError(f"environment kind {env.kind!r} is not supported (procedural, hdri)")
        self.environment = env

    def _hdri(self, path: str | None):
        """The loaded image of an HDRI file, kept for later scenes (:data:`MAX_CACHED_HDRIS`)."""
        if not path or not os.path.isfile(path):
            raise FileNotFoundError(f"{path}: HDRI file of the environment not found")
        key = os.path.realpath(path)
        img = self.hdris.get(key)
        if img is not None:
            self.hdris.move_to_end(key)
            return img
        try:
            img = self.bpy.data.images.load(path, check_existing=False)
        except RuntimeError as e:
            raise RuntimeError(f"{path}: Blender cannot read this HDRI ({e})") from None
        if img.size[0] == 0:
            self.bpy.data.images.remove(img)
            raise RuntimeError(f"{path}: Blender reads no pixels from this HDRI")
        self.hdris[key] = img
        while len(self.hdris) > MAX_CACHED_HDRIS:
            old = self.hdris.popitem(last=False)[1]
            if old is not img and old.users == 0:
                self.bpy.data.images.remove(old)
        return img

    def build(self, payload: ScenePayload) -> list[int]:
        """Replace the scene content with ``payload``'s; returns the mesh keys now cached."""
        for key, mp in payload.meshes.items():
            if key in self.meshes:
                continue
            self.meshes[key] = self._object_mesh(key, mp)
        missing = sorted({o.mesh_key for o in payload.objects} - set(self.meshes))
        if missing:
            raise KeyError(f"scene refers to mesh keys {missing} the worker was not sent")
        self._clear_build()
        for o in payload.objects:
            self.meshes.move_to_end(o.mesh_key)
        used = {o.mesh_key for o in payload.objects}
        while len(self.meshes) > MAX_CACHED_MESHES:
            key = next(k for k in self.meshes if k not in used) if len(used) < len(self.meshes) else None
            if key is None:
                break
            self._drop_mesh(self.meshes.pop(key))
        self._table(payload.table)
        # An HDRI scene's lights are the rasteriser's stand-in for the map's key light
        # (Environment's docstring): a path tracer lights from the map alone.
        self._lights(payload.lights if payload.environment.kind != "hdri" else ())
        self._world(payload.environment)
        for o in payload.objects:
            self._add_object(f"object_{o.pass_index}", self.meshes[o.mesh_key], o.T_world_from_obj,
                             o.pass_index)
        self.n_objects = len(payload.objects)
        return list(self.meshes)

    # -- rendering ----------------------------------------------------------------------------

    def _camera(self, view: ViewRequest):
        K: Intrinsics = view.intrinsics
        r = self.scene.render
        r.resolution_x, r.resolution_y = int(K.width_px), int(K.height_px)
        # fy through the pixel aspect ratio (Blender: both >= 1; a pixel is pa_y / pa_x as tall
        # as it is wide, in angle), fx through the focal length over the horizontal sensor.
        pa_x, pa_y = (1.0, K.fx / K.fy) if K.fx >= K.fy else (K.fy / K.fx, 1.0)
        r.pixel_aspect_x, r.pixel_aspect_y = pa_x, pa_y
        ob = self.cameras[view.name]
        cam = ob.data
        cam.lens = K.fx * SENSOR_WIDTH_MM / K.width_px
        # Lens shift in units of the image width: the frame centre is u = (W - 1) / 2 in
        # OpenCV pixels; shift_x > 0 moves the frame right (the principal point left), shift_y
        # > 0 moves it up (the principal point down, i.e. to larger v), in pa-scaled rows.
        cam.shift_x = ((K.width_px - 1) / 2.0 - K.cx) / K.width_px
        cam.shift_y = (K.cy - (K.height_px - 1) / 2.0) / K.width_px * (pa_y / pa_x)
        ob.matrix_world = _matrix(np.asarray(view.T_world_from_cam, dtype=np.float64) @ _CV_TO_BLENDER)
        self.scene.camera = ob

    def _set_passes(self, passes: bool) -> None:
        if self.passes == passes:
            return
        vl = self.scene.view_layers[0]
        vl.use_pass_z = vl.use_pass_object_index = passes
        fmt = self.scene.render.image_settings
        if passes:
            fmt.media_type = "MULTI_LAYER_IMAGE"
            fmt.file_format = "OPEN_EXR_MULTILAYER"
            fmt.color_depth = "32"       # depth in float32 metres
        else:
            fmt.media_type = "IMAGE"
            fmt.file_format = "OPEN_EXR"
            fmt.color_depth = "16"       # half float: ample for 8-bit sRGB, half the bytes
        fmt.color_mode = "RGBA"
        fmt.exr_codec = "NONE"           # the file lives for one read in RAM: no compression
        self.passes = passes

    def render(self, view: ViewRequest, *, passes: bool = False) -> ViewResult:
        """Render ``view`` of the current build: sRGB, plus alpha, depth and object index with
        ``passes`` (alpha only when the pixels are not square, see above)."""
        from lvs6d.render.environment import background_srgb_uint8
        if self.environment is None:
            raise RuntimeError("render before build: the worker holds no scene")
        t0, c0 = time.perf_counter(), time.process_time()
        # Blender 5.0.1 fails to write a multilayer EXR with non-square pixels ("Error writing
        # render result"): then only the combined layer (colour and alpha) is written.
        multilayer = passes and view.intrinsics.fx == view.intrinsics.fy
        self._set_passes(multilayer)
        self._camera(view)
        self.scene.cycles.seed = int(view.seed)
        path = os.path.join(self.tmp_dir, f"view_{view.name}.exr")
        self.scene.render.filepath = path
        self.bpy.ops.render.render(write_still=True)
        t1, c1 = time.perf_counter(), time.process_time()
        layers = read_exr(path)
        os.unlink(path)
        t2 = time.perf_counter()
        combined = layers["Combined"]                                   # (H, W, 4) linear RGBA
        alpha = np.clip(combined[..., 3], 0.0, 1.0)
        if self.environment.kind == "procedural":
            # Film transparent: Cycles' colour is premultiplied by coverage; the environment
            # fills the rest, blended in linear RGB.
            bg = srgb_to_linear(background_srgb_uint8(self.environment, view.T_world_from_cam,
                                                      view.intrinsics))   # (H, W, 3)
            lin = combined[..., :3] + (1.0 - alpha)[..., None] * bg
        else:
            lin = combined[..., :3]
        rgb = linear_to_srgb_uint8(lin)
        depth = index = None
        if multilayer:
            z = layers["Depth"][..., 0]
            depth = np.where(z < _BACKGROUND_DEPTH, z, 0.0).astype(np.float32)
            idx = np.rint(layers["Object Index"][..., 0]).astype(np.int32)
            index = np.where(idx == TABLE_PASS_INDEX, -1, idx).astype(np.int32)
        t3 = time.perf_counter()
        return ViewResult(rgb=rgb, depth_m=depth, object_index=index, alpha=alpha if passes else None,
                          timings_s={"render": t1 - t0, "render_cpu": c1 - c0, "read": t2 - t1,
                                     "composite": t3 - t2})

    def close(self) -> None:
        self._clear_build()
        for me in list(self.meshes.values()):
            self._drop_mesh(me)
        self.meshes.clear()


def build_blender_scene(settings: CyclesSettings, tmp_dir: str) -> BlenderScene:
    """A :class:`BlenderScene` (imports bpy: call it in the worker process only)."""
    return BlenderScene(settings, tmp_dir)
