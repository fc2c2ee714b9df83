"""Choosing the RGB backend from the configuration.

"auto" is Blender (Cycles, photoreal) when ``bpy`` is importable and pyrender (OpenGL
rasteriser) otherwise; "blender" without bpy fails at once, naming the extra to install. Only
:func:`lvs6d.optional.is_available` (``importlib.util.find_spec``) looks for bpy here: nothing in
this process imports it (the Blender backend runs it in a worker subprocess).
"""

from __future__ import annotations

import logging

from lvs6d.optional import is_available
from lvs6d.render.base import Renderer

log = logging.getLogger(__name__)

RENDERERS: tuple[str, ...] = ("auto", "pyrender", "blender")
BLENDER_EXTRA_HINT = "pip install 'lvs6d[blender]' (bpy==5.0.1, Python 3.11)"


class BackendUnavailableError(NotImplementedError):
    """The requested renderer backend is not available in this build or environment."""


def _bpy_available() -> bool:
    """Whether ``bpy`` (Blender as a Python module) is importable, without importing it."""
    return is_available("bpy")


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


def require_bpy() -> None:
    """Raise :class:`BackendUnavailableError` naming the extra when ``bpy`` is not importable."""
    if not _bpy_available():
        raise BackendUnavailableError(
            f"render.renderer = 'blender' needs Blender as a Python module, which is not installed: "
            f"{BLENDER_EXTRA_HINT}. Or use --renderer pyrender (the OpenGL rasteriser; 'auto' picks "
            f"it when bpy is absent).")


def build_renderer(cfg, camera) -> Renderer:
    """The RGB backend for ``RenderConfig`` ``cfg`` and ``CameraConfig`` ``camera``.

    "pyrender" -> :class:`~lvs6d.render.pyrender_backend.PyrenderRenderer` on ``cfg.gl`` with
    the camera's near/far clipping; "blender" -> :class:`~lvs6d.render.blender_backend.BlenderRenderer`
    (its worker process starts at the first render), or :class:`BackendUnavailableError` naming
    the ``blender`` extra when bpy is absent; "auto" -> Blender when ``bpy`` is importable, else
    pyrender.
    """
    name = resolve_renderer_name(cfg.renderer)
    if name == "blender":
        require_bpy()
        from lvs6d.render.blender_backend import build_blender_renderer
        return build_blender_renderer(cfg, camera)
    from lvs6d.render.pyrender_backend import PyrenderRenderer
    return PyrenderRenderer(gl=cfg.gl, near_m=camera.near_m, far_m=camera.far_m)
