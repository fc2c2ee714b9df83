"""Google Scanned Objects: ``<model>/meshes/model.obj`` (+ ``model.mtl``), the texture in
``<model>/materials/textures/``, optional ``metadata.pbtxt``.

GSO's ``model.mtl`` names ``texture.png`` while the file lives in
``../materials/textures/``: that folder is searched too. GSO has no categories: a model's
category comes from the :class:`~lvs6d.catalogue.categories.CategoryTable` (model name,
keywords, then the ``categories { first: ... }`` entry of its ``metadata.pbtxt``). GSO files
are in metres. A folder of the root without ``meshes/model.obj`` is reported unused.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Sequence

from lvs6d.catalogue.base import ObjectKey
from lvs6d.catalogue.categories import CategoryTable
from lvs6d.catalogue.scanned import Discovery, ScanEntry, UnusedFile

SOURCE = "gso"
MESH_RELPATH = Path("meshes") / "model.obj"
TEXTURE_RELDIR = Path("materials") / "textures"
_PBTXT_CATEGORY = re.compile(r"categories\s*\{[^}]*?first:\s*\"([^\"]+)\"", re.S)


def metadata_category(model_dir: Path) -> str | None:
    """The first category of ``metadata.pbtxt`` ("Shoe"), or None."""
    p = model_dir / "metadata.pbtxt"
    try:
        m = _PBTXT_CATEGORY.search(p.read_text(errors="replace"))
    except OSError:
        return None
    return m.group(1) if m else None


def discover_gso(root: str | Path, table: CategoryTable, categories: Sequence[str] = ()) -> Discovery:
    """One entry per ``<root>/<model>/meshes/model.obj``, sorted by model name; a folder
    without it is reported unused.

    categories : keep only these (empty: all). Raises FileNotFoundError for a missing root.
    """
    root = Path(root).expanduser()
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: objects.gso.dir is not a folder")
    entries, unused = [], []
    for model_dir in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        mesh = model_dir / MESH_RELPATH
        if not mesh.is_file():
            unused.append(UnusedFile(model_dir, f"no {MESH_RELPATH.as_posix()} (a GSO model folder holds "
                                                f"<model>/{MESH_RELPATH.as_posix()}; see --layout folder)"))
            continue
        choice = table.classify(model_dir.name, metadata_category(model_dir))
        if categories and choice.category not in categories:
            continue
        entries.append(ScanEntry(ObjectKey(SOURCE, choice.category, model_dir.name), mesh,
                                 (model_dir / TEXTURE_RELDIR, model_dir / "materials"), choice))
    return Discovery(tuple(entries), tuple(unused), "gso layout")
