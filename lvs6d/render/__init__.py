"""Rendering: the renderer interface, its backends and the shared ground-truth pass.

- :mod:`lvs6d.render.base`: :class:`Renderer` (RGB backends implement it), :class:`StereoRGB`.
- :mod:`lvs6d.render.groundtruth`: depth, amodal/visible masks and BOP gt_info from geometry,
  identical for every backend.
- :mod:`lvs6d.render.pyrender_backend`: the OpenGL rasteriser backend.
- :mod:`lvs6d.render.environment`, :mod:`lvs6d.render.table`: the background and table.
- :mod:`lvs6d.render.gl_context`: choosing the headless OpenGL platform (OSMesa / EGL).

Nothing here imports OpenGL or pyrender at import time; backends load them on first use.
See ``docs/rendering.md``.
"""

from lvs6d.render.base import Renderer, StereoRGB
from lvs6d.render.factory import BackendUnavailableError, build_renderer, resolve_renderer_name

__all__ = ["Renderer", "StereoRGB", "BackendUnavailableError", "build_renderer",
           "resolve_renderer_name"]
