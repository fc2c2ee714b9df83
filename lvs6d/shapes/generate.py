"""``sample_shape``: a mesh in, its contract shape samples out (pure; usable while rendering).

Order of work: merge the geometry, normalise it into the spherical voxel space, check it,
build its occupancy field (:mod:`lvs6d.shapes.occupancy` picks the inside test), then draw
surface points, uniform points and near-surface points from ``rng`` in that order and label
the query points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvs6d.dataset.shape_samples import MIN_SURFACE_POINTS, ShapeSamples
from lvs6d.shapes.mesh_check import MeshCheck, check_mesh
from lvs6d.shapes.normalise import SphereFrame, geometry_only, sphere_frame, to_sphere_space
from lvs6d.shapes.occupancy import OccupancyField, build_occupancy
from lvs6d.shapes.sampling import perturb, sample_surface, sample_unit_ball

# Distance (units of the radius) at which a surface normal is probed on both sides against the
# occupancy field: 1e-4 is 10 um on a 10 cm object, far above float32 round-off (~1e-7) and
# below the half-thickness of any real part.
NORMAL_PROBE = 1e-4


@dataclass(frozen=True, eq=False)
class PreparedShape:
    """A model made ready for sampling.

    Attributes
    ----------
    vertices : (V, 3) float64
        Merged vertices in the spherical voxel space (units of the radius, model frame).
    faces : (F, 3) int64
        Triangles, reoriented outward when the mesh was inside-out.
    frame : SphereFrame
        Centre and radius (metres) of the normalisation.
    check : MeshCheck
        The mesh check of ``vertices`` / ``faces``.
    field : OccupancyField
        The inside test for query points in the spherical voxel space.
    """

    vertices: np.ndarray
    faces: np.ndarray
    frame: SphereFrame
    check: MeshCheck
    field: OccupancyField


def prepare_shape(mesh_m, *, method: str = "auto", n_threads: int = 1) -> PreparedShape:
    """Normalise and check a mesh and build its occupancy field.

    Parameters
    ----------
    mesh_m : trimesh.Trimesh
        The model, metres, model frame (for a BOP model the origin is already its AABB centre).
        Not modified.
    method : {"auto", "rays", "capped", "winding", "exact"}
        Inside test (see :mod:`lvs6d.shapes.occupancy`).
    n_threads : int
        Threads for the ray test.

    Returns
    -------
    PreparedShape
    """
    geom = geometry_only(mesh_m.vertices, mesh_m.faces)
    if len(geom.faces) == 0:
        raise ValueError("the mesh has no faces")
    frame = sphere_frame(geom.vertices, geom.faces)
    v = to_sphere_space(geom.vertices, frame)
    f = np.asarray(geom.faces, dtype=np.int64)
    check = check_mesh(v, f)
    if check.signed_volume < 0.0:
        # Inside-out as a whole (negative enclosed volume): flip every triangle so that face
        # normals point outward. The winding-number sign does not matter to the labels.
        f = f[:, ::-1].copy()
        check = check_mesh(v, f)
    field = build_occupancy(v, f, method=method, check=check, n_threads=n_threads)
    return PreparedShape(vertices=v, faces=f, frame=frame, check=check, field=field)


def orient_normals(points: np.ndarray, normals: np.ndarray, field: OccupancyField) -> np.ndarray:
    """Flip the normals that point into the solid, as the occupancy field says.

    A normal is flipped only on clear evidence: inside at ``p + eps n`` and outside at
    ``p - eps n`` (eps = :data:`NORMAL_PROBE`). This fixes inverted components of a mesh whose
    overall orientation is right, and leaves cavity walls (outward from the solid) alone.

    Parameters
    ----------
    points : (N, 3) float
        Surface points, spherical voxel space.
    normals : (N, 3) float
        Unit normals at ``points``.
    field : OccupancyField

    Returns
    -------
    (N, 3) float64
        The normals, some negated.
    """
    n = np.asarray(normals, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    occ = field(np.concatenate([p + NORMAL_PROBE * n, p - NORMAL_PROBE * n]))
    plus, minus = occ[:len(p)], occ[len(p):]
    flip = (plus == 1) & (minus == 0)
    return np.where(flip[:, None], -n, n)


def sample_prepared(shape: PreparedShape, rng: np.random.Generator, *, n_surface: int = 2048,
                    n_uniform: int = 100_000, n_near_per_level: int = 50_000,
                    near_sigmas: tuple[float, ...] = (0.005, 0.05)) -> ShapeSamples:
    """Draw and label the samples of a prepared shape; see :func:`sample_shape`."""
    if n_surface < MIN_SURFACE_POINTS:
        raise ValueError(f"n_surface={n_surface}: the contract asks for at least {MIN_SURFACE_POINTS}")
    if n_uniform < 0 or n_near_per_level < 0:
        raise ValueError("point counts must be non-negative")
    surf = sample_surface(shape.vertices, shape.faces, n_surface, rng)
    uniform = sample_unit_ball(n_uniform, rng)
    # Near-surface levels are drawn ordered by face (coherent rays label them faster) and
    # shuffled after labelling, so that any prefix of a level is a uniform subsample.
    near = [perturb(sample_surface(shape.vertices, shape.faces, n_near_per_level, rng, by_face=True).points, s, rng)
            for s in near_sigmas]
    query = np.concatenate([uniform, *near]).astype(np.float32)            # (Nq, 3)
    # Label the float32 points that are stored, not their float64 originals.
    occupancy = np.asarray(shape.field(query), dtype=np.uint8)
    order = np.concatenate([np.arange(n_uniform)] + [
        n_uniform + k * n_near_per_level + rng.permutation(n_near_per_level) for k in range(len(near_sigmas))])
    query, occupancy = query[order], occupancy[order]
    normals = orient_normals(surf.points, surf.normals, shape.field)
    return ShapeSamples(
        surface_points=surf.points.astype(np.float32),
        surface_normals=normals.astype(np.float32),
        query_points=query,
        occupancy=occupancy,
        n_uniform=int(n_uniform),
        radius_mm=shape.frame.radius_mm,
    )


def sample_shape(mesh_m, rng: np.random.Generator, *, n_surface: int = 2048,
                 n_uniform: int = 100_000, n_near_per_level: int = 50_000,
                 near_sigmas: tuple[float, ...] = (0.005, 0.05), method: str = "auto",
                 n_threads: int = 1) -> ShapeSamples:
    """The contract shape samples of a mesh (``docs/format.md``, "Shape samples").

    Parameters
    ----------
    mesh_m : trimesh.Trimesh
        The model, metres, model frame; not modified. It is centred at its AABB centre and
        divided by its bounding-sphere radius (largest referenced-vertex distance from it).
    rng : numpy.random.Generator
        Source of randomness (per model: see :func:`lvs6d.shapes.dataset_shapes.model_rng`).
    n_surface : int
        Surface points, at least 2048.
    n_uniform : int
        Query points uniform in the unit ball.
    n_near_per_level : int
        Near-surface query points per noise level.
    near_sigmas : tuple of float
        Gaussian noise per axis of the near-surface levels, in units of the radius.
    method : {"auto", "rays", "capped", "winding", "exact"}
        Inside test; ``"auto"``: ray crossings for closed meshes, capped winding numbers
        for open ones (see :mod:`lvs6d.shapes.occupancy`).
    n_threads : int
        Threads for the ray test.

    Returns
    -------
    ShapeSamples
        ``n_uniform + len(near_sigmas) * n_near_per_level`` labelled query points.
    """
    shape = prepare_shape(mesh_m, method=method, n_threads=n_threads)
    return sample_prepared(shape, rng, n_surface=n_surface, n_uniform=n_uniform,
                           n_near_per_level=n_near_per_level, near_sigmas=near_sigmas)
