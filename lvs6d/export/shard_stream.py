"""Shards written while a render run goes (``output.layout: webdataset``): each finished scene's
pairs are appended, in scene-index order, to tar shards in ``DIR/shards/``, the same shards
``lvs6d export --format webdataset`` writes (:mod:`lvs6d.export.webdataset`).

A scene is rendered into its folder ``DIR/SPLIT/SCENE`` as in the folder layout (whole or not at
all, :class:`lvs6d.dataset.writer.SceneWriter`); that folder is the staging area. After every
finished scene :meth:`ShardStream.advance` takes the finished scenes whose turn has come (scene
order within the writer's scenes, whatever order the workers finish them in: a scene that
finished early waits on disk), adds their pairs to the open shard and writes the shard when it
is full, by :func:`lvs6d.export.webdataset.fits`, the export's rule. A staged scene is removed
once every one of its pairs is in a written shard; at the end of the run the last shard is
written and the split's staging folder is gone. So the shards are the export's shards of the
same run byte for byte: members in name order from the same files and the same pair JSON,
grouped by the same rule, in the same order.

Writers: a run ``--shard I/N`` is one writer. Its shards are ``SPLIT-NNNNNN.tar`` when N is 1
and ``SPLIT-wIofN-NNNNNN.tar`` otherwise, so N writers (N machines, or N Ray drivers) never
write one file; its progress is ``DIR/shards/.SPLIT[-wIofN]-render.json`` (the shards written,
with sizes and sha256, the first pair not in one, the obj_ids seen, whether the writer is
complete). When a writer completes it tries :func:`merge_shards`: once all N writers of the
split are complete, that writes ``SPLIT-meta.json``, ``SPLIT-shapes.npy`` (from ``DIR/shapes``)
and ``SPLIT-index.json`` over every writer's shards (writer 0's first). ``lvs6d merge-shards
DIR`` runs it by hand.

Resume: a shard is written under a temporary name and renamed when whole (no torn shard under a
final name); the progress file is rewritten after each shard, then the appended scenes are
removed. A run that starts again reads the progress file, keeps the shards it lists whose files
have the recorded size, removes the writer's temporary and unlisted shards and the staged scenes
already in shards, and renders the rest: the pairs of the open shard that was lost come back from
their staged scenes, which are removed only once that shard is written. The resumed run's
shards are therefore those of an uninterrupted one. The index is removed when a writer starts
and written by the merge, so ``SPLIT-index.json`` exists only beside a complete set.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from lvs6d.atomic import atomic_write_bytes
from lvs6d.config.exporters import WebdatasetOptions
from lvs6d.dataset import layout as L
from lvs6d.dataset import shards as S
from lvs6d.dataset.files import camera_effects_path
from lvs6d.dataset.reader import load_dataset_meta, load_scene_records
from lvs6d.export.webdataset import (
    dump_json,
    fits,
    planned_shard,
    remove_temporary_shards,
    shard_entry,
    write_index,
    write_shard,
    write_sidecars,
)

STATE_TPL = ".{prefix}-render.json"


def writer_prefix(split: str, writer: tuple[int, int]) -> str:
    """``SPLIT`` for a run of one writer, ``SPLIT-wIofN`` for writer I of N."""
    i, n = writer
    return split if n == 1 else f"{split}-w{i}of{n}"


def state_path(out_dir: Path, split: str, writer: tuple[int, int]) -> Path:
    return Path(out_dir) / STATE_TPL.format(prefix=writer_prefix(split, writer))


def _read_state(path: Path) -> dict | None:
    try:
        d = S.parse_json(path.read_bytes(), str(path))
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) and d.get("format") == S.FORMAT and isinstance(d.get("shards"), list) else None


def writer_states(out_dir: Path, split: str) -> dict[tuple[int, int], dict]:
    """The progress files of ``split``'s writers in ``out_dir``, by writer (I, N)."""
    found: dict[tuple[int, int], dict] = {}
    if not Path(out_dir).is_dir():
        return found
    for p in sorted(Path(out_dir).iterdir()):
        d = _read_state(p) if p.name.startswith(".") and p.name.endswith("-render.json") else None
        if d is not None and d.get("split") == split and isinstance(d.get("writer"), list):
            w = (int(d["writer"][0]), int(d["writer"][1]))
            if p.name == state_path(out_dir, split, w).name:
                found[w] = d
    return found


