"""A catalogue of scanned mesh files: the shared part of the GSO, OmniObject3D and folder sources.

A source's layout module finds its files and names them (:class:`Discovery`: one
:class:`ScanEntry` per asset, with key, mesh file, texture folders and how its category was
chosen, and one :class:`UnusedFile` per mesh file or model folder it did not use, with the
reason). :class:`ScannedCatalogue` prepares every entry once, on first use
(:mod:`lvs6d.catalogue.prepare`, through the on-disk :mod:`lvs6d.catalogue.cache`), keeps
the usable ones and reports the rest: each bad asset is logged as a warning naming the file
and the reason as it is met, then one summary lists every skip. An asset skipped for its size
is told the ``objects.category_table`` line that would accept it. Its keys are the usable
entries sorted by (category, instance), which fixes their BOP obj_ids for a given set of
files and options.
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from lvs6d.catalogue.base import Catalogue, Material, ObjectAsset, ObjectKey
from lvs6d.catalogue.cache import AssetCache, build_asset_cache, content_key
from lvs6d.catalogue.categories import CategoryChoice, CategoryTable, build_category_table, sizes_m_line, widened_range
from lvs6d.catalogue.prepare import (
    UNIT_SCALE_M,
    BadAssetError,
    PrepareOptions,
    build_prepare_options,
    choose_unit,
    find_texture,
    obj_texture_names,
    prepare_mesh,
    read_source_mesh,
)
from lvs6d.config.sources import SOURCES, is_scanned
from lvs6d.untrusted import is_safe_name

log = logging.getLogger("lvs6d.catalogue")
REASONS_SHOWN = 3        # skipped assets (or unused files) named in the no-usable-asset message
SIZE_MARGIN = 0.1        # the suggested sizes_m range holds a too small / large asset with 10% to spare
SCAN_MATERIAL = Material(base_color=(0.6, 0.6, 0.6), roughness=0.6, metallic=0.0, name="scan")


@dataclass(frozen=True)
class ScanEntry:
    """One asset of a source: its key, mesh file and where its texture may be."""

    key: ObjectKey
    mesh_path: Path
    texture_dirs: tuple[Path, ...] = ()
    category_choice: CategoryChoice | None = None   # None: the category is a folder name


@dataclass(frozen=True)
class UnusedFile:
    """A mesh file (or a folder that looks like a model) a source found and did not use."""

    path: Path
    reason: str

    def __str__(self) -> str:
        return f"{self.path}: {self.reason}"


@dataclass(frozen=True)
class Discovery:
    """What a layout module found under a source's root.

    entries : the assets (any order). unused : every mesh file and model folder left out, with
    why. layout : how the root was read, in words ("gso layout", "2 model folders, ...").
    """

    entries: tuple[ScanEntry, ...]
    unused: tuple[UnusedFile, ...] = ()
    layout: str = ""


@dataclass(frozen=True)
class AssetProblem:
    """A bad asset: ``action`` "skipped" (left out) or "untextured" (used without texture)."""

    key: ObjectKey
    path: str
    reason: str
    action: str

    def __str__(self) -> str:
        return f"{self.path}: {self.reason} ({self.action})"


@dataclass
class PrepareReport:
    """What the preparation of a source did."""

    prepared: int = 0                    # made this time
    cached: int = 0                      # read from the cache
    problems: list[AssetProblem] = field(default_factory=list)
    seconds: float = 0.0


def entry_files(entry: ScanEntry) -> list[Path]:
    """The files an asset is made from (mesh, its MTL and texture when found): the cache key."""
    files = [entry.mesh_path]
    if entry.mesh_path.suffix.lower() == ".obj":
        mtl, names = obj_texture_names(entry.mesh_path)
        if mtl is not None:
            files.append(mtl)
            for name in names:
                tex = find_texture(mtl.parent, name, entry.texture_dirs)
                if tex is not None:
                    files.append(tex)
    return files


class ScannedCatalogue(Catalogue):
    """Objects from scanned mesh files (see the module docstring).

    Parameters
    ----------
    source : str
        The source name in the keys ("gso", "omni", "folder").
    found : Discovery
        What the layout module found: the assets (any order; keys must be unique), the mesh
        files and model folders the layout left out, with why (reported, never read), and how
        the root was read, in words, for ``lvs6d assets check``.
    options : PrepareOptions
        Unit, face budget, missing-texture policy; ``size_range_m`` is replaced per entry by
        ``table.size_range_m(category)``.
    table : CategoryTable
        Plausible sizes per category.
    cache : AssetCache
        Where prepared assets are kept.
    cache_size : int
        Loaded assets kept in memory (LRU). Treat their meshes as read-only.
    root : str or Path
        The source's folder, for messages (:meth:`no_usable_asset_message`).
    categories : sequence of str
        The category filter the entries were found with (empty: all), for messages.
    """

    def __init__(self, *, source: str, found: Discovery, options: PrepareOptions, table: CategoryTable,
                 cache: AssetCache, cache_size: int = 64, root: str | Path = "", categories: Sequence[str] = ()):
        entries, unused, layout = found.entries, found.unused, found.layout
        keys = [e.key for e in entries]
        if len(set(keys)) != len(keys):
            raise ValueError(f"{source}: duplicate object keys among {len(keys)} entries")
        self.source, self.root, self.category_filter = source, str(root), tuple(categories)
        self.unused, self.layout = tuple(unused), layout
        self._entries = sorted(entries, key=lambda e: (e.key.category, e.key.instance))
        self.options, self.table, self.cache = options, table, cache
        self._good: dict[ObjectKey, tuple[ScanEntry, str, dict]] | None = None
        self.report = PrepareReport()
        self._cached_load = functools.lru_cache(maxsize=int(cache_size))(self._load)

    def _options_for(self, category: str) -> PrepareOptions:
        o = self.options
        return PrepareOptions(unit=o.unit, size_range_m=self.table.size_range_m(category),
                              max_faces=o.max_faces, missing_texture=o.missing_texture)

    def _prepare_one(self, entry: ScanEntry) -> tuple[str, dict]:
        opts = self._options_for(entry.key.category)
        try:
            files = entry_files(entry)
            key = content_key(files, {"unit": opts.unit, "size_range_m": list(opts.size_range_m),
                                      "max_faces": opts.max_faces, "missing_texture": opts.missing_texture})
        except OSError as e:
            return "", {"status": "bad", "reason": f"unreadable: {e.strerror}", "path": str(entry.mesh_path)}
        meta = self.cache.get_meta(key)
        # A size skip cached before the accepting sizes_m line was part of it is made again.
        stale = meta is not None and meta.get("reason", "").startswith("absurd size") and "accept_sizes_m" not in meta
        if meta is not None and not stale:
            self.report.cached += 1
            return key, meta
        source = None
        try:
            source = read_source_mesh(entry.mesh_path, entry.texture_dirs)
            prepared = prepare_mesh(source, entry.mesh_path, opts)
        except BadAssetError as e:
            meta = {"status": "bad", "reason": e.reason, "path": str(entry.mesh_path)}
            if e.reason.startswith("absurd size") and source is not None:
                accept, hint = self._size_hint(entry.key.category, source.mesh, opts)
                meta.update(reason=f"{e.reason}; {hint}", accept_sizes_m=list(accept))
            self.cache.put(key, meta)
            self.report.prepared += 1
            return key, meta
        m = prepared.mesh
        meta = {"status": "ok", "path": str(entry.mesh_path), "unit": prepared.unit,
                "scale_to_m": prepared.scale_to_m, "watertight": prepared.watertight,
                "n_faces": len(m.faces), "n_faces_source": prepared.n_faces_source,
                "size_m": [float(x) for x in m.extents], "texture_path": prepared.texture_path,
                "textured": getattr(m.visual, "kind", None) == "texture",
                "warnings": list(prepared.warnings)}
        self.cache.put(key, meta, m)
        self.report.prepared += 1
        return key, meta

    def _size_hint(self, category: str, mesh, opts: PrepareOptions) -> tuple[tuple[float, float], str]:
        """(the widened range, the sentence giving the sizes_m line that accepts this mesh).

        The size is read in the source's unit, or for unit "auto" in the unit that comes
        closest to the category's range; the range is widened to hold it (:data:`SIZE_MARGIN`).
        """
        import numpy as np

        v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
        used = v[np.unique(f)] if len(f) else v
        extent = float((used.max(axis=0) - used.min(axis=0)).max())      # file units
        lo, hi = opts.size_range_m
        if opts.unit == "auto":
            def miss(scale):           # log distance of the size to the range
                size = extent * scale
                return max(np.log(lo / size), np.log(size / hi), 0.0)
            unit = min(UNIT_SCALE_M, key=lambda u: miss(UNIT_SCALE_M[u]))
        else:
            unit = opts.unit
        accept = widened_range((lo, hi), extent * UNIT_SCALE_M[unit], SIZE_MARGIN)
        unit, scale = choose_unit(extent, opts.unit, accept, "")           # what the wider range gives
        hint = (f"to use it as a {category} of {1000 * extent * scale:.1f} mm (unit {unit}), add "
                f"`{sizes_m_line(category, accept)}` to your objects.category_table")
        if opts.unit != "auto":
            other = [u for u, s in UNIT_SCALE_M.items() if u != opts.unit and lo <= extent * s <= hi]
            if other:
                hint += (f", or set objects.{self.source}.unit={other[0]} "
                         f"({1000 * extent * UNIT_SCALE_M[other[0]]:.1f} mm)")
        return accept, hint

    def _prepare_all(self) -> dict[ObjectKey, tuple[ScanEntry, str, dict]]:
        if self._good is not None:
            return self._good
        t0 = time.perf_counter()
        good = {}
        for entry in self._entries:
            unsafe = [f"{what} {name!r}" for what, name in (("category", entry.key.category),
                                                            ("instance", entry.key.instance))
                      if not is_safe_name(name)]
            if unsafe:  # names become file names downstream: such an asset is never used
                problem = AssetProblem(entry.key, str(entry.mesh_path),
                                       f"unsafe {' and '.join(unsafe)} (letters, digits, '_', '-', '.' only)",
                                       "skipped")
                log.warning("asset skipped: %s", problem)
                self.report.problems.append(problem)
                continue
            key, meta = self._prepare_one(entry)
            path = meta.get("path", str(entry.mesh_path))
            if meta["status"] != "ok":
                problem = AssetProblem(entry.key, path, meta["reason"], "skipped")
                log.warning("asset skipped: %s", problem)
                self.report.problems.append(problem)
                continue
            for w in meta.get("warnings", []):
                if w.startswith("missing texture") or w.startswith("unreadable texture"):
                    problem = AssetProblem(entry.key, path, w.split("; rendered")[0], "untextured")
                    log.warning("asset untextured: %s", problem)
                    self.report.problems.append(problem)
            good[entry.key] = (entry, key, meta)
        self.report.seconds = time.perf_counter() - t0
        skipped = [p for p in self.report.problems if p.action == "skipped"]
        if self.report.problems:
            log.warning("%s: %d of %d assets skipped, %d untextured:\n%s", self.source, len(skipped),
                        len(self._entries), len(self.report.problems) - len(skipped),
                        "\n".join(f"  {p}" for p in self.report.problems))
        self._good = good
        return good

    # -- the Catalogue interface ---------------------------------------------------------------

    def categories(self) -> list[str]:
        return sorted({k.category for k in self._prepare_all()})

    def keys(self) -> list[ObjectKey]:
        return list(self._prepare_all())     # entries were sorted by (category, instance)

    def load(self, key: ObjectKey) -> ObjectAsset:
        if key not in self._prepare_all():
            raise KeyError(f"{key} is not in this catalogue (or was skipped as a bad asset)")
        return self._cached_load(key)

    def _load(self, key: ObjectKey) -> ObjectAsset:
        entry, cache_key, meta = self._good[key]
        mesh = self.cache.load_mesh(cache_key)
        return ObjectAsset(key=key, mesh=mesh, material=SCAN_MATERIAL, watertight=bool(meta["watertight"]),
                           source_path=str(entry.mesh_path))

    def problems(self) -> list[AssetProblem]:
        """Every bad asset met (skipped or untextured), in key order."""
        self._prepare_all()
        return list(self.report.problems)

    def fallbacks(self) -> list[ScanEntry]:
        """The entries whose category fell back to "object" (no table rule matched), key order."""
        return [e for e in self._entries if e.category_choice is not None and e.category_choice.rule == "fallback"]

    def no_usable_asset_message(self) -> str | None:
        """None when the source has a usable asset; else one line naming the folder, why it has
        none (nothing found, or the count and first reasons of the skipped) and the check command."""
        if self._prepare_all():
            return None
        where = f"objects.{self.source}.dir: {self.root}"
        check = f"see `lvs6d assets check {self.root} --layout {self.source}`"
        if not self._entries:
            of = f" of objects.categories {', '.join(self.category_filter)}" if self.category_filter else ""
            unused = ""
            if self.unused:
                shown = "; ".join(str(u) for u in self.unused[:REASONS_SHOWN])
                more = f"; {len(self.unused) - REASONS_SHOWN} more" if len(self.unused) > REASONS_SHOWN else ""
                unused = f"; not used: {shown}{more}"
            return (f"{where} holds no usable asset: no mesh{of} found (expected "
                    f"{SOURCES.get(self.source).meta.get('layout', 'mesh files')}){unused}; {check}")
        skipped = [p for p in self.report.problems if p.action == "skipped"]
        shown = "; ".join(f"{p.path}: {p.reason}" for p in skipped[:REASONS_SHOWN])
        more = f"; {len(skipped) - REASONS_SHOWN} more" if len(skipped) > REASONS_SHOWN else ""
        return (f"{where} holds no usable asset: all {len(self._entries)} skipped as bad "
                f"({shown}{more}); {check}")

    def asset_meta(self, key: ObjectKey) -> dict:
        """The preparation record of a usable asset (unit, faces, size, texture, warnings)."""
        return dict(self._prepare_all()[key][2])


def scanned_sources() -> tuple[str, ...]:
    """The names of the registered scanned sources (:data:`lvs6d.config.sources.SOURCES`)."""
    return tuple(e.name for e in SOURCES.entries() if is_scanned(e))


def build_scanned_catalogue(objects_cfg, source: str, categories: Sequence[str] | None = None):
    """Factory: the catalogue of the scanned source ``source`` (a :data:`~lvs6d.config.sources.SOURCES`
    entry, e.g. "gso") of an ``ObjectsConfig``: its ``discover`` function over ``objects.<source>.dir``."""
    entry = SOURCES.get(source)
    if not is_scanned(entry):
        raise ValueError(f"objects.catalogue: {source!r} is not a scanned source (scanned: {', '.join(scanned_sources())})")
    root = objects_cfg.source(source).dir
    if not root:
        raise ValueError(f"objects.{source}.dir: empty; name the folder of the {source} source")
    cats = tuple(objects_cfg.categories if categories is None else categories)
    table = build_category_table(objects_cfg.category_table)
    found = entry.load()(root, table, cats)
    return ScannedCatalogue(source=source, found=found,
                            options=build_prepare_options(objects_cfg, source, table.fallback_size_m),
                            table=table, cache=build_asset_cache(objects_cfg), root=root, categories=cats)
