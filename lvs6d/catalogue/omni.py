"""OmniObject3D: ``raw_scans/<category>/<category>_<id>/Scan/Scan.obj`` with ``Scan.mtl`` and
its texture beside it; the category is the folder name, the instance ``<category>_<id>``.

``objects.omni_dir`` may name the folder holding ``raw_scans/`` or ``raw_scans/`` itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from lvs6d.catalogue.base import ObjectKey
from lvs6d.catalogue.scanned import ScanEntry

SOURCE = "omni"


def discover_omni(root: str | Path, categories: Sequence[str] = ()) -> list[ScanEntry]:
    """One entry per ``Scan/Scan.obj`` (any case of ``.obj``), sorted by category and instance."""
    root = Path(root).expanduser()
    scans = root / "raw_scans" if (root / "raw_scans").is_dir() else root
    if not scans.is_dir():
        raise FileNotFoundError(f"{root}: objects.omni_dir is not a folder")
    entries = []
    for cat_dir in sorted(p for p in scans.iterdir() if p.is_dir()):
        if categories and cat_dir.name not in categories:
            continue
        for inst_dir in sorted(p for p in cat_dir.iterdir() if p.is_dir()):
            scan_dir = inst_dir / "Scan"
            objs = sorted(scan_dir.glob("*.obj")) + sorted(scan_dir.glob("*.OBJ")) if scan_dir.is_dir() else []
            if not objs:
                continue
            mesh = scan_dir / "Scan.obj" if (scan_dir / "Scan.obj").is_file() else objs[0]
            entries.append(ScanEntry(ObjectKey(SOURCE, cat_dir.name, inst_dir.name), mesh, (scan_dir,)))
    return entries


def build_omni_catalogue(objects_cfg):
    """Factory: the omni catalogue of an ``ObjectsConfig`` (``objects.omni_dir``)."""
    from lvs6d.catalogue.scanned import build_scanned_catalogue
    return build_scanned_catalogue(objects_cfg, SOURCE)
