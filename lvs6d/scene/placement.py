"""Resting poses and collision-free placement of objects on the table.

An object rests in one of the stable poses of its convex hull (trimesh's quasi-static
analysis: the hull face the centre of mass falls onto, with the probability that a random drop
ends there), turned by a random yaw. Objects are placed one by one at random positions; a
position is accepted when the convex hull of the object's footprint (its vertices projected
onto the table) keeps ``min_gap_m`` from every footprint already placed. Two objects standing
on a plane whose footprint hulls are disjoint cannot interpenetrate, so this is exact for
non-intersection (and conservative: it never stacks or nests objects).

Every decision here is taken on values snapped to the grids of :mod:`lvs6d.numeric`, so it comes
out the same on every CPU: stable poses are listed in a canonical order (snapped probability,
then the support normal), footprints are built from snapped points, and objects of equal
snapped footprint area keep their draw order.
"""

from __future__ import annotations

import functools
import hashlib
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from shapely import affinity
from shapely.geometry import MultiPoint, Polygon, box

from lvs6d.catalogue.base import ObjectAsset
from lvs6d.numeric import AREA_GRID_M2, PROBABILITY_GRID, compose, snap, snap_m, snap_transform
from lvs6d.scene.transforms import make_T, rot_z


@dataclass(frozen=True, eq=False)
class StablePoses:
    """Resting poses of a model on the plane z = 0.

    transforms : (P, 4, 4) float64, model frame -> a frame whose z = 0 plane is the support,
        with the hull's lowest point at z = 0 (to :data:`lvs6d.numeric.GRID_M`).
    probabilities : (P,) float64, summing to 1.
    """

    transforms: np.ndarray
    probabilities: np.ndarray


# Bump when _compute_stable_poses changes what it returns: old cache files are then ignored.
_CACHE_VERSION = 2   # 2: canonical order, snapped transforms and probabilities


def stable_pose_cache_dir() -> Path | None:
    """Where stable poses are kept between processes: ``$LVS6D_CACHE_DIR/stable_poses``
    (default ``~/.cache/lvs6d/stable_poses``); ``LVS6D_CACHE_DIR=off`` turns the disk cache off.

    The analysis costs up to ~1 s per object and every worker process of every run would
    otherwise redo it for each object it meets.
    """
    root = os.environ.get("LVS6D_CACHE_DIR", "")
    if root.lower() in ("off", "none", "0"):
        return None
    return (Path(root) if root else Path.home() / ".cache" / "lvs6d") / "stable_poses"


@functools.lru_cache(maxsize=512)
def _stable_poses_cached(key: str, vertices_bytes: bytes, faces_bytes: bytes) -> StablePoses:
    vertices = np.frombuffer(vertices_bytes, dtype=np.float64).reshape(-1, 3)
    faces = np.frombuffer(faces_bytes, dtype=np.int64).reshape(-1, 3)
    cache = stable_pose_cache_dir()
    path = None
    if cache is not None:
        # Keyed by the geometry itself: the same mesh gets the same poses whatever its name.
        h = hashlib.sha256(f"v{_CACHE_VERSION}".encode() + vertices_bytes + b"|" + faces_bytes)
        path = cache / f"{h.hexdigest()[:32]}.npz"
        try:
            with np.load(path) as z:
                return StablePoses(z["transforms"].astype(np.float64), z["probabilities"].astype(np.float64))
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
            pass  # not cached yet (or a damaged entry): compute and (re)write it
    poses = _compute_stable_poses(trimesh.Trimesh(vertices, faces, process=False))
    if path is not None:
        _save_cache_entry(path, poses)
    return poses


