"""Backend selection (lvs6d.render.factory): auto picks Blender when bpy is importable, and
"blender" without bpy fails at once naming the extra."""

from __future__ import annotations

import importlib.util
import sys

import pytest

from lvs6d.config import CameraConfig, RenderConfig
from lvs6d.config.renderers import RENDERERS
from lvs6d.render import (
    BackendUnavailableError,
    build_renderer,
    factory,
    resolve_renderer_name,
)

HAVE_BPY = importlib.util.find_spec("bpy") is not None


def test_resolve_names(monkeypatch):
    assert resolve_renderer_name("pyrender") == "pyrender"
    assert resolve_renderer_name("blender") == "blender"
    monkeypatch.setattr(factory, "is_available", lambda module: False)
    assert resolve_renderer_name("auto") == "pyrender"
    monkeypatch.setattr(factory, "is_available", lambda module: True)
    assert resolve_renderer_name("auto") == "blender"
    with pytest.raises(ValueError):
        resolve_renderer_name("cycles")


def test_auto_follows_whether_bpy_is_installed():
    assert factory._usable(RENDERERS.get("blender")) is HAVE_BPY
    assert resolve_renderer_name("auto") == ("blender" if HAVE_BPY else "pyrender")


def test_blender_without_bpy_names_the_extra(monkeypatch):
    monkeypatch.setattr(factory, "is_available", lambda module: False)
    with pytest.raises(BackendUnavailableError, match=r"pip install 'lvs6d\[blender\]'"):
        build_renderer(RenderConfig(renderer="blender"), CameraConfig())
    assert issubclass(BackendUnavailableError, NotImplementedError)


def test_render_command_with_blender_but_no_bpy_fails_at_once(monkeypatch, tmp_path, capsys):
    from lvs6d.cli import main
    monkeypatch.setattr(factory, "is_available", lambda module: False)
    rc = main(["render", "--out", str(tmp_path / "ds"), "--scenes", "1", "--renderer", "blender", "--quiet"])
    assert rc == 2
    assert "lvs6d[blender]" in capsys.readouterr().err
    assert not (tmp_path / "ds" / "train").exists()            # nothing rendered or written


def test_nothing_imports_bpy_in_this_process():
    # The backend runs Blender in a worker subprocess; choosing or building it imports nothing.
    assert "bpy" not in sys.modules


@pytest.mark.skipif(not HAVE_BPY, reason="bpy is not installed (pip install 'lvs6d[blender]')")
@pytest.mark.slow
def test_build_blender_reads_the_render_settings():
    cfg = RenderConfig.of(renderer="auto", blender={
        "samples": 7, "denoise": False, "max_bounces": 3, "device": "cpu", "threads": 2, "restart_every": 5,
        "filter_px": 0.5, "adaptive_threshold": 0.02, "timeout_s": 60.0})
    r = build_renderer(cfg, CameraConfig(near_m=0.1, far_m=5.0))
    try:
        assert r.name == "blender" and r.worker_pid is None      # no worker before a render
        s = r.settings
        assert (s.samples, s.denoise, s.max_bounces, s.device, s.threads, s.filter_px) == (7, False, 3, "cpu", 2, 0.5)
        assert (s.adaptive_threshold, s.near_m, s.far_m) == (0.02, 0.1, 5.0)
        assert (r.restart_every, r.timeout_s) == (5, 60.0)
    finally:
        r.close()
    assert "bpy" not in sys.modules


def test_build_pyrender(gl_platform):
    cam = CameraConfig()
    with build_renderer(RenderConfig(renderer="pyrender", gl=gl_platform), cam) as r:
        assert r.name == "pyrender"
        assert (r.near_m, r.far_m) == (cam.near_m, cam.far_m)
