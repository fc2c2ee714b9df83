"""OmniObject3D: ``raw_scans/<category>/<category>_<id>/Scan/Scan.obj`` with ``Scan.mtl`` and
its texture beside it; the category is the folder name, the instance ``<category>_<id>``.

``objects.omni.dir`` may name the folder holding ``raw_scans/`` or ``raw_scans/`` itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from lvs6d.catalogue.base import ObjectKey
from lvs6d.catalogue.categories import CategoryTable
from lvs6d.catalogue.scanned import Discovery, ScanEntry, UnusedFile

SOURCE = "omni"


def discover_omni(root: str | Path, table: CategoryTable | None = None, categories: Sequence[str] = ()) -> Discovery:
    """One entry per ``Scan/Scan.obj`` (any case of ``.obj``), sorted by category and instance;
    an instance folder without an OBJ in ``Scan/`` and every other OBJ there are reported unused."""
    root = Path(root).expanduser()
    scans = root / "raw_scans" if (root / "raw_scans").is_dir() else root
    if not scans.is_dir():
        raise FileNotFoundError(f"{root}: objects.omni.dir is not a folder")
    entries, unused = [], []
    for cat_dir in sorted(p for p in scans.iterdir() if p.is_dir() and not p.name.startswith(".")):
        if categories and cat_dir.name not in categories:
            continue
        for inst_dir in sorted(p for p in cat_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
            scan_dir = inst_dir / "Scan"
            objs = sorted(scan_dir.glob("*.obj")) + sorted(scan_dir.glob("*.OBJ")) if scan_dir.is_dir() else []
            if not objs:
                unused.append(UnusedFile(inst_dir, "no Scan/*.obj (OmniObject3D: <category>/<instance>/Scan/Scan.obj)"))
                continue
            mesh = scan_dir / "Scan.obj" if (scan_dir / "Scan.obj").is_file() else objs[0]
            unused += [UnusedFile(p, f"a second mesh of {inst_dir.name}: {mesh.name} was used")
                       for p in objs if p != mesh]
            entries.append(ScanEntry(ObjectKey(SOURCE, cat_dir.name, inst_dir.name), mesh, (scan_dir,)))
    return Discovery(tuple(entries), tuple(unused), "omni layout")
