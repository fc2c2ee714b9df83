"""The run lock: at most one live run writes any scene of a dataset folder.

A render run claims the scenes it will write (one split, a set of scene indices) before it
writes anything, and holds the claim until it ends. A second run whose claim shares a scene of
the same split with a live one is refused (:class:`RunLockedError`, naming the folder and the
other run) before it has written a byte; runs over disjoint scene sets (``--shard 0/2`` and
``--shard 1/2``, or ``train`` and ``test``) hold their claims side by side.

The claims of a folder live in ``ROOT/.lvs6d-lock/`` (a dot name: readers of the dataset
ignore it, ``docs/format.md``):

- ``runs.json``: the registry, a JSON list of claim records. Read and rewritten only while
  holding ``flock`` on it, in place (never renamed: the lock and the content stay one inode,
  and a network file system revalidates a file's cache when a lock on it is taken).
- ``RUNID.lock``: one per claim, holding the same record and ``flock``-ed by its run for as
  long as the run lasts. The kernel drops a flock when its process dies, ``kill -9`` included,
  so a claim whose file someone else can lock belongs to a dead run and counts for nothing.

Acquiring locks the registry, refuses if a live claim overlaps ours (writing nothing), else
drops the dead claims, creates and locks our file, adds our record and unlocks the registry.
Releasing removes our record and file. Only the process that runs the shard (the parent of a
pool, the Ray driver) holds the claim; its workers write scenes under it.
"""

from __future__ import annotations

import datetime as _dt
import errno
import fcntl
import json
import math
import os
import re
import socket
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from lvs6d.dataset import layout as L

REGISTRY = "runs.json"
_RUN_ID_RE = re.compile(r"[0-9a-f]{12}")  # uuid4().hex[:12]; the claim file is RUN_ID.lock


class RunLockedError(RuntimeError):
    """Another live run holds scenes this run would write (the message names it), or the lock
    could not be taken at all (a file system without ``flock``)."""


def _runs_of(scene_ids: Iterable[int]) -> tuple[range, ...]:
    """Sorted distinct ``scene_ids`` as maximal arithmetic runs (a ``--shard I/N`` is one).

    A ``range`` (what :func:`lvs6d.pipeline.shard_indices` returns) is taken as it is, never
    enumerated: a run may hold 10^9 scenes.
    """
    if isinstance(scene_ids, range):
        r = scene_ids if scene_ids.step > 0 else scene_ids[::-1]
        if not r:
            return ()
        return (range(r[0], r[-1] + 1, r.step if len(r) > 1 else 1),)  # canonical stop and step
    ids = sorted({int(i) for i in scene_ids})
    out, k = [], 0
    while k < len(ids):
        if k + 1 == len(ids):
            out.append(range(ids[k], ids[k] + 1))
            break
        step, j = ids[k + 1] - ids[k], k + 1
        while j + 1 < len(ids) and ids[j + 1] - ids[j] == step:
            j += 1
        out.append(range(ids[k], ids[j] + 1, step))
        k = j + 1
    return tuple(out)


def _ranges_overlap(a: range, b: range) -> bool:
    """Whether two non-empty ranges of positive step share an index, in O(log step) whatever
    their lengths (the Chinese remainder theorem, not a walk over the indices)."""
    lo, hi = max(a[0], b[0]), min(a[-1], b[-1])
    if lo > hi:
        return False
    g = math.gcd(a.step, b.step)
    if (b.start - a.start) % g:
        return False  # the residues never meet
    # x = a.start + k * a.step with x = b.start (mod b.step): k = d/g * (a.step/g)^-1 (mod m).
    m = b.step // g
    k = (b.start - a.start) // g * pow(a.step // g, -1, m) % m if m > 1 else 0
    x0, period = a.start + k * a.step, a.step * m      # the common indices: x0 + j * lcm
    return x0 - (x0 - lo) // period * period <= hi     # the first of them at or after lo


@dataclass(frozen=True)
class Claim:
    """The scenes one run writes: ``scenes`` of ``split``; ``shard`` (I, N) only describes them."""

    split: str
    scenes: tuple[range, ...]
    shard: tuple[int, int] = (0, 1)

    def __len__(self) -> int:
        return sum(len(r) for r in self.scenes)

    def overlaps(self, other: "Claim") -> bool:
        return self.split == other.split and any(
            _ranges_overlap(a, b) for a in self.scenes for b in other.scenes)

    def covers(self, scene_ids: Iterable[int]) -> bool:
        return all(any(int(i) in r for r in self.scenes) for i in scene_ids)


