"""Per-object simulation assets: mesh files written to the export folder, and mass properties.

File names are relative to the export folder: ``meshes/NAME_visual.obj`` (metres, object frame,
vertex colours kept), ``meshes/NAME_col_K.stl`` (convex pieces, metres, object frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvs6d.sim.materials import density_kg_m3

MESH_DIR = "meshes"


@dataclass(frozen=True)
class BodyAssets:
    """What a writer needs for one object.

    visual_file : str, relative path of the visual OBJ.
    collision_files : tuple of str, relative paths of the convex pieces (STL).
    rgba : (4,) float in [0, 1], mean vertex colour (the MJCF geom colour).
    mass_kg : float, kg.
    com_m : (3,) float64, metres, object frame: centre of mass.
    inertia_kg_m2 : (3, 3) float64, kg m^2, about the centre of mass, object-frame axes.
    density_kg_m3 : float, the density used.
    volume_m3 : float, closed volume of the visual mesh (its convex hull when not watertight).
    collision_method : "coacd" or "hull".
    """

    visual_file: str
    collision_files: tuple[str, ...]
    rgba: tuple[float, float, float, float]
    mass_kg: float
    com_m: np.ndarray
    inertia_kg_m2: np.ndarray
    density_kg_m3: float
    volume_m3: float
    collision_method: str


def mean_rgba(mesh) -> tuple[float, float, float, float]:
    """Mean vertex colour of a mesh, in [0, 1]; mid grey without colours."""
    vc = getattr(mesh.visual, "vertex_colors", None)
    if vc is None or len(vc) != len(mesh.vertices):
        return (0.6, 0.6, 0.6, 1.0)
    c = np.asarray(vc, np.float64)[:, :3].mean(axis=0) / 255.0
    return (float(c[0]), float(c[1]), float(c[2]), 1.0)


def mass_properties(mesh, density: float) -> tuple[float, float, np.ndarray, np.ndarray]:
    """(volume m^3, mass kg, com (3,) m, inertia (3, 3) kg m^2 about the com) of a mesh.

    Uses the mesh itself when it is a closed volume, else its convex hull.
    """
    solid = mesh if mesh.is_volume else mesh.convex_hull
    vol = abs(float(solid.volume))
    # trimesh's moment_inertia is for unit density, about the centre of mass, mesh axes.
    inertia = np.asarray(solid.moment_inertia, np.float64) * density
    if solid.volume < 0:  # inverted winding flips the sign of every integral
        inertia = -inertia
    return vol, vol * density, np.asarray(solid.center_mass, np.float64), inertia


def write_body_assets(obj, decomposition, out_dir: str | Path) -> BodyAssets:
    """Write the visual and collision meshes of ``obj`` (a SimObject) and compute its mass."""
    out_dir = Path(out_dir)
    (out_dir / MESH_DIR).mkdir(parents=True, exist_ok=True)
    visual = f"{MESH_DIR}/{obj.name}_visual.obj"
    obj.mesh.export(out_dir / visual, include_color=True, include_normals=False, include_texture=False)
    cols = []
    for k, piece in enumerate(decomposition.pieces):
        rel = f"{MESH_DIR}/{obj.name}_col_{k:02d}.stl"
        piece.export(out_dir / rel)
        cols.append(rel)
    rho = density_kg_m3(obj.category)
    vol, mass, com, inertia = mass_properties(obj.mesh, rho)
    return BodyAssets(visual_file=visual, collision_files=tuple(cols), rgba=mean_rgba(obj.mesh), mass_kg=mass,
                      com_m=com, inertia_kg_m2=inertia, density_kg_m3=rho, volume_m3=vol,
                      collision_method=decomposition.method)
