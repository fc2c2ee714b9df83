"""Sampling one tabletop scene: table, objects at rest, environment, lights and rig poses.

The environment is the procedural sky (default) or, with ``render.environment: hdri``, an HDRI
of ``render.hdri_dir`` from the split's side of the HDRI split (``lvs6d/hdri/library.py``).

The scene's random streams come from ``np.random.SeedSequence([run_seed, scene_index])``
alone (plus the split name's crc32 outside "train": :func:`scene_entropy`), split into one child
stream per concern (table, objects, placement, environment,
cameras). A scene is therefore the same whatever order or worker renders it, and changing,
say, the number of frames leaves the objects where they were.
"""

from __future__ import annotations

import dataclasses
import time
import zlib
from typing import Sequence

import numpy as np

from lvs6d.catalogue.base import Catalogue, ObjectKey
from lvs6d.config import check_seed
from lvs6d.hdri.library import build_hdri_library, lighting_of
from lvs6d.numeric import snap_transform, snap_tree
from lvs6d.scene.appearance import sample_environment, sample_lights, sample_table
from lvs6d.scene.data import PlacedObject, Scene, StereoRig
from lvs6d.scene.materials import MaterialSpec, build_material, sample_object_material
from lvs6d.scene.placement import place_objects
from lvs6d.scene.rig import build_rig, build_rig_pose_ranges, sample_rig_pose

# Streams are appended, never reordered: SeedSequence child i is the same whatever the count,
# so "materials" and "effects" left every earlier stream's draws as they were.
STREAMS = ("table", "objects", "placement", "environment", "cameras", "materials", "effects")


def scene_entropy(run_seed: int, scene_index: int, split: str = "train") -> list[int]:
    """The SeedSequence entropy of a scene: [run seed, scene index], plus the split name's crc32
    for a split other than "train", so test scene i shares no table, light or camera draw with
    train scene i. ``scene_info.json`` records it as ``seed_sequence``."""

    entropy = [check_seed(run_seed, "run seed"), int(scene_index)]
    if split != "train":
        entropy.append(zlib.crc32(split.encode()))
    return entropy


def scene_streams(run_seed: int, scene_index: int, split: str = "train") -> dict[str, np.random.Generator]:
    """One independent generator per concern, from (run seed, scene index, split) only."""
    children = np.random.SeedSequence(scene_entropy(run_seed, scene_index, split)).spawn(len(STREAMS))
    return {name: np.random.default_rng(s) for name, s in zip(STREAMS, children)}


def split_keys(cfg, catalogue: Catalogue) -> list[ObjectKey]:
    """The objects a split samples from: seen instances for train / val, unseen for test."""
    from lvs6d.catalogue import require_usable
    from lvs6d.splits.instances import build_instance_split, filter_keys

    require_usable(catalogue)   # an empty or all-bad asset folder: say so, not "no seen instances"
    keys = catalogue.keys()
    want = "test" if cfg.output.split == "test" else "train"
    chosen = filter_keys(keys, build_instance_split(keys, cfg.splits), want)
    if not chosen:
        raise ValueError(f"output.split: no {'unseen' if want == 'test' else 'seen'} instances to sample: "
                         + no_instances_advice(cfg, keys))
    return chosen


def no_instances_advice(cfg, keys: list[ObjectKey]) -> str:
    """Why a catalogue of ``keys`` holds no unseen instance, and what to change: a category keeps
    its only instance seen, so the advice depends on how many instances the categories have and
    on where they come from (procedural: ``objects.instances_per_category``; scanned: one model
    each unless the category table groups several)."""
    per_cat: dict[str, int] = {}
    for k in keys:
        per_cat[k.category] = per_cat.get(k.category, 0) + 1
    if cfg.splits.unseen_fraction <= 0:
        return "splits.unseen_fraction is 0 (raise it, e.g. to 0.2)"
    if any(n >= 2 for n in per_cat.values()):
        return "raise splits.unseen_fraction"
    sources = sorted({k.source for k in keys})
    head = (f"each of the catalogue's {len(per_cat)} categories has one instance, and a category keeps its "
            "only instance seen")
    if sources == ["procedural"]:
        return f"{head}; raise objects.instances_per_category to 2 or more"
    return (f"{head} (sources: {', '.join(sources)}); give a category several models (more scans of it, or an "
            "objects.category_table that maps several models to it), or render the objects to hold out as a "
            "separate dataset from a folder of their own (objects.<source>.dir): a model trained on this one has "
            "never seen them")


