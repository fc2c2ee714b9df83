"""A plain folder of meshes (``.obj`` + MTL + texture, ``.glb``, ``.gltf``, ``.ply``, ``.stl``),
in the layouts meshes are shipped in, decided per folder so the same files always read the same:

- **flat files**: each mesh file directly in the root is one model; instance = the file stem
  (``mug.obj`` and ``mug.ply`` are one model ``mug``: the first by suffix preference is used).
- **model folders** (YCB, many robotics repositories): a folder of the root holding meshes
  directly or in one of :data:`MODEL_MESH_DIRS` (``<model>/textured.obj``,
  ``<model>/google_16k/textured.obj``, ``<model>/meshes/model.obj``) is one model;
  instance = the folder name.
- **category folders** (``<category>/<instance>/*.obj``, as before): a folder of the root
  with a subfolder that holds a mesh directly and is not named like :data:`MODEL_MESH_DIRS`;
  category = the folder name, instance = the subfolder name, mesh as before (directly in the
  instance folder, first by :data:`~lvs6d.catalogue.prepare.MESH_SUFFIXES`, then name).

A folder of the root is a category folder when the last rule holds, else a model folder when
it has a mesh where a model folder's are looked for. The category of a flat file or model folder
comes from the :class:`~lvs6d.catalogue.categories.CategoryTable` (model name, keywords, a
``metadata.pbtxt`` beside it, then "object"). In a model folder the mesh used is, in order: not
named or placed as a collision mesh, directly in the folder before :data:`MODEL_MESH_DIRS` (in
that order), by suffix preference, by name. Every other mesh file under the root, and every
folder of the root without a mesh, is reported (:class:`~lvs6d.catalogue.scanned.UnusedFile`)
with the reason. Names starting with "." are ignored. Two assets with one key (``mug.obj``
beside a folder ``mug/``): category folders win over model folders, model folders over flat
files. An OBJ's texture is looked for beside its MTL and in the model's folder.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Sequence

from lvs6d.catalogue.base import ObjectKey
from lvs6d.catalogue.categories import CategoryTable, name_words
from lvs6d.catalogue.prepare import MESH_SUFFIXES
from lvs6d.catalogue.scanned import Discovery, ScanEntry, UnusedFile

SOURCE = "folder"
# Where a model folder's mesh may be, after the folder itself, in preference order: YCB's
# google_16k / google_64k / google_512k / poisson / tsdf, GSO-like meshes/, robotics repos'
# mesh/, visual/ and textured/; collision/ last (a convex decomposition, not for rendering).
MODEL_MESH_DIRS = ("google_16k", "meshes", "mesh", "visual", "textured", "google_64k", "google_512k",
                   "poisson", "tsdf", "collision")
log = logging.getLogger("lvs6d.catalogue")


def _visible(p: Path) -> bool:
    return not p.name.startswith(".")


def mesh_files(folder: Path) -> list[Path]:
    """The mesh files directly in ``folder`` (suffix in MESH_SUFFIXES, any case), by name."""
    return sorted(p for p in folder.iterdir() if _visible(p) and p.is_file() and p.suffix.lower() in MESH_SUFFIXES)


def _subdirs(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if _visible(p) and p.is_dir())


def pick_mesh(inst_dir: Path) -> Path | None:
    """The mesh of a category folder's instance folder: directly in it, first by suffix
    preference, then name (the rule of the category layout, kept for its obj_ids); or None."""
    files = mesh_files(inst_dir)
    if not files:
        return None
    files.sort(key=lambda p: (MESH_SUFFIXES.index(p.suffix.lower()), p.name))
    return files[0]


def _is_collision(path: Path, model_dir: Path) -> bool:
    return "collision" in name_words(path.stem) or any(
        "collision" in name_words(d.name) for d in path.parents if d != model_dir and model_dir in d.parents)


def model_mesh_candidates(model_dir: Path) -> list[Path]:
    """A model folder's meshes where they are looked for, the one to use first (module docstring)."""
    ranked = [(0, p) for p in mesh_files(model_dir)]
    for sub in _subdirs(model_dir):
        if sub.name.lower() in MODEL_MESH_DIRS:
            ranked += [(1 + MODEL_MESH_DIRS.index(sub.name.lower()), p) for p in mesh_files(sub)]
    ranked.sort(key=lambda rp: (_is_collision(rp[1], model_dir), rp[0], MESH_SUFFIXES.index(rp[1].suffix.lower()),
                                rp[1].relative_to(model_dir).as_posix()))
    return [p for _, p in ranked]


def is_category_folder(folder: Path) -> bool:
    """Whether a folder of the root is a category folder (see the module docstring)."""
    return any(sub.name.lower() not in MODEL_MESH_DIRS and mesh_files(sub) for sub in _subdirs(folder))


def _rel(path: Path, root: Path) -> str:
    return path.relative_to(root).as_posix()


def _metadata_category(model_dir: Path) -> str | None:
    from lvs6d.catalogue.gso import metadata_category
    return metadata_category(model_dir)


