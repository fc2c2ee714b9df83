"""A plain folder of meshes: ``<category>/<instance>/*.{obj,ply,glb,gltf,stl}``.

The category and instance are the folder names. An instance folder with several mesh files
uses the first by suffix preference (:data:`~lvs6d.catalogue.prepare.MESH_SUFFIXES`, then
name); an OBJ's texture is looked for beside its MTL and in the instance folder.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Sequence

from lvs6d.catalogue.base import ObjectKey
from lvs6d.catalogue.prepare import MESH_SUFFIXES
from lvs6d.catalogue.scanned import ScanEntry

SOURCE = "folder"
log = logging.getLogger("lvs6d.catalogue")


def pick_mesh(inst_dir: Path) -> Path | None:
    """The mesh file of an instance folder (see the module docstring), or None."""
    files = [p for p in inst_dir.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES]
    if not files:
        return None
    files.sort(key=lambda p: (MESH_SUFFIXES.index(p.suffix.lower()), p.name))
    return files[0]


def discover_folder(root: str | Path, categories: Sequence[str] = ()) -> list[ScanEntry]:
    """One entry per instance folder holding a mesh, sorted by category and instance."""
    root = Path(root).expanduser()
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: objects.folder_dir is not a folder")
    entries = []
    for cat_dir in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        if categories and cat_dir.name not in categories:
            continue
        for inst_dir in sorted(p for p in cat_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
            mesh = pick_mesh(inst_dir)
            if mesh is None:
                log.warning("%s: no mesh file (%s); ignored", inst_dir, ", ".join(MESH_SUFFIXES))
                continue
            entries.append(ScanEntry(ObjectKey(SOURCE, cat_dir.name, inst_dir.name), mesh, (inst_dir,)))
    return entries


def build_folder_catalogue(objects_cfg):
    """Factory: the folder catalogue of an ``ObjectsConfig`` (``objects.folder_dir``)."""
    from lvs6d.catalogue.scanned import build_scanned_catalogue
    return build_scanned_catalogue(objects_cfg, SOURCE)
