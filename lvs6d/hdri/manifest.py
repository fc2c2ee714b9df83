"""HDRI manifests: lists of public HDRIs to fetch (``hdri_manifests/*.yaml``).

A manifest is YAML::

    name: polyhaven_indoor_1k            # the manifest's name
    licence: CC0-1.0                     # default licence of its items
    source: https://polyhaven.com/hdris/indoor
    items:
      - name: studio_small_03            # unique within the manifest; the file is NAME + suffix
        url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/studio_small_03_1k.hdr
        resolution: [1024, 512]          # width, height (px), when known
        licence: CC0-1.0                 # optional, overrides the manifest's
        sha256: null                     # hex digest when known; else recorded on first fetch

Unknown keys, a missing url, a duplicate name or a malformed checksum raise ValueError naming
the file and the item.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlparse

from lvs6d.hdri.io import HDRI_SUFFIXES

MANIFEST_DIR = Path(__file__).resolve().parents[2] / "hdri_manifests"   # in a source checkout
_SHA256 = re.compile(r"^[0-9a-f]{64}$")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class ManifestItem:
    """One HDRI: name, url, licence, resolution (width, height) or None, sha256 or None."""

    name: str
    url: str
    licence: str
    resolution: tuple[int, int] | None
    sha256: str | None

    @property
    def file_name(self) -> str:
        """NAME plus the URL's suffix (.hdr or .exr)."""
        return self.name + Path(urlparse(self.url).path).suffix.lower()


@dataclass(frozen=True)
class Manifest:
    name: str
    licence: str
    source: str
    items: tuple[ManifestItem, ...]
    path: str


def resolve_manifest_path(name_or_path: str | Path) -> Path:
    """A manifest file: a path, or the name of one in ``hdri_manifests/`` of the checkout."""
    p = Path(name_or_path).expanduser()
    if p.is_file():
        return p
    for cand in (MANIFEST_DIR / f"{name_or_path}.yaml", MANIFEST_DIR / str(name_or_path)):
        if cand.is_file():
            return cand
    raise FileNotFoundError(f"{name_or_path}: no such manifest file (nor in {MANIFEST_DIR})")


def load_manifest(path: str | Path) -> Manifest:
    """Read and validate a manifest (see the module docstring)."""
    import yaml

    path = resolve_manifest_path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not valid YAML ({e})") from None
    if not isinstance(data, dict) or not isinstance(data.get("items"), list):
        raise ValueError(f"{path}: expected a mapping with an 'items' list")
    unknown = sorted(set(data) - {"name", "licence", "source", "items", "description"})
    if unknown:
        raise ValueError(f"{path}: unknown keys {unknown}")
    licence = str(data.get("licence", "unknown"))
    items, seen = [], set()
    for i, it in enumerate(data["items"]):
        where = f"{path}: items[{i}]"
        if not isinstance(it, dict):
            raise ValueError(f"{where}: expected a mapping")
        bad = sorted(set(it) - {"name", "url", "licence", "resolution", "sha256"})
        if bad:
            raise ValueError(f"{where}: unknown keys {bad}")
        name, url = it.get("name"), it.get("url")
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(f"{where}: name {name!r} must be letters, digits, '_', '-', '.'")
        if name in seen:
            raise ValueError(f"{where}: duplicate name {name!r}")
        seen.add(name)
        if not isinstance(url, str) or urlparse(url).scheme not in ("http", "https"):
            raise ValueError(f"{where} ({name}): url must be http(s), got {url!r}")
        if Path(urlparse(url).path).suffix.lower() not in HDRI_SUFFIXES:
            raise ValueError(f"{where} ({name}): url must end in {' or '.join(HDRI_SUFFIXES)}")
        sha = it.get("sha256")
        if sha is not None and not (isinstance(sha, str) and _SHA256.match(sha.lower())):
            raise ValueError(f"{where} ({name}): sha256 must be 64 hex digits, got {sha!r}")
        res = it.get("resolution")
        if res is not None:
            if not (isinstance(res, (list, tuple)) and len(res) == 2 and all(isinstance(x, int) and x > 0 for x in res)):
                raise ValueError(f"{where} ({name}): resolution must be [width, height], got {res!r}")
            res = (int(res[0]), int(res[1]))
        items.append(ManifestItem(name=name, url=url, licence=str(it.get("licence", licence)),
                                  resolution=res, sha256=sha.lower() if sha else None))
    return Manifest(name=str(data.get("name", path.stem)), licence=licence,
                    source=str(data.get("source", "")), items=tuple(items), path=str(path))