def discover_folder(root: str | Path, table: CategoryTable, categories: Sequence[str] = ()) -> Discovery:
    """The assets of a plain folder and every mesh file or folder left out (module docstring).

    table : names the category of flat files and model folders. categories : keep only these
    (empty: all). Raises FileNotFoundError when ``root`` is not a folder.
    """
    root = Path(root).expanduser()
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: objects.folder.dir is not a folder")
    found: list[tuple[int, ScanEntry]] = []        # (priority: 0 category, 1 model, 2 flat file, entry)
    unused: list[UnusedFile] = []
    accounted: set[Path] = set()                   # mesh files used, reported or filtered out
    n_flat = n_model = n_category = 0

    # Flat files: one model per stem.
    by_stem: dict[str, list[Path]] = {}
    for p in mesh_files(root):
        by_stem.setdefault(p.stem, []).append(p)
    for stem, files in sorted(by_stem.items()):
        files.sort(key=lambda p: (MESH_SUFFIXES.index(p.suffix.lower()), p.name))
        accounted.update(files)
        unused += [UnusedFile(p, f"a second mesh of model {stem}: {files[0].name} was used") for p in files[1:]]
        choice = table.classify(stem)
        n_flat += 1
        if categories and choice.category not in categories:
            continue
        found.append((2, ScanEntry(ObjectKey(SOURCE, choice.category, stem), files[0], (root,), choice)))

    for folder in _subdirs(root):
        if is_category_folder(folder):
            n_category += 1
            accounted.update(mesh_files(folder))
            unused += [UnusedFile(p, f"a mesh file in category folder {folder.name}/: only its instance folders' "
                                     f"meshes are used (<category>/<instance>/{p.name})") for p in mesh_files(folder)]
            for inst_dir in _subdirs(folder):
                mesh = pick_mesh(inst_dir)
                if mesh is None:
                    if not any(p.suffix.lower() in MESH_SUFFIXES for p in inst_dir.rglob("*")):
                        unused.append(UnusedFile(inst_dir, f"no mesh file in it (an instance folder of category "
                                                           f"folder {folder.name}/ holds its mesh directly)"))
                    continue
                others = mesh_files(inst_dir)
                accounted.update(others)
                unused += [UnusedFile(p, f"a second mesh of {folder.name}/{inst_dir.name}: {mesh.name} was used")
                           for p in others if p != mesh]
                if categories and folder.name not in categories:
                    continue
                found.append((0, ScanEntry(ObjectKey(SOURCE, folder.name, inst_dir.name), mesh, (inst_dir,))))
            continue
        candidates = model_mesh_candidates(folder)
        if candidates:
            n_model += 1
            mesh = candidates[0]
            accounted.update(candidates)
            unused += [UnusedFile(p, f"a second mesh of model {folder.name}: {_rel(mesh, folder)} was used")
                       for p in candidates[1:]]
            choice = table.classify(folder.name, _metadata_category(folder))
            if categories and choice.category not in categories:
                continue
            texture_dirs = tuple(dict.fromkeys((mesh.parent, folder, folder / "materials" / "textures",
                                                folder / "materials", folder / "textures")))
            found.append((1, ScanEntry(ObjectKey(SOURCE, choice.category, folder.name), mesh, texture_dirs, choice)))
        elif not any(p.suffix.lower() in MESH_SUFFIXES for p in folder.rglob("*")):
            unused.append(UnusedFile(folder, "no mesh file in it (expected <model>/*.obj, <model>/meshes/*.obj "
                                             "or <category>/<instance>/*.obj)"))

    # Every other mesh file: deeper than any layout looks.
    for p in sorted(root.rglob("*")):
        if (p.suffix.lower() in MESH_SUFFIXES and p.is_file() and p not in accounted
                and not any(part.startswith(".") for part in p.relative_to(root).parts)):
            unused.append(UnusedFile(p, "deeper than the layouts look (*.obj, <model>/*.obj, "
                                        "<model>/<meshes|google_16k|...>/*.obj, <category>/<instance>/*.obj)"))

    entries: dict[ObjectKey, ScanEntry] = {}
    for _, entry in sorted(found, key=lambda pe: (pe[0], str(pe[1].mesh_path))):
        if entry.key in entries:
            unused.append(UnusedFile(entry.mesh_path, f"a second asset {entry.key.category}/{entry.key.instance}: "
                                                      f"{entries[entry.key].mesh_path} was used"))
            continue
        entries[entry.key] = entry
    for u in unused:
        log.info("%s: not used: %s", SOURCE, u)
    left_out = [u for u in unused if not u.reason.startswith("a second mesh")]
    if left_out:        # a second mesh of a model is normal (YCB ships several); the rest may be a mistake
        log.warning("%s: %d mesh files or folders under %s not used (`lvs6d assets check %s` says why), e.g. %s",
                    SOURCE, len(left_out), root, root, left_out[0])
    parts = [f"{n} {what}{'s' if n != 1 else ''}" for n, what in ((n_flat, "flat file"),
                                                                  (n_model, "model folder"),
                                                                  (n_category, "category folder")) if n]
    return Discovery(tuple(entries.values()), tuple(sorted(unused, key=lambda u: str(u.path))),
                     f"folder layout ({', '.join(parts) or 'no mesh found'})")
