"""The occupancy interface, and the choice of inside test for a mesh.

An occupancy field is a callable ``field(points) -> (N,) uint8`` with a ``method`` name and a
``winding_numbers(points)`` method. Four implement it:

=======  ==========================================================  ========================
method   how                                                         used for
=======  ==========================================================  ========================
rays     signed ray crossings, Open3D / Embree (:mod:`.rays`)         closed meshes (exact)
capped   rays on the mesh plus cone caps, minus the caps' winding    open meshes (robust)
         number (:mod:`.capped`)
winding  libigl's fast generalised winding number (:mod:`.winding`)  fallback, cross-check
exact    exact generalised winding number, NumPy (:mod:`.winding`)   reference in tests, docs
=======  ==========================================================  ========================

All four label by the generalised winding number ``w`` (``|w| > 0.5`` is inside); ``rays``
and ``capped`` only compute it faster. ``method="auto"`` runs
:func:`~lvs6d.shapes.mesh_check.check_mesh` and takes ``rays`` for a closed mesh, ``capped``
for an open one (docs/shapes.md says why and how accurate each is). The check, not a
``watertight`` flag from ``objects.json``, decides: it is exact and cheap. ``auto`` then
cross-checks the choice against ``winding`` on :data:`CROSS_CHECK_POINTS` fixed probe points
and takes ``winding`` if more than :data:`CROSS_CHECK_TOLERANCE` of them disagree (coincident
faces inside one shell are the one case the ray count can get wrong).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from lvs6d.shapes.capped import build_capped_occupancy
from lvs6d.shapes.mesh_check import MeshCheck, check_mesh
from lvs6d.shapes.rays import build_ray_occupancy, has_open3d
from lvs6d.shapes.sampling import perturb, sample_surface
from lvs6d.shapes.winding import build_winding_occupancy, has_igl

METHODS = ("auto", "rays", "capped", "winding", "exact")

# Probe points of the cross-check (half uniform in the padded AABB, half near the surface at
# 1% of the AABB diagonal), from a fixed seed so that the choice is deterministic.
CROSS_CHECK_POINTS = 2000
CROSS_CHECK_SEED = 20240613
# Largest tolerated fraction of disagreeing probes (-): 1e-3 = 2 of 2000; a clean closed mesh
# disagrees only within ~1e-7 of its surface, which no probe comes near in practice.
CROSS_CHECK_TOLERANCE = 1e-3


class OccupancyField(Protocol):
    """What every inside test provides."""

    method: str

    def winding_numbers(self, points: np.ndarray) -> np.ndarray:
        """(N,) winding numbers at (N, 3) query points (int32 or float64)."""

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(N,) uint8 occupancy at (N, 3) query points: 1 inside, 0 outside."""


def choose_method(check: MeshCheck) -> str:
    """The inside test ``method="auto"`` takes for a checked mesh (before the cross-check).

    Parameters
    ----------
    check : MeshCheck
        From :func:`~lvs6d.shapes.mesh_check.check_mesh` on the merged geometry.

    Returns
    -------
    str
        ``"rays"`` for a closed mesh, ``"capped"`` for an open one; ``"winding"`` for either
        when Open3D is not installed.
    """
    if not has_open3d():
        return "winding"
    return "rays" if check.closed else "capped"


def cross_check(field: "OccupancyField", reference: "OccupancyField", vertices: np.ndarray,
                faces: np.ndarray) -> float:
    """Fraction of fixed probe points on which two occupancy fields disagree.

    Parameters
    ----------
    field, reference : OccupancyField
        Fields of the same mesh.
    vertices : (V, 3) float
        Positions of that mesh (the probes follow its AABB).
    faces : (F, 3) int
        Its triangles (for the near-surface probes).

    Returns
    -------
    float
        Disagreeing fraction in [0, 1].
    """

    rng = np.random.default_rng(CROSS_CHECK_SEED)
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    pad = 0.05 * (hi - lo)
    n = CROSS_CHECK_POINTS // 2
    uniform = rng.uniform(lo - pad, hi + pad, size=(n, 3))
    near = perturb(sample_surface(v, faces, n, rng).points, 0.01 * float(np.linalg.norm(hi - lo)), rng)
    probes = np.concatenate([uniform, near])
    return float(np.mean(field(probes) != reference(probes)))


def build_occupancy(vertices: np.ndarray, faces: np.ndarray, *, method: str = "auto",
                    check: MeshCheck | None = None, n_threads: int = 1) -> OccupancyField:
    """Factory: the occupancy field of a mesh.

    Parameters
    ----------
    vertices : (V, 3) float
        Positions with coincident vertices merged, any unit and frame (queries use the same).
    faces : (F, 3) int
        Triangle vertex indices, counter-clockwise seen from outside.
    method : {"auto", "rays", "capped", "winding", "exact"}
        See the module docstring. Forcing ``"rays"`` on an open mesh raises ``ValueError``:
        ray crossings on a broken surface give answers that depend on the ray.
    check : MeshCheck, optional
        A check already made on these arrays (else one is made when needed).
    n_threads : int
        Threads for the ray tests of ``rays`` and ``capped`` (1: one core per model).

    Returns
    -------
    OccupancyField
    """
    if method not in METHODS:
        raise ValueError(f"unknown occupancy method {method!r}; expected one of {METHODS}")
    if method in ("auto", "rays"):
        check = check if check is not None else check_mesh(vertices, faces)
        if method == "rays" and not check.closed:
            raise ValueError(f"method 'rays' needs a closed mesh; this one has "
                             f"{check.n_open_edges} open edges (use 'capped', 'winding' or 'auto')")
    if method == "auto":
        method = choose_method(check)
        if method != "winding" and has_igl():
            field = _build(method, vertices, faces, n_threads)
            reference = build_winding_occupancy(vertices, faces)
            if cross_check(field, reference, vertices, faces) > CROSS_CHECK_TOLERANCE:
                return reference
            return field
    return _build(method, vertices, faces, n_threads)


def _build(method: str, vertices: np.ndarray, faces: np.ndarray, n_threads: int) -> OccupancyField:
    if method == "rays":
        return build_ray_occupancy(vertices, faces, n_threads=n_threads)
    if method == "capped":
        return build_capped_occupancy(vertices, faces, n_threads=n_threads)
    return build_winding_occupancy(vertices, faces, exact=(method == "exact"))
