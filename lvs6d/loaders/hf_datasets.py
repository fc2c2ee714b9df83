"""A shard set (``docs/format.md``, "Shards") read by Hugging Face ``datasets``, through its own
``webdataset`` builder: ``datasets.load_dataset("webdataset", data_files=..., features=...)``.

The builder infers the columns from the first few samples and refuses samples whose members
differ; an lvs6d pair has one mask member per object and view, so pairs with different object
counts have different members. :func:`shard_features` gives the builder the columns instead:
every member a pair of at most ``max_objects`` objects can have (``KEY.json`` as a struct of
the record's fields, numbers exact; each PNG as ``datasets.Image(decode=False)``, its bytes the
member's bytes); a pair's row holds None in the mask columns of the objects it lacks, and None
in a record field another pair has and it lacks (``camera_effects``).
:func:`load_shards_with_datasets` reads a set's index and meta file for the shard list, the
stereo ground truth and the most objects a scene of the run has (``scene.objects_max`` of the
run's config) and calls the builder. A row's non-None members, given to
:class:`lvs6d.dataset.shards.ShardPair`, give the pair the folder gives.
"""

from __future__ import annotations

from pathlib import Path

from lvs6d.dataset import shards as S
from lvs6d.optional import optional_import


def require_datasets(what: str = "reading shards with Hugging Face datasets"):
    return optional_import("datasets", purpose=what, package="datasets", extra="shards", pip="datasets")


def shard_suffixes(max_objects: int, *, stereo_gt: bool) -> list[str]:
    """Every member suffix a pair of at most ``max_objects`` objects can have, sorted."""
    return S.required_suffixes(int(max_objects), stereo_gt=stereo_gt)


def record_feature(record: dict):
    """The ``datasets`` feature of the pair records shaped like ``record`` (one pair's
    ``KEY.json``, decoded): Arrow's struct of it, whose float64 and int64 fields hold the
    record's numbers exactly (``datasets.Json`` would keep 10 significant digits, ujson's)."""
    ds = require_datasets()
    pa = optional_import("pyarrow", purpose="reading shards with Hugging Face datasets", extra="shards")
    return ds.Features.from_arrow_schema(pa.Table.from_pylist([{S.JSON_MEMBER: record}]).schema)[S.JSON_MEMBER]


def shard_features(max_objects: int, *, stereo_gt: bool, record: dict):
    """``datasets.Features`` of a shard set's rows: ``__key__``, ``__url__``, ``json`` (the pair
    record, a struct shaped like ``record``: :func:`record_feature`) and one
    ``datasets.Image(decode=False)`` column per PNG member a pair of ``max_objects`` can have."""
    ds = require_datasets()
    cols = {"__key__": ds.Value("string"), "__url__": ds.Value("string")}
    for suffix in shard_suffixes(max_objects, stereo_gt=stereo_gt):
        cols[suffix] = record_feature(record) if suffix == S.JSON_MEMBER else ds.Image(decode=False)
    return ds.Features(cols)


def first_record(shard: str | Path) -> dict:
    """The first pair record (``KEY.json``, decoded) of a local shard."""
    for sample in S.shard_samples(shard):
        return S.parse_json(sample[S.JSON_MEMBER], f"{shard}: {sample['__key__']}.{S.JSON_MEMBER}")
    raise ValueError(f"{shard}: holds no pair")


def row_sample(row: dict) -> dict:
    """A ``datasets`` row as the sample :class:`~lvs6d.dataset.shards.ShardPair` reads: key, url
    and each present member's bytes (or the decoded JSON)."""
    out: dict = {"__key__": row["__key__"], "__url__": row["__url__"]}
    for k, v in row.items():
        if k.startswith("__") or v is None:
            continue
        out[k] = v["bytes"] if isinstance(v, dict) and "bytes" in v and k != S.JSON_MEMBER else v
    return out


def load_shards_with_datasets(index: str | Path, *, split: str = "train", cache_dir: str | Path | None = None,
                              max_objects: int | None = None):
    """The pairs of the shard set whose ``SPLIT-index.json`` is ``index`` (a file, or the folder
    holding it for ``split``) as a ``datasets.Dataset``, one row per pair, in index order.

    max_objects : the most objects a pair has (default: ``scene.objects_max`` of the run's config
        in the meta file). cache_dir : ``datasets``' cache (default its own).
    """
    ds = require_datasets()
    path = Path(index)
    if path.is_dir():
        path = path / S.index_name(split)
    d = S.parse_json(path.read_bytes(), str(path))
    if not isinstance(d, dict) or d.get("format") != S.FORMAT:
        raise ValueError(f"{path}: not a shard index of format {S.FORMAT}")
    folder = path.parent
    meta = S.load_shard_meta((folder / d["meta"]["name"]).read_bytes(), str(folder / d["meta"]["name"]))
    if max_objects is None:
        info = meta.record.get("dataset_info") or {}
        max_objects = ((info.get("config") or {}).get("scene") or {}).get("objects_max")
        if max_objects is None:
            raise ValueError(f"{folder / d['meta']['name']}: records no scene.objects_max; pass max_objects")
    files = [str(folder / e["name"]) for e in d["shards"]]
    return ds.load_dataset("webdataset", data_files={split: files}, split=split,
                           features=shard_features(int(max_objects), stereo_gt=meta.stereo_gt,
                                                   record=first_record(files[0])),
                           cache_dir=None if cache_dir is None else str(cache_dir))
