"""Choosing the RGB backend from the configuration, through the renderer registry.

:data:`lvs6d.config.renderers.RENDERERS` maps each name to its factory and options. "auto" is
the first entry, by ``auto_rank``, whose ``requires`` module is importable (Blender when
``bpy`` is there, pyrender otherwise); naming a backend whose module is missing fails at once,
naming what to install. Only :func:`lvs6d.optional.is_available` (``importlib.util.find_spec``)
looks for a module here: nothing in this process imports bpy (the Blender backend runs it in a
worker subprocess).
"""

from __future__ import annotations

import logging

from lvs6d.config.registry import Entry
from lvs6d.config.renderers import RENDERERS
from lvs6d.optional import is_available
from lvs6d.render.base import Renderer

log = logging.getLogger(__name__)


class BackendUnavailableError(NotImplementedError):
    """The requested renderer backend is not available in this build or environment."""


def _usable(entry: Entry) -> bool:
    """Whether the module ``entry`` requires (if any) is importable, without importing it."""
    need = entry.meta.get("requires")
    return need is None or is_available(need)


def resolve_renderer_name(name: str) -> str:
    """The backend ``name`` stands for: "auto" -> the first usable entry by ``auto_rank``
    (Blender when ``bpy`` is importable, else pyrender); a registered name stands for itself."""
    if name != "auto":
        RENDERERS.get(name)          # a ValueError naming the known ones
        return name
    ranked = sorted(RENDERERS.entries(), key=lambda e: e.meta.get("auto_rank", 100))
    for entry in ranked:
        if _usable(entry):
            log.info("renderer 'auto' resolved to %r", entry.name)
            return entry.name
    raise BackendUnavailableError("render.renderer = 'auto': no registered renderer is usable here")


def require_usable(name: str) -> Entry:
    """The registry entry of ``name``, or :class:`BackendUnavailableError` naming what to install."""
    entry = RENDERERS.get(name)
    if not _usable(entry):
        hint = entry.meta.get("install_hint") or f"install {entry.meta.get('requires')}"
        others = [e.name for e in RENDERERS.entries() if e.name != name and _usable(e)]
        raise BackendUnavailableError(
            f"render.renderer = {name!r} needs the module {entry.meta.get('requires')!r}, which is not installed: "
            f"{hint}." + (f" Or use --renderer {others[0]} ('auto' picks what is installed)." if others else ""))
    return entry


def build_renderer(cfg, camera) -> Renderer:
    """The RGB backend for ``RenderConfig`` ``cfg`` and ``CameraConfig`` ``camera``: the
    registered factory of ``cfg.renderer`` (after resolving "auto"), called with both configs;
    the backend reads its own options from ``cfg.<name>`` (e.g. ``render.blender``)."""
    name = resolve_renderer_name(cfg.renderer)
    entry = require_usable(name)
    return entry.load()(cfg, camera)