def sample_material(objects_cfg, category: str, rng: np.random.Generator) -> MaterialSpec | None:
    """One placed object's material (None: its asset's own), from the scene's "materials" stream.

    A category made of one material (``glassware.PREFERRED_MATERIAL``: a wine glass is glass)
    gets it; any other draws from ``objects.transparent_fraction`` / ``metal_fraction`` /
    ``glossy_fraction`` (:func:`lvs6d.scene.materials.sample_object_material`). With those at 0
    and no such category nothing is drawn.
    """
    from lvs6d.catalogue.generators.glassware import PREFERRED_MATERIAL

    o = objects_cfg
    if category in PREFERRED_MATERIAL:
        return build_material(PREFERRED_MATERIAL[category], rng)
    m = sample_object_material(rng, transparent_fraction=o.transparent_fraction,
                               metal_fraction=o.metal_fraction, glossy_fraction=o.glossy_fraction)
    return None if m.kind == "asset" else m


def sample_scene(cfg, catalogue: Catalogue, run_seed: int, scene_index: int,
                 rig: StereoRig | None = None, keys: Sequence[ObjectKey] | None = None) -> Scene:
    """Sample scene ``scene_index`` of a run.

    Parameters
    ----------
    cfg : lvs6d.config.Config
    catalogue : the object source; object keys are drawn uniformly over categories, then over
        a category's instances.
    rig : the stereo rig (default: from ``cfg.camera``).
    keys : the objects to draw from (default: :func:`split_keys`, the split's instances).
    """
    t0 = time.perf_counter()
    rngs = scene_streams(run_seed, scene_index, cfg.output.split)
    keys_by_cat: dict[str, list[ObjectKey]] = {}
    for k in (split_keys(cfg, catalogue) if keys is None else keys):
        keys_by_cat.setdefault(k.category, []).append(k)
    rig = rig or build_rig(cfg.camera)
    sc = cfg.scene
    table = sample_table(rngs["table"], size_m=sc.table_size_m, aspect=sc.table_aspect,
                         thickness_m=sc.table_thickness_m)

    r = rngs["objects"]
    n = int(r.integers(sc.objects_min, sc.objects_max + 1))
    categories = sorted(keys_by_cat)
    drawn = []
    for _ in range(n):
        inst = keys_by_cat[categories[int(r.integers(len(categories)))]]
        drawn.append(inst[int(r.integers(len(inst)))])
    assets = [catalogue.load(k) for k in drawn]
    t1 = time.perf_counter()

    placements = place_objects(assets, table.size_xy_m, rngs["placement"],
                               placement_radius_m=sc.placement_radius_m, min_gap_m=sc.min_gap_m,
                               max_tries=sc.max_placement_tries)
    objects = tuple(PlacedObject(catalogue.obj_id(k), k, p.T_world_from_obj, p.pose_index,
                                 sample_material(cfg.objects, k.category, rngs["materials"]))
                    for k, p in zip(drawn, placements) if p is not None)
    dropped = sum(p is None for p in placements)
    t2 = time.perf_counter()

    if getattr(cfg.render, "environment", "procedural") == "hdri":
        from lvs6d.scene.appearance import hdri_lights, sample_hdri_environment
        library = build_hdri_library(cfg.render, cfg.splits)
        environment = sample_hdri_environment(rngs["environment"], library, cfg.output.split,
                                              cfg.render.hdri_strength)
        lights = hdri_lights(environment, lighting_of(environment.hdri_path))
    else:
        environment = sample_environment(rngs["environment"])
        lights = sample_lights(rngs["environment"], environment)

    centres = np.array([o.T_world_from_obj[:3, 3] for o in objects]).reshape(-1, 3)
    target = centres.mean(axis=0) if len(centres) else np.zeros(3)
    ranges = build_rig_pose_ranges(cfg.camera, sc.max_camera_tries)
    frames = tuple(sample_rig_pose(rig, target, centres, rngs["cameras"], ranges)
                   for _ in range(sc.frames_per_scene))
    t3 = time.perf_counter()
    timings = {"load_assets_s": t1 - t0, "placement_s": t2 - t1, "cameras_s": t3 - t2,
               "total_s": t3 - t0}
    return snapped_scene(Scene(scene_index=scene_index, seed=int(run_seed), rig=rig, table=table,
                               environment=environment, lights=lights, objects=objects, frames=frames,
                               dropped=dropped, info={"timings": timings}))


def snapped_scene(scene: Scene) -> Scene:
    """``scene`` with every sampled number on the cross-machine grids of :mod:`lvs6d.numeric`
    (transforms by :func:`~lvs6d.numeric.snap_transform`, other floats to ``GRID_M``), so the
    renderers and the writer start from the same bits on every CPU. The rig (the camera
    configuration) is kept exactly as configured."""
    d = scene.to_dict()
    for part in ("table", "environment", "lights"):
        d[part] = snap_tree(d[part])
    d["objects"] = [{**snap_tree({k: v for k, v in o.items() if k != "T_world_from_obj"}),
                     "T_world_from_obj": snap_transform(o["T_world_from_obj"]).tolist()} for o in d["objects"]]
    d["frames"] = [{"T_world_from_left": snap_transform(f["T_world_from_left"]).tolist()} for f in d["frames"]]
    return dataclasses.replace(Scene.from_dict(d), info=scene.info)
