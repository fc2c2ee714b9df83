"""What a category generator is and what it returns.

A generator is a function ``make(rng) -> GeneratedObject``: every random choice it makes is
drawn from ``rng``, so an instance is a pure function of the generator's seed. The registry
in :mod:`lvs6d.catalogue.generators` maps category names to :class:`CategorySpec`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh

from lvs6d.catalogue import csg
from lvs6d.catalogue.base import Material

COMPLEXITIES = ("simple", "medium", "complex")


@dataclass(frozen=True, eq=False)
class GeneratedObject:
    """One generated instance.

    mesh : trimesh.Trimesh
        Metres, z up, natural resting pose, watertight, with (V, 4) uint8 sRGB vertex colours.
    material : Material
        Roughness / metalness and the instance's dominant colour (linear RGB).
    """

    mesh: trimesh.Trimesh
    material: Material


@dataclass(frozen=True)
class CategorySpec:
    """A registered category.

    name : str
        Category name, the registry key.
    make : Callable[[np.random.Generator], GeneratedObject]
        The generator.
    size_range_m : tuple[float, float]
        Range of the largest AABB extent of an instance, metres (real-world sizes).
    complexity : str
        One of ``COMPLEXITIES``; how much geometry the category has.
    """

    name: str
    make: Callable[[np.random.Generator], GeneratedObject]
    size_range_m: tuple[float, float]
    complexity: str

    def __post_init__(self) -> None:
        if self.complexity not in COMPLEXITIES:
            raise ValueError(f"{self.name}: complexity {self.complexity!r} not in {COMPLEXITIES}")
        lo, hi = self.size_range_m
        if not 0.0 < lo < hi:
            raise ValueError(f"{self.name}: bad size_range_m {self.size_range_m}")


def finish(solid: csg.Solid, size_range_m: tuple[float, float], *, name: str,
           base_rgb: tuple[float, float, float], roughness: float, metallic: float = 0.0,
           color_fn: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None
           ) -> GeneratedObject:
    """Put ``solid`` on z = 0 (centred in x, y), keep it in range, convert it.

    Generators build at real-world size; if the largest extent still falls outside
    ``size_range_m`` (metres) the solid is scaled uniformly to the nearest bound.
    base_rgb : (3,) sRGB 0..1, the dominant colour; stored linearised in the material.
    """
    lo, hi = csg.bounds(solid)
    extent = float((hi - lo).max())
    target = float(np.clip(extent, *size_range_m))
    if target != extent:
        solid = solid.scale(target / extent)
    mesh = csg.to_trimesh(csg.on_ground(solid), color_fn)
    linear = tuple(float(c) ** 2.2 for c in base_rgb)
    return GeneratedObject(mesh=mesh, material=Material(base_color=linear, roughness=roughness,
                                                        metallic=metallic, name=name))
