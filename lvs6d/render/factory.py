"""Choosing the RGB backend from the configuration."""

from __future__ import annotations

import importlib.util
import logging

from lvs6d.render.base import Renderer

log = logging.getLogger(__name__)

RENDERERS: tuple[str, ...] = ("auto", "pyrender", "blender")


class BackendUnavailableError(NotImplementedError):
    """The requested renderer backend is not available in this build or environment."""


def _bpy_available() -> bool:
    """Whether ``bpy`` (Blender as a Python module) is importable, without importing it."""
    try:
        return importlib.util.find_spec("bpy") is not None
    except (ImportError, ValueError):
        return False


def resolve_renderer_name(name: str) -> str:
    """The backend ``name`` stands for: "auto" -> "blender" when ``bpy`` is importable, else
    "pyrender"; "pyrender" and "blender" stand for themselves.
    """
    if name not in RENDERERS:
        raise ValueError(f"renderer must be one of {RENDERERS}, got {name!r}")
    if name != "auto":
        return name
    resolved = "blender" if _bpy_available() else "pyrender"
    log.info("renderer 'auto' resolved to %r (bpy %s)", resolved,
             "importable" if resolved == "blender" else "not importable")
    return resolved


def build_renderer(cfg, camera) -> Renderer:
    """The RGB backend for ``RenderConfig`` ``cfg`` and ``CameraConfig`` ``camera``.

    "pyrender" -> :class:`~lvs6d.render.pyrender_backend.PyrenderRenderer` on ``cfg.gl`` with
    the camera's near/far clipping; "blender" -> :class:`BackendUnavailableError` (the Blender
    backend is added by a later issue); "auto" -> Blender when ``bpy`` is importable, else
    pyrender.
    """
    name = resolve_renderer_name(cfg.renderer)
    if name == "blender":
        raise BackendUnavailableError(
            "the Blender (Cycles) renderer backend is not available yet: it is added by a later "
            "issue. Use render.renderer = 'pyrender' (or 'auto', which falls back to pyrender).")
    from lvs6d.render.pyrender_backend import PyrenderRenderer
    return PyrenderRenderer(gl=cfg.gl, near_m=camera.near_m, far_m=camera.far_m)
