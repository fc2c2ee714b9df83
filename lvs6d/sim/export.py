"""Export a SimScene to a folder: meshes, the MJCF or URDF document, and a manifest.

The folder holds ``meshes/``, ``scene.xml`` (MJCF) or ``scene.urdf`` and ``sim_manifest.json``
(source frame, clearance, per object: collision method, piece count and why coacd was replaced
by the hull, density, mass and how it was found, the material massed and what named it, volume,
coverage of the visual mesh by the pieces). Progress, one line per object, goes to ``progress``
(the CLI: stderr).

The material of a ground-truth object is looked for in its model's name (``instance`` of the
dataset's ``objects.json``: a GSO folder name), then in the ``metadata.pbtxt`` beside its
``source_path`` (description and categories), then in its category's name
(:func:`lvs6d.sim.materials.material_of`); a predicted object has only its category.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from lvs6d.dataset import files as F
from lvs6d.dataset.bop_io import save_json
from lvs6d.sim.assets import write_body_assets
from lvs6d.sim.collision import CollisionOptions, coacd_available, coverage, decompose
from lvs6d.sim.scene import lift_objects

FORMATS = ("mjcf", "urdf")
CLEARANCE_M = 0.0005     # 0.5 mm: objects start this far above the table (no initial penetration)
MANIFEST_FILE = "sim_manifest.json"
METADATA_FILE = "metadata.pbtxt"
METADATA_MAX_BYTES = 1 << 18   # read at most this much of a metadata.pbtxt


@dataclass(frozen=True)
class ExportResult:
    """Where the export went: ``path`` (scene.xml / scene.urdf) and the manifest dict."""

    path: Path
    manifest: dict


def export_scene(scene, out_dir: str | Path, fmt: str = "mjcf", collision=None,
                 clearance_m: float = CLEARANCE_M, seed: int = 0, cache=None,
                 progress: Callable[[str], None] | None = None) -> ExportResult:
    """Write ``scene`` (SimScene) for a simulator.

    Parameters
    ----------
    fmt : "mjcf" or "urdf".
    collision : a :class:`~lvs6d.sim.collision.CollisionOptions`, or a method name ("auto",
        "coacd", "hull") with the default options; None: "auto".
    clearance_m : metres, gap between each object's lowest point and the table top.
    seed : seeds the coverage samples (and coacd, when ``collision`` is a method name).
    cache : a :class:`~lvs6d.sim.collision_cache.PieceCache` of decompositions; None: none.
    progress : called with one line per object (its decomposition and time); None: silent.
    """
    from lvs6d.sim.materials import build_friction

    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    if collision is None or isinstance(collision, str):
        collision = CollisionOptions(method=collision or "auto", seed=seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = lift_objects(scene, clearance_m)
    rng = np.random.default_rng(seed)
    hints = model_hints(scene)
    assets, rows, done = [], [], {}
    n = len(scene.objects)
    method = collision.method if collision.method != "auto" else ("coacd" if coacd_available() else "hull")
    cap = f", cap {collision.timeout_s:g} s" if method == "coacd" else ""
    for i, o in enumerate(scene.objects):
        key = id(o.mesh)   # the same model twice in a frame: decompose once
        if key not in done:
            if progress is not None:
                progress(f"[{i + 1}/{n}] {o.name}: {method} collision of {len(o.mesh.faces)} faces{cap} ...")
            done[key] = decompose(o.mesh, collision, cache, o.name)
            if progress is not None:
                d = done[key]
                how = "cached" if d.cached else f"{d.seconds:.1f} s"
                why = f" (instead of coacd: {d.note})" if d.note else ""
                progress(f"[{i + 1}/{n}] {o.name}: {len(d.pieces)} {d.method} piece(s), {how}{why}")
        dec = done[key]
        a = write_body_assets(o, dec, out, *hints.get(o.obj_id, ("", "")))
        cov = coverage(o.mesh, dec.pieces, rng)
        assets.append(a)
        rows.append({"name": o.name, "obj_id": o.obj_id, "category": o.category,
                     "collision": a.collision_method, "n_pieces": len(a.collision_files),
                     "collision_note": dec.note, "collision_cached": dec.cached,
                     "mass_method": a.mass_method, "shell_thickness_m": a.shell_thickness_m,
                     "density_kg_m3": a.density_kg_m3, "mass_kg": a.mass_kg, "volume_m3": a.volume_m3,
                     "material": a.material, "material_source": a.material_source,
                     "coverage": asdict(cov), "T_world_from_obj": o.T_world_from_obj})
    friction = build_friction()
    if fmt == "mjcf":
        from lvs6d.sim.mjcf import write_mjcf
        path = write_mjcf(out, scene, assets, friction)
    else:
        from lvs6d.sim.urdf import write_urdf
        path = write_urdf(out, scene, assets, friction)
    manifest = {"format": fmt, "scene_file": path.name, "source": scene.source, "clearance_m": clearance_m,
                "collision_options": asdict(collision), "friction": asdict(friction),
                "table": asdict(scene.table), "objects": rows}
    save_json(out / MANIFEST_FILE, manifest)
    return ExportResult(path=path, manifest=manifest)


def metadata_text(source_path: str | Path | None) -> str:
    """The material words of the ``metadata.pbtxt`` of a model (beside its mesh file
    ``source_path``, or one folder up: GSO's ``<model>/meshes/model.obj``); "" when none is
    found or readable (a dataset made on another machine)."""
    from lvs6d.sim.materials import pbtxt_material_text

    if not source_path:
        return ""
    p = Path(source_path)
    for d in (p.parent, p.parent.parent):
        f = d / METADATA_FILE
        try:
            if f.is_file():
                with open(f, "rb") as fh:
                    return pbtxt_material_text(fh.read(METADATA_MAX_BYTES).decode("utf-8", "replace"))
        except OSError:
            return ""
    return ""


def model_hints(scene) -> dict[int, tuple[str, str]]:
    """obj_id -> (model name, metadata text) of a ground-truth scene's objects, from the
    ``objects.json`` of its dataset (``instance``, ``source_path``); empty for another scene."""

    src = scene.source
    if src.get("kind") != "gt" or not src.get("dataset"):
        return {}
    try:
        objects = F.load_objects(src["dataset"])
    except (OSError, ValueError):
        return {}
    ids = {o.obj_id for o in scene.objects}
    return {oid: (info.instance or "", metadata_text(info.source_path))
            for oid, info in objects.items() if oid in ids}
