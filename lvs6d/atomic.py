"""Atomic file writes: the bytes go to a temporary sibling that is renamed over the target when
complete, so a reader sees the old file or the whole new one and an interrupted run never leaves a
half-written file under its final name. A failed write raises :class:`WriteError` naming the file.

Used for every dataset file (:mod:`lvs6d.dataset.bop_io`, :mod:`lvs6d.dataset.writer`) and for
the outputs of the model and the commands.
"""

from __future__ import annotations

import os
from pathlib import Path


class WriteError(OSError):
    """A file could not be written (the message names the file and the reason)."""


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary sibling and a rename: readers see the old
    file or the whole new one, never part of it. Raises :class:`WriteError` naming the file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.part{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise WriteError(e.errno, f"{path}: cannot write ({e.strerror})") from None
