"""Cycles' settings: CyclesSettings rejects bad values by name, and configure_render puts every
field into bpy's scene, which then renders (in a subprocess: nothing here imports bpy)."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import pytest

from lvs6d.render.blender_payload import CyclesSettings


def test_settings_reject_bad_values_by_name():
    for kw, word in ((dict(denoise_prefilter="SHARP"), "denoise_prefilter"), (dict(denoise_quality="best"), "denoise_quality"),
                     (dict(device="metal"), "device"), (dict(samples=0), "samples"),
                     (dict(diffuse_bounces=-2), "diffuse_bounces"), (dict(tile_px=0), "tile_px"),
                     (dict(sampling_pattern="SOBOL_BURLEY"), "sampling_pattern"),
                     (dict(clamp_indirect=-1.0), "clamp_indirect")):
        with pytest.raises(ValueError, match=word):
            CyclesSettings(**kw)


_PROBE = r"""
import json, sys, bpy
from lvs6d.render.blender_cycles import configure_render
from lvs6d.render.blender_payload import CyclesSettings
s = CyclesSettings(**json.loads(sys.argv[1]))
scene = bpy.context.scene
configure_render(scene, s, "CPU")
scene.cycles.device = "CPU"
r, c = scene.render, scene.cycles
r.resolution_x, r.resolution_y = 32, 20
r.filepath = sys.argv[2]
bpy.ops.render.render(write_still=True)
print("SETTINGS " + json.dumps({k: getattr(c, k) for k in (
    "samples", "use_adaptive_sampling", "adaptive_threshold", "adaptive_min_samples", "use_denoising",
    "denoising_prefilter", "denoising_quality", "max_bounces", "diffuse_bounces", "glossy_bounces",
    "transmission_bounces", "caustics_reflective", "caustics_refractive", "tile_size", "sampling_pattern",
    "use_guiding", "use_light_tree", "sample_clamp_indirect", "blur_glossy")}
    | {"use_persistent_data": r.use_persistent_data, "threads": r.threads, "threads_mode": r.threads_mode}))
"""


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy is not installed (pip install 'lvs6d[blender]')")
def test_every_setting_reaches_bpy_and_renders(tmp_path):
    s = dict(samples=3, adaptive_threshold=0.05, denoise=True, max_bounces=5, diffuse_bounces=2, glossy_bounces=3,
             denoise_prefilter="ACCURATE", denoise_quality="BALANCED", min_samples=2, caustics=True,
             persistent_data=False, tile_px=64, threads=1, sampling_pattern="BLUE_NOISE", guiding=True,
             light_tree=False, clamp_indirect=3.0, filter_glossy=0.5)
    out = tmp_path / "probe.png"
    p = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(s), str(out)], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    got = json.loads(next(line for line in p.stdout.splitlines() if line.startswith("SETTINGS "))[9:])
    assert got["samples"] == 3 and got["use_adaptive_sampling"] and got["adaptive_threshold"] == pytest.approx(0.05)
    assert got["adaptive_min_samples"] == 2 and got["use_denoising"]
    assert (got["denoising_prefilter"], got["denoising_quality"]) == ("ACCURATE", "BALANCED")
    assert (got["max_bounces"], got["diffuse_bounces"], got["glossy_bounces"], got["transmission_bounces"]) == (5, 2, 3, 5)
    assert got["caustics_reflective"] and got["caustics_refractive"] and got["tile_size"] == 64
    assert not got["use_persistent_data"] and (got["threads_mode"], got["threads"]) == ("FIXED", 1)
    assert (got["sampling_pattern"], got["use_guiding"], got["use_light_tree"]) == ("BLUE_NOISE", True, False)
    assert (got["sample_clamp_indirect"], got["blur_glossy"]) == pytest.approx((3.0, 0.5))
    assert out.stat().st_size > 100    # Cycles accepted the settings and wrote an image


def test_render_config_fields_reach_the_worker_settings():
    from lvs6d.config import ConfigError, build_config
    from lvs6d.render.blender_backend import build_blender_renderer

    cfg = build_config(overrides={"render": {"blender": {
        "min_samples": 8, "caustics": True, "denoise_prefilter": "ACCURATE", "denoise_quality": "BALANCED",
        "diffuse_bounces": 2, "glossy_bounces": 3, "persistent_data": False, "tile_px": 256,
        "sampling_pattern": "BLUE_NOISE"}}})
    s = build_blender_renderer(cfg.render, cfg.camera).settings
    assert (s.min_samples, s.caustics, s.denoise_prefilter, s.denoise_quality) == (8, True, "ACCURATE", "BALANCED")
    assert (s.diffuse_bounces, s.glossy_bounces, s.persistent_data, s.tile_px) == (2, 3, False, 256)
    assert s.sampling_pattern == "BLUE_NOISE"
    with pytest.raises(ConfigError, match="render.blender.denoise_prefilter"):
        build_config(overrides={"render": {"blender": {"denoise_prefilter": "SHARP"}}})