@dataclass(frozen=True)
class Holder:
    """Who holds a claim: ``started`` is ISO 8601, UTC, to the second."""

    run_id: str
    host: str
    pid: int
    started: str
    claim: Claim

    def record(self) -> dict:
        c = self.claim
        return {"run_id": self.run_id, "host": self.host, "pid": self.pid, "started": self.started,
                "split": c.split, "shard": list(c.shard),
                "scenes": [[r.start, r.stop, r.step] for r in c.scenes], "n_scenes": len(c)}

    @classmethod
    def from_record(cls, d: dict) -> "Holder":
        """The holder of a record read from the lock folder (ValueError if malformed)."""
        if not _RUN_ID_RE.fullmatch(str(d.get("run_id"))):
            raise ValueError(f"not a run id: {d.get('run_id')!r}")  # it names a file we unlink
        claim = Claim(split=str(d["split"]), shard=tuple(d.get("shard", (0, 1))),
                      scenes=tuple(range(*map(int, r)) for r in d["scenes"]))
        return cls(run_id=str(d["run_id"]), host=str(d["host"]), pid=int(d["pid"]),
                   started=str(d["started"]), claim=claim)

    def describe(self) -> str:
        i, n = self.claim.shard
        return (f"host {self.host}, pid {self.pid}, since {self.started}, split {self.claim.split}, "
                f"shard {i}/{n}, {len(self.claim)} scenes")


# The claims this process holds, by run id: clear_stale_temp_dirs asks before removing anything.
_HELD: dict[str, "RunLock"] = {}


def holds(root: Path, split: str, scene_ids: Iterable[int]) -> bool:
    """Whether this process holds live claims on every one of ``scene_ids`` of ``root/split``."""
    root_s = str(Path(root).resolve())
    mine = [lk.claim for lk in _HELD.values() if lk.root_s == root_s and lk.claim.split == split]
    return all(any(c.covers([i]) for c in mine) for i in scene_ids)


