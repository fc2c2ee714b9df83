"""Object catalogues: where the objects of a scene come from."""

from __future__ import annotations

from lvs6d.catalogue.base import Catalogue, Material, ObjectAsset, ObjectKey
from lvs6d.config.sources import SOURCES, is_scanned

__all__ = ["Catalogue", "Material", "ObjectAsset", "ObjectKey", "build_catalogue", "build_source", "catalogue_problems",
           "require_usable"]


def build_catalogue(objects_cfg) -> Catalogue:
    """Factory: the catalogue named by ``objects_cfg.catalogue`` (an ``ObjectsConfig``).

    A source registered in :data:`lvs6d.config.sources.SOURCES`: "procedural" (embedded), or a
    scanned one ("gso", "omni", "folder": meshes under ``objects.<source>.dir``); or "combined"
    (the sources of ``objects.sources``, in order).
    """
    name = objects_cfg.catalogue
    if name == "combined":
        from lvs6d.catalogue.combined import build_combined_catalogue
        return build_combined_catalogue(objects_cfg)
    if getattr(objects_cfg, "sources", ()):
        raise ValueError("objects.sources: only used with objects.catalogue=combined")
    return build_source(objects_cfg, name)


def build_source(objects_cfg, name: str, categories=None) -> Catalogue:
    """The catalogue of one registered source ``name``; ``categories`` (None: ``objects.categories``)."""
    import dataclasses

    from lvs6d.catalogue.scanned import build_scanned_catalogue

    entry = SOURCES.get(name)
    if is_scanned(entry):
        return build_scanned_catalogue(objects_cfg, name, categories)
    if categories is not None:
        objects_cfg = dataclasses.replace(objects_cfg, categories=tuple(categories))
    return entry.load()(objects_cfg)


def catalogue_problems(catalogue: Catalogue) -> list:
    """The bad assets a catalogue met (``AssetProblem``s; none for the procedural one)."""
    fn = getattr(catalogue, "problems", None)
    return list(fn()) if fn else []


def require_usable(catalogue: Catalogue) -> None:
    """Raise ValueError when ``catalogue`` has no usable object at all. For scanned sources the
    one-line message names each folder, why it holds nothing usable and how to check it."""
    if catalogue.keys():
        return
    parts = getattr(catalogue, "parts", (catalogue,))      # a combined catalogue's sources
    lines = [m for m in (getattr(p, "no_usable_asset_message", lambda: None)() for p in parts) if m]
    raise ValueError(" | ".join(lines) if lines else "objects: the catalogue holds no object to sample")
