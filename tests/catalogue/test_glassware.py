"""The glass, plastic and metal categories (lvs6d.catalogue.generators.glassware)."""

from __future__ import annotations

import numpy as np
import pytest

from lvs6d.catalogue.generators.glassware import CATEGORIES, PREFERRED_MATERIAL
from lvs6d.scene.materials import MATERIAL_KINDS

NAMES = sorted(CATEGORIES)


@pytest.mark.parametrize("name", NAMES)
def test_instances_are_watertight_hollow_in_range_and_seeded(name):
    make, (lo, hi), _ = CATEGORIES[name]
    meshes = [make(np.random.default_rng(s)).mesh for s in range(3)]
    for m in meshes:
        assert m.is_watertight and m.volume > 0
        assert lo - 1e-6 <= m.extents.max() <= hi + 1e-6
        assert abs(m.bounds[0][2]) < 1e-9                 # resting on z = 0
        # vessels with walls: the solid fills little of its hull (a solid would be ~0.8)
        assert m.volume / m.convex_hull.volume < 0.35
    assert not np.allclose(meshes[0].extents, meshes[1].extents)
    again = make(np.random.default_rng(0)).mesh
    assert np.array_equal(again.vertices, meshes[0].vertices)


@pytest.mark.parametrize("name", ["drinking_glass", "glass_jar"])
def test_the_wall_is_as_thick_as_modelled(name):
    """A horizontal ray through the axis at mid height crosses glass twice per side, and the
    wall between the crossings is 1-5 mm thick: the thickness refraction sees is real."""
    m = CATEGORIES[name][0](np.random.default_rng(2)).mesh
    z = 0.5 * m.extents[2]
    hits, _, _ = m.ray.intersects_location([[-1.0, 0.0, z]], [[1.0, 0.0, 0.0]])
    xs = np.sort(hits[:, 0])
    assert len(xs) == 4
    walls = (xs[1] - xs[0], xs[3] - xs[2])
    assert all(0.001 <= w <= 0.005 for w in walls), walls


def test_preferred_materials_are_known_kinds():
    assert set(PREFERRED_MATERIAL) == set(CATEGORIES)
    assert set(PREFERRED_MATERIAL.values()) <= set(MATERIAL_KINDS)
