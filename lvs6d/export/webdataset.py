"""``lvs6d export DIR --format webdataset``: a split as POSIX tar shards in the ``webdataset``
library's conventions (``docs/format.md``, "Shards (webdataset layout)").

``OUT/SPLIT-000000.tar``, ... hold at most ``shard_size`` stereo pairs each (and, with
``max_shard_bytes``, at most that many bytes, unless one pair alone is larger); one key per pair
(``SCENE_IMID``), one member per image, mask and annotation, the PNG members the dataset's files
byte for byte (:func:`lvs6d.dataset.shards.pair_members`). ``OUT/SPLIT-meta.json`` holds the
dataset-level records once, ``OUT/SPLIT-shapes.npy`` the split's surface points (when the
dataset has ``shapes/``), and ``OUT/SPLIT-index.json``, written last, lists every shard (file
name, pairs, first / last key, members, bytes, sha256) and the totals.

Determinism: members in name order, each a regular file with mtime 0, mode 0644, owner 0:0 and
no user or group name, in the USTAR format (no pax headers, so no timestamps), written with
Python's ``tarfile``: the same dataset gives byte-identical shards.

Atomicity and resume: each shard is written under a temporary name in ``OUT``
(``.SPLIT-000000.tar.tmp-...``) and renamed into place once complete, so a killed run leaves no
torn shard under a final name. The index is removed when a run starts and written when it
ends, so ``SPLIT-index.json`` exists only beside a complete set; in between, the entries of
the shards done so far go to ``OUT/.SPLIT-index.json.partial``. A later run over the same ``OUT``
plans the shards again and keeps each shard whose earlier entry (from the index or the
partial file) has the same plan (member names and sizes, the source files' modification
times, the JSON members' and the meta file's digests) and whose file still has the recorded
size and sha256; it rewrites the others, removes the temporary files and the shards of the
split beyond the new last one, and writes the index. A resumed run therefore gives the bytes
of an uninterrupted one. One export at a time per ``OUT`` and split.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import secrets
import tarfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvs6d.atomic import atomic_write_bytes
from lvs6d.dataset import shards as S
from lvs6d.dataset.files import camera_effects_path
from lvs6d.dataset.reader import iter_frames, load_dataset_meta
from lvs6d.dataset.shape_samples import load_shape_arrays, shape_path
from lvs6d.export.report import ExportReport
from lvs6d.untrusted import check_name

BLOCK = tarfile.BLOCKSIZE       # 512: a header, and the unit member data is padded to
RECORD = tarfile.RECORDSIZE     # 10240: tarfile pads the archive to a whole record


def tar_size(member_sizes) -> int:
    """The exact size of the USTAR archive ``tarfile`` writes for members of these sizes: a
    header block and the padded data per member, two zero blocks, padded to a record."""
    n = sum(BLOCK + -(-int(s) // BLOCK) * BLOCK for s in member_sizes) + 2 * BLOCK
    return -(-n // RECORD) * RECORD


@dataclass(frozen=True)
class PlannedShard:
    """One shard to write: its members (name, source) in name order, keys, exact size and plan digest."""

    index: int
    name: str
    keys: tuple[str, ...]
    members: tuple[tuple[str, S.SourceMember], ...]
    size: int
    plan: str


def _plan_digest(meta_sha: str, members) -> str:
    rows = [[name, m.size, m.mtime_ns if m.data is None else S.sha256_of(m.data)] for name, m in members]
    return S.sha256_of(json.dumps({"meta": meta_sha, "members": rows}, separators=(",", ":")).encode())


def plan_shards(pairs: list[tuple[str, list[S.SourceMember]]], split: str, shard_size: int,
                max_shard_bytes: int, meta_sha: str) -> list[PlannedShard]:
    """Pairs (in key order) into shards of at most ``shard_size`` pairs and, when
    ``max_shard_bytes`` > 0, at most that many bytes (a pair larger than that gets a shard alone)."""
    groups: list[list[tuple[str, list[S.SourceMember]]]] = []
    sizes: list[int] = []
    for key, members in pairs:
        ms = [m.size for m in members]
        if groups and fits(len(groups[-1]), sizes, ms, shard_size, max_shard_bytes):
            groups[-1].append((key, members))
            sizes += ms
        else:
            groups.append([(key, members)])
            sizes = list(ms)
    return [planned_shard(i, S.shard_name(split, i), group, meta_sha) for i, group in enumerate(groups)]


def fits(n_pairs: int, sizes: list[int], pair_sizes: list[int], shard_size: int, max_shard_bytes: int) -> bool:
    """Whether a pair whose members have ``pair_sizes`` bytes joins a shard of ``n_pairs`` pairs
    whose members have ``sizes`` bytes (the rule :func:`plan_shards` fills shards by)."""
    return 0 < n_pairs < shard_size and (max_shard_bytes <= 0 or tar_size(sizes + pair_sizes) <= max_shard_bytes)


def planned_shard(index: int, name: str, group: list[tuple[str, list[S.SourceMember]]],
                  meta_sha: str | None) -> PlannedShard:
    """The shard ``name`` holding ``group``'s pairs (key, members), members in name order;
    its plan digest from ``meta_sha`` and the members' sizes and sources (None: no plan, "")."""
    members = tuple(sorted(((f"{key}.{m.suffix}", m) for key, ms in group for m in ms), key=lambda t: t[0]))
    return PlannedShard(index=index, name=name, keys=tuple(k for k, _ in group), members=members,
                        size=tar_size(m.size for _, m in members),
                        plan="" if meta_sha is None else _plan_digest(meta_sha, members))


