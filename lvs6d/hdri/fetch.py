"""``lvs6d hdri fetch``: download the HDRIs of a manifest, resumable and verified.

For each item, into ``OUT/NAME.hdr`` (or ``.exr``):

- **Resume.** Bytes arrive in ``OUT/.NAME.part.hdr``; a later run (or a retry after a dropped
  connection) asks for the rest with an HTTP ``Range: bytes=N-`` request and appends when the
  server answers 206 (a 200 answer starts over). The final name appears only once the file is
  whole and verified.
- **Checksum.** The manifest's ``sha256`` when it has one; otherwise the one recorded in the
  lock file ``OUT/hdri.lock.json`` on the first download; otherwise it is recorded now. A
  mismatch fails the item and deletes the bad bytes.
- **Decode check.** The file must decode (:func:`lvs6d.hdri.io.read_hdri`); the decoded size
  is recorded in the lock file and compared with the manifest's ``resolution``.

A file already in place is verified the same way and not downloaded again. Failed items are
reported and the others go on.
"""

from __future__ import annotations

import hashlib
import http.client
import logging
import os
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from lvs6d.dataset.bop_io import load_json, save_json
from lvs6d.hdri.io import HdriError, read_hdri
from lvs6d.hdri.manifest import Manifest, ManifestItem

log = logging.getLogger("lvs6d.hdri")
LOCK_NAME = "hdri.lock.json"
CHUNK_BYTES = 1 << 16
USER_AGENT = "lvs6d-hdri-fetch"


@dataclass(frozen=True)
class FetchResult:
    """What happened to one item: status "downloaded" | "resumed" | "present" | "failed"."""

    name: str
    status: str
    path: str | None
    sha256: str | None = None
    bytes: int = 0
    error: str | None = None


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def load_lock(out_dir: Path) -> dict:
    p = Path(out_dir) / LOCK_NAME
    if not p.is_file():
        return {}
    try:
        data = load_json(p)
    except ValueError as e:
        raise ValueError(f"{p}: corrupt lock file ({e}); delete it to record checksums again") from None
    return dict(data.get("items", {}))


def save_lock(out_dir: Path, items: dict) -> None:
    save_json(Path(out_dir) / LOCK_NAME, {"format_version": 1, "items": items})


def _download(url: str, part: Path, timeout_s: float) -> bool:
    """Fetch ``url`` into ``part``, resuming from its size; True if it resumed (206)."""
    offset = part.stat().st_size if part.exists() else 0
    headers = {"User-Agent": USER_AGENT}
    if offset:
        headers["Range"] = f"bytes={offset}-"
    req = urllib.request.Request(url, headers=headers)
    try:
        resp = urllib.request.urlopen(req, timeout=timeout_s)
    except urllib.error.HTTPError as e:
        if e.code == 416 and offset:      # nothing left to send: the part is whole
            return True
        raise
    with resp:
        resumed = offset > 0 and resp.status == 206
        length = resp.headers.get("Content-Length")
        got = 0
        with open(part, "ab" if resumed else "wb") as f:
            while chunk := resp.read(CHUNK_BYTES):
                f.write(chunk)
                got += len(chunk)
            f.flush()
            os.fsync(f.fileno())
    if length is not None and got < int(length):    # the connection dropped: resume next try
        raise ConnectionError(f"connection closed after {got} of {length} bytes")
    return resumed


def _verify(path: Path, item: ManifestItem, expected: str | None) -> tuple[str, tuple[int, int]]:
    """(sha256, (width, height)) of a whole file; raise ValueError on a mismatch or bad decode."""
    sha = file_sha256(path)
    if expected and sha != expected:
        raise ValueError(f"checksum mismatch: expected sha256 {expected}, got {sha}")
    try:
        img = read_hdri(path)
    except HdriError as e:
        raise ValueError(f"does not decode: {e.reason}") from None
    size = (int(img.shape[1]), int(img.shape[0]))
    if item.resolution is not None and size != item.resolution:
        raise ValueError(f"decoded size {size[0]} x {size[1]} is not the manifest's "
                         f"{item.resolution[0]} x {item.resolution[1]}")
    return sha, size


def fetch_item(item: ManifestItem, out_dir: Path, lock: dict, *, timeout_s: float = 60.0,
               retries: int = 3) -> FetchResult:
    """Fetch one item (see the module docstring); updates ``lock`` in place when it succeeds."""
    out_dir = Path(out_dir)
    final = out_dir / item.file_name
    part = out_dir / f".{item.name}.part{final.suffix}"
    recorded = lock.get(item.name, {}).get("sha256")
    expected = item.sha256 or recorded
    status = "present"
    try:
        if not final.is_file():
            resumed = part.exists() and part.stat().st_size > 0
            for attempt in range(retries + 1):
                try:
                    resumed = _download(item.url, part, timeout_s) or resumed
                    break
                except (urllib.error.URLError, OSError, TimeoutError, http.client.HTTPException) as e:
                    if isinstance(e, urllib.error.HTTPError) and e.code < 500:
                        raise ValueError(f"HTTP {e.code} from {item.url}") from None
                    if attempt == retries:
                        raise ValueError(f"download failed after {retries + 1} tries ({e}); "
                                         f"run again to resume from {part.stat().st_size if part.exists() else 0} "
                                         "bytes") from None
                    time.sleep(min(2.0 ** attempt, 10.0) * 0.1)
            try:
                sha, size = _verify(part, item, expected)
            except ValueError:
                part.unlink(missing_ok=True)       # bad bytes: the next run starts over
                raise
            os.replace(part, final)
            status = "resumed" if resumed else "downloaded"
        else:
            sha, size = _verify(final, item, expected)
    except ValueError as e:
        log.warning("HDRI %s failed: %s", item.name, e)
        return FetchResult(item.name, "failed", None, error=str(e))
    lock[item.name] = {"url": item.url, "sha256": sha, "bytes": final.stat().st_size,
                       "width": size[0], "height": size[1], "licence": item.licence,
                       "file": final.name}
    return FetchResult(item.name, status, str(final), sha, final.stat().st_size)


def fetch_manifest(manifest: Manifest, out_dir: str | Path, *, timeout_s: float = 60.0,
                   retries: int = 3, names: tuple[str, ...] = ()) -> list[FetchResult]:
    """Fetch every item (or those in ``names``) into ``out_dir``; the lock file is saved after
    each success, so an interrupted run keeps what it verified."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lock = load_lock(out_dir)
    results = []
    for item in manifest.items:
        if names and item.name not in names:
            continue
        r = fetch_item(item, out_dir, lock, timeout_s=timeout_s, retries=retries)
        if r.status != "failed":
            save_lock(out_dir, lock)
        results.append(r)
    return results
