"""Collision geometry: an approximate convex decomposition of a mesh, and how well it covers it.

``method``: "coacd" (the ``coacd`` package), "hull" (one convex hull) or "auto" (coacd when
importable, else the hull). Every piece is a closed convex mesh in the object frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

METHODS = ("auto", "coacd", "hull")
COVER_TOL_M = 1e-3       # a surface sample within 1 mm of a piece counts as covered
N_COVER_SAMPLES = 2000   # surface samples used to measure coverage


@dataclass(frozen=True)
class Decomposition:
    """Convex pieces of one mesh.

    pieces : tuple of trimesh.Trimesh, convex, metres, object frame.
    method : "coacd" or "hull" (the one actually used).
    """

    pieces: tuple
    method: str


@dataclass(frozen=True)
class Coverage:
    """How the pieces relate to the visual mesh.

    volume_ratio : sum of piece volumes / mesh volume (>= 1 roughly; overlaps count twice).
    covered_fraction : fraction of surface samples within COVER_TOL_M of some piece.
    all_convex : every piece equals its own convex hull.
    """

    volume_ratio: float
    covered_fraction: float
    all_convex: bool


def _hull(mesh):
    return mesh.convex_hull


def _coacd(mesh, threshold: float, max_hulls: int, seed: int):
    try:
        import coacd
    except ImportError as e:
        raise RuntimeError("convex decomposition needs the 'coacd' package: pip install coacd") from e
    import trimesh

    coacd.set_log_level("error")
    m = coacd.Mesh(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64))
    parts = coacd.run_coacd(m, threshold=threshold, max_convex_hull=max_hulls, seed=seed,
                            preprocess_mode="auto")
    # Re-hull every part: coacd's parts are convex up to its own tolerance only.
    return [trimesh.Trimesh(vertices=np.asarray(v), faces=np.asarray(f), process=True).convex_hull
            for v, f in parts]


def decompose(mesh, method: str = "auto", threshold: float = 0.08, max_hulls: int = 16,
              seed: int = 0) -> Decomposition:
    """Convex pieces of ``mesh`` (trimesh.Trimesh, metres, object frame).

    threshold : coacd's concavity threshold (dimensionless, relative to the mesh size).
    max_hulls : upper bound on the number of pieces (coacd).
    """
    if method not in METHODS:
        raise ValueError(f"collision method must be one of {METHODS}, got {method!r}")
    if method == "auto":
        try:
            import coacd  # noqa: F401
            method = "coacd"
        except ImportError:
            method = "hull"
    if method == "hull":
        return Decomposition(pieces=(_hull(mesh),), method="hull")
    pieces = [p for p in _coacd(mesh, threshold, max_hulls, seed) if p.volume > 1e-12]
    if not pieces:  # degenerate result: fall back to the hull rather than no collision at all
        return Decomposition(pieces=(_hull(mesh),), method="hull")
    return Decomposition(pieces=tuple(pieces), method="coacd")


def _signed_outside(points: np.ndarray, piece) -> np.ndarray:
    """(N,) float64, metres: max over the piece's face planes of the signed plane distance
    (<= 0 inside); an upper bound on the distance outside the convex piece."""
    n = np.asarray(piece.face_normals, np.float64)                        # (F, 3) outward
    d = np.einsum("fj,fj->f", n, np.asarray(piece.triangles[:, 0], np.float64))  # (F,)
    return (points @ n.T - d).max(axis=1)


def coverage(mesh, pieces, rng: np.random.Generator) -> Coverage:
    """Volume ratio and surface coverage of ``pieces`` over ``mesh`` (both metres, object frame)."""
    import trimesh

    pts = np.asarray(trimesh.sample.sample_surface(mesh, N_COVER_SAMPLES, seed=int(rng.integers(2**31)))[0])
    out = np.min([_signed_outside(pts, p) for p in pieces], axis=0)      # (N,)
    vol = abs(float(mesh.volume)) if mesh.is_volume else abs(float(mesh.convex_hull.volume))
    convex = all(abs(p.volume - p.convex_hull.volume) <= 1e-6 * max(p.convex_hull.volume, 1e-12) + 1e-12
                 for p in pieces)
    return Coverage(volume_ratio=float(sum(p.volume for p in pieces) / max(vol, 1e-15)),
                    covered_fraction=float(np.mean(out <= COVER_TOL_M)), all_convex=bool(convex))


def build_decomposer(method: str = "auto", **kwargs):
    """A ``mesh -> Decomposition`` callable with fixed options."""
    if method not in METHODS:
        raise ValueError(f"collision method must be one of {METHODS}, got {method!r}")
    return lambda mesh: decompose(mesh, method=method, **kwargs)
