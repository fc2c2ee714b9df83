"""Preparing a scanned mesh file for rendering: read, check, scale, centre, decimate, fill seams.

The steps, for one file (OBJ with its MTL and texture, PLY, GLB / glTF, STL):

1. **Read.** The mesh as stored, vertices split at texture seams (every vertex has one UV; a
   vertex the file gives two UVs becomes two vertices: keeping the file's vertex list instead,
   trimesh's ``maintain_order``, gave 1030 of the scissors' 20448 face corners the UV of
   another island, a stripe across the atlas on every seam triangle). An OBJ's texture is
   found through its MTL's ``map_Kd``: beside the MTL, then in the extra folders given (GSO's
   MTL names ``texture.png`` that lives in ``../materials/textures/``). A texture the MTL
   names but no folder has is *missing*.
2. **Check** (:class:`BadAssetError` names the file and the reason): unreadable, an OBJ cut
   short or whose faces point at missing vertices, texture coordinates or normals (before
   reading it; the reason names the line: ``line 5123: face has 1 vertex (file cut short?)``,
   :mod:`lvs6d.catalogue.obj_integrity`), no faces, NaN / infinite vertices, zero volume
   (flat or degenerate), absurd size.
3. **Unit** to metres: "m" / "cm" / "mm", or "auto": of the three, the one that puts the
   largest extent inside the category's plausible range, the closest (in log scale) to the
   range's geometric middle. No unit fitting -> absurd size.
4. **Centre** at the AABB centre (BOP's rule, :class:`~lvs6d.catalogue.base.ObjectAsset`).
5. **Decimate** above ``max_faces`` with the texture kept (:func:`decimate_textured`).
6. **Watertight?** True when the surface, coincident vertices merged, is closed
   (:func:`lvs6d.shapes.mesh_check.check_mesh`). An open scan is kept as it is for rendering
   and flagged ``watertight=False``; the shape samples then label its inside by generalised
   winding numbers (``lvs6d/shapes/occupancy.py`` chooses ``capped`` for open meshes).
7. **Texture seams.** The atlas background (texels no UV triangle covers) takes the colour of
   the nearest island texel (:mod:`lvs6d.catalogue.texture_seams`), so mip-mapped (minified)
   renders show no black seams.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from lvs6d.catalogue.obj_integrity import obj_problem
from lvs6d.numeric import centre_on_grid
from lvs6d.shapes.mesh_check import check_mesh
from lvs6d.shapes.normalise import geometry_only

log = logging.getLogger("lvs6d.catalogue")

MESH_SUFFIXES = (".obj", ".glb", ".gltf", ".ply", ".stl")   # preference order in a folder
UNIT_SCALE_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UNITS = ("auto", *UNIT_SCALE_M)
FLAT_RATIO = 1e-4           # smallest / largest extent below this: flat, zero volume
HULL_VOLUME_RATIO = 1e-7    # convex hull volume / largest extent^3 below this: zero volume
UV_CHART_SEPARATION = 10.0  # chart offset in the UV lookup tree, in AABB diagonals
_MAP_KD = re.compile(r"^\s*map_Kd\s+(.+?)\s*$", re.MULTILINE)   # options, then the file name
_MTLLIB = re.compile(r"^\s*mtllib\s+(.+?)\s*$", re.MULTILINE)


class BadAssetError(ValueError):
    """An asset that cannot be used; ``str()`` names the file and the reason."""

    def __init__(self, path: str | Path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = str(path), reason


@dataclass(frozen=True, eq=False)
class SourceMesh:
    """A mesh file as read, before any change.

    mesh : trimesh.Trimesh, file units, file frame; ``TextureVisuals`` (uv + image) when the
        texture was found. texture_path : the image used. texture_problem : why a texture
        named by the file is not there (None when none is missing).
    """

    mesh: object
    texture_path: str | None
    texture_problem: str | None


@dataclass(frozen=True)
class PrepareOptions:
    """How to prepare one source's files.

    unit : "auto" | "m" | "cm" | "mm" (the files' length unit). size_range_m : (min, max)
    plausible largest extent after scaling, metres. max_faces : decimation budget (0: none).
    missing_texture : "untextured" (render without, warn) | "skip". fill_texture_seams :
    fill the atlas background from the UV islands (step 7; off only to measure the seams).
    """

    unit: str = "auto"
    size_range_m: tuple[float, float] = (0.01, 1.5)
    max_faces: int = 200000
    missing_texture: str = "untextured"
    fill_texture_seams: bool = True

    def __post_init__(self):
        if self.unit not in UNITS:
            raise ValueError(f"unit must be one of {UNITS}, got {self.unit!r}")
        if self.missing_texture not in ("untextured", "skip"):
            raise ValueError(f"missing_texture must be 'untextured' or 'skip', got {self.missing_texture!r}")


@dataclass(frozen=True, eq=False)
class PreparedMesh:
    """A mesh ready for an :class:`~lvs6d.catalogue.base.ObjectAsset`.

    mesh : trimesh.Trimesh, metres, model frame (origin at the AABB centre), texture kept.
    watertight : closed once coincident vertices are merged. unit, scale_to_m : what the
    file's numbers were multiplied by. n_faces_source : faces in the file. warnings : notes
    (missing texture, decimation) already logged.
    """

    mesh: object
    watertight: bool
    unit: str
    scale_to_m: float
    n_faces_source: int
    texture_path: str | None
    warnings: tuple[str, ...]


def obj_texture_names(obj_path: Path) -> tuple[Path | None, list[str]]:
    """(the MTL file, the distinct ``map_Kd`` image names it gives, in order) of an OBJ.

    The file name is the last word of a ``map_Kd`` line (options such as ``-s 1 1 1`` come
    first); the MTL is the OBJ's ``mtllib``, else the OBJ's name with ``.mtl``.
    """
    head = obj_path.read_bytes()[:1 << 16].decode("utf-8", "replace")
    libs = _MTLLIB.findall(head)
    mtl = obj_path.parent / libs[0] if libs else obj_path.with_suffix(".mtl")
    if not mtl.is_file():
        return None, []
    names = []
    for line in _MAP_KD.findall(mtl.read_text(errors="replace")):
        name = line.split()[-1].replace("\\", "/")
        if name not in names:
            names.append(name)
    return mtl, names


def find_texture(base_dir: Path, name: str, extra_dirs: Sequence[Path] = ()) -> Path | None:
    """The image ``name`` beside ``base_dir`` or in one of ``extra_dirs`` (by file name)."""
    for d in (base_dir, *extra_dirs):
        for cand in (Path(d) / name, Path(d) / Path(name).name):
            if cand.is_file():
                return cand
    return None


def read_source_mesh(path: str | Path, texture_dirs: Sequence[str | Path] = ()) -> SourceMesh:
    """Read one mesh file (see the module docstring, step 1); raise :class:`BadAssetError`."""
    import trimesh
    from PIL import Image

    path = Path(path)
    if not path.is_file():
        raise BadAssetError(path, "unreadable: no such file")
    texture_path = problem = None
    image = None
    multi_material = False
    if path.suffix.lower() == ".obj":
        try:
            broken = obj_problem(path.read_bytes())
            mtl, names = obj_texture_names(path)
        except OSError as e:
            raise BadAssetError(path, f"unreadable: {e.strerror}") from None
        if broken is not None:      # cut short (trimesh would drop the cut face without a word)
            raise BadAssetError(path, broken)
        # Several textures: trimesh packs them into one atlas while loading (it finds them
        # beside the MTL); one texture: found here, also in the source's texture folders.
        multi_material = len(names) > 1
        name = names[0] if len(names) == 1 else None
        if name:
            found = find_texture(mtl.parent, name, [Path(d) for d in texture_dirs])
            if found is None:
                looked = ", ".join(str(d) for d in (mtl.parent, *texture_dirs))
                problem = f"missing texture: {mtl.name} names {name}, not found in {looked}"
            else:
                try:
                    with Image.open(found) as im:
                        image = im.convert("RGB")
                    texture_path = str(found)
                except (OSError, ValueError) as e:
                    problem = f"unreadable texture {found}: {e}"
    try:
        # process=False keeps the faces' order and splits a vertex at each texture seam (one UV
        # per vertex); maintain_order=True would keep one of a seam vertex's UVs only.
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:   # trimesh raises many types on a broken file
        raise BadAssetError(path, f"unreadable: {type(e).__name__}: {e}") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise BadAssetError(path, "no faces (no triangle mesh in the file)")
    mesh = loaded
    visual = mesh.visual
    uv = getattr(visual, "uv", None) if getattr(visual, "kind", None) == "texture" else None
    if image is None and uv is not None and (path.suffix.lower() != ".obj" or multi_material):
        mat = getattr(visual, "material", None)      # glTF: the PBR base colour texture
        img = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
        if img is not None:
            image = img.convert("RGB")
            texture_path = f"{path} (embedded)"
    if image is not None and uv is not None and len(uv) == len(mesh.vertices):
        mesh.visual = trimesh.visual.TextureVisuals(uv=np.asarray(uv, dtype=np.float64), image=image)
    elif getattr(visual, "kind", None) == "vertex":
        pass                                          # keep per-vertex colours (PLY)
    else:
        if image is not None and problem is None:
            problem = "texture without per-vertex UV coordinates"
        mesh.visual = trimesh.visual.ColorVisuals(mesh)
        texture_path = None
    return SourceMesh(mesh=mesh, texture_path=texture_path, texture_problem=problem)


def choose_unit(largest_extent: float, unit: str, size_range_m: tuple[float, float],
                path: str | Path) -> tuple[str, float]:
    """(unit, metres per file unit) for a file whose largest extent is ``largest_extent``."""
    lo, hi = size_range_m
    if unit != "auto":
        size = largest_extent * UNIT_SCALE_M[unit]
        if not lo <= size <= hi:
            raise BadAssetError(path, f"absurd size: largest extent {size:.4g} m in unit {unit} is outside "
                                      f"the plausible [{lo:g}, {hi:g}] m of its category")
        return unit, UNIT_SCALE_M[unit]
    mid = np.log(np.sqrt(lo * hi))
    fits = [(abs(np.log(largest_extent * s) - mid), u, s) for u, s in UNIT_SCALE_M.items()
            if lo <= largest_extent * s <= hi]
    if not fits:
        raise BadAssetError(path, f"absurd size: largest extent {largest_extent:.4g} (file units) fits "
                                  f"[{lo:g}, {hi:g}] m in none of m, cm, mm")
    _, u, s = min(fits)
    return u, s


def check_geometry(mesh, path: str | Path) -> None:
    """Raise :class:`BadAssetError` for no faces, NaN vertices or zero volume (step 2)."""
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if len(f) == 0 or len(v) < 3:
        raise BadAssetError(path, "no faces")
    if not np.isfinite(v).all():
        raise BadAssetError(path, f"NaN or infinite vertices ({int((~np.isfinite(v)).any(axis=1).sum())} of {len(v)})")
    if f.min() < 0 or f.max() >= len(v):
        raise BadAssetError(path, "faces reference missing vertices (truncated file?)")
    used = v[np.unique(f)]
    ext = used.max(axis=0) - used.min(axis=0)
    if ext.max() <= 0 or ext.min() <= FLAT_RATIO * ext.max():
        raise BadAssetError(path, f"zero volume: flat (extents {ext.tolist()})")
    from scipy.spatial import ConvexHull, QhullError
    try:
        hull_volume = ConvexHull(used).volume
    except (QhullError, ValueError):
        hull_volume = 0.0
    if hull_volume <= HULL_VOLUME_RATIO * ext.max() ** 3:
        raise BadAssetError(path, "zero volume: degenerate (its convex hull has no volume)")


def _charts(n_vertices: int, faces: np.ndarray) -> np.ndarray:
    """(V,) int chart (vertex-connected component) of each vertex; unreferenced: -1."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n_vertices, n_vertices))
    _, comp = connected_components(g, directed=False)
    comp = comp.astype(np.int64)
    used = np.zeros(n_vertices, bool)
    used[faces.reshape(-1)] = True
    comp[~used] = -1
    return comp


def decimate_textured(mesh, max_faces: int):
    """A copy of ``mesh`` with at most about ``max_faces`` faces, UV texture kept.

    Quadric edge collapse (Open3D) runs on the seam-split mesh, where texture seams are open
    boundaries held by a heavy boundary weight, so no collapse joins two texture charts. Each
    new vertex then takes the UV of the nearest original vertex *of its own chart* (charts
    found as connected components; a new component votes for its chart by its vertices'
    nearest original vertices). The UV error is at most about one original edge length.

    mesh : trimesh.Trimesh, any unit. Returns a new trimesh.Trimesh (same unit and frame).
    """
    import open3d as o3d
    import trimesh
    from scipy.spatial import cKDTree

    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f.astype(np.int32)))
    dec = om.simplify_quadric_decimation(int(max_faces), boundary_weight=1000.0)
    dec.remove_unreferenced_vertices()
    dv, df = np.asarray(dec.vertices), np.asarray(dec.triangles).astype(np.int64)
    visual = mesh.visual
    uv = getattr(visual, "uv", None) if getattr(visual, "kind", None) == "texture" else None
    if uv is None:
        out = trimesh.Trimesh(dv, df, process=False)
        if getattr(visual, "kind", None) == "vertex":
            _, nearest = cKDTree(v).query(dv)
            out.visual = trimesh.visual.ColorVisuals(out, vertex_colors=np.asarray(visual.vertex_colors)[nearest])
        return out
    chart = _charts(len(v), f)
    used = chart >= 0
    _, nearest = cKDTree(v[used]).query(dv)                        # unconstrained nearest
    new_comp = _charts(len(dv), df)
    votes = chart[used][nearest]
    comp_chart = {}
    for c in np.unique(new_comp[new_comp >= 0]):
        vals, counts = np.unique(votes[new_comp == c], return_counts=True)
        comp_chart[int(c)] = int(vals[np.argmax(counts)])
    target = np.array([comp_chart.get(int(c), -1) for c in new_comp])
    # Nearest original vertex in the chart: charts pushed apart along a 4th coordinate.
    sep = UV_CHART_SEPARATION * float(np.linalg.norm(v.max(0) - v.min(0)) or 1.0)
    tree = cKDTree(np.c_[v[used], chart[used] * sep])
    _, idx = tree.query(np.c_[dv, np.maximum(target, 0) * sep])
    new_uv = np.asarray(uv, dtype=np.float64)[np.flatnonzero(used)[idx]]
    out = trimesh.Trimesh(dv, df, process=False)
    out.visual = trimesh.visual.TextureVisuals(uv=new_uv, image=visual.material.image)
    return out


