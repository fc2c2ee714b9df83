"""``lvs6d preview DIR``: one contact sheet PNG per scene, to check a dataset by eye.

Each row of a sheet is one stereo pair (frame); its five tiles are the left image, the right
image, the visible masks over the left image with category labels, the models' 3D boxes
projected into the left image, and the left depth colour-mapped (turbo, near = blue; black
where there is no surface). Tiles are ``tile_width`` px wide at the images' aspect, so a
sheet is 5 x tile_width wide and n_frames x tile_height tall.

Boxes are the model-frame AABBs of ``models/models_info.json`` (mm: min_x..min_x + size_x,
...), moved into the camera with ``cam_R_m2c`` / ``cam_t_m2c`` and projected with ``cam_K``,
OpenCV pixel centres (pixel column i is centred at u = i), as the contract says.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lvs6d.dataset import files as F
from lvs6d.dataset import layout as L
from lvs6d.dataset.bop_io import save_png

TILES = ("left", "right", "masks", "boxes", "depth")
TILE_WIDTH = 480
# The 12 edges of a box whose corner k has the offsets (bit 0 -> x, bit 1 -> y, bit 2 -> z).
BOX_EDGES = [(a, a | b) for a in range(8) for b in (1, 2, 4) if not a & b]


def box_corners_mm(info) -> np.ndarray:
    """(8, 3) float64, mm, model frame: corner k of the AABB of a ``models_info.json`` entry
    (a :class:`lvs6d.dataset.records.ModelInfo` or its JSON dict)."""
    if not isinstance(info, dict):
        info = info.to_json()
    lo = np.array([info["min_x"], info["min_y"], info["min_z"]], np.float64)
    size = np.array([info["size_x"], info["size_y"], info["size_z"]], np.float64)
    bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1           # (8, 3) 0/1
    return lo + bits * size


def project_mm(K: np.ndarray, R_m2c: np.ndarray, t_m2c_mm: np.ndarray, X_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project model points into an image.

    K (3, 3) px; R_m2c (3, 3); t_m2c_mm (3,) mm; X_mm (N, 3) mm, model frame. Returns uv
    (N, 2) float64 px (OpenCV centres) and z (N,) mm, camera depth (uv is undefined where
    z <= 0).
    """
    Xc = X_mm @ np.asarray(R_m2c).T + np.asarray(t_m2c_mm).reshape(1, 3)    # (N, 3) mm, camera
    z = Xc[:, 2]
    p = Xc @ np.asarray(K).T                                                # (N, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = p[:, :2] / p[:, 2:3]
    return uv, z


def object_colour(obj_id: int) -> tuple[int, int, int]:
    """A stable, saturated RGB colour per obj_id (golden-ratio hues)."""
    import colorsys
    h = (obj_id * 0.618033988749895) % 1.0
    return tuple(int(255 * c) for c in colorsys.hsv_to_rgb(h, 0.85, 1.0))