def _save_cache_entry(path: Path, poses: StablePoses) -> None:
    """Write ``path`` atomically (another worker may be reading or writing the same entry);
    a cache that cannot be written is only slower, never an error."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            np.savez(f, transforms=poses.transforms, probabilities=poses.probabilities)
        os.replace(tmp, path)
    except OSError:
        try:
            tmp.unlink()
        except OSError:
            pass


def com_strictly_inside(mesh: trimesh.Trimesh, com_m: np.ndarray) -> bool:
    """Whether ``com_m`` (3,) lies strictly behind every face of ``mesh.convex_hull``: the test
    :func:`trimesh.poses.compute_stable_poses` draws its centre of mass until it passes. With
    ``sigma = 0`` it draws the same point every time, so a point that fails it loops forever."""
    cvh = mesh.convex_hull
    dots = np.einsum("ij,ij->i", np.asarray(com_m, np.float64) - cvh.triangles_center, cvh.face_normals)
    return bool(len(dots)) and bool(np.all(dots < 0.0))


def _compute_stable_poses(mesh: trimesh.Trimesh) -> StablePoses:
    hull = mesh.convex_hull
    com = mesh.center_mass if mesh.is_volume else hull.center_mass
    # trimesh analyses the hull of what it is given. The hull's own hull can come back from qhull
    # with a sliver face facing inward (a procedural cheese wedge of catalogue seed 1 did): the
    # centre of mass then fails trimesh's inside test for ever. Such a hull is analysed through the
    # mesh (whose hull is `hull` itself); one that fails both ways falls back to the upright pose.
    source = hull if com_strictly_inside(hull, com) else mesh if com_strictly_inside(mesh, com) else None
    try:
        if source is None:
            raise ValueError("centre of mass not strictly inside the hull")
        # trimesh's spherical-area formula takes the sqrt of a round-off negative on sliver hull
        # faces (a RuntimeWarning in every run); such a pose's probability is dropped below.
        with np.errstate(invalid="ignore"):
            transforms, probs = trimesh.poses.compute_stable_poses(source, center_mass=com, n_samples=1)
        finite = np.isfinite(np.asarray(probs, dtype=np.float64))
        transforms, probs = np.asarray(transforms)[finite], np.asarray(probs, dtype=np.float64)[finite]
    except Exception:  # degenerate hulls: fall back to the upright pose
        transforms, probs = np.eye(4)[None], np.ones(1)
    if len(transforms) == 0:
        transforms, probs = np.eye(4)[None], np.ones(1)
    out = []
    for T in transforms:
        T = snap_transform(T)
        # Sit exactly on z = 0: trimesh puts the support face there up to round-off.
        z_min = (compose(hull.vertices, T[:3, :3].T) + T[:3, 3])[:, 2].min()
        T[2, 3] = snap_m(T[2, 3] - z_min)
        out.append(T)
    return canonical_stable_poses(np.stack(out), np.asarray(probs, dtype=np.float64))


def canonical_stable_poses(transforms: np.ndarray, probabilities: np.ndarray) -> StablePoses:
    """The poses in an order that does not depend on the CPU.

    transforms : (P, 4, 4) float64; probabilities : (P,) float64, any order (trimesh sorts by
    raw probability, and symmetric faces tie: which comes first is then decided by the last bits).
    Probabilities are snapped to :data:`~lvs6d.numeric.PROBABILITY_GRID`; poses are ordered by
    snapped probability (largest first), ties by the support normal in the model frame (row 2 of
    the rotation, rounded to 1e-6) and then by the rest of the rotation. Poses a drop almost
    never ends in (< 2 % of the likeliest: knife-edge balances) are dropped.
    """
    p = snap(probabilities, PROBABILITY_GRID)
    keep = p >= 0.02 * p.max()
    transforms, p = transforms[keep], p[keep]
    R = np.round(transforms[:, :3, :3] * 1e6).astype(np.int64)     # (P, 3, 3) tie-break keys
    order = sorted(range(len(p)), key=lambda i: (-p[i], tuple(R[i, 2]), tuple(R[i, 0]), tuple(R[i, 1])))
    p = p[order]
    return StablePoses(transforms[order], p / p.sum())


def stable_poses(asset: ObjectAsset) -> StablePoses:
    """The resting poses of ``asset`` (cached in the process and on disk: :func:`stable_pose_cache_dir`)."""
    m = asset.mesh
    return _stable_poses_cached(str(asset.key), np.ascontiguousarray(m.vertices, np.float64).tobytes(),
                                np.ascontiguousarray(m.faces, np.int64).tobytes())


def sample_resting_rotation(asset: ObjectAsset, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """A stable pose and a uniform yaw.

    Returns
    -------
    T_rest_from_obj : (4, 4) float64, model frame -> table frame at the origin (lowest point z = 0).
    pose_index : int, which stable pose.
    """
    poses = stable_poses(asset)
    i = int(rng.choice(len(poses.probabilities), p=poses.probabilities))
    yaw = rng.uniform(0.0, 2.0 * np.pi)
    T = snap_transform(compose(make_T(rot_z(yaw), np.zeros(3)), poses.transforms[i]))
    return T, i


def footprint(asset: ObjectAsset, T_world_from_obj: np.ndarray) -> Polygon:
    """Convex hull of the object's vertices projected onto the table plane (metres)."""
    hull_v = asset.mesh.convex_hull.vertices
    xy = snap_m(compose(hull_v, T_world_from_obj[:2, :3].T) + T_world_from_obj[:2, 3])
    return MultiPoint(xy).convex_hull          # shapely 2 takes the (N, 2) array whole