def is_closed_solid(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Whether the surface, coincident vertices merged, is closed with positive volume."""

    g = geometry_only(vertices, faces)
    c = check_mesh(np.asarray(g.vertices), np.asarray(g.faces))
    return bool(c.closed and c.signed_volume > 0)


def prepare_mesh(source: SourceMesh, path: str | Path, options: PrepareOptions) -> PreparedMesh:
    """Steps 2-6 of the module docstring on a read file; raise :class:`BadAssetError`."""
    import trimesh

    mesh = source.mesh
    warnings = []
    if source.texture_problem:
        if options.missing_texture == "skip":
            raise BadAssetError(path, source.texture_problem)
        warnings.append(f"{source.texture_problem}; rendered untextured")
    check_geometry(mesh, path)
    n_faces_source = len(mesh.faces)
    mesh = mesh.copy()
    mesh.remove_unreferenced_vertices()
    extent = float(mesh.extents.max())
    unit, scale = choose_unit(extent, options.unit, options.size_range_m, path)
    lo, hi = mesh.bounds
    # Model frame: file units -> metres, origin at the AABB centre (BOP).
    # Snapped to the cross-machine grid (lvs6d.numeric) before anything decides on them.
    mesh.vertices = centre_on_grid((np.asarray(mesh.vertices, dtype=np.float64) - (lo + hi) / 2.0) * scale)
    if options.max_faces and len(mesh.faces) > options.max_faces:
        mesh = decimate_textured(mesh, options.max_faces)
        mesh.vertices = centre_on_grid(mesh.vertices)       # decimation moves the AABB a little
        warnings.append(f"decimated from {n_faces_source} to {len(mesh.faces)} faces")
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise BadAssetError(path, "no faces after decimation")
    watertight = is_closed_solid(mesh.vertices, mesh.faces)
    if options.fill_texture_seams and getattr(mesh.visual, "kind", None) == "texture":
        mesh = _with_filled_texture(mesh)
    return PreparedMesh(mesh=mesh, watertight=watertight, unit=unit, scale_to_m=scale,
                        n_faces_source=n_faces_source, texture_path=source.texture_path,
                        warnings=tuple(warnings))


def _with_filled_texture(mesh):
    """``mesh`` (not modified) with its atlas background filled from the UV islands (step 7)."""
    import trimesh
    from PIL import Image

    from lvs6d.catalogue.texture_seams import fill_uv_background

    image = mesh.visual.material.image
    filled = fill_uv_background(np.asarray(image.convert("RGB")), mesh.visual.uv, mesh.faces)
    if not filled.filled:
        return mesh
    out = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    out.visual = trimesh.visual.TextureVisuals(uv=np.asarray(mesh.visual.uv, np.float64),
                                               image=Image.fromarray(filled.image))
    return out


def build_prepare_options(objects_cfg, source: str, size_range_m: tuple[float, float]) -> PrepareOptions:
    """Factory: the options of the scanned source ``source`` from an ``ObjectsConfig`` (its unit
    from ``objects.<source>.unit``)."""
    return PrepareOptions(unit=objects_cfg.source(source).unit, size_range_m=size_range_m,
                          max_faces=objects_cfg.max_faces, missing_texture=objects_cfg.missing_texture)