def try_flock(fd: int, op: int, path: Path, wait_s: float) -> bool:
    """``flock(fd, op)``, polling up to ``wait_s`` (0: one try); False if still held by another;
    :class:`RunLockedError` naming ``path`` on a file system without ``flock``. (The training
    runs' folder lock, :func:`lvs6d.model.train.engine.training_lock`, takes its lock here too.)"""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            fcntl.flock(fd, op | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        except OSError as e:
            if e.errno in (errno.ENOLCK, errno.ENOSYS, errno.EOPNOTSUPP):
                raise RunLockedError(
                    f"{path}: this file system does not support flock ({e.strerror}), so concurrent "
                    "runs cannot be kept apart; mount it with locking (NFS without 'nolock', Lustre "
                    "with '-o flock') or render or train into a local folder (docs/scaling.md)") from None
            raise


def _alive(lock_dir: Path, run_id: str) -> bool:
    """Whether the run of ``RUNID.lock`` still holds it (a shared lock is refused while it does)."""
    try:
        fd = os.open(lock_dir / f"{run_id}.lock", os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        if try_flock(fd, fcntl.LOCK_SH, lock_dir, 0.0):
            fcntl.flock(fd, fcntl.LOCK_UN)
            return False
        return True
    finally:
        os.close(fd)


def _read_registry(fd: int, lock_dir: Path) -> list[Holder]:
    data = b""
    while chunk := os.pread(fd, 1 << 16, len(data)):
        data += chunk
    text = data.decode(errors="replace").strip()
    try:
        # raw_decode: a write cut short between pwrite and ftruncate leaves old bytes after the
        # new list; the list itself is whole (one small pwrite).
        records = json.JSONDecoder().raw_decode(text)[0] if text else []
        if not isinstance(records, list):
            raise ValueError("not a list")
    except ValueError:
        # An unreadable registry (edited by hand): every claim file holds its own record.
        records = []
        for p in sorted(lock_dir.glob("*.lock")):
            try:
                records.append(json.loads(p.read_text()))
            except (OSError, ValueError):
                continue
    out = []
    for r in records:
        try:
            out.append(Holder.from_record(r))
        except (ValueError, KeyError, TypeError, AttributeError):
            continue  # a malformed record is no claim
    return out


def _write(fd: int, content) -> None:
    data = (json.dumps(content, indent=1, sort_keys=True) + "\n").encode()
    os.pwrite(fd, data, 0)
    os.ftruncate(fd, len(data))
    os.fsync(fd)  # visible to the next holder on another machine of a network file system


class RunLock:
    """The claim of one run on ``claim``'s scenes of the dataset folder ``root``.

    Use as a context manager, or :meth:`acquire` / :meth:`release`. ``wait_s`` bounds the wait
    for the registry (held by other runs for milliseconds while they acquire or release); an
    overlapping live claim is refused at once, not waited for.
    """

    def __init__(self, root: Path, claim: Claim, *, wait_s: float = 30.0) -> None:
        self.root, self.claim, self.wait_s = Path(root), claim, wait_s
        self.lock_dir = self.root / L.LOCK_DIR
        self.root_s = ""
        self.holder: Holder | None = None
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def _registry(self) -> int:
        """An fd of the registry, locked exclusively (the caller closes it)."""
        fd = os.open(self.lock_dir / REGISTRY, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            if not try_flock(fd, fcntl.LOCK_EX, self.lock_dir / REGISTRY, self.wait_s):
                raise RunLockedError(f"{self.lock_dir / REGISTRY}: still locked after {self.wait_s:.0f} s "
                                     "(a run hung while taking or giving back its claim?)")
        except BaseException:
            os.close(fd)
            raise
        return fd

    def acquire(self) -> "RunLock":
        """Take the claim; raise :class:`RunLockedError` (having written nothing) if a live run
        holds any of its scenes."""
        if self.held:
            return self
        # Creates ROOT and its lock folder for a new dataset; a folder another run is writing
        # has both already, so a refused run creates nothing.
        self.lock_dir.mkdir(parents=True, exist_ok=True)
        reg = self._registry()
        try:
            holders = _read_registry(reg, self.lock_dir)
            live = [h for h in holders if _alive(self.lock_dir, h.run_id)]
            for h in live:
                if h.claim.overlaps(self.claim):
                    raise RunLockedError(
                        f"{self.root}: another run is rendering scenes of this one ({h.describe()}); "
                        "nothing written: wait for it to end, or render a disjoint --shard")
            live_ids = {h.run_id for h in live}
            for h in holders:  # dead claims: their runs were killed before they released
                if h.run_id not in live_ids:
                    (self.lock_dir / f"{h.run_id}.lock").unlink(missing_ok=True)
            me = Holder(run_id=uuid.uuid4().hex[:12], host=socket.gethostname(), pid=os.getpid(),
                        started=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                        claim=self.claim)
            path = self.lock_dir / f"{me.run_id}.lock"
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)  # a new file nobody else has opened: no wait
                _write(fd, me.record())
                _write(reg, [h.record() for h in live] + [me.record()])
            except BaseException:
                path.unlink(missing_ok=True)
                os.close(fd)
                raise
        finally:
            os.close(reg)  # unlocks the registry
        self._fd, self.holder, self.root_s = fd, me, str(self.root.resolve())
        _HELD[me.run_id] = self
        return self

    def release(self) -> None:
        """Give the claim back (idempotent; never raises: it runs in ``finally`` blocks)."""
        if self._fd is None or self.holder is None:
            return
        me, fd = self.holder, self._fd
        _HELD.pop(me.run_id, None)
        try:
            reg = self._registry()
            try:
                _write(reg, [h.record() for h in _read_registry(reg, self.lock_dir) if h.run_id != me.run_id])
            finally:
                os.close(reg)
        except (OSError, RunLockedError):
            pass  # the record stays; our file's lock goes below, so the next run drops it as dead
        (self.lock_dir / f"{me.run_id}.lock").unlink(missing_ok=True)
        os.close(fd)  # drops our flock
        self._fd = None

    def __enter__(self) -> "RunLock":
        return self.acquire()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.release()


def live_holders(root: Path) -> list[Holder]:
    """The live claims on ``root`` (read-only: dead ones are left for the next run to drop)."""
    lock_dir = Path(root) / L.LOCK_DIR
    if not (lock_dir / REGISTRY).is_file():
        return []
    fd = os.open(lock_dir / REGISTRY, os.O_RDONLY)
    try:
        try_flock(fd, fcntl.LOCK_SH, lock_dir / REGISTRY, 30.0)
        return [h for h in _read_registry(fd, lock_dir) if _alive(lock_dir, h.run_id)]
    finally:
        os.close(fd)


def build_run_lock(root: Path, split: str, scene_ids: Iterable[int], *, shard: tuple[int, int] = (0, 1),
                   wait_s: float = 30.0) -> RunLock:
    """The (not yet acquired) run lock of a run writing ``scene_ids`` of ``root/split``."""
    return RunLock(root, Claim(split=split, scenes=_runs_of(scene_ids), shard=(int(shard[0]), int(shard[1]))),
                   wait_s=wait_s)
