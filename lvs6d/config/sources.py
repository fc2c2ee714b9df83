"""The object sources: each name, its implementation, its options section (``objects.<name>``).

A *scanned* source is a folder of mesh files in some layout: its implementation is a function
``discover(root, table, categories) -> (entries, unused)`` (:mod:`lvs6d.catalogue.scanned`
prepares, caches and loads what it finds); its options are at least ``dir`` and ``unit``. A
non-scanned source's implementation is a catalogue factory ``build(objects_cfg)``, and its
``known_categories`` (a collection of names) lets a combined catalogue leave it out when
``objects.categories`` names none of them. To add a
source, write its module and add one ``SOURCES.add`` line here (``docs/architecture.md``, "How
to add an asset source").
"""

from __future__ import annotations

from dataclasses import dataclass

from lvs6d.config.fields import option
from lvs6d.config.registry import Registry

SOURCES = Registry("object source", "objects.catalogue")
UNITS = ("auto", "m", "cm", "mm")


@dataclass(frozen=True)
class GsoOptions:
    """Google Scanned Objects (``objects.gso``)."""

    dir: str = option("", "root of a Google Scanned Objects copy: one <model>/meshes/model.obj per model")
    unit: str = option("m", "length unit of the files (auto: the one whose size fits the category)", choices=UNITS)


@dataclass(frozen=True)
class OmniOptions:
    """OmniObject3D (``objects.omni``)."""

    dir: str = option("", "root of an OmniObject3D copy: raw_scans/<category>/<category>_<id>/Scan/Scan.obj")
    unit: str = option("auto", "length unit of the files", choices=UNITS)


@dataclass(frozen=True)
class FolderOptions:
    """A plain folder of meshes (``objects.folder``)."""

    dir: str = option("", "root of a plain mesh folder: flat files, <model>/ folders or <category>/<instance>/ "
                          "(docs/assets.md)")
    unit: str = option("auto", "length unit of the files", choices=UNITS)


SOURCES.add("procedural", "lvs6d.catalogue.procedural:build_procedural_catalogue",
            doc="the embedded procedural catalogue (no files needed)", scanned=False,
            known_categories="lvs6d.catalogue.generators:ALL_GENERATORS")
SOURCES.add("gso", "lvs6d.catalogue.gso:discover_gso", options=GsoOptions, doc="Google Scanned Objects",
            scanned=True, layout="<model>/meshes/model.obj")
SOURCES.add("omni", "lvs6d.catalogue.omni:discover_omni", options=OmniOptions, doc="OmniObject3D raw scans",
            scanned=True, layout="raw_scans/<category>/<category>_<id>/Scan/Scan.obj")
SOURCES.add("folder", "lvs6d.catalogue.folder:discover_folder", options=FolderOptions,
            doc="a plain folder of .obj / .ply / .glb / .gltf / .stl meshes", scanned=True,
            layout="*.{obj,ply,glb,gltf,stl}, <model>/*.{...} or <category>/<instance>/*.{...}")


def is_scanned(entry) -> bool:
    """Whether a :data:`SOURCES` entry is a scanned (mesh folder) source."""
    return bool(entry.meta.get("scanned"))