def colourise_depth(depth_m: np.ndarray) -> np.ndarray:
    """(H, W) float metres -> (H, W, 3) uint8 RGB, turbo from the 2nd to 98th percentile."""
    import cv2
    valid = depth_m > 0
    out = np.zeros(depth_m.shape + (3,), np.uint8)
    if not valid.any():
        return out
    lo, hi = np.percentile(depth_m[valid], [2, 98])
    g = np.clip((depth_m - lo) / max(hi - lo, 1e-6), 0, 1)
    col = cv2.applyColorMap((g * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[:, :, ::-1]
    out[valid] = col[valid]
    return out


def _to_tile(uv: np.ndarray, s: float) -> np.ndarray:
    """Image px (OpenCV centres) -> tile px of a resize by s (area resampling)."""
    return (uv + 0.5) * s - 0.5


def _text(img: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.4) -> None:
    import cv2
    org = (int(org[0]), int(org[1]))
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)


def frame_tiles(root: Path, split: str, scene_id: int, im_id: int, *, tile_width: int,
                objects: dict, models_info: dict, scene: dict) -> list[np.ndarray]:
    """The five (th, tile_width, 3) uint8 tiles of one frame (see the module docstring).

    objects, models_info : int obj_id -> ObjectInfo / ModelInfo (:mod:`lvs6d.dataset.files`);
    scene : {"camera": im_id -> CameraEntry, "gt": im_id -> GtEntry tuple} of the left view.
    """
    import cv2


    sdir = L.scene_dir(root, split, scene_id)
    cam, gts = scene["camera"][int(im_id)], scene["gt"][int(im_id)]
    left = F.load_rgb(sdir, im_id, "left")
    right = F.load_rgb(sdir, im_id, "right")
    depth = F.load_depth_m(sdir, im_id, cam.depth_scale, "left")
    h, w = left.shape[:2]
    s = tile_width / w
    size = (tile_width, max(1, int(round(h * s))))

    def fit(img: np.ndarray) -> np.ndarray:
        return cv2.resize(img, size, interpolation=cv2.INTER_AREA)

    overlay = left.astype(np.float32) * 0.45                               # dimmed background
    labels = []
    for gt_id, g in enumerate(gts):
        if not F.mask_path(sdir, im_id, gt_id, "left").is_file():
            continue
        m = F.load_mask(sdir, im_id, gt_id, "left")
        if m.any():
            overlay[m] = 0.4 * left[m] + 0.6 * np.array(object_colour(g.obj_id), np.float32)
            ys, xs = np.nonzero(m)
            labels.append((objects[g.obj_id].category if g.obj_id in objects else str(g.obj_id),
                           _to_tile(np.array([xs.mean(), ys.mean()]), s)))
    masks = fit(overlay.clip(0, 255).astype(np.uint8))
    for name, (u, v) in labels:
        _text(masks, name, (u - 3.0 * len(name), v + 4))

    boxes = fit(left)
    K = cam.K
    for g in gts:
        info = models_info.get(g.obj_id)
        if info is None:
            continue
        uv, z = project_mm(K, g.R_m2c, g.t_m2c_mm, box_corners_mm(info))
        if (z <= 0).any():
            continue  # a corner behind the camera: no meaningful box
        q = np.round(_to_tile(uv, s) * 16).astype(np.int64)  # 4 fractional bits for cv2.line
        for a, b in BOX_EDGES:
            cv2.line(boxes, tuple(q[a]), tuple(q[b]), object_colour(g.obj_id), 1, cv2.LINE_AA, shift=4)
    tiles = [fit(left), fit(right), masks, boxes, fit(colourise_depth(depth))]
    _text(tiles[0], f"{split}/{scene_id:06d} im {im_id}", (4, 14))
    return tiles


def contact_sheet(root: str | Path, split: str, scene_id: int, *, tile_width: int = TILE_WIDTH,
                  max_frames: int | None = None) -> np.ndarray:
    """(n_frames x th, 5 x tile_width, 3) uint8 RGB contact sheet of one scene."""

    root = Path(root)
    sdir = L.scene_dir(root, split, scene_id)
    scene = {"camera": F.load_scene_camera(sdir, "left"), "gt": F.load_scene_gt(sdir, "left")}
    objects = F.load_objects(root)
    models_info = F.load_models_info(root)
    im_ids = sorted(scene["gt"])[:max_frames]
    if not im_ids:
        raise ValueError(f"{sdir}: no frames")
    rows = [np.concatenate(frame_tiles(root, split, scene_id, i, tile_width=tile_width, objects=objects,
                                       models_info=models_info, scene=scene), axis=1) for i in im_ids]
    return np.concatenate(rows, axis=0)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("preview", help="contact sheet PNGs of scenes (images, masks, boxes, depth)",
                       description="Write one contact sheet PNG per scene: per frame the left and "
                                   "right images, visible masks with category labels, projected 3D "
                                   "boxes and colour-mapped depth.")
    p.add_argument("dir", metavar="DIR", help="dataset folder")
    p.add_argument("--scene", type=int, action="append", default=None, metavar="N",
                   help="only scene N (repeatable; default: every complete scene)")
    p.add_argument("--split", default=None, help="only this split folder (e.g. train)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default DIR/previews)")
    p.add_argument("--tile-width", type=int, default=TILE_WIDTH, help=f"tile width, px (default {TILE_WIDTH})")
    p.add_argument("--max-frames", type=int, default=None, help="at most this many frames per sheet")
    p.add_argument("--max-scenes", type=int, default=None, help="at most this many sheets")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lvs6d.splits.dataset_splits import done_scenes

    root = Path(args.dir)
    if args.tile_width < 16:
        raise ValueError(f"--tile-width must be at least 16, got {args.tile_width}")
    scenes = [(sp, i) for sp, i in done_scenes(root)
              if (args.split is None or sp == args.split) and (args.scene is None or i in args.scene)]
    if args.scene is not None:
        missing = sorted(set(args.scene) - {i for _, i in scenes})
        if missing:
            raise FileNotFoundError(f"{root}: no complete scene {missing[0]}"
                                    + (f" in split {args.split}" if args.split else ""))
    scenes = scenes[:args.max_scenes]
    if not scenes:
        raise FileNotFoundError(f"{root}: no complete scene to preview")
    out = Path(args.out) if args.out else root / "previews"
    for split, scene_id in scenes:
        sheet = contact_sheet(root, split, scene_id, tile_width=args.tile_width, max_frames=args.max_frames)
        path = out / f"{split}_{scene_id:06d}.png"
        save_png(path, sheet)
        print(f"{path}: {sheet.shape[1]}x{sheet.shape[0]}")
    return 0
