"""Object catalogues: where the objects of a scene come from."""

from __future__ import annotations

from lvs6d.catalogue.base import Catalogue, Material, ObjectAsset, ObjectKey

__all__ = ["Catalogue", "Material", "ObjectAsset", "ObjectKey", "build_catalogue"]


def build_catalogue(objects_cfg) -> Catalogue:
    """Factory: the catalogue named by ``objects_cfg.catalogue`` (an ``ObjectsConfig``)."""
    if objects_cfg.catalogue == "procedural":
        from lvs6d.catalogue.procedural import build_procedural_catalogue
        return build_procedural_catalogue(objects_cfg)
    raise ValueError(f"objects.catalogue: unknown catalogue {objects_cfg.catalogue!r}")