class _HashingFile:
    """A write-only file wrapper that hashes and counts what passes through (for ``tarfile``)."""

    def __init__(self, f) -> None:
        self.f, self.sha, self.n = f, hashlib.sha256(), 0

    def write(self, b) -> int:
        self.f.write(b)
        self.sha.update(b)
        self.n += len(b)
        return len(b)

    def tell(self) -> int:
        return self.n


def _tarinfo(name: str, size: int) -> tarfile.TarInfo:
    ti = tarfile.TarInfo(name)
    ti.size, ti.mtime, ti.mode, ti.type = int(size), 0, S.MEMBER_MODE, tarfile.REGTYPE
    ti.uid = ti.gid = 0
    ti.uname = ti.gname = ""
    return ti


def _member_data(m: S.SourceMember) -> bytes:
    if m.data is not None:
        return m.data
    assert m.path is not None
    data = m.path.read_bytes()
    if len(data) != m.size:
        raise RuntimeError(f"{m.path}: {len(data)} bytes, {m.size} when the export was planned (the dataset "
                           "changed during the export; run it again)")
    return data


def _add_member(tar: tarfile.TarFile, name: str, data: bytes) -> None:
    tar.addfile(_tarinfo(name, len(data)), io.BytesIO(data))


def write_shard(out_dir: Path, shard: PlannedShard) -> tuple[int, str]:
    """Write ``shard`` under a temporary name in ``out_dir`` and rename it into place when it is
    complete (and synced); (bytes, sha256). A failure removes the temporary file."""
    final = out_dir / shard.name
    tmp = out_dir / f".{shard.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        with open(tmp, "wb") as f:
            hf = _HashingFile(f)
            with tarfile.open(fileobj=hf, mode="w", format=tarfile.USTAR_FORMAT) as tar:
                for name, m in shard.members:
                    _add_member(tar, name, _member_data(m))
            f.flush()
            os.fsync(f.fileno())
        if hf.n != shard.size:
            raise RuntimeError(f"{final}: wrote {hf.n} bytes, planned {shard.size}")
        os.replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return hf.n, hf.sha.hexdigest()


def shard_entry(shard: PlannedShard, size: int, sha: str) -> dict:
    """The index's entry of a written shard (``plan``: the export's resume key, null for a
    shard a render run wrote)."""
    return {"name": shard.name, "pairs": len(shard.keys), "first_key": shard.keys[0], "last_key": shard.keys[-1],
            "members": len(shard.members), "bytes": int(size), "sha256": sha, "plan": shard.plan or None}


def _earlier_entries(out_dir: Path, split: str) -> dict[str, dict]:
    """Shard entries of an earlier export of ``split`` into ``out_dir``: its index, then its
    partial file (newer), by shard name; unreadable files count as none."""
    found: dict[str, dict] = {}
    for path in (out_dir / S.index_name(split), _partial_path(out_dir, split)):
        if not path.is_file():
            continue
        try:
            d = S.parse_json(path.read_bytes(), str(path))
        except (OSError, ValueError):
            continue
        if isinstance(d, dict) and d.get("format") == S.FORMAT and isinstance(d.get("shards"), list):
            found.update({e["name"]: e for e in d["shards"] if isinstance(e, dict) and isinstance(e.get("name"), str)})
    return found


