"""What the Blender worker process is sent: scenes and meshes as plain, picklable arrays.

The Blender backend renders in a subprocess (:mod:`lvs6d.render.blender_worker`) that never
sees a trimesh object: the parent turns each :class:`~lvs6d.catalogue.base.ObjectAsset` into a
:class:`MeshPayload` once per worker (vertices split at creases exactly as the pyrender backend
splits them, so both backends shade with the same normals), and each scene into a
:class:`ScenePayload` that refers to its meshes by an integer key.

Nothing here imports bpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvs6d.catalogue.base import ObjectAsset
from lvs6d.mesh_visual import decode_visual
from lvs6d.render.color import srgb_to_linear
from lvs6d.scene.data import Environment, Intrinsics, Light, Table


@dataclass(frozen=True)
class CyclesSettings:
    """How the worker renders (see ``RenderConfig``; docs/blender.md has measured costs)."""

    samples: int = 64                 # path-tracing samples per pixel (the most, when adaptive)
    adaptive_threshold: float = 0.01  # Cycles' noise threshold; 0 = every pixel gets all samples
    denoise: bool = True              # OpenImageDenoise on the final image (albedo + normal guided)
    max_bounces: int = 4              # light bounces of any kind along a path
    diffuse_bounces: int = -1         # diffuse bounces; -1 = max_bounces
    glossy_bounces: int = -1          # glossy bounces; -1 = max_bounces
    denoise_prefilter: str = "FAST"   # OIDN guide prefilter: "NONE" | "FAST" | "ACCURATE"
    denoise_quality: str = "HIGH"     # OIDN quality: "HIGH" | "BALANCED" | "FAST"
    min_samples: int = 0              # adaptive sampling: samples before a pixel may stop; 0 = Cycles' own
    caustics: bool = False            # reflective and refractive caustics
    persistent_data: bool = True      # keep Cycles' synced scene (BVH, shaders, images) between renders
    tile_px: int = 2048               # Cycles render tile, pixels a side
    sampling_pattern: str = "TABULATED_SOBOL"  # "TABULATED_SOBOL" | "BLUE_NOISE" | "AUTOMATIC"
    guiding: bool = False             # path guiding (Open PGL; CPU only): learns where light comes from
    light_tree: bool = True           # Cycles' light tree for choosing which light to sample
    clamp_indirect: float = 10.0      # largest indirect-light sample value (Blender's default 10; 0: no clamp)
    filter_glossy: float = 1.0        # blur of glossy lobes after blurry bounces (Blender's default 1)
    device: str = "auto"              # "auto" | "cpu" | "cuda" | "optix"
    threads: int = 0                  # CPU render threads; 0 = one per core
    filter_px: float = 1.5            # Blackman-Harris pixel filter width, pixels (0.01: none)
    near_m: float = 0.05              # camera clip start, metres (the ground-truth pass's near)
    far_m: float = 10.0               # camera clip end, metres

    def __post_init__(self):
        choices = {"denoise_prefilter": ("NONE", "FAST", "ACCURATE"),
                   "denoise_quality": ("HIGH", "BALANCED", "FAST"),
                   "sampling_pattern": ("TABULATED_SOBOL", "BLUE_NOISE", "AUTOMATIC"),
                   "device": ("auto", "cpu", "cuda", "optix")}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"CyclesSettings.{name}={getattr(self, name)!r}: not one of {', '.join(allowed)}")
        for name, low in (("samples", 1), ("max_bounces", 0), ("diffuse_bounces", -1), ("glossy_bounces", -1),
                          ("min_samples", 0), ("tile_px", 8), ("threads", 0),
                          ("clamp_indirect", 0), ("filter_glossy", 0)):
            if float(getattr(self, name)) < low:
                raise ValueError(f"CyclesSettings.{name}={getattr(self, name)!r}: must be >= {low}")


@dataclass(frozen=True, eq=False)
class MeshPayload:
    """One object's render mesh, model frame (origin at the AABB centre), metres.

    vertices : (V, 3) float32, metres, model frame
        Split at creases sharper than ``lvs6d.render.shading.SMOOTH_ANGLE_DEG``: every face is
        shaded smooth and Blender's angle-weighted vertex normals equal pyrender's.
    faces : (F, 3) int32
        Counter-clockwise seen from outside.
    colors_linear : (V, 3) float32 or None
        Per-vertex linear RGB (decoded from the mesh's sRGB vertex colours).
    uv : (V, 2) float32 or None
        Texture coordinates, origin at the image's bottom-left (trimesh / OBJ convention).
    texture_srgb : (h, w, 3) uint8 or None
        sRGB image, rows top-down; used with ``uv``; takes precedence over ``colors_linear``.
    base_color_linear : (3,) floats
        Colour where the mesh has neither texture nor vertex colours.
    roughness, metallic : float
        Principled BSDF parameters (0..1).
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors_linear: np.ndarray | None
    uv: np.ndarray | None
    texture_srgb: np.ndarray | None
    base_color_linear: tuple[float, float, float]
    roughness: float
    metallic: float

    @property
    def nbytes(self) -> int:
        arrays = (self.vertices, self.faces, self.colors_linear, self.uv, self.texture_srgb)
        return int(sum(a.nbytes for a in arrays if a is not None))


@dataclass(frozen=True, eq=False)
class PlacedMesh:
    """One object instance of a scene: which mesh, where, and its id in the index pass."""

    mesh_key: int                 # key of its MeshPayload (see BlenderRenderer)
    T_world_from_obj: np.ndarray  # (4, 4) float64, metres
    pass_index: int               # 1..N in scene.objects order (0: nothing, table: its own)
    material: dict | None = None  # MaterialSpec.to_dict() of its own material; None: the mesh's


@dataclass(frozen=True, eq=False)
class ScenePayload:
    """Everything of a :class:`~lvs6d.scene.data.Scene` the worker builds, frames excluded."""

    table: Table
    environment: Environment
    lights: tuple[Light, ...]
    objects: tuple[PlacedMesh, ...]
    meshes: dict[int, MeshPayload]    # only those the worker does not hold yet


@dataclass(frozen=True, eq=False)
class ViewRequest:
    """One camera to render from the scene the worker holds."""

    T_world_from_cam: np.ndarray  # (4, 4) float64, OpenCV camera -> world, metres
    intrinsics: Intrinsics
    seed: int                     # Cycles sampling seed, 0 .. 2^31 - 1
    name: str = "left"            # which camera object of the build ("left" / "right")


@dataclass(frozen=True, eq=False)
class ViewResult:
    """What the worker returns per view.

    rgb : (H, W, 3) uint8
        sRGB, the environment composited behind the surfaces.
    depth_m : (H, W) float32 or None
        Cycles' depth pass (camera z, metres; 0 where no surface), when passes were asked for.
    object_index : (H, W) int32 or None
        Cycles' object index pass: n + 1 for ``scene.objects[n]``, -1 the table, 0 nothing.
    alpha : (H, W) float32 or None
        Surface coverage (0..1) of the pixel filter; 1 everywhere with an HDRI environment
        (the camera sees the map itself).
    timings_s : dict
        "render" (Cycles, including its scene sync and denoising; "render_cpu": the CPU
        seconds of all its threads), "read" (the EXR back),
        "composite" (background and sRGB encoding).
    """

    rgb: np.ndarray
    depth_m: np.ndarray | None = None
    object_index: np.ndarray | None = None
    alpha: np.ndarray | None = None
    timings_s: dict | None = None


def build_mesh_payload(asset: ObjectAsset) -> MeshPayload:
    """The :class:`MeshPayload` of ``asset`` (vertex colours, or its UV texture when it has one)."""
    from lvs6d.render.shading import SMOOTH_ANGLE_DEG, smooth_geometry

    m, mat = asset.mesh, asset.material
    if len(m.faces) == 0:
        raise ValueError(f"asset {asset.key}: its mesh has no faces")
    src, faces, _ = smooth_geometry(m, np.deg2rad(SMOOTH_ANGLE_DEG))
    # Faces repeating a vertex cover nothing (the ground-truth pass draws no pixel of them) and
    # make an invalid Blender polygon: left out.
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    visual = decode_visual(m)
    colors = uv = texture = None
    if visual.kind == "texture":
        uv, texture = visual.uv[src], visual.texture_srgb
    elif visual.kind == "vertex":
        colors = srgb_to_linear(visual.vertex_colors_srgba[src][:, :3])   # (V', 3)
    return MeshPayload(vertices=np.asarray(m.vertices, dtype=np.float32)[src],
                       faces=np.ascontiguousarray(faces, dtype=np.int32),
                       colors_linear=colors, uv=uv, texture_srgb=texture,
                       base_color_linear=tuple(float(c) for c in mat.base_color),
                       roughness=float(mat.roughness), metallic=float(mat.metallic))
