"""``ShapeSampleDataset``: the shape samples of a dataset folder as a PyTorch map-style dataset.

Each item is one model in one pose: a subset of its surface points and a batch of labelled
query points, half drawn from the uniform ones and half from the near-surface ones. In
pose-aware mode (UniPR's) the item is rotated by a rotation uniform on SO(3); otherwise it is
canonical. Normalisation ``"sphere"`` keeps the spherical voxel space, in which a rotation
leaves the scale alone; ``"cube"`` maps the rotated shape's axis-aligned box into the unit
cube, the baseline of the paper's ablation, whose scale changes with the rotation.

An item draws from its own generator, seeded by (seed, epoch, index), so it is the same
whatever the DataLoader's worker count or order; :meth:`ShapeSampleDataset.set_epoch` gives
new rotations and subsets each epoch. Occupancy is invariant under the similarity applied, so
the stored labels stay right: ``p_item = scale * (R @ p - offset)``.

Torch is imported only by ``__getitem__``; :meth:`ShapeSampleDataset.item_arrays` gives the
same item as NumPy arrays without it. The class is a plain map-style dataset (``__len__`` and
``__getitem__``), which ``torch.utils.data.DataLoader`` takes as it is.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from lvs6d.dataset.files import dataset_file, load_objects
from lvs6d.dataset.shape_samples import SHAPE_NAME_RE, ShapeSamples, list_shape_files, load_shape_samples, shapes_dir
from lvs6d.optional import optional_import
from lvs6d.shapes.normalise import cube_similarity
from lvs6d.shapes.partial import PartialViews, completion_frame, completion_queries, visible_points
from lvs6d.shapes.sampling import sample_rotation

NORMALISATIONS = ("sphere", "cube")

# Tag of the dataset-item stream in the seed sequence (distinct from the file-writing stream).
DATASET_STREAM = 0xDA7A


def _torch():
    return optional_import("torch", purpose="ShapeSampleDataset items (torch tensors)", package="PyTorch",
                           extra="model", pip="torch==2.13.0",
                           alternative="or use item_arrays() for NumPy arrays")


def _pick(n_have: int, n_want: int, rng: np.random.Generator) -> np.ndarray:
    """(n_want,) int64 row indices: without replacement when there are enough rows."""
    if n_have == 0:
        raise ValueError("no rows to draw from")
    if n_want <= n_have:
        return rng.choice(n_have, size=n_want, replace=False)
    return rng.integers(0, n_have, size=n_want)


class ShapeSampleDataset:
    """Shape samples served per (model, pose).

    Parameters
    ----------
    paths : sequence of path-like
        ``shapes/obj_OBJID.npz`` files (``docs/format.md``, "Shape samples").
    seed : int
        Seed of the items' generators.
    n_surface : int
        Surface points per item.
    n_query : int
        Query points per item: ``n_query // 2`` uniform, the rest near-surface.
    pose_aware : bool
        Rotate each item by a uniform random rotation (True) or keep it canonical (False).
    normalisation : {"sphere", "cube"}
        Spherical voxel space, or the rotated AABB into the unit cube (largest side 1).
    samples_per_model : int
        Items per model and epoch (index ``i`` serves model ``i % n_models``).
    partial : PartialViews
        The share of items whose surface points are a simulated single view in a completion frame
        (:mod:`lvs6d.shapes.partial`; "sphere" only): the visible side with noise and strays, in
        a frame off by a detector-like error and enlarged by ``partial.margin``; their queries
        are uniform in that frame's ball (empty outside the object's own) plus the near-surface
        ones, all in that frame. Such items carry ``partial`` 1.0, the others 0.0 (the key is
        there only when ``partial.fraction`` > 0, and drawing them comes after every other draw
        of the item, so the default serves exactly the items it always did).
    """

    def __init__(self, paths: Sequence[str | os.PathLike], *, seed: int, n_surface: int = 2048,
                 n_query: int = 4096, pose_aware: bool = True, normalisation: str = "sphere",
                 samples_per_model: int = 1, partial: PartialViews = PartialViews()) -> None:
        if normalisation not in NORMALISATIONS:
            raise ValueError(f"normalisation must be one of {NORMALISATIONS}, got {normalisation!r}")
        if not paths:
            raise ValueError("no shape sample files given")
        if n_surface < 1 or n_query < 2 or samples_per_model < 1:
            raise ValueError("n_surface >= 1, n_query >= 2 and samples_per_model >= 1 are required")
        self.paths = tuple(Path(p) for p in paths)
        self.seed = int(seed)
        self.n_surface = int(n_surface)
        self.n_query = int(n_query)
        self.pose_aware = bool(pose_aware)
        self.normalisation = normalisation
        self.samples_per_model = int(samples_per_model)
        if partial.fraction > 0 and normalisation != "sphere":
            raise ValueError("partial views are simulated in the spherical voxel space only (normalisation='sphere')")
        self.partial = partial
        self.epoch = 0
        self._cache: dict[Path, ShapeSamples] = {}   # loaded files, per process

    def __len__(self) -> int:
        return len(self.paths) * self.samples_per_model

    def set_epoch(self, epoch: int) -> None:
        """Draw different poses and subsets from now on (call once per epoch)."""
        self.epoch = int(epoch)

    def obj_id(self, index: int) -> int:
        """The obj_id of the model item ``index`` serves (from its file name; -1 if unnamed)."""
        m = SHAPE_NAME_RE.fullmatch(self.paths[index % len(self.paths)].name)
        return int(m.group(1)) if m else -1

    def samples(self, index: int) -> ShapeSamples:
        """The stored (canonical) samples of the model item ``index`` serves."""
        path = self.paths[index % len(self.paths)]
        if path not in self._cache:
            self._cache[path] = load_shape_samples(path)
        return self._cache[path]

    def item_rng(self, index: int) -> np.random.Generator:
        """The generator of item ``index`` in the current epoch."""
        return np.random.default_rng(np.random.SeedSequence(
            [DATASET_STREAM, self.seed, self.epoch, int(index)]))

    def item_arrays(self, index: int) -> dict:
        """Item ``index`` as NumPy arrays.

        Returns
        -------
        dict
            ``surface_points`` (n_surface, 3) float32 and ``surface_normals`` (n_surface, 3)
            float32 (unit); ``query_points`` (n_query, 3) float32, uniform ones first;
            ``occupancy`` (n_query,) float32 (1 inside); ``R`` (3, 3) float32, the rotation
            applied; ``offset`` (3,) float32 and ``scale`` () float32, the rest of the
            similarity ``p_item = scale * (R @ p - offset)`` from the stored frame (0 and 1 for
            "sphere"); ``radius_mm`` () float32; ``obj_id`` () int64. Points are in the item
            frame, in units of the sphere radius ("sphere") or of the largest AABB side ("cube").
        """
        if not 0 <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} items")
        s = self.samples(index)
        rng = self.item_rng(index)
        # Fixed draw order: rotation, surface subset, uniform subset, near subset.
        R = sample_rotation(rng) if self.pose_aware else np.eye(3)
        i_surf = _pick(len(s.surface_points), self.n_surface, rng)
        n_uni = self.n_query // 2
        i_uni = _pick(s.n_uniform, n_uni, rng)
        i_near = s.n_uniform + _pick(len(s.query_points) - s.n_uniform, self.n_query - n_uni, rng)
        i_query = np.concatenate([i_uni, i_near])
        if self.normalisation == "cube":
            # The rotated shape's AABB, estimated from all stored surface samples (their
            # density bounds the error: ~1e-2 of the radius for 2048 points on a sphere).
            offset, scale = cube_similarity(s.surface_points.astype(np.float64) @ R.T)
        else:
            offset, scale = np.zeros(3), 1.0
        surf = scale * (s.surface_points[i_surf].astype(np.float64) @ R.T - offset)    # (n_surface, 3)
        query = scale * (s.query_points[i_query].astype(np.float64) @ R.T - offset)    # (n_query, 3)
        normals = s.surface_normals[i_surf].astype(np.float64) @ R.T                 # (n_surface, 3)
        occupancy = s.occupancy[i_query].astype(np.float32)
        extra = {}
        if self.partial.fraction > 0:
            partial = bool(rng.random() < self.partial.fraction)
            if partial:
                surf, query, occupancy = self._partial(s, R, i_near, rng)
            extra["partial"] = np.float32(partial)
        return {
            "surface_points": surf.astype(np.float32),
            "surface_normals": normals.astype(np.float32),
            "query_points": query.astype(np.float32),
            "occupancy": occupancy,
            "R": R.astype(np.float32),
            "offset": np.asarray(offset, dtype=np.float32),
            "scale": np.float32(scale),
            "radius_mm": np.float32(s.radius_mm),
            "obj_id": np.int64(self.obj_id(index)),
            **extra,
        }

    def _partial(self, s: ShapeSamples, R: np.ndarray, i_near: np.ndarray, rng: np.random.Generator):
        """(surface (n_surface, 3), queries (n_query, 3), occupancy (n_query,)) of a simulated view
        in a completion frame; see the class docstring."""
        pts = s.surface_points.astype(np.float64) @ R.T
        nrm = s.surface_normals.astype(np.float64) @ R.T
        vis = visible_points(pts, nrm, rng, self.partial.view)
        centre, radius = completion_frame(rng, self.partial.margin, self.partial.view)
        surf = (vis[_pick(len(vis), self.n_surface, rng)] - centre) / radius
        n_uni = self.n_query // 2
        uni = s.query_points[:s.n_uniform].astype(np.float64) @ R.T
        q_uni, occ_uni = completion_queries(uni, s.occupancy[:s.n_uniform], n_uni, centre, radius, rng)
        q_near = (s.query_points[i_near].astype(np.float64) @ R.T - centre) / radius
        return (surf, np.concatenate([q_uni, q_near]),
                np.concatenate([occ_uni, s.occupancy[i_near].astype(np.float32)]))

    def __getitem__(self, index: int) -> dict:
        """Item ``index`` as torch tensors (same keys, shapes and dtypes as :meth:`item_arrays`)."""
        torch = _torch()
        return {k: torch.as_tensor(np.asarray(v)) for k, v in self.item_arrays(index).items()}


def shape_sample_paths(dataset_dir: str | os.PathLike, objects: str = "all") -> list[Path]:
    """The ``shapes/obj_OBJID.npz`` files of a dataset folder, sorted.

    ``objects``: "all" (every file), or "train" / "test": only those of the seen / unseen
    instances, by the ``split`` of each object in ``objects.json``.
    """
    files = list_shape_files(dataset_dir)
    paths = [p for _, p in files]
    if objects == "all":
        return paths
    if objects not in ("train", "test"):
        raise ValueError(f"objects must be train, test or all, got {objects!r}")
    table = dataset_file(dataset_dir, "objects")
    try:
        split_of = {k: v.split for k, v in load_objects(dataset_dir).items()}
    except (OSError, ValueError) as e:
        raise ValueError(f"{table}: cannot read the objects' splits ({e}); use objects='all'") from e
    keep = [p for obj_id, p in files if split_of.get(obj_id) == objects]
    if not keep:
        raise ValueError(f"{shapes_dir(dataset_dir)}: no shape samples of {objects} objects ({len(paths)} files in all)")
    return keep


def build_shape_dataset(dataset_dir: str | os.PathLike, *, seed: int, **kwargs) -> ShapeSampleDataset:
    """Factory: a :class:`ShapeSampleDataset` over ``DATASET/shapes/obj_*.npz``.

    Parameters
    ----------
    dataset_dir : path-like
        A dataset folder whose ``shapes/`` has been written (``lvs6d shapes DIR``).
    seed : int
        Seed of the items' generators.
    **kwargs
        The other keyword arguments of :class:`ShapeSampleDataset`.
    """
    return ShapeSampleDataset(shape_sample_paths(dataset_dir), seed=seed, **kwargs)
