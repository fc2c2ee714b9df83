"""Make the materials / camera-effects contact sheet from two renders of the same scenes.

    python docs/contact_sheet.py out/glass out/glass_effects docs/images/glass_metal_effects.jpg

Both datasets are runs of one config and seed, the second with ``effects.enabled=true`` (and
``output.stereo_gt=true`` in the first, for the disparity row). Rows: the pair as rendered,
the pair with the camera effects, the left disparity (colour map) and occlusion mask with the
objects' materials named.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from lvs6d.dataset import layout as L
from lvs6d.dataset.bop_io import load_json, load_png


def _colormap(d: np.ndarray) -> np.ndarray:
    """(H, W) disparity -> (H, W, 3) uint8 (dark blue far .. yellow near; black = none)."""
    import cv2
    valid = d > 0
    lo, hi = (np.percentile(d[valid], [1, 99]) if valid.any() else (0.0, 1.0))
    t = np.clip((d - lo) / max(hi - lo, 1e-6), 0, 1)
    rgb = cv2.applyColorMap((t * 255).astype(np.uint8), cv2.COLORMAP_VIRIDIS)[:, :, ::-1]
    rgb[~valid] = 0
    return rgb


def _label(img: np.ndarray, text: str) -> np.ndarray:
    im = Image.fromarray(img)
    d = ImageDraw.Draw(im)
    d.rectangle([0, 0, 8 + 6 * len(text), 14], fill=(0, 0, 0))
    d.text((4, 2), text, fill=(255, 255, 255))
    return np.asarray(im)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("plain", help="dataset rendered without camera effects (with output.stereo_gt)")
    p.add_argument("effects", help="the same run with effects.enabled=true")
    p.add_argument("out")
    p.add_argument("--scene", type=int, default=0)
    p.add_argument("--im", type=int, default=0)
    a = p.parse_args()
    rows = []
    for root, tag in ((Path(a.plain), "rendered"), (Path(a.effects), "camera effects")):
        info = load_json(root / "dataset_info.json")
        sdir = L.scene_dir(root, info["config"]["output"]["split"], a.scene)
        rows.append([_label(load_png(sdir / L.RGB_TPL.format(sfx=L.suffix(v), im_id=a.im)), f"{v}, {tag}")
                     for v in L.VIEWS])
    root = Path(a.plain)
    info = load_json(root / "dataset_info.json")
    sdir = L.scene_dir(root, info["config"]["output"]["split"], a.scene)
    from lvs6d.dataset.disparity_io import load_disparity, load_occlusion
    disp = load_disparity(sdir / L.DISPARITY_TPL.format(sfx="", im_id=a.im), info["disparity_scale"])
    occ = load_occlusion(sdir / L.OCCLUSION_TPL.format(sfx="", im_id=a.im))
    occ_rgb = np.repeat((occ * 255).astype(np.uint8)[..., None], 3, axis=2)
    kinds = sorted({o["material"]["name"] for o in load_json(sdir / L.SCENE_LVS6D)[str(a.im)]})
    rows.append([_label(_colormap(disp), "left disparity"),
                 _label(occ_rgb, "left occluded; materials: " + ", ".join(kinds))])
    sheet = np.concatenate([np.concatenate(r, axis=1) for r in rows], axis=0)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(sheet).save(a.out, quality=90)


if __name__ == "__main__":
    main()
