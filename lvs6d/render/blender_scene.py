"""The Cycles scene inside the Blender worker process: built once per lvs6d scene, rendered
from any number of cameras.

Runs only in :mod:`lvs6d.render.blender_worker` (it imports ``bpy``, Blender as a Python
module, at construction). :meth:`BlenderScene.build` turns a
:class:`~lvs6d.render.blender_payload.ScenePayload` into Blender objects: the object meshes
and their materials from :mod:`lvs6d.render.blender_datablocks` (cached across scenes), the
table, lamps and world from :mod:`lvs6d.render.blender_world`.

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
A procedural environment's background is composited here, behind the film-transparent render.
"""

from __future__ import annotations

import os
import time

import numpy as np

from lvs6d.color import linear_to_srgb_uint8, srgb_to_linear
from lvs6d.render.blender_cycles import configure_render, read_exr, select_device
from lvs6d.render.blender_datablocks import MeshCache, drop_mesh, object_material
from lvs6d.render.blender_payload import CyclesSettings, ScenePayload, ViewRequest, ViewResult
from lvs6d.render.blender_world import HdriCache, new_lamp, set_world, table_mesh_datablock
from lvs6d.scene.data import Environment, Intrinsics

TABLE_PASS_INDEX = 32767      # object index of the table (Blender's largest); objects are 1..N
SENSOR_WIDTH_MM = 36.0        # any value works: the focal length is given in the same unit
GLASS_BOUNCES = 12            # least transmission bounces of a scene with glass (see build)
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
        self.meshes = MeshCache()        # object meshes, kept across scenes
        self.hdris = HdriCache()         # HDRI images, kept across scenes
        self.objects: list = []          # bpy Objects of the current build (objects, table, lamps)
        self.owned: list = []            # datablocks of the current build, removed with it
        self.environment: Environment | None = None
        self.n_objects = 0
        self.passes: bool | None = None

    # -- the scene ----------------------------------------------------------------------------

    def _clear_build(self, retired: list | None = None) -> None:
        """Remove the current build; its images go to ``retired`` when given (see build)."""
        data = self.bpy.data
        for ob in self.objects:
            data.objects.remove(ob, do_unlink=True)
        for block in self.owned:
            if isinstance(block, self.bpy.types.Mesh):
                drop_mesh(block, retired)
            elif isinstance(block, self.bpy.types.Light):
                data.lights.remove(block)
            elif isinstance(block, self.bpy.types.Material):
                data.materials.remove(block)
            elif isinstance(block, self.bpy.types.Image):
                if retired is None:
                    data.images.remove(block)
                else:
                    retired.append(block)
        self.objects, self.owned = [], []

    def _add_object(self, name: str, data_block, T_world_from_obj, pass_index: int = 0):
        ob = self.bpy.data.objects.new(name, data_block)
        ob.matrix_world = _matrix(T_world_from_obj)
        ob.pass_index = int(pass_index)
        self.scene.collection.objects.link(ob)
        self.objects.append(ob)
        return ob

    def build(self, payload: ScenePayload) -> list[int]:
        """Replace the scene content with ``payload``'s; returns the mesh keys now cached.

        The previous build's images are removed only once this build's exist: a new image
        allocated where a removed one was is taken by Cycles' persistent data for the old one
        (its pixels kept: seen as the previous scene's table colour on the next scene)."""
        retired: list = []
        self.meshes.add(payload.meshes)
        self.meshes.require(o.mesh_key for o in payload.objects)
        self._clear_build(retired)
        self.meshes.use([o.mesh_key for o in payload.objects], retired)
        table = table_mesh_datablock(payload.table)
        self.owned.append(table)
        self._add_object("table", table, np.eye(4), TABLE_PASS_INDEX)
        # An HDRI scene's lights are the rasteriser's stand-in for the map's key light
        # (Environment's docstring): a path tracer lights from the map alone.
        for n, light in enumerate(payload.lights if payload.environment.kind != "hdri" else ()):
            lamp, T_world_from_lamp = new_lamp(n, light)
            self.owned.append(lamp)
            self._add_object(f"light_{n}", lamp, T_world_from_lamp)
        self.owned.extend(set_world(self.world, self.scene, payload.environment, self.hdris))
        self.environment = payload.environment
        for o in payload.objects:
            ob = self._add_object(f"object_{o.pass_index}", self.meshes[o.mesh_key], o.T_world_from_obj,
                                  o.pass_index)
            if o.material is not None:
                mat = object_material(f"object_{o.pass_index}_material", self.meshes[o.mesh_key], o.material)
                ob.material_slots[0].link = "OBJECT"
                ob.material_slots[0].material = mat
                self.owned.append(mat)
        # A glass vessel is four refractions deep (in and out of both walls): paths through
        # transparent objects get at least GLASS_BOUNCES transmission bounces (a path ended
        # sooner renders black); other scenes keep render.blender.max_bounces.
        glass = any(o.material is not None and float(o.material["transmission"]) > 0 for o in payload.objects)
        bounces = max(int(self.settings.max_bounces), GLASS_BOUNCES) if glass else int(self.settings.max_bounces)
        c = self.scene.cycles
        c.max_bounces = c.transmission_bounces = c.transparent_max_bounces = bounces
        self.n_objects = len(payload.objects)
        for img in retired:
            self.bpy.data.images.remove(img)
        return self.meshes.keys()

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
        self.meshes.clear()


def build_blender_scene(settings: CyclesSettings, tmp_dir: str) -> BlenderScene:
    """A :class:`BlenderScene` (imports bpy: call it in the worker process only)."""
    return BlenderScene(settings, tmp_dir)
