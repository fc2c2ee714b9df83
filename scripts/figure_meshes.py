"""Predicted meshes beside the ground truth, for one stereo pair of a dataset: a figure for the docs.

    python scripts/figure_meshes.py DATASET --predictions P/predictions.json --out FIG.png
        [--split test] [--scene N] [--frame N] [--score-threshold 0] [--width 640] [--title T]

Three panels of the left view, ``--width`` pixels wide each: the image; the ground-truth models
at their annotated poses; the predicted meshes of the detections scoring at least
``--score-threshold`` (by default all that ``lvs6d predict`` reported), each shaded by a light at the camera over
the dimmed image. A predicted mesh takes the colour of the ground-truth object whose centre is
nearest its own (within two of its radii), grey otherwise, so that the panels pair up. Rendered
with pyrender on the headless OpenGL platform lvs6d picks (OSMesa or EGL). The image is renamed
into place when whole.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lvs6d.atomic import atomic_write_bytes  # noqa: E402
from lvs6d.dataset.files import load_model_m  # noqa: E402
from lvs6d.dataset.predictions import load_prediction_mesh, load_predictions  # noqa: E402
from lvs6d.dataset.reader import load_scene_records  # noqa: E402

PALETTE = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48], [145, 30, 180],
                    [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212], [0, 128, 128],
                    [220, 190, 255], [170, 110, 40], [128, 0, 0], [170, 255, 195], [128, 128, 0]], float) / 255.0
GREY = np.array([0.6, 0.6, 0.6])


def render_meshes(meshes: list[tuple[np.ndarray, np.ndarray, np.ndarray]], K: np.ndarray, hw: tuple[int, int],
                  background: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: ``meshes`` ((V, 3) vertices in the OpenCV camera frame, metres; (F, 3)
    faces; (3,) colour in 0..1) drawn with intrinsics ``K`` over ``background`` (H, W, 3) uint8
    dimmed to 35 %."""
    import trimesh

    from lvs6d.render.gl_context import import_pyrender

    pyrender = import_pyrender("auto")
    H, W = hw
    scene = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 0.0], ambient_light=[0.35, 0.35, 0.35])
    gl_from_cv = np.diag([1.0, -1.0, -1.0])
    for v, f, colour in meshes:
        if len(f) == 0:
            continue
        mesh = trimesh.Trimesh(np.asarray(v, float) @ gl_from_cv.T, np.asarray(f, np.int64), process=False)
        material = pyrender.MetallicRoughnessMaterial(baseColorFactor=[*colour, 1.0], metallicFactor=0.0,
                                                      roughnessFactor=0.8, doubleSided=True)
        scene.add(pyrender.Mesh.from_trimesh(mesh, material=material, smooth=False))
    scene.add(pyrender.IntrinsicsCamera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], znear=0.02, zfar=20.0))
    scene.add(pyrender.DirectionalLight(color=[1.0, 1.0, 1.0], intensity=3.0))
    renderer = pyrender.OffscreenRenderer(W, H)
    try:
        colour_img, depth = renderer.render(scene)
    finally:
        renderer.delete()
    drawn = (np.asarray(depth) > 0)[..., None]
    out = np.where(drawn, colour_img[..., :3], 0.35 * background.astype(float))
    return np.clip(out, 0, 255).astype(np.uint8)


def figure(dataset: Path, predictions: Path, split: str, scene: int | None, frame: int | None,
           threshold: float, width: int, title: str) -> np.ndarray:
    """(H, 3 W, 3) uint8 figure of one pair (the first predicted frame when scene / frame are None)."""
    import cv2

    from lvs6d.loaders.resize import resize_image, resize_K

    preds = load_predictions(predictions)
    frames = [f for f in preds.frames if (scene is None or f.scene_id == scene) and (frame is None or f.im_id == frame)]
    if not frames:
        raise SystemExit(f"{predictions}: no frame {scene}/{frame}")
    pf = frames[0]
    records = load_scene_records(dataset, split, pf.scene_id)
    rgb = records.rgb(pf.im_id, "left")
    K = np.asarray(records.camera(pf.im_id, "left").K, float)
    H, W = rgb.shape[:2]
    h = int(round(H * width / W))
    img, Ks = resize_image(rgb, (h, width)), resize_K(K, (H, W), (h, width))
    objs = records.objects(pf.im_id)
    gt, centres = [], []
    for n in range(len(objs)):
        model = load_model_m(dataset, int(objs.obj_id[n]))
        v = np.asarray(model.vertices_m, float) @ objs.R_cam_from_obj[n].T + objs.center_m[n]
        gt.append((v, np.asarray(model.faces, np.int64), PALETTE[n % len(PALETTE)]))
        centres.append(v.mean(axis=0) if len(v) else objs.center_m[n])
    pred = []
    for k, o in enumerate(pf.objects):
        if o.score < threshold or not o.mesh_path:
            continue
        mesh = load_prediction_mesh(predictions.parent, o.mesh_path, f"{predictions}: object {k} mesh_path")
        c = np.asarray(o.center_m, float)
        d = [float(np.linalg.norm(c - g)) for g in centres]
        near = int(np.argmin(d)) if d else -1
        colour = PALETTE[near % len(PALETTE)] if near >= 0 and d[near] < 2.0 * o.scale_m else GREY
        pred.append((np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64), colour))
    panels = [img, render_meshes(gt, Ks, (h, width), img), render_meshes(pred, Ks, (h, width), img)]
    shown = f"predicted ({len(pred)})" if threshold <= 0 else f"predicted, score >= {threshold:g} ({len(pred)})"
    labels = [title or f"{dataset.name} {split} scene {pf.scene_id} pair {pf.im_id}",
              f"ground truth ({len(gt)} objects)", shown]
    for p, text in zip(panels, labels):
        cv2.putText(p, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA)
    return np.concatenate(panels, axis=1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset", type=Path)
    p.add_argument("--predictions", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--split", default="test")
    p.add_argument("--scene", type=int)
    p.add_argument("--frame", type=int)
    p.add_argument("--score-threshold", type=float, default=0.0,
                   help="draw only detections scoring at least this (default: all that predict reported)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--title", default="")
    a = p.parse_args(argv)
    import cv2

    fig = figure(a.dataset, a.predictions, a.split, a.scene, a.frame, a.score_threshold, a.width, a.title)
    ok, png = cv2.imencode(".png", fig[:, :, ::-1])
    if not ok:
        raise SystemExit(f"{a.out}: PNG encoding failed")
    atomic_write_bytes(a.out, png.tobytes())
    print(f"wrote {a.out} ({fig.shape[1]} x {fig.shape[0]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
