"""COCO run-length-encoded masks (pycocotools), imported at first use.

pycocotools is needed by the COCO and UniPR exports only; it is not a core dependency.
"""

from __future__ import annotations

import numpy as np

from lvs6d.optional import optional_import


def mask_utils():
    """``pycocotools.mask``, or an ImportError saying how to install it."""
    return optional_import("pycocotools.mask", purpose="the COCO and UniPR exports", package="pycocotools",
                           extra="export")


def encode_mask(mask: np.ndarray) -> dict:
    """(H, W) bool mask -> COCO RLE {"size": [H, W], "counts": str} (compressed, JSON-ready)."""
    m = np.asfortranarray(np.asarray(mask, dtype=bool).astype(np.uint8))  # pycocotools: column-major
    rle = mask_utils().encode(m)
    return {"size": [int(rle["size"][0]), int(rle["size"][1])], "counts": rle["counts"].decode("ascii")}


def rle_area(rle: dict) -> int:
    """Pixels inside an RLE mask."""
    return int(mask_utils().area({"size": rle["size"], "counts": rle["counts"].encode("ascii")}))


def rle_bbox(rle: dict) -> list[float]:
    """COCO bbox [x, y, w, h] of an RLE mask (w counts pixels: a one-pixel mask has w = 1)."""
    box = mask_utils().toBbox({"size": rle["size"], "counts": rle["counts"].encode("ascii")})
    return [float(v) for v in box]
