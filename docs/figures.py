"""Make the README figure from a rendered dataset: left / right RGB over visible / amodal masks.

    python docs/figures.py out/demo docs/images/demo_pair.jpg [--scene 0] [--im 0]
"""

from __future__ import annotations

import argparse
import colorsys
from pathlib import Path

import numpy as np
from PIL import Image

from lvs6d.dataset import layout as L
from lvs6d.dataset.bop_io import load_depth, load_json, load_png


def overlay(rgb: np.ndarray, masks: list[np.ndarray], outline_only: bool = False) -> np.ndarray:
    out = rgb.astype(np.float32) * 0.45
    for i, m in enumerate(masks):
        c = np.array(colorsys.hsv_to_rgb((i * 0.618) % 1.0, 0.8, 1.0)) * 255
        if outline_only:
            import cv2
            edge = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((5, 5), np.uint8)) > 0
            out[edge] = c
        else:
            out[m] = 0.35 * out[m] + 0.65 * c
    return out.clip(0, 255).astype(np.uint8)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("dataset")
    p.add_argument("out")
    p.add_argument("--scene", type=int, default=0)
    p.add_argument("--im", type=int, default=0)
    p.add_argument("--width", type=int, default=1600)
    a = p.parse_args()
    root = Path(a.dataset)
    info = load_json(root / "dataset_info.json")
    sdir = L.scene_dir(root, info["config"]["output"]["split"], a.scene)
    tiles = []
    for view in L.VIEWS:
        sfx = L.suffix(view)
        rgb = load_png(sdir / L.RGB_TPL.format(sfx=sfx, im_id=a.im))
        n = len(load_json(sdir / f"scene_gt{sfx}.json")[str(a.im)])
        vis = [load_png(sdir / L.MASK_VISIB_TPL.format(sfx=sfx, im_id=a.im, gt_id=g)) > 0 for g in range(n)]
        amo = [load_png(sdir / L.MASK_TPL.format(sfx=sfx, im_id=a.im, gt_id=g)) > 0 for g in range(n)]
        depth = load_depth(sdir / L.DEPTH_TPL.format(sfx=sfx, im_id=a.im), info["depth_scale"])
        valid = depth > 0
        lo, hi = np.percentile(depth[valid], [1, 99]) if valid.any() else (0, 1)
        d = np.clip((depth - lo) / max(hi - lo, 1e-6), 0, 1)
        import cv2
        dcol = cv2.applyColorMap((255 * (1 - d)).astype(np.uint8), cv2.COLORMAP_TURBO)[:, :, ::-1].copy()
        dcol[~valid] = 0
        tiles.append([rgb, overlay(rgb, vis), overlay(rgb, amo, outline_only=True), dcol])
    # Rows: RGB, visible masks, amodal outlines, depth; columns: left, right.
    grid = np.concatenate([np.concatenate([left, right], axis=1) for left, right in zip(*tiles)], axis=0)
    img = Image.fromarray(grid)
    img = img.resize((a.width, int(a.width * img.height / img.width)), Image.LANCZOS)
    img.save(a.out, quality=88)
    print(f"wrote {a.out}: rows = RGB, visible masks, amodal outlines, depth; columns = left, right")


if __name__ == "__main__":
    main()
