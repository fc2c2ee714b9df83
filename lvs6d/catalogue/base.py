"""The catalogue interface: where objects come from.

Every object source (the procedural catalogue, and later scanned-mesh folders) implements
:class:`Catalogue`. A catalogue lists object keys in a fixed order; the dataset's BOP
``obj_id`` of an object is its position in that order plus one, so ids are stable for a given
source and configuration.

An :class:`ObjectAsset` is what renderers, writers and the shape sampler consume: a mesh in
metres in the model frame (origin at the centre of its axis-aligned bounding box, BOP's rule)
with its appearance.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import trimesh


@dataclass(frozen=True)
class Material:
    """Surface appearance, shared by every backend.

    base_color : (3,) linear 0..1 RGB, the fallback colour of a mesh with neither per-vertex
        colours nor a UV texture (both live on the mesh's ``visual``, not here).
    roughness, metallic : 0..1.
    name : a label, recorded, not used for shading.
    """

    base_color: tuple[float, float, float] = (0.7, 0.7, 0.7)
    roughness: float = 0.5
    metallic: float = 0.0
    name: str = "default"


@dataclass(frozen=True)
class ObjectKey:
    """Identifies one object instance of one source."""

    source: str
    category: str
    instance: str

    def __str__(self) -> str:
        return f"{self.source}/{self.category}/{self.instance}"


@dataclass(frozen=True, eq=False)
class ObjectAsset:
    """A ready-to-render object.

    mesh : trimesh.Trimesh
        Metres, model frame: origin at the AABB centre. Per-vertex colours
        (``mesh.visual.vertex_colors``, (V, 4) uint8 sRGB) or a UV texture carry appearance.
    material : Material
        Roughness and metalness (and a fallback colour when the mesh has none).
    watertight : bool
        Whether ``mesh`` is a closed 2-manifold (its inside is well defined).
    source_path : str | None
        File the mesh came from; ``None`` for procedural objects.
    """

    key: ObjectKey
    mesh: trimesh.Trimesh
    material: Material = field(default_factory=Material)
    watertight: bool = True
    source_path: str | None = None

    @property
    def category(self) -> str:
        return self.key.category

    @property
    def sphere_radius_m(self) -> float:
        """Bounding-sphere radius about the model origin: largest vertex distance, metres."""
        return float(np.linalg.norm(self.mesh.vertices, axis=1).max())

    @property
    def size_m(self) -> np.ndarray:
        """(3,) float64, metres: AABB extents along the model's x, y, z."""
        return np.asarray(self.mesh.extents, dtype=np.float64)


class Catalogue(ABC):
    """A source of objects, listed in a fixed order."""

    @abstractmethod
    def categories(self) -> list[str]:
        """Category names, sorted."""

    @abstractmethod
    def keys(self) -> list[ObjectKey]:
        """Every object of the source, in a fixed order (defines BOP obj_ids)."""

    @abstractmethod
    def load(self, key: ObjectKey) -> ObjectAsset:
        """The asset of ``key``; deterministic, may be cached."""

    def instances(self, category: str) -> list[ObjectKey]:
        """The keys of one category, in catalogue order."""
        return [k for k in self.keys() if k.category == category]

    def obj_id(self, key: ObjectKey) -> int:
        """BOP obj_id (1-based) of ``key``."""
        return self._index()[key]

    def key_of(self, obj_id: int) -> ObjectKey:
        """Inverse of :meth:`obj_id`."""
        return self.keys()[obj_id - 1]

    def _index(self) -> dict[ObjectKey, int]:
        idx = getattr(self, "_obj_index", None)
        if idx is None:
            idx = {k: i + 1 for i, k in enumerate(self.keys())}
            self._obj_index = idx
        return idx