def _partial_path(out_dir: Path, split: str) -> Path:
    return out_dir / f".{S.index_name(split)}.partial"


def _keep(out_dir: Path, shard: PlannedShard, entry: dict | None) -> bool:
    """Whether the shard already on disk is this one: same plan, recorded size and sha256."""
    path = out_dir / shard.name
    if entry is None or entry.get("plan") != shard.plan or not path.is_file():
        return False
    if path.stat().st_size != entry.get("bytes") or entry.get("bytes") != shard.size:
        return False
    return S.file_digest(path)[1] == entry.get("sha256")


def dump_json(content) -> bytes:
    """The index's and the meta file's bytes: indented, sorted keys, a trailing newline."""
    return (json.dumps(content, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()


def default_shards_out(root: str | Path) -> Path:
    root = Path(root).resolve()
    return root.with_name(root.name + "_shards")


def shape_points(root: Path, obj_ids: list[int], notes: list[str]) -> np.ndarray | None:
    """(n_objects, P, 3) float32: the first P ``surface_points`` of each model (P the fewest any
    of them has), or None (with a note) when ``shapes/`` lacks a model of the split."""
    missing = [i for i in obj_ids if not shape_path(root, i).is_file()]
    if missing:
        notes.append(f"{shape_path(root, missing[0])}: missing ({len(missing)} of the split's {len(obj_ids)} models "
                     "have no shape samples), so the shard set has no shape points; run `lvs6d shapes DIR` and "
                     "export again (rendered shards: `lvs6d merge-shards DIR`) to serve them")
        return None
    pts = [load_shape_arrays(shape_path(root, i), ("surface_points",))["surface_points"] for i in obj_ids]
    p = min(len(a) for a in pts)
    return np.stack([np.asarray(a[:p], np.float32) for a in pts]) if pts else np.zeros((0, 0, 3), np.float32)


def remove_temporary_shards(out_dir: Path, split: str, writer: tuple[int, int]) -> None:
    """Remove the temporary shards of ``split`` and ``writer`` a killed run left in ``out_dir``."""
    for p in out_dir.iterdir():
        t = S.TEMP_SHARD_RE.match(p.name)
        parsed = S.parse_shard_name(t.group("name")) if t else None
        if parsed and parsed[0] == split and parsed[1] == tuple(writer):
            p.unlink(missing_ok=True)


@dataclass(frozen=True)
class Sidecars:
    """The set's sidecars as written: the index's ``meta`` and ``shapes`` entries, the files."""

    meta: dict
    shapes: dict | None
    files: tuple[Path, ...]


def write_sidecars(root: Path, out_dir: Path, split: str, obj_ids: list[int], *, camera_effects: bool,
                   notes: list[str]) -> Sidecars:
    """Write ``SPLIT-shapes.npy`` (the first P surface points of each of ``obj_ids``, when
    ``root/shapes`` has them all; else none, with a note) and ``SPLIT-meta.json``
    (:func:`lvs6d.dataset.shards.meta_record` of ``root``)."""
    files: list[Path] = []
    shapes_entry = shapes_info = None
    points = shape_points(root, obj_ids, notes)
    if points is not None:
        data = S.encode_npy(points)
        shapes_path = out_dir / S.shapes_name(split)
        atomic_write_bytes(shapes_path, data)
        files.append(shapes_path)
        shapes_entry = {"name": shapes_path.name, "bytes": len(data), "sha256": S.sha256_of(data)}
        shapes_info = {"name": shapes_path.name, "obj_ids": list(obj_ids), "n_points": int(points.shape[1])}
    else:
        (out_dir / S.shapes_name(split)).unlink(missing_ok=True)
    meta_bytes = dump_json(S.meta_record(root, split, camera_effects=camera_effects, shapes=shapes_info))
    meta_path = out_dir / S.meta_name(split)
    atomic_write_bytes(meta_path, meta_bytes)
    meta = {"name": meta_path.name, "bytes": len(meta_bytes), "sha256": S.sha256_of(meta_bytes)}
    return Sidecars(meta=meta, shapes=shapes_entry, files=(meta_path, *files))


def write_index(out_dir: Path, split: str, options, sidecars: Sidecars, entries: list[dict]) -> dict:
    """Write ``SPLIT-index.json`` over ``entries`` (in their order) and the sidecars; its totals.
    ``options``: the shard limits (``shard_size``, ``max_shard_bytes``)."""
    totals = {"shards": len(entries), "pairs": sum(e["pairs"] for e in entries),
              "members": sum(e["members"] for e in entries), "bytes": sum(e["bytes"] for e in entries)}
    index = {"format": S.FORMAT, "format_version": S.FORMAT_VERSION, "split": split,
             "options": {"shard_size": int(options.shard_size), "max_shard_bytes": int(options.max_shard_bytes)},
             "meta": sidecars.meta, "shapes": sidecars.shapes, "shards": entries, "totals": totals}
    atomic_write_bytes(out_dir / S.index_name(split), dump_json(index))
    return totals


def export_webdataset(root: str | Path, out: str | Path | None, *, split: str, options) -> ExportReport:
    """The registered "webdataset" exporter (:mod:`lvs6d.config.exporters`): ``split`` of
    ``root`` as shards in ``out`` (default ``DIR_shards`` beside ``DIR``), resumable (module
    docstring); ``options`` a ``WebdatasetOptions`` (``shard_size``, ``max_shard_bytes``)."""
    root = Path(root)
    check_name(split, "--split")
    meta = load_dataset_meta(root)
    out_dir = Path(out) if out is not None else default_shards_out(root)
    notes: list[str] = []

    pairs: list[tuple[str, list[S.SourceMember]]] = []
    obj_ids: set[int] = set()
    scenes_with_effects: dict[int, bool] = {}
    n_objects = 0
    stereo_gt = meta.disparity_scale is not None
    for ref, rec in iter_frames(root, split):
        if ref.scene_id not in scenes_with_effects:
            scenes_with_effects[ref.scene_id] = camera_effects_path(rec.scene_dir).is_file()
        members = S.pair_members(rec, ref.im_id, meta.category_ids, stereo_gt=stereo_gt)
        pairs.append((S.pair_key(ref.scene_id, ref.im_id), members))
        lv = rec.scene_gt_lvs6d[ref.im_id]
        obj_ids.update(e.obj_id for e in lv)
        n_objects += len(lv)
    if not pairs:
        raise ValueError(f"{root / split}: no complete scene in split {split!r}; nothing to export")
    camera_effects = all(scenes_with_effects.values())

    out_dir.mkdir(parents=True, exist_ok=True)
    earlier = _earlier_entries(out_dir, split)
    index_path, partial = out_dir / S.index_name(split), _partial_path(out_dir, split)
    index_path.unlink(missing_ok=True)          # no index beside an incomplete set
    remove_temporary_shards(out_dir, split, (0, 1))

    sidecars = write_sidecars(root, out_dir, split, sorted(obj_ids), camera_effects=camera_effects, notes=notes)
    meta_sha = sidecars.meta["sha256"]

    plan = plan_shards(pairs, split, int(options.shard_size), int(options.max_shard_bytes), meta_sha)
    entries: list[dict] = []
    written = kept = 0
    for shard in plan:
        entry = earlier.get(shard.name)
        if _keep(out_dir, shard, entry):
            assert entry is not None
            entries.append(shard_entry(shard, int(entry["bytes"]), str(entry["sha256"])))
            kept += 1
        else:
            entries.append(shard_entry(shard, *write_shard(out_dir, shard)))
            written += 1
        atomic_write_bytes(partial, dump_json({"format": S.FORMAT, "format_version": S.FORMAT_VERSION, "split": split,
                                           "shards": entries}))
    for p in out_dir.iterdir():                 # shards of an earlier, longer export
        parsed = S.parse_shard_name(p.name)
        if parsed and parsed[0] == split and parsed[1] == (0, 1) and parsed[2] >= len(plan):
            p.unlink()

    totals = write_index(out_dir, split, options, sidecars, entries)
    partial.unlink(missing_ok=True)
    files = [index_path, *sidecars.files, *(out_dir / e["name"] for e in entries)]
    resumed = f", {kept} kept from an earlier run" if kept else ""
    summary = (f"OK: webdataset export of split {split!r}: {totals['pairs']} stereo pairs in {totals['shards']} "
               f"shards ({written} written{resumed}), {totals['members']} members, {totals['bytes'] / 1e6:.1f} MB "
               f"-> {index_path}")
    return ExportReport(format="webdataset", out_dir=out_dir, files=tuple(files), n_images=totals["pairs"],
                        n_annotations={"left": n_objects, "right": n_objects}, notes=tuple(notes), summary=summary)
