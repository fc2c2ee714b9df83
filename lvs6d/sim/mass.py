"""Mass, centre of mass and inertia of one object: a closed solid, a closed wall, or an open
scan's shell.

Dataset models (and scans as trimesh loads them) split vertices at texture and colour seams,
so by index their surface is open even when it is closed in space. The coincident vertices are
merged first (:func:`lvs6d.shapes.normalise.geometry_only`); then

- **solid**: the merged surface is closed (watertight, consistently wound): mass = its volume
  x the category's bulk density (:data:`lvs6d.sim.materials.DENSITY_KG_M3`), or x the density
  of the material its name, metadata or category names (:func:`lvs6d.sim.materials.material_of`,
  :data:`~lvs6d.sim.materials.MATERIALS`); inertia of the uniform solid;
- **wall**: it is closed, of a hollow category (:data:`~lvs6d.sim.materials.HOLLOW_CATEGORIES`:
  bowls, mugs, pans, ...), a material is named and the mesh's volume exceeds its area x the
  material's vessel wall (:data:`~lvs6d.sim.materials.WALL_M`): the mesh is a solid block of
  the vessel, its inside included, so mass = area x wall x the material's density, inertia of
  that uniform thin shell. A closed mesh below that volume already is its walls (a scan taken
  inside and out, this project's procedural vessels) and is massed as a solid of the material;
- **shell**: it is still open (an open scan: no inside, no volume): mass = its surface area x
  the category's wall thickness (:data:`lvs6d.sim.materials.SHELL`) x the wall material's
  density (the named material's, else the category's), inertia of that uniform thin shell.

Every method has mass = ``volume_m3`` x ``density_kg_m3``. Without a material word (or for a
:data:`~lvs6d.sim.materials.BULK_CATEGORIES` closed mesh, whose mass is its contents) the
category's values are used as before: ``material`` None, ``material_source`` "default".

Measured (tests/sim/test_material_density.py): the GSO porcelain utensil holder scaled to the
88.7 mm ramekin of issue 21 (category bowl, 61.2 cm^3 of walls): 37 g at the bowl's 600 kg/m^3,
147 g as porcelain (a real ramekin: 150 - 180 g); the same holder at its 175 mm (471.7 cm^3):
236 g -> 1.13 kg.

Before this, an unmerged closed model (a frying pan: 159 cm^3) was massed as its convex hull
(1452 cm^3, 9.1x too heavy), and an open scan too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvs6d.shapes.normalise import geometry_only
from lvs6d.sim.materials import BULK_CATEGORIES, HOLLOW_CATEGORIES, MaterialChoice, density_kg_m3, material_of, shell_of

MIN_VOLUME_RATIO = 1e-6   # |volume| / AABB volume below this: no usable volume (a flat closed sheet)


@dataclass(frozen=True, eq=False)
class MassProperties:
    """How heavy one object is and how its mass is spread.

    method : "solid" (closed volume x density), "wall" (closed, hollow category: area x the
        material's wall x density) or "shell" (open: area x the category's thickness x density).
    mass_kg : kg.
    com_m : (3,) float64, metres, object frame: centre of mass.
    inertia_kg_m2 : (3, 3) float64, kg m^2, about the centre of mass, object-frame axes.
    volume_m3 : m^3, the closed volume (solid) or area x thickness (wall, shell).
    area_m2 : m^2, surface area of the merged mesh.
    density_kg_m3 : kg/m^3, the category's bulk density (solid without a material), else the
        material's density (solid, wall, shell).
    shell_thickness_m : metres, the wall thickness (wall, shell), 0 for a solid.
    material : the material used (a key of :data:`lvs6d.sim.materials.MATERIALS`; for a shell
        without a named one, None), or None: the category's bulk density.
    material_source : "name", "metadata", "category" (what named ``material``) or "default"
        (the category's values).
    """

    method: str
    mass_kg: float
    com_m: np.ndarray
    inertia_kg_m2: np.ndarray
    volume_m3: float
    area_m2: float
    density_kg_m3: float
    shell_thickness_m: float
    material: str | None = None
    material_source: str = "default"


def closed_solid(mesh):
    """The merged geometry of ``mesh`` (trimesh.Trimesh, any unit), wound outward, when it
    encloses a volume; else None. ``mesh`` is not modified."""

    g = geometry_only(mesh.vertices, mesh.faces)
    if len(g.faces) == 0 or not (g.is_watertight and g.is_winding_consistent):
        return None
    vol = float(g.volume)
    box = float(np.prod(np.maximum(g.extents, 1e-12)))
    if not np.isfinite(vol) or abs(vol) <= MIN_VOLUME_RATIO * box:
        return None
    if vol < 0:   # inward winding flips the sign of every volume integral
        g.invert()
    return g


def shell_integrals(vertices: np.ndarray, faces: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(area, centroid (3,), second moment (3, 3) about the centroid) of a triangle surface.

    vertices : (V, 3) float64, any unit L. faces : (F, 3) int. The second moment is
    C = integral of (x - c)(x - c)^T dA (unit L^4); a uniform shell of areal density s has
    mass s * area and inertia s * (trace(C) I - C).
    """
    t = np.asarray(vertices, np.float64)[np.asarray(faces, np.int64)]        # (F, 3, 3)
    a = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)   # (F,)
    area = float(a.sum())
    if area <= 0:
        raise ValueError("a surface of zero area has no shell mass")
    centroid = (a[:, None] * t.mean(axis=1)).sum(axis=0) / area               # (3,)
    p = t - centroid                                                          # (F, 3, 3)
    s = p.sum(axis=1)                                                         # (F, 3)
    # Exact over a triangle: integral of x x^T dA = A / 12 (sum_i v_i v_i^T + s s^T), s = sum_i v_i.
    second = np.einsum("f,fij->ij", a / 12.0,
                       np.einsum("fki,fkj->fij", p, p) + np.einsum("fi,fj->fij", s, s))
    return area, centroid, second