def _key_position(key: str) -> tuple[int, int]:
    m = S.KEY_RE.match(key)
    if m is None:
        raise ValueError(f"{key!r} is not a pair key")
    return int(m.group(1)), int(m.group(2))


@dataclass
class _OpenShard:
    """The pairs appended since the last written shard: (key, members), their sizes, objects."""

    pairs: list = field(default_factory=list)
    sizes: list[int] = field(default_factory=list)
    obj_ids: set[int] = field(default_factory=set)
    camera_effects: bool = True


class ShardStream:
    """The shard writer of one render run (writer ``(I, N)``, its scenes ``scenes`` in order).

    root : the dataset folder (its dataset-level files written); the shards go to
        ``root/shards``, the scenes are staged in ``root/split``.
    scenes : the writer's scene indices, increasing (:func:`lvs6d.pipeline.shard_indices`).
    n_scenes : the run's ``--scenes`` (recorded: a complete writer is not extended).
    """

    def __init__(self, root: Path, split: str, scenes: range, *, writer: tuple[int, int], n_scenes: int,
                 shard_size: int, max_shard_bytes: int) -> None:
        self.root, self.split, self.scenes = Path(root), split, scenes
        self.writer = (int(writer[0]), int(writer[1]))
        self.n_scenes = int(n_scenes)
        self.options = WebdatasetOptions(shard_size=int(shard_size), max_shard_bytes=int(max_shard_bytes))
        self.out_dir = self.root / L.SHARDS_DIR
        meta = load_dataset_meta(self.root)
        self.category_ids = meta.category_ids
        self.stereo_gt = meta.disparity_scale is not None
        self.entries: list[dict] = []
        self.obj_ids: set[int] = set()
        self.camera_effects = True
        self.next_scene = scenes.start if scenes else 0   # first scene not wholly in a written shard
        self.next_im = 0                                   # its first pair not in one
        self.cursor = 0             # position in ``scenes`` of the next scene to append
        self.cursor_im = 0
        self.open = _OpenShard()
        self._open_state()

    # -- starting and resuming ---------------------------------------------------------------------

    def _check_writers(self) -> None:
        other = sorted({w[1] for w in writer_states(self.out_dir, self.split)} - {self.writer[1]})
        if other:
            raise RuntimeError(f"{self.out_dir}: holds the shards of split {self.split!r} rendered as --shard I/"
                               f"{other[0]}; this run is --shard {self.writer[0]}/{self.writer[1]}. Render with the "
                               "same N, or into a new --out folder")

    def _open_state(self) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._check_writers()
        path = state_path(self.out_dir, self.split, self.writer)
        state = _read_state(path)
        if state is not None:
            limits = state.get("options", {})
            if limits != {"shard_size": self.options.shard_size, "max_shard_bytes": self.options.max_shard_bytes}:
                raise RuntimeError(f"{path}: shards written with {limits}, this run asks for shard_size "
                                   f"{self.options.shard_size}, max_shard_bytes {self.options.max_shard_bytes}")
            if state.get("complete") and int(state.get("n_scenes", -1)) != self.n_scenes:
                raise RuntimeError(f"{path}: this writer finished a run of {state.get('n_scenes')} scenes and wrote "
                                   f"its last shard; --scenes {self.n_scenes} would regroup it. Render into a new "
                                   "--out folder (or with the same --scenes)")
            self._resume_from(state)
        # No index beside an incomplete set; the merge writes it when every writer is complete.
        (self.out_dir / S.index_name(self.split)).unlink(missing_ok=True)
        remove_temporary_shards(self.out_dir, self.split, self.writer)
        listed = {e["name"] for e in self.entries}
        for p in self.out_dir.iterdir():    # written after the last progress file, or by a longer run
            parsed = S.parse_shard_name(p.name)
            if parsed and parsed[0] == self.split and parsed[1] == self.writer and p.name not in listed:
                p.unlink()
        self._drop_staged(L.list_split(self.root, self.split))
        self.cursor = self._position(self.next_scene)
        self.cursor_im = self.next_im

    def _resume_from(self, state: dict) -> None:
        """Keep the listed shards up to the first one missing or of another size."""
        kept: list[dict] = []
        for e in state["shards"]:
            p = self.out_dir / str(e.get("name"))
            if e.get("name") != S.shard_name(self.split, len(kept), self.writer) or not p.is_file() \
                    or p.stat().st_size != e.get("bytes"):
                break
            kept.append(e)
        self.entries = kept
        if len(kept) == len(state["shards"]):
            nxt = state.get("next", {})
            self.next_scene, self.next_im = int(nxt.get("scene", self.next_scene)), int(nxt.get("im_id", 0))
            self.obj_ids = {int(i) for i in state.get("obj_ids", [])}
            self.camera_effects = bool(state.get("camera_effects", True))
            return
        # A shard went missing: start again from its first pair; the obj_ids and camera effects of
        # the shards kept are read back from their pair records.
        bad = state["shards"][len(kept)]
        self.next_scene, self.next_im = _key_position(str(bad["first_key"]))
        for e in kept:
            for sample in S.shard_samples(self.out_dir / e["name"]):
                pair = S.ShardPair(sample)
                self.obj_ids.update(int(o["obj_id"]) for o in pair.record.get("objects", []))
                self.camera_effects &= pair.record.get("camera_effects") is not None

    def _position(self, scene_id: int) -> int:
        """Position in ``scenes`` of the first scene at or after ``scene_id``."""
        r = self.scenes
        if not r or scene_id <= r.start:
            return 0
        return min(len(r), -(-(scene_id - r.start) // r.step))

    def pending(self) -> range:
        """The writer's scenes not wholly in a written shard (some may be staged, done)."""
        return self.scenes[self._position(self.next_scene):]

    def _drop_staged(self, listing: L.SplitListing) -> None:
        """Remove the staged scenes of this writer that are wholly in written shards."""
        for i in sorted(listing.done | listing.unfinished):
            if i in self.scenes and i < self.next_scene:
                shutil.rmtree(L.scene_dir(self.root, self.split, i), ignore_errors=True)

    # -- appending ----------------------------------------------------------------------------------

    def advance(self) -> int:
        """Append the finished scenes whose turn has come; the number of pairs appended."""
        n = 0
        while self.cursor < len(self.scenes):
            sid = self.scenes[self.cursor]
            if not L.is_done(self.root, self.split, sid):
                break
            rec = load_scene_records(self.root, self.split, sid)
            effects = camera_effects_path(rec.scene_dir).is_file()
            im_ids = sorted(rec.scene_gt["left"])
            for im_id in im_ids:
                if im_id < self.cursor_im:
                    continue
                members = S.pair_members(rec, im_id, self.category_ids, stereo_gt=self.stereo_gt)
                objs = {e.obj_id for e in rec.scene_gt_lvs6d[im_id]}
                last = im_id == im_ids[-1]
                after = (self.scenes[self.cursor + 1] if self.cursor + 1 < len(self.scenes)
                         else self.scenes.stop, 0) if last else (sid, im_id + 1)
                self._append(S.pair_key(sid, im_id), members, objs, effects, before=(sid, im_id), after=after)
                n += 1
            self.cursor += 1
            self.cursor_im = 0
        return n

    def _append(self, key: str, members: list[S.SourceMember], obj_ids: set[int], effects: bool, *,
                before: tuple[int, int], after: tuple[int, int]) -> None:
        """Add one pair (``before``: its own position, ``after``: the next pair's), writing the
        open shard first when the pair does not fit in it and after when it is full."""
        sizes = [m.size for m in members]
        o = self.open
        if o.pairs and not fits(len(o.pairs), o.sizes, sizes, self.options.shard_size, self.options.max_shard_bytes):
            self._write_open(before)
        o = self.open
        o.pairs.append((key, members))
        o.sizes += sizes
        o.obj_ids |= obj_ids
        o.camera_effects &= effects
        if len(o.pairs) >= self.options.shard_size:
            self._write_open(after)

    def _write_open(self, next_pair: tuple[int, int]) -> None:
        """Write the open shard, record it, then remove the scenes now wholly in shards."""
        n = len(self.entries)
        shard = planned_shard(n, S.shard_name(self.split, n, self.writer), self.open.pairs, None)
        size, sha = write_shard(self.out_dir, shard)
        self.entries.append(shard_entry(shard, size, sha))
        self.obj_ids |= self.open.obj_ids
        self.camera_effects &= self.open.camera_effects
        done_before = self.next_scene
        self.next_scene, self.next_im = next_pair
        self.open = _OpenShard()
        self._save_state(complete=False)
        for i in self.scenes[self._position(done_before):self._position(self.next_scene)]:
            shutil.rmtree(L.scene_dir(self.root, self.split, i), ignore_errors=True)

    def _save_state(self, *, complete: bool) -> None:
        state = {"format": S.FORMAT, "format_version": S.FORMAT_VERSION, "split": self.split,
                 "writer": list(self.writer), "n_scenes": self.n_scenes,
                 "options": {"shard_size": self.options.shard_size, "max_shard_bytes": self.options.max_shard_bytes},
                 "shards": self.entries, "next": {"scene": self.next_scene, "im_id": self.next_im},
                 "obj_ids": sorted(self.obj_ids), "camera_effects": self.camera_effects, "complete": complete}
        atomic_write_bytes(state_path(self.out_dir, self.split, self.writer), dump_json(state))

    def finish(self) -> "MergeReport":
        """Append what is left, write the last shard, mark the writer complete and merge the
        index when every writer of the split is (:func:`merge_shards`)."""
        self.advance()
        if self.cursor < len(self.scenes):
            raise RuntimeError(f"scene {self.scenes[self.cursor]:06d}: not rendered, so the shards cannot be "
                               "finished (run the command again to resume)")
        if self.open.pairs:
            self._write_open((self.scenes.stop, 0))
        self._save_state(complete=True)
        try:
            os.rmdir(self.root / self.split)        # the staging folder, empty unless other writers use it
        except OSError:
            pass
        return merge_shards(self.root, self.split)


@dataclass(frozen=True)
class MergeReport:
    """What :func:`merge_shards` did: the index written (None while writers are missing)."""

    index: Path | None
    writers: int
    waiting_for: tuple[int, ...] = ()
    shards: int = 0
    pairs: int = 0
    bytes: int = 0
    notes: tuple[str, ...] = ()

    @property
    def summary(self) -> str:
        if self.index is None:
            return (f"shards: {self.writers - len(self.waiting_for)} of {self.writers} writers complete; the index "
                    f"is written when --shard {', '.join(f'{i}/{self.writers}' for i in self.waiting_for)} "
                    "finish(es) (or by `lvs6d merge-shards DIR` then)")
        return (f"shards: {self.pairs} stereo pairs in {self.shards} shards ({self.bytes / 1e6:.1f} MB) from "
                f"{self.writers} writer(s) -> {self.index}")


def merge_shards(root: str | Path, split: str) -> MergeReport:
    """Write ``split``'s ``SPLIT-index.json`` (and meta and shape points) in ``root/shards`` over
    the shards of all its writers, writer 0's first, once every writer is complete; otherwise
    write nothing and say which writers are missing. RuntimeError when the writers' progress
    files disagree (different N or shard limits)."""
    root = Path(root)
    out_dir = root / L.SHARDS_DIR
    states = writer_states(out_dir, split)
    if not states:
        raise RuntimeError(f"{out_dir}: no shards of split {split!r} rendered with output.layout webdataset")
    counts = sorted({w[1] for w in states})
    if len(counts) > 1:
        raise RuntimeError(f"{out_dir}: shards of split {split!r} from runs split into {counts} writers")
    n = counts[0]
    limits = {dump_json(s.get("options")) for s in states.values()}
    if len(limits) > 1:
        raise RuntimeError(f"{out_dir}: the writers of split {split!r} used different shard limits")
    waiting = tuple(i for i in range(n) if not states.get((i, n), {}).get("complete"))
    if waiting:
        return MergeReport(index=None, writers=n, waiting_for=waiting)
    ordered = [states[(i, n)] for i in range(n)]
    entries = [e for s in ordered for e in s["shards"]]
    obj_ids = sorted({int(i) for s in ordered for i in s.get("obj_ids", [])})
    effects = all(bool(s.get("camera_effects", True)) for s in ordered)
    opts = ordered[0]["options"]
    notes: list[str] = []
    sidecars = write_sidecars(root, out_dir, split, obj_ids, camera_effects=effects, notes=notes)
    totals = write_index(out_dir, split, WebdatasetOptions(**opts), sidecars, entries)
    return MergeReport(index=out_dir / S.index_name(split), writers=n, shards=totals["shards"],
                       pairs=totals["pairs"], bytes=totals["bytes"], notes=tuple(notes))


def build_shard_stream(root: Path, cfg, scenes: range, *, shard: tuple[int, int], n_scenes: int) -> ShardStream:
    """The shard writer of a run of ``cfg`` (``output.layout`` webdataset) over ``scenes``."""
    return ShardStream(root, cfg.output.split, scenes, writer=shard, n_scenes=n_scenes,
                       shard_size=cfg.output.shard_size, max_shard_bytes=cfg.output.max_shard_bytes)
