"""Names and paths that come from data: checked before anything is built from them.

Category and model names, mesh paths of a predictions file, manifest names and the like are
written by someone else (a scanned-asset folder, a user's category table, a downloaded
dataset). Wherever one of them becomes part of a file name or a path, it goes through here:

- :func:`check_name`: a name is one path component of letters, digits, ``_``, ``-`` and ``.``
  (no separator, no leading dot, no ``..``), at most :data:`MAX_NAME_LEN` characters;
- :func:`path_under`: a relative path read from a file resolves inside its root folder.

Both raise :class:`UnsafeNameError` (a ValueError, so the CLI prints it and exits 2) naming
where the value came from.
"""

from __future__ import annotations

import re
from pathlib import Path

MAX_NAME_LEN = 128
_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]*")


class UnsafeNameError(ValueError):
    """A name or path from data would leave its folder or is not a plain file-name component."""


def is_safe_name(name: object) -> bool:
    """True for a plain file-name component (see the module docstring)."""
    return (isinstance(name, str) and len(name) <= MAX_NAME_LEN and _SAFE_NAME.fullmatch(name) is not None
            and ".." not in name)


def check_name(name: object, where: str) -> str:
    """``name`` if it is safe (:func:`is_safe_name`), else UnsafeNameError naming ``where``."""
    if not is_safe_name(name):
        raise UnsafeNameError(f"{where}: {name!r} is not a safe name (letters, digits, '_', '-', '.'; "
                              f"no path separators, no leading dot, no '..', at most {MAX_NAME_LEN} characters)")
    return name


def path_under(root: str | Path, relative: str | Path, where: str) -> Path:
    """``root / relative``, resolved, if it lies inside ``root``; else UnsafeNameError.

    Absolute paths, ``..`` components and symlinks that lead outside ``root`` are refused.
    """
    base = Path(root).resolve()
    rel = Path(relative)
    if rel.is_absolute():
        raise UnsafeNameError(f"{where}: {str(relative)!r} is an absolute path; expected one relative to {base}")
    target = (base / rel).resolve()
    if target != base and base not in target.parents:
        raise UnsafeNameError(f"{where}: {str(relative)!r} leads outside {base}")
    return target

