"""Collision geometry: an approximate convex decomposition of a mesh, and how well it covers it.

``method``: "coacd" (the ``coacd`` package), "hull" (one convex hull) or "auto" (coacd when
installed, else the hull). Every piece is a closed convex mesh in the object frame, metres, and
every :class:`Decomposition` says which method made it: "coacd", "vhacdx" (the fallback) or "hull".

coacd, per object (:func:`decompose`):

1. **Merge** coincident vertices (dataset models split them at colour seams, which coacd takes
   for an open, non-manifold surface and remeshes).
2. **Cache**: the pieces are looked up by the merged mesh's content and the options
   (:mod:`lvs6d.sim.collision_cache`).
3. **Decimate** above ``max_faces`` (quadric edge collapse, Open3D): once merged, a closed mesh
   is no longer remeshed by coacd, so its time grows with its faces (a GSO utensil holder
   subdivided to 58k faces: 42 s merged, 13 s decimated to 4000; 78 s as the split mesh it
   was given before). An open mesh is remeshed by coacd's own preprocessing (about 28k faces
   at its resolution 50) whatever it is given, and stays slow (a 26k-face open magnifying
   glass: 26-30 s here). ``benchmarks/sim_collision.py``.
4. **Time cap**: coacd runs in a child process (:mod:`lvs6d.sim.coacd_worker`) that is killed
   after ``timeout_s``.
5. **Fallback**: when coacd times out or fails, V-HACD 4 (the ``vhacdx`` package, what
   ``trimesh.decomposition.convex_decomposition`` calls) decomposes the same mesh in the same
   kind of child: at most ``vhacdx_max_hulls`` pieces from a ``vhacdx_resolution``-voxel grid,
   killed after ``vhacdx_timeout_s``; seconds where coacd took minutes, several pieces where one
   hull would fill a wire dish drainer (its pieces: 0.1-0.3 of its hull's volume,
   ``benchmarks/collision_fallback.py``). Only when vhacdx is not installed or fails too does
   the object get its convex hull. Either way a warning names the object and the manifest says
   why coacd was replaced. The fallback is cached for that cap too, so the next export does not
   wait again; a larger cap tries coacd again.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import lvs6d
from lvs6d.shapes.normalise import geometry_only
from lvs6d.sim.collision_cache import pieces_key

log = logging.getLogger("lvs6d.sim")

METHODS = ("auto", "coacd", "hull")
MADE_BY = ("coacd", "vhacdx", "hull")   # Decomposition.method: what actually made the pieces
COVER_TOL_M = 1e-3       # a surface sample within 1 mm of a piece counts as covered
N_COVER_SAMPLES = 2000   # surface samples used to measure coverage
MIN_PIECE_VOLUME_M3 = 1e-12   # coacd parts below this (degenerate slivers) are dropped


@dataclass(frozen=True)
class CollisionOptions:
    """How to make the collision pieces of every object.

    method : "auto" | "coacd" | "hull".
    threshold : coacd's concavity threshold (dimensionless, relative to the mesh size).
    max_hulls : upper bound on the number of pieces (coacd).
    max_faces : the merged mesh is decimated to this many faces before coacd (0: never).
    timeout_s : seconds coacd may take per object before the fallback (vhacdx, else the hull).
    seed : coacd's seed.
    vhacdx_max_hulls : upper bound on the number of fallback pieces (V-HACD's maxConvexHulls).
    vhacdx_resolution : voxels in V-HACD's grid over the mesh (its time and detail grow with it).
    vhacdx_timeout_s : seconds the fallback may take before the convex hull is used instead.
    """

    method: str = "auto"
    threshold: float = 0.08
    max_hulls: int = 16
    max_faces: int = 4000
    timeout_s: float = 60.0
    seed: int = 0
    vhacdx_max_hulls: int = 32
    vhacdx_resolution: int = 100_000
    vhacdx_timeout_s: float = 30.0

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"collision method must be one of {METHODS}, got {self.method!r}")
        if not self.timeout_s > 0:
            raise ValueError(f"collision timeout must be > 0 s, got {self.timeout_s}")
        if self.max_faces < 0 or (0 < self.max_faces < 100):
            raise ValueError(f"collision max_faces must be 0 (no decimation) or >= 100, got {self.max_faces}")
        if self.vhacdx_max_hulls < 1:
            raise ValueError(f"vhacdx max_hulls must be >= 1, got {self.vhacdx_max_hulls}")
        if self.vhacdx_resolution < 10_000:
            raise ValueError(f"vhacdx resolution must be >= 10000 voxels, got {self.vhacdx_resolution}")
        if not self.vhacdx_timeout_s > 0:
            raise ValueError(f"vhacdx timeout must be > 0 s, got {self.vhacdx_timeout_s}")


@dataclass(frozen=True)
class Decomposition:
    """Convex pieces of one mesh.

    pieces : tuple of trimesh.Trimesh, convex, metres, object frame.
    method : "coacd", "vhacdx" or "hull": the one that made the pieces (:data:`MADE_BY`).
    note : why coacd was replaced ("coacd timed out after 60 s"; with the hull also why vhacdx
        was not used: "coacd timed out after 60 s; vhacdx is not installed"); "" otherwise.
    cached : the pieces came from the cache.
    n_faces : faces of the mesh coacd (and vhacdx) was given (merged, decimated); 0 for the hull method.
    seconds : wall time of this call, seconds.
    """

    pieces: tuple
    method: str
    note: str = ""
    cached: bool = False
    n_faces: int = 0
    seconds: float = 0.0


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


class DecompositionTimeout(RuntimeError):
    """A decomposition child did not finish within its time cap."""


class CoacdTimeout(DecompositionTimeout):
    """coacd did not finish within its time cap."""


class VhacdxTimeout(DecompositionTimeout):
    """vhacdx (the fallback) did not finish within its time cap."""


def coacd_available() -> bool:
    """Whether coacd is installed (found, not imported: see :mod:`lvs6d.sim.coacd_worker`)."""
    return importlib.util.find_spec("coacd") is not None


def vhacdx_available() -> bool:
    """Whether vhacdx is installed (found, not imported: it runs in the child too)."""
    return importlib.util.find_spec("vhacdx") is not None


def _hull(mesh):
    return mesh.convex_hull


def decimated(mesh, max_faces: int):
    """``mesh`` (trimesh.Trimesh, merged) with at most about ``max_faces`` faces (a new mesh)."""
    import open3d as o3d
    import trimesh

    om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices, np.float64)),
                                   o3d.utility.Vector3iVector(np.asarray(mesh.faces, np.int32)))
    dec = om.simplify_quadric_decimation(int(max_faces))
    dec.remove_degenerate_triangles()
    dec.remove_unreferenced_vertices()
    return trimesh.Trimesh(np.asarray(dec.vertices), np.asarray(dec.triangles, np.int64), process=False)


def run_coacd_child(vertices: np.ndarray, faces: np.ndarray, params: dict, timeout_s: float) -> list:
    """coacd's parts [(vertices (n, 3), faces (m, 3)), ...] of a mesh, from a child process.

    Raises :class:`CoacdTimeout` after ``timeout_s`` seconds (the child is killed) and
    RuntimeError when the child fails.
    """
    return _run_child("coacd", vertices, faces, params, timeout_s, CoacdTimeout)


def vhacdx_params(options: CollisionOptions) -> dict:
    """vhacdx's keyword arguments for ``options`` (the rest: V-HACD's defaults, flood fill and
    shrink-wrap on, at most 64 vertices per piece)."""
    return {"maxConvexHulls": int(options.vhacdx_max_hulls), "resolution": int(options.vhacdx_resolution)}


def run_vhacdx_child(vertices: np.ndarray, faces: np.ndarray, params: dict, timeout_s: float) -> list:
    """vhacdx's parts [(vertices (n, 3), faces (m, 3)), ...] of a mesh, from a child process.

    params : vhacdx's keyword arguments (:func:`vhacdx_params`). Raises :class:`VhacdxTimeout`
    after ``timeout_s`` seconds (the child is killed) and RuntimeError when the child fails.
    """
    return _run_child("vhacdx", vertices, faces, params, timeout_s, VhacdxTimeout)


def _run_child(backend: str, vertices: np.ndarray, faces: np.ndarray, params: dict, timeout_s: float,
               timeout_error: type) -> list:
    env = dict(os.environ)
    package_root = str(Path(lvs6d.__file__).resolve().parent.parent)   # the child imports lvs6d too
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH", "")) if p)
    with tempfile.TemporaryDirectory(prefix=f"lvs6d-{backend}-") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, vertices=np.asarray(vertices, np.float64), faces=np.asarray(faces, np.int64),
                 params=np.array(json.dumps(dict(params, backend=backend))))
        try:
            res = subprocess.run([sys.executable, "-m", "lvs6d.sim.coacd_worker", str(src), str(dst)],
                                 env=env, capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:   # subprocess.run has killed the child
            raise timeout_error(f"{backend} timed out after {timeout_s:g} s") from None
        if res.returncode != 0 or not dst.is_file():
            last = (res.stderr.strip().splitlines() or [f"exit status {res.returncode}"])[-1]
            raise RuntimeError(f"{backend} failed: {last}")
        with np.load(dst, allow_pickle=False) as z:
            v, f = z["vertices"], z["faces"]
            nv, nf = z["vertex_counts"], z["face_counts"]
    parts, v0, f0 = [], 0, 0
    for a, b in zip(nv, nf):
        parts.append((v[v0:v0 + a], f[f0:f0 + b]))
        v0, f0 = v0 + a, f0 + b
    return parts


def _convex_pieces(parts) -> tuple:
    import trimesh

    # Re-hull every part: coacd's and vhacdx's parts are convex up to their own tolerance only.
    pieces = [trimesh.Trimesh(vertices=np.asarray(v), faces=np.asarray(f), process=True).convex_hull
              for v, f in parts if len(v) >= 4]
    return tuple(p for p in pieces if p.volume > MIN_PIECE_VOLUME_M3)


_coacd_pieces = _convex_pieces   # the name benchmarks/sim_collision.py imports


def _fallback_pieces(work, options: CollisionOptions) -> tuple[tuple, str]:
    """(vhacdx's pieces of ``work``, "") or ((), why there are none)."""
    if not vhacdx_available():
        return (), "vhacdx is not installed"
    try:
        pieces = _convex_pieces(run_vhacdx_child(work.vertices, work.faces, vhacdx_params(options),
                                                 options.vhacdx_timeout_s))
    except RuntimeError as e:   # VhacdxTimeout too
        return (), str(e)
    return (pieces, "") if pieces else ((), "vhacdx returned no usable piece")


def decompose(mesh, options: CollisionOptions = CollisionOptions(), cache=None, name: str = "") -> Decomposition:
    """Convex pieces of ``mesh`` (trimesh.Trimesh, metres, object frame); see the module docstring.

    cache : a :class:`~lvs6d.sim.collision_cache.PieceCache`, or None (nothing kept).
    name : the object, for the warning when coacd is replaced (by vhacdx or the hull).
    """

    t0 = time.perf_counter()
    method = options.method
    if method == "auto":
        method = "coacd" if coacd_available() else "hull"
    elif method == "coacd" and not coacd_available():
        raise RuntimeError("convex decomposition needs the 'coacd' package: pip install coacd")
    if method == "hull":
        return Decomposition(pieces=(_hull(mesh),), method="hull", seconds=time.perf_counter() - t0)
    merged = geometry_only(mesh.vertices, mesh.faces)
    key_options = {"method": "coacd", "threshold": options.threshold, "max_hulls": options.max_hulls,
                   "max_faces": options.max_faces, "seed": options.seed}
    key = pieces_key(merged.vertices, merged.faces, key_options)
    # The fallback's entry also names what it would be (vhacdx and its options, or the hull), so
    # installing vhacdx or changing its options does not return an older fallback.
    fallback = ({"fallback": "vhacdx", "vhacdx_timeout_s": options.vhacdx_timeout_s, **vhacdx_params(options)}
                if vhacdx_available() else {"fallback": "hull"})
    fallback_key = pieces_key(merged.vertices, merged.faces,
                              dict(key_options, fallback_timeout_s=options.timeout_s, **fallback))
    if cache is not None:
        for k in (key, fallback_key):
            hit = cache.get(k)
            if hit is not None:
                return Decomposition(pieces=hit.pieces, method=hit.meta["method"], note=hit.meta.get("note", ""),
                                     cached=True, n_faces=int(hit.meta.get("n_faces", 0)),
                                     seconds=time.perf_counter() - t0)
    work = merged
    if options.max_faces and len(work.faces) > options.max_faces:
        work = decimated(merged, options.max_faces)
    params = {"threshold": options.threshold, "max_convex_hull": options.max_hulls, "seed": options.seed,
              "preprocess_mode": "auto"}
    try:
        pieces = _convex_pieces(run_coacd_child(work.vertices, work.faces, params, options.timeout_s))
        note = "" if pieces else "coacd returned no usable piece"
    except RuntimeError as e:   # CoacdTimeout too
        pieces, note = (), str(e)
    if pieces:
        dec = Decomposition(pieces=pieces, method="coacd", n_faces=len(work.faces))
        k = key
    else:
        k = fallback_key
        pieces, why_not = _fallback_pieces(work, options)
        if pieces:
            log.warning("%s: %s; using %d vhacdx pieces instead (raise --collision-timeout-s to wait longer "
                        "for coacd)", name or "object", note, len(pieces))
            dec = Decomposition(pieces=pieces, method="vhacdx", note=note, n_faces=len(work.faces))
        else:
            # No collision at all would let the object fall through the table: the hull instead.
            note = f"{note}; {why_not}"
            log.warning("%s: %s; using its convex hull (raise --collision-timeout-s to wait longer)",
                        name or "object", note)
            dec = Decomposition(pieces=(_hull(merged),), method="hull", note=note, n_faces=len(work.faces))
    if cache is not None:
        cache.put(k, dec.pieces, {"method": dec.method, "note": dec.note, "n_faces": dec.n_faces})
    return Decomposition(pieces=dec.pieces, method=dec.method, note=dec.note, n_faces=dec.n_faces,
                         seconds=time.perf_counter() - t0)


def _signed_outside(points: np.ndarray, piece) -> np.ndarray:
    """(N,) float64, metres: max over the piece's face planes of the signed plane distance
    (<= 0 inside); an upper bound on the distance outside the convex piece."""
    n = np.asarray(piece.face_normals, np.float64)                        # (F, 3) outward
    d = np.einsum("fj,fj->f", n, np.asarray(piece.triangles[:, 0], np.float64))  # (F,)
    return (points @ n.T - d).max(axis=1)


def coverage(mesh, pieces, rng: np.random.Generator) -> Coverage:
    """Volume ratio and surface coverage of ``pieces`` over ``mesh`` (both metres, object frame)."""
    import trimesh

    from lvs6d.sim.mass import closed_solid

    pts = np.asarray(trimesh.sample.sample_surface(mesh, N_COVER_SAMPLES, seed=int(rng.integers(2**31)))[0])
    out = np.min([_signed_outside(pts, p) for p in pieces], axis=0)      # (N,)
    solid = closed_solid(mesh)   # seam vertices merged; an open mesh: its convex hull
    vol = abs(float(solid.volume)) if solid is not None else abs(float(mesh.convex_hull.volume))
    convex = all(abs(p.volume - p.convex_hull.volume) <= 1e-6 * max(p.convex_hull.volume, 1e-12) + 1e-12
                 for p in pieces)
    return Coverage(volume_ratio=float(sum(p.volume for p in pieces) / max(vol, 1e-15)),
                    covered_fraction=float(np.mean(out <= COVER_TOL_M)), all_convex=bool(convex))