@dataclass(frozen=True)
class Placement:
    """One placed object."""

    T_world_from_obj: np.ndarray  # (4, 4) float64
    pose_index: int
    footprint: Polygon


def place_objects(assets: list[ObjectAsset], table_size_xy_m: tuple[float, float],
                  rng: np.random.Generator, *, placement_radius_m: float, min_gap_m: float,
                  max_tries: int, table_margin_m: float = 0.02) -> list[Placement | None]:
    """Place ``assets`` on the table; ``None`` for an object with no free spot.

    Every object first gets its resting rotation; then objects are placed largest footprint
    first (small objects fill the gaps between big ones rather than blocking them). Positions
    are uniform in a disc about the table centre whose radius starts at
    ``placement_radius_m`` and widens to 2.5 x over an object's ``max_tries`` attempts, so a
    crowded scene spreads out instead of dropping objects. The whole footprint must lie on the
    table, ``table_margin_m`` from its edge. Results are in the order of ``assets``.
    """
    half = np.asarray(table_size_xy_m) / 2.0 - table_margin_m
    table_area = box(-half[0], -half[1], half[0], half[1])
    rests = [sample_resting_rotation(a, rng) for a in assets]
    local_fps = [footprint(a, T) for a, (T, _) in zip(assets, rests)]
    # Two draws of one object in one stable pose have equal areas up to round-off: compare
    # snapped areas, so the order (and every placement after it) is the same on every CPU.
    areas = snap([fp.area for fp in local_fps], AREA_GRID_M2)
    order = sorted(range(len(assets)), key=lambda i: (-areas[i], i))
    placed: list[Polygon] = []
    out: list[Placement | None] = [None] * len(assets)
    for i in order:
        (T_rest, pose_index), local_fp = rests[i], local_fps[i]
        c = np.asarray(local_fp.centroid.coords[0])
        for attempt in range(max_tries):
            radius = placement_radius_m * (1.0 + 1.5 * attempt / max(max_tries - 1, 1))
            r = radius * np.sqrt(rng.uniform())
            phi = rng.uniform(0.0, 2.0 * np.pi)
            xy = snap_m(np.array([r * np.cos(phi), r * np.sin(phi)]) - c)
            fp = affinity.translate(local_fp, xy[0], xy[1])
            if not table_area.contains(fp):
                continue
            grown = fp.buffer(min_gap_m, join_style=2)
            if any(grown.intersects(p) for p in placed):
                continue
            T = T_rest.copy()
            T[:2, 3] = snap_m(T[:2, 3] + xy)
            out[i] = Placement(T, pose_index, fp)
            placed.append(fp)
            break
    return out
