"""``ShardStereoDataset``: the stereo pairs of a shard set (``lvs6d export --format webdataset``)
as a torch ``IterableDataset``, read by the ``webdataset`` library.

Each pair gives exactly the item :class:`~lvs6d.loaders.stereo_dataset.StereoSceneDataset`
gives for it with the same options: both build it with :mod:`lvs6d.loaders.items` from the
same records and the same PNG bytes (:class:`lvs6d.dataset.shards.ShardPair`), so only the
order differs. The shards are local paths or any URL ``webdataset.gopen`` opens (``http(s)://``,
``pipe:``, ``gs://``, ...); the loader reads nothing but the shards and the set's small
sidecars (``SPLIT-meta.json``, ``SPLIT-shapes.npy``; ``SPLIT-index.json`` when given).

Order and splitting, per epoch (``set_epoch``): with ``shuffle_shards`` the shard list is
permuted by ``numpy.random.default_rng([seed, epoch])``, the same permutation in every process;
then it is dealt out over the (rank, worker) slots, rank-major: slot ``rank * num_workers +
worker`` of ``world_size * num_workers`` reads every shard ``i`` with ``i % world_size == rank``
and ``i // world_size % num_workers == worker`` (``split_by="shard"``: webdataset's own
node / worker splitting, applied through its ``nodesplitter`` / ``workersplitter`` hooks), or
every shard, keeping every pair ``j`` of the epoch's sequence with ``j % slots == slot``
(``split_by="pair"``: for sets with fewer shards than slots; each slot then reads the whole
set). Either way every pair of the set is yielded exactly once per epoch across all ranks and
workers. With ``shuffle_buffer`` > 0 each slot shuffles its pairs through a buffer of that
many (undecoded) samples, drawn by ``default_rng([seed, epoch, slot, slots])``. The order is
therefore a function of (seed, epoch, world_size, num_workers) alone.

rank / world_size come from ``torch.distributed`` when it is initialised, or are given. The
class is a plain Python class registered as a virtual subclass of
``torch.utils.data.IterableDataset`` when it is constructed (``isinstance`` holds, DataLoader
treats it as iterable), so that importing this module does not import torch or webdataset.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvs6d.dataset import shards as S
from lvs6d.dataset.checks import intrinsics_problem
from lvs6d.loaders.items import ItemBuilder, item_options, item_tensors
from lvs6d.loaders.optional_torch import require_torch
from lvs6d.optional import optional_import

SPLIT_BY = ("shard", "pair")


def require_webdataset(what: str = "ShardStereoDataset"):
    """The ``webdataset`` module, or an ImportError saying how to install it (the ``shards`` extra)."""
    return optional_import("webdataset", purpose=what, package="webdataset", extra="shards", pip="webdataset")


def _sibling(url: str, name: str) -> str:
    """``name`` in the folder of ``url`` (a path or a URL)."""
    head, sep, _ = url.rpartition("/")
    return f"{head}{sep}{name}" if sep else name


def _read(url: str) -> bytes:
    """The bytes of a small file of the set, local or remote (``webdataset.gopen``)."""
    wds = require_webdataset()
    try:
        with wds.gopen(url, "rb") as f:
            return f.read()
    except FileNotFoundError:
        raise FileNotFoundError(f"{url}: missing") from None


def resolve_source(source, meta: str | None = None) -> tuple[list[str], str, dict | None]:
    """(shard URLs in index order, the meta file's URL, the index or None) of a source: a folder
    holding one ``SPLIT-index.json``, an index path or URL, a
    webdataset URL spec (``train-{000000..000009}.tar``, ``a.tar::b.tar``) or a list of shard
    paths / URLs. Without an index the meta file is ``meta`` or ``SPLIT-meta.json`` beside the
    first shard (its name ``SPLIT-NNNNNN.tar``)."""
    wds = require_webdataset()
    index = None
    if isinstance(source, (list, tuple)):
        urls = [str(u) for u in source]
    else:
        spec = str(source)
        p = Path(spec)
        if "://" not in spec and p.is_dir():
            found = sorted(q.name for q in p.iterdir() if S.INDEX_RE.match(q.name))
            if len(found) != 1:
                raise ValueError(f"{p}: holds {len(found)} shard indexes ({', '.join(found) or 'none'}); pass "
                                 "the one to read (OUT/SPLIT-index.json)")
            spec = str(p / found[0])
        if S.INDEX_RE.match(spec.rpartition("/")[2]):
            index = S.parse_json(_read(spec), spec)
            if not isinstance(index, dict) or index.get("format") != S.FORMAT or not isinstance(index.get("shards"), list):
                raise ValueError(f"{spec}: not a shard index of format {S.FORMAT}")
            if index.get("format_version") != S.FORMAT_VERSION:
                raise ValueError(f"{spec}: format {S.FORMAT} v{index.get('format_version')}, expected "
                                 f"v{S.FORMAT_VERSION}")
            urls = [_sibling(spec, str(e["name"])) for e in index["shards"]]
            if meta is None:
                meta = _sibling(spec, str(index["meta"]["name"]))
        else:
            urls = list(wds.shardlists.expand_urls(spec))
    if not urls:
        raise ValueError(f"{source!r}: no shards")
    if meta is None:
        m = S.SHARD_RE.match(urls[0].rpartition("/")[2])
        if m is None:
            raise ValueError(f"{urls[0]}: not named SPLIT-NNNNNN.tar, so the meta file cannot be found; pass meta=")
        meta = _sibling(urls[0], S.meta_name(m.group("split")))
    return urls, str(meta), index


@dataclass(frozen=True)
class StreamOptions:
    """How a :class:`ShardStereoDataset` orders and splits its pairs (module docstring).

    Attributes
    ----------
    shuffle_buffer : int
        Pairs each (rank, worker) shuffles through; 0 keeps the shards' order.
    shuffle_shards : bool or None
        Permute the shard list each epoch; None: when ``shuffle_buffer`` > 0.
    seed, epoch : int
        The order is a function of (seed, epoch, world_size, num_workers);
        :meth:`ShardStereoDataset.set_epoch` before each epoch gives each its own order.
    rank, world_size : int or None
        This process's distributed rank and the number of ranks; None: from
        ``torch.distributed`` when it is initialised, else 0 and 1.
    split_by : {"shard", "pair"}
        Deal shards (default) or pairs out to the ranks x workers.
    """

    shuffle_buffer: int = 0
    shuffle_shards: bool | None = None
    seed: int = 0
    epoch: int = 0
    rank: int | None = None
    world_size: int | None = None
    split_by: str = "shard"

    def __post_init__(self) -> None:
        if int(self.shuffle_buffer) < 0 or int(self.seed) < 0 or int(self.epoch) < 0:
            raise ValueError("shuffle_buffer, seed and epoch must be >= 0")
        if self.split_by not in SPLIT_BY:
            raise ValueError(f"split_by must be one of {SPLIT_BY}, got {self.split_by!r}")
        if (self.rank is None) != (self.world_size is None):
            raise ValueError("give both rank and world_size, or neither (then torch.distributed's)")
        if self.world_size is not None and not (int(self.world_size) >= 1
                                                and 0 <= int(self.rank or 0) < int(self.world_size)):
            raise ValueError(f"rank {self.rank} of world_size {self.world_size}: need 0 <= rank < world_size")

    @property
    def shuffles_shards(self) -> bool:
        return self.shuffle_buffer > 0 if self.shuffle_shards is None else bool(self.shuffle_shards)


class ShardStereoDataset:
    """The stereo pairs of a shard set as a torch ``IterableDataset`` (module docstring).

    Parameters
    ----------
    source : path, URL or list of them
        A folder holding one ``SPLIT-index.json``, an index path or URL (``out/train-index.json``),
        a webdataset URL spec (brace expansion, ``::``-separated) or a list of shard paths / URLs.
    resize, contents, min_visible_px, visible_in, n_shape_points
        As :class:`~lvs6d.loaders.stereo_dataset.StereoSceneDataset`; the items are its items.
    stream : StreamOptions or None
        Shuffling, seed, epoch and the rank / worker split; None: ``StreamOptions()`` (the
        shards' order, split by shard over torch.distributed's ranks and the DataLoader's workers).
    meta : path or URL or None
        The set's ``SPLIT-meta.json`` when it is not beside the first shard.
    """

    def __init__(self, source, *, resize: tuple[int, int] | None = None, contents=None, min_visible_px: int = 200,
                 visible_in: str = "left", n_shape_points: int = 2048, stream: StreamOptions | None = None,
                 meta: str | None = None) -> None:
        torch = require_torch("ShardStereoDataset")   # fail here, not in a worker
        require_webdataset()
        torch.utils.data.IterableDataset.register(ShardStereoDataset)
        opts = item_options(resize, contents, min_visible_px, visible_in, n_shape_points)
        stream = StreamOptions() if stream is None else stream
        if not isinstance(stream, StreamOptions):
            raise TypeError(f"stream must be a StreamOptions, got {type(stream).__name__}")
        self.urls, self.meta_url, self.index = resolve_source(source, meta)
        self.n_pairs: int | None = int(self.index["totals"]["pairs"]) if self.index is not None else None
        self.contents = opts.contents
        self.resize = opts.resize
        self.stream = stream

        smeta = S.load_shard_meta(_read(self.meta_url), self.meta_url)
        self.shard_meta = smeta
        self.meta = smeta.meta
        self.split = smeta.split
        why = intrinsics_problem(smeta.camera.K)
        if why:
            raise ValueError(f"{self.meta_url}: camera K (fx, fy, cx, cy) {why}")
        if min(self.meta.width_px, self.meta.height_px) < 1 or not (np.isfinite(self.meta.baseline_m)
                                                                   and self.meta.baseline_m > 0):
            raise ValueError(f"{self.meta_url}: image size {self.meta.width_px} x {self.meta.height_px} and "
                             f"baseline {self.meta.baseline_m} m must be positive")
        hint = "export the shards from a dataset that has it, or pass contents=ItemContents({}=False)"
        if self.contents.with_stereo_gt and not smeta.stereo_gt:
            raise FileNotFoundError(f"{self.meta_url}: the shards hold no stereo ground truth (the dataset was "
                                    f"rendered without output.stereo_gt); {hint.format('with_stereo_gt')}")
        if self.contents.with_camera_effects and not smeta.camera_effects:
            raise FileNotFoundError(f"{self.meta_url}: the shards hold no camera-effect records for every scene "
                                    f"(effects.enabled); {hint.format('with_camera_effects')}")
        self._points: dict[int, np.ndarray] = {}
        if self.contents.with_shape_points:
            self._points = self._load_points(smeta, opts.n_shape_points)
        self._builder = ItemBuilder(self.meta, opts, self._surface_points)

    def _load_points(self, smeta: S.ShardMeta, n: int) -> dict[int, np.ndarray]:
        if smeta.shapes is None:
            raise FileNotFoundError(f"{self.meta_url}: the shard set has no shape points (the dataset had no "
                                    "shapes/ when it was exported: run `lvs6d shapes DIR` and export again), or "
                                    "pass contents=ItemContents(with_shape_points=False)")
        url = _sibling(self.meta_url, smeta.shapes["name"])
        pts = S.decode_npy(_read(url), url)
        ids = [int(i) for i in smeta.shapes["obj_ids"]]
        if pts.dtype != np.float32 or pts.ndim != 3 or pts.shape[0] != len(ids) or pts.shape[2] != 3:
            raise ValueError(f"{url}: shape {pts.shape} {pts.dtype}, expected ({len(ids)}, P, 3) float32")
        if pts.shape[1] < n:
            raise ValueError(f"{url}: {pts.shape[1]} surface points per model; need at least n_shape_points={n}")
        return {i: np.ascontiguousarray(pts[k, :n], np.float32) for k, i in enumerate(ids)}

    def _surface_points(self, obj_id: int) -> np.ndarray:
        if obj_id not in self._points:
            raise ValueError(f"{self.meta_url}: obj_id {obj_id} has no shape points in the shard set")
        return self._points[obj_id]

    @property
    def image_size_hw(self) -> tuple[int, int]:
        """(H, W) of the items' images."""
        return self._builder.image_size_hw

    def set_epoch(self, epoch: int) -> None:
        """The epoch whose order the next iteration gives (call it before creating the iterator)."""
        self.stream = dataclasses.replace(self.stream, epoch=int(epoch))

    def _rank_world(self) -> tuple[int, int]:
        if self.stream.world_size is not None:
            return int(self.stream.rank or 0), int(self.stream.world_size)
        dist = require_torch("ShardStereoDataset").distributed
        if dist.is_available() and dist.is_initialized():
            return int(dist.get_rank()), int(dist.get_world_size())
        return 0, 1

    def slot(self) -> tuple[int, int, int, int]:
        """(rank, world_size, worker, num_workers) of the calling process."""
        rank, world = self._rank_world()
        info = require_torch("ShardStereoDataset").utils.data.get_worker_info()
        worker, n_workers = (int(info.id), int(info.num_workers)) if info is not None else (0, 1)
        return rank, world, worker, n_workers

    def epoch_shards(self) -> list[str]:
        """The shard URLs of this epoch, in the order they are dealt out."""
        if not self.stream.shuffles_shards:
            return list(self.urls)
        order = np.random.default_rng([self.stream.seed, self.stream.epoch]).permutation(len(self.urls))
        return [self.urls[i] for i in order]

    def wants(self, name: str) -> bool:
        """Whether the items need member ``name`` (the others are skipped unread into memory: the
        amodal masks always, visible masks, depth and stereo ground truth unless asked for)."""
        suffix = name.partition(".")[2]
        if suffix.startswith("mask_visib_"):
            return self.contents.with_masks
        if suffix.startswith("mask_"):
            return False
        if suffix.startswith("depth_"):
            return self.contents.with_depth
        if suffix.startswith(("disparity_", "occlusion_")):
            return self.contents.with_stereo_gt
        return True

    def samples(self) -> Iterator[dict]:
        """This process's raw samples of the epoch (webdataset's dicts of member bytes), in order."""
        wds = require_webdataset()
        rank, world, worker, n_workers = self.slot()
        slots, slot = world * n_workers, rank * n_workers + worker
        urls = self.epoch_shards()
        st = self.stream
        if st.split_by == "shard":
            pipeline = wds.WebDataset(urls, shardshuffle=False, empty_check=False, select_files=self.wants,
                                      nodesplitter=lambda src: itertools.islice(src, rank, None, world),
                                      workersplitter=lambda src: itertools.islice(src, worker, None, n_workers))
            stream: Iterator[dict] = iter(pipeline)
        else:
            pipeline = wds.WebDataset(urls, shardshuffle=False, empty_check=False, select_files=self.wants,
                                      nodesplitter=None, workersplitter=None)
            stream = (s for j, s in enumerate(pipeline) if j % slots == slot)
        if st.shuffle_buffer > 0:
            stream = _shuffled(stream, st.shuffle_buffer, np.random.default_rng([st.seed, st.epoch, slot, slots]))
        return stream

    def iter_arrays(self) -> Iterator[dict]:
        """This process's items as NumPy arrays (as ``StereoSceneDataset.item_arrays``)."""
        for sample in self.samples():
            yield self._builder.arrays(S.ShardPair(sample))

    def __iter__(self) -> Iterator[dict]:
        for a in self.iter_arrays():
            yield item_tensors(a, "ShardStereoDataset")


def _shuffled(stream: Iterator[dict], size: int, rng: np.random.Generator) -> Iterator[dict]:
    """``stream`` through a shuffle buffer of ``size``: fill it, then yield a random element per
    new one and put the new one in its place; the rest in random order at the end."""
    buf: list[dict] = []
    for s in stream:
        if len(buf) < size:
            buf.append(s)
            continue
        j = int(rng.integers(size))
        out, buf[j] = buf[j], s
        yield out
    for j in rng.permutation(len(buf)):
        yield buf[int(j)]
