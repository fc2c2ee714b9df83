"""Cycles' side of the Blender worker: render settings, the compute device, and reading back
the EXR files Cycles writes.

Runs only inside :mod:`lvs6d.render.blender_worker` (it imports ``bpy``); used by
:class:`lvs6d.render.blender_scene.BlenderScene`.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from lvs6d.optional import optional_import, try_import
from lvs6d.render.blender_payload import CyclesSettings


def _oiio():
    """OpenImageIO's Python module from inside the bpy wheel (bpy does not put it on sys.path)."""
    oiio = try_import("OpenImageIO")
    if oiio is not None:
        return oiio
    import bpy
    site = os.path.join(bpy.utils.resource_path("LOCAL"), "python", "lib",
                        f"python{sys.version_info.major}.{sys.version_info.minor}", "site-packages")
    if site not in sys.path:
        sys.path.append(site)
    return optional_import("OpenImageIO", purpose=f"reading EXR files (the bpy wheel's, under {site})",
                           extra="blender", pip="bpy==5.0.1")


def read_exr(path: str) -> dict[str, np.ndarray]:
    """The layers of an EXR written by Blender: {layer name: (H, W, C) float32}, rows top-down.

    A single-layer file gives {"Combined": RGBA}; a multilayer one its passes by name
    ("Combined", "Depth", "Object Index", ...), the view-layer prefix dropped.
    """
    oiio = _oiio()
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise RuntimeError(f"{path}: cannot read the EXR Blender wrote ({oiio.geterror()})")
    try:
        out, sub = {}, 0
        while inp.seek_subimage(sub, 0):
            spec = inp.spec()
            parts = spec.channelnames[0].split(".")     # "ViewLayer.Depth.Z" or "R"
            layer = ".".join(parts[1:-1]) if len(parts) >= 3 else "Combined"
            out[layer] = np.asarray(inp.read_image(sub, 0, 0, spec.nchannels, "float"), dtype=np.float32)
            sub += 1
        return out
    finally:
        inp.close()


def select_device(device: str) -> str:
    """Enable Cycles' compute device for ``device`` ("auto" | "cpu" | "cuda" | "optix").

    "auto" takes OptiX, else CUDA, whichever finds a GPU first, else the CPU. Returns the one
    in use: "CPU", "OPTIX" or "CUDA". An explicit GPU kind that finds no GPU raises.
    """
    import bpy
    scene = bpy.context.scene
    if device == "cpu":
        scene.cycles.device = "CPU"
        return "CPU"
    prefs = bpy.context.preferences.addons["cycles"].preferences
    kinds = ("OPTIX", "CUDA") if device == "auto" else (device.upper(),)
    seen = []
    for kind in kinds:
        try:
            devices = list(prefs.get_devices_for_type(kind))
        except (TypeError, ValueError):   # a kind this build does not know
            devices = []
        gpus = [d for d in devices if d.type == kind]
        seen += [f"{d.type}:{d.name}" for d in devices]
        if gpus:
            prefs.compute_device_type = kind
            for d in devices:
                d.use = d.type == kind
            scene.cycles.device = "GPU"
            return kind
    if device != "auto":
        raise RuntimeError(f"render.blender.device={device}: Cycles finds no {device.upper()} device "
                           f"(devices: {', '.join(seen) or 'none'}); use render.blender.device=auto or cpu")
    scene.cycles.device = "CPU"
    return "CPU"


def configure_render(scene, s: CyclesSettings, device: str) -> None:
    """Render settings of ``scene`` from ``s`` (engine, sampling, light paths, film, output)."""
    r, c = scene.render, scene.cycles
    r.engine = "CYCLES"
    c.samples = int(s.samples)
    c.use_adaptive_sampling = s.adaptive_threshold > 0
    if s.adaptive_threshold > 0:
        c.adaptive_threshold = float(s.adaptive_threshold)
    c.use_denoising = bool(s.denoise)
    if s.denoise:
        c.denoiser = "OPENIMAGEDENOISE"
        c.denoising_input_passes = "RGB_ALBEDO_NORMAL"
        # Prefilter FAST: the albedo and normal guides are used as rendered, not denoised first
        # (ACCURATE denoises them too). Costs against quality: docs/blender.md.
        c.denoising_prefilter = s.denoise_prefilter
        c.denoising_quality = s.denoise_quality
        c.denoising_use_gpu = device != "CPU"
    c.adaptive_min_samples = int(s.min_samples)
    c.sampling_pattern = s.sampling_pattern
    c.use_guiding = bool(s.guiding)
    c.use_light_tree = bool(s.light_tree)
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = float(s.clamp_indirect)
    c.blur_glossy = float(s.filter_glossy)
    c.max_bounces = int(s.max_bounces)
    for name in ("transmission_bounces", "transparent_max_bounces"):
        setattr(c, name, int(s.max_bounces))
    c.diffuse_bounces = int(s.max_bounces if s.diffuse_bounces < 0 else s.diffuse_bounces)
    c.glossy_bounces = int(s.max_bounces if s.glossy_bounces < 0 else s.glossy_bounces)
    c.volume_bounces = 0
    # Off by default: noise for no visible gain on a tabletop (benchmarks/cycles_quality.py).
    c.caustics_reflective = c.caustics_refractive = bool(s.caustics)
    c.use_auto_tile = True
    c.tile_size = int(s.tile_px)
    c.pixel_filter_type = "BLACKMAN_HARRIS"
    c.filter_width = float(s.filter_px)
    r.threads_mode = "FIXED" if s.threads > 0 else "AUTO"
    if s.threads > 0:
        r.threads = int(s.threads)
    # Keep the synced scene (BVH, compiled shaders, images) between views and frames: only the
    # first render after a build pays for them (measured in docs/blender.md).
    r.use_persistent_data = bool(s.persistent_data)
    r.use_compositing = r.use_sequencer = False
    r.resolution_percentage = 100
    r.dither_intensity = 0.0
    r.use_file_extension = False
