"""A synthetic evaluation dataset on disk: box models, random poses, both views' visibility.

Just the files ``lvs6d.eval`` reads (``categories.json``, ``models/``, one scene of
``scene_gt_lvs6d.json``, ``scene_gt_info.json``, ``scene_gt_info_right.json``), fast to write,
with the cases the protocols treat specially: objects under 200 visible pixels in one view only,
the category ``bread``, a category in no subset and objects closer than 4 cm to each other.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SPLIT = "test"
# (category, subset); obj_id = position + 1
CATEGORIES = (("cup", "easy"), ("box", "easy"), ("can", "medium"), ("knife", "medium"),
              ("bread", "hard"), ("teapot", "hard"), ("spoon", None))


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """(3, 3) float64: a uniformly random rotation (QR of a Gaussian matrix, sign-fixed)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def write_synthetic_dataset(root: Path, rng: np.random.Generator, n_frames: int = 12,
                            objects_per_frame: int = 5) -> Path:
    """Write the dataset under ``root`` and return ``root``.

    Models: one box per category, extents 40-160 mm. Poses: random rotations, centres in a
    0.5 x 0.3 x 0.4 m box around 1 m depth; in a third of the frames one object gets a
    neighbour 1.5-3.5 cm away. Visible pixels: 50-3000 per view, drawn independently.
    """
    import trimesh

    root = Path(root)
    (root / "models").mkdir(parents=True, exist_ok=True)
    cats = [{"id": i + 1, "name": n, "subset": s} for i, (n, s) in enumerate(CATEGORIES)]
    (root / "categories.json").write_text(json.dumps(cats))
    extents_mm = {}
    for i in range(len(CATEGORIES)):
        ext = rng.uniform(40.0, 160.0, 3)  # (3,) mm
        extents_mm[i + 1] = ext
        mesh = trimesh.creation.box(extents=ext)
        (root / "models" / f"obj_{i + 1:06d}.ply").write_bytes(
            trimesh.exchange.ply.export_ply(mesh, encoding="binary"))
    scene = root / SPLIT / "000000"
    scene.mkdir(parents=True, exist_ok=True)
    gt, info, info_right = {}, {}, {}
    for im in range(n_frames):
        objs = []
        for _ in range(objects_per_frame):
            obj_id = int(rng.integers(1, len(CATEGORIES) + 1))
            objs.append((obj_id, np.array([0, 0, 1.0]) + rng.uniform(-1, 1, 3) * [0.25, 0.15, 0.2]))
        if im % 3 == 0:  # a neighbour closer than the 4 cm limit
            d = rng.normal(size=3)
            objs.append((int(rng.integers(1, len(CATEGORIES) + 1)),
                         objs[0][1] + rng.uniform(0.015, 0.035) * d / np.linalg.norm(d)))
        gt[str(im)] = [{"obj_id": oid, "category": CATEGORIES[oid - 1][0], "center_m": c.tolist(),
                        "scale_m": float(0.5e-3 * np.linalg.norm(extents_mm[oid])),
                        "size_m": (1e-3 * extents_mm[oid]).tolist(),
                        "R_cam_from_obj": random_rotation(rng).ravel().tolist()} for oid, c in objs]
        info[str(im)] = [{"px_count_visib": int(rng.integers(50, 3000))} for _ in objs]
        info_right[str(im)] = [{"px_count_visib": int(rng.integers(50, 3000))} for _ in objs]
    (scene / "scene_gt_lvs6d.json").write_text(json.dumps(gt))
    (scene / "scene_gt_info.json").write_text(json.dumps(info))
    (scene / "scene_gt_info_right.json").write_text(json.dumps(info_right))
    (scene / "_DONE").write_text("ok\n")
    return root


def hand_built_frame(root: Path, n_points: int = 800):
    """One hand-built frame (0, 0) over the models of a synthetic dataset at ``root``: cup kept;
    bread (dropped by unipr); can < 200 px right; box < 200 px left; spoon (no subset) kept;
    centres 0.3 m apart at 1 m, upright. Returns (GroundTruth, pred) where ``pred(g, score,
    category, d)`` is an exact prediction of ``g`` (its model's samples) moved by ``d`` metres."""
    from dataclasses import replace

    from lvs6d.dataset.bop_io import load_ply
    from lvs6d.dataset.predictions import PredObject
    from lvs6d.eval.ground_truth import GroundTruth, ModelPoints, load_ground_truth

    base = load_ground_truth(root, SPLIT, 200)
    tmpl = base.frames[min(base.frames)][0]
    objs = []
    for i, (cat, obj_id, px_l, px_r) in enumerate([("cup", 1, 500, 500), ("bread", 5, 500, 500), ("can", 3, 500, 150),
                                                    ("box", 2, 150, 500), ("spoon", 7, 900, 900)]):
        v_m = np.asarray(load_ply(root / f"models/obj_{obj_id:06d}.ply").vertices) * 1e-3
        objs.append(replace(tmpl, gt_id=i, obj_id=obj_id, category=cat, center_m=np.array([0.3 * i, 0.0, 1.0]),
                            scale_m=float(np.linalg.norm(v_m, axis=1).max()), size_m=np.ptp(v_m, axis=0),
                            R_cam_from_obj=np.eye(3), px_count_visib=px_l, px_count_visib_right=px_r,
                            ignore=px_l < 200))
    gt = GroundTruth(root=base.root, split=SPLIT, frames={(0, 0): tuple(objs)}, categories=base.categories)
    models = ModelPoints(root, n_points, 0)

    def pred(g, score, category, d=np.zeros(3)):
        return PredObject(score=score, category=category, center_m=tuple(g.center_m + d), scale_m=g.scale_m,
                          points_m=tuple(map(tuple, models.posed_points_m(g) + d)))

    return gt, pred
