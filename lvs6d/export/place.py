"""Putting a dataset's image files into an export folder: hard link, symbolic link or copy."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

MODES = ("auto", "hardlink", "symlink", "copy")


def place_file(src: Path, dst: Path, mode: str = "auto") -> str:
    """Make ``dst`` hold the bytes of ``src``; returns how ("hardlink", "symlink" or "copy").

    ``auto`` hard-links when ``src`` and ``dst`` share a filesystem (no extra space, and the
    export survives deleting the dataset) and copies otherwise. ``symlink`` writes a link
    relative to ``dst``'s folder, so the dataset and the export can move together. An
    existing ``dst`` is replaced, so re-running an export is safe.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise FileNotFoundError(f"{src}: missing")
    dst.parent.mkdir(parents=True, exist_ok=True)
    if dst.is_symlink() or dst.exists():
        dst.unlink()
    if mode == "symlink":
        os.symlink(os.path.relpath(src.resolve(), dst.parent.resolve()), dst)
        return "symlink"
    if mode in ("auto", "hardlink"):
        try:
            os.link(src, dst)
            return "hardlink"
        except OSError:
            if mode == "hardlink":
                raise
    shutil.copy2(src, dst)
    return "copy"
