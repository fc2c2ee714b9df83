"""Backend selection (lvs6d.render.factory)."""

from __future__ import annotations

import pytest

from lvs6d.config import CameraConfig, RenderConfig
from lvs6d.render import BackendUnavailableError, build_renderer, resolve_renderer_name
from lvs6d.render import factory


def test_resolve_names(monkeypatch):
    assert resolve_renderer_name("pyrender") == "pyrender"
    assert resolve_renderer_name("blender") == "blender"
    monkeypatch.setattr(factory, "_bpy_available", lambda: False)
    assert resolve_renderer_name("auto") == "pyrender"
    monkeypatch.setattr(factory, "_bpy_available", lambda: True)
    assert resolve_renderer_name("auto") == "blender"
    with pytest.raises(ValueError):
        resolve_renderer_name("cycles")


def test_auto_is_pyrender_without_bpy():
    assert factory._bpy_available() is False      # not installed on the build machines
    assert resolve_renderer_name("auto") == "pyrender"


def test_blender_is_not_available_yet():
    with pytest.raises(BackendUnavailableError, match="not available yet"):
        build_renderer(RenderConfig(renderer="blender"), CameraConfig())
    assert issubclass(BackendUnavailableError, NotImplementedError)


def test_build_pyrender(gl_platform):
    cam = CameraConfig()
    with build_renderer(RenderConfig(renderer="pyrender", gl=gl_platform), cam) as r:
        assert r.name == "pyrender"
        assert (r.near_m, r.far_m) == (cam.near_m, cam.far_m)
