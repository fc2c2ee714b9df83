"""The RGB backends: each name, its implementation, its options section (``render.<name>``).

To add a renderer, write its module (a :class:`lvs6d.render.base.Renderer` and a factory
``build(render_cfg, camera_cfg) -> Renderer``; heavy imports inside the factory) and add one
``RENDERERS.add`` line here, with an options dataclass if it has settings
(``docs/architecture.md``, "How to add a renderer"). ``render.renderer: auto`` takes the first
entry, in ``auto_rank`` order, whose ``requires`` module is importable.
"""

from __future__ import annotations

from dataclasses import dataclass

from lvs6d.config.fields import option
from lvs6d.config.registry import Registry

RENDERERS = Registry("renderer", "render.renderer")


@dataclass(frozen=True)
class BlenderOptions:
    """Blender / Cycles (``render.blender``): path tracing in a worker process (docs/blender.md)."""

    samples: int = option(64, "path-tracing samples per pixel", 1, 100000)
    adaptive_threshold: float = option(0.01, "Cycles' adaptive-sampling noise threshold, pixels stop below it "
                                             "(0: every pixel takes all samples)", 0.0, 1.0)
    denoise: bool = option(True, "OpenImageDenoise (albedo and normal guided) on each image")
    max_bounces: int = option(4, "most light bounces along a path (diffuse, glossy, transmission)", 0, 1024)
    diffuse_bounces: int = option(-1, "most diffuse bounces (-1: max_bounces)", -1, 1024)
    glossy_bounces: int = option(-1, "most glossy bounces (-1: max_bounces)", -1, 1024)
    min_samples: int = option(0, "adaptive sampling, samples before a pixel may stop (0: Cycles' own)", 0, 100000)
    caustics: bool = option(False, "reflective and refractive caustics (noisy; off as in most datasets)")
    denoise_prefilter: str = option("FAST", "OIDN prefilter of its albedo / normal guides",
                                    choices=("NONE", "FAST", "ACCURATE"))
    denoise_quality: str = option("HIGH", "OIDN quality", choices=("HIGH", "BALANCED", "FAST"))
    sampling_pattern: str = option("TABULATED_SOBOL", "Cycles' sampling pattern; BLUE_NOISE spreads the noise so "
                                                      "the denoiser removes more (docs/blender.md)",
                                   choices=("TABULATED_SOBOL", "BLUE_NOISE", "AUTOMATIC"))
    device: str = option("auto", "Cycles device; auto = OptiX, else CUDA when a GPU is found, else CPU",
                         choices=("auto", "cpu", "cuda", "optix"))
    threads: int = option(0, "CPU render threads (0: one per core)", 0, 1024)
    restart_every: int = option(10, "restart the worker process after this many scenes (its memory grows; "
                                    "0: never)", 0, 1000000)
    persistent_data: bool = option(True, "keep Cycles' synced scene (BVH, shaders, images) between the views "
                                         "and frames of a scene")
    tile_px: int = option(2048, "render tile size, pixels a side", 8, 65536)
    filter_px: float = option(1.5, "pixel filter width (Blackman-Harris), pixels; 0.01 samples pixel centres "
                                   "only (no anti-aliasing)", 0.01, 10.0)
    timeout_s: float = option(3600.0, "longest wait for one scene build or stereo pair before the worker is "
                                      "killed and the run fails", 1.0, 1e6)


RENDERERS.add("pyrender", "lvs6d.render.pyrender_backend:build_pyrender_renderer",
              doc="OpenGL rasteriser (OSMesa / EGL): fast, no path tracing", auto_rank=1)
RENDERERS.add("blender", "lvs6d.render.blender_backend:build_blender_renderer", options=BlenderOptions,
              doc="Blender Cycles path tracer (bpy), photoreal", auto_rank=0, requires="bpy",
              install_hint="pip install 'lvs6d[blender]' (bpy==5.0.1, Python 3.11)")