def mass_properties(mesh, category: str, name: str = "", metadata: str = "",
                    material: MaterialChoice | None = None) -> MassProperties:
    """Mass properties of ``mesh`` (trimesh.Trimesh, metres, object frame) of ``category``.

    name : the model's name (a GSO folder name: "..._White_Porcelain_Utensil_Holder_900028"),
        searched for a material word; "" none.
    metadata : the model's metadata text (:func:`lvs6d.sim.materials.pbtxt_material_text`); "" none.
    material : the choice to use instead of :func:`lvs6d.sim.materials.material_of` of the above.
    """
    choice = material if material is not None else material_of(category, name, metadata)
    solid = closed_solid(mesh)
    if solid is not None:
        vol, area = float(solid.volume), float(solid.area)
        if choice.material is None or category in BULK_CATEGORIES:
            rho, used, source = density_kg_m3(category), None, "default"
        else:
            rho, used, source = choice.density_kg_m3, choice.material, choice.source
            wall = choice.wall_m
            if category in HOLLOW_CATEGORIES and area * wall < vol:
                return _thin_shell("wall", np.asarray(solid.vertices), np.asarray(solid.faces), wall, rho,
                                   used, source)
        # trimesh's moment_inertia: unit density, about the centre of mass, mesh axes.
        return MassProperties(method="solid", mass_kg=vol * rho,
                              com_m=np.asarray(solid.center_mass, np.float64),
                              inertia_kg_m2=np.asarray(solid.moment_inertia, np.float64) * rho,
                              volume_m3=vol, area_m2=area, density_kg_m3=rho,
                              shell_thickness_m=0.0, material=used, material_source=source)
    shell = shell_of(category)
    if choice.material is None:
        return _thin_shell("shell", np.asarray(mesh.vertices), np.asarray(mesh.faces), shell.thickness_m,
                           shell.density_kg_m3, None, "default")
    return _thin_shell("shell", np.asarray(mesh.vertices), np.asarray(mesh.faces), shell.thickness_m,
                       choice.density_kg_m3, choice.material, choice.source)


def _thin_shell(method: str, vertices: np.ndarray, faces: np.ndarray, thickness_m: float, rho: float,
                material: str | None, source: str) -> MassProperties:
    """A uniform thin shell of ``thickness_m`` x ``rho`` over a surface (metres)."""
    area, com, second = shell_integrals(vertices, faces)
    s = thickness_m * rho
    inertia = s * (np.trace(second) * np.eye(3) - second)
    return MassProperties(method=method, mass_kg=area * s, com_m=com, inertia_kg_m2=inertia,
                          volume_m3=area * thickness_m, area_m2=area, density_kg_m3=float(rho),
                          shell_thickness_m=float(thickness_m), material=material, material_source=source)
