"""``lvs6d export DIR --format coco``: COCO instance annotations, one file per view.

``OUT/coco_SPLIT_left.json`` and ``OUT/coco_SPLIT_right.json`` hold the same image ids (image
``k`` of both files is the same stereo pair) and file names relative to the dataset folder
(``train/000000/rgb/000000.png``, ``.../rgb_right/...``), so the images are not copied: point
the COCO image root at DIR. Each object visible in a view (at least ``min_visible_px`` visible
pixels there) gets one annotation in that view: its visible mask as compressed RLE, the mask's
box and area, ``iscrowd`` 0, the ``categories.json`` id. Field by field: ``docs/exports.md``.
"""

from __future__ import annotations

import json
from pathlib import Path

from lvs6d.dataset.layout import FORMAT_VERSION, VIEWS
from lvs6d.dataset.reader import DatasetMeta, iter_frames, load_dataset_meta
from lvs6d.export.report import ExportReport
from lvs6d.export.rle import encode_mask, rle_area, rle_bbox


def coco_categories(meta: DatasetMeta) -> list[dict]:
    """COCO ``categories``: id and name from ``categories.json``, subset kept as an extra."""
    return [{"id": int(c.id), "name": str(c.name), "supercategory": "object",
             "subset": c.subset} for c in meta.categories]


def default_coco_out(root: str | Path) -> Path:
    """``DIR_coco`` beside the dataset (not inside it: a folder in DIR reads as a split)."""
    root = Path(root).resolve()
    return root.parent / f"{root.name}_coco"


def build_coco(root: str | Path, *, split: str = "train", min_visible_px: int = 1) -> dict[str, dict]:
    """The COCO dictionaries of both views of one split.

    Parameters
    ----------
    root : path-like
        Dataset folder.
    split : str
    min_visible_px : int
        An object gets an annotation in a view when it has at least this many visible pixels
        there (>= 1: a COCO annotation needs a non-empty mask).

    Returns
    -------
    dict
        view ("left", "right") -> COCO dict (info, licenses, images, annotations, categories).
        Image ids start at 1 and follow (scene, im_id) order; annotation ids start at 1 per file.
    """
    if min_visible_px < 1:
        raise ValueError(f"min_visible_px must be >= 1, got {min_visible_px}")
    root = Path(root)
    meta = load_dataset_meta(root)
    cat_ids = meta.category_ids
    out = {}
    for view in VIEWS:
        out[view] = {"info": {"description": f"lvs6d dataset {root.name}, split {split}, {view} view",
                              "version": f"lvs6d format {FORMAT_VERSION}", "date_created": meta.created,
                              "contributor": "lvs6d", "lvs6d_dataset": str(root.resolve()),
                              "split": split, "view": view},
                     "licenses": [], "images": [], "annotations": [], "categories": coco_categories(meta)}
    image_id = 0
    for ref, rec in iter_frames(root, split):
        image_id += 1
        objs = rec.objects(ref.im_id)
        for view in VIEWS:
            coco = out[view]
            coco["images"].append({
                "id": image_id, "file_name": rec.rgb_path(ref.im_id, view).relative_to(root).as_posix(),
                "width": meta.width_px, "height": meta.height_px, "split": ref.split,
                "scene_id": ref.scene_id, "im_id": ref.im_id})
            for n in range(len(objs)):
                if objs.px_count_visib[view][n] < min_visible_px:
                    continue
                mask = rec.mask_visib(ref.im_id, n, view)
                rle = encode_mask(mask)
                coco["annotations"].append({
                    "id": len(coco["annotations"]) + 1, "image_id": image_id,
                    "category_id": cat_ids[objs.category[n]], "segmentation": rle,
                    "area": rle_area(rle), "bbox": rle_bbox(rle), "iscrowd": 0,
                    "obj_id": int(objs.obj_id[n]), "gt_id": n,
                    "visib_fract": float(objs.visib_fract[view][n])})
    return out


def export_coco(root: str | Path, out: str | Path | None = None, *, split: str = "train",
                min_visible_px: int = 1) -> ExportReport:
    """Write ``OUT/coco_SPLIT_left.json`` and ``OUT/coco_SPLIT_right.json`` (see :func:`build_coco`).

    ``out`` defaults to :func:`default_coco_out`.
    """
    out_dir = Path(out) if out is not None else default_coco_out(root)
    cocos = build_coco(root, split=split, min_visible_px=min_visible_px)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for view, coco in cocos.items():
        path = out_dir / f"coco_{split}_{view}.json"
        tmp = path.with_name(f".{path.name}.part")
        tmp.write_text(json.dumps(coco))
        tmp.replace(path)  # no half-written annotation file under the final name
        files.append(path)
    return ExportReport(format="coco", out_dir=out_dir, files=tuple(files),
                        n_images=len(cocos["left"]["images"]),
                        n_annotations={v: len(c["annotations"]) for v, c in cocos.items()})


def run_coco_export(root: str | Path, out: str | Path | None, *, split: str, options) -> ExportReport:
    """The registered "coco" exporter (:mod:`lvs6d.config.exporters`): :func:`export_coco` with
    a ``CocoOptions``."""
    return export_coco(root, out, split=split, min_visible_px=options.min_visible_px)
