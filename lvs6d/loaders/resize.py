"""Resizing a frame consistently: images, masks, depth, K and boxes (NumPy + OpenCV).

OpenCV's ``resize`` maps pixel centres (dst (u + 0.5) * s = src (u + 0.5)), exactly the
mapping :meth:`lvs6d.scene.data.Intrinsics.resized` applies to K, so a point that projects to
pixel (u, v) before resizing projects to the same scene point after it. Boxes in the pixel-edge
convention (:mod:`lvs6d.dataset.reader`) scale by plain multiplication under that mapping.
"""

from __future__ import annotations

import numpy as np

from lvs6d.scene.data import Intrinsics


def _cv2():
    import cv2
    return cv2


def resize_image(image: np.ndarray, size_hw: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8 -> (h, w, 3) uint8: area averaging to shrink, bilinear to enlarge."""
    cv2 = _cv2()
    h, w = size_hw
    if image.shape[:2] == (h, w):
        return image
    shrink = h * w < image.shape[0] * image.shape[1]
    return cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def resize_nearest(array: np.ndarray, size_hw: tuple[int, int]) -> np.ndarray:
    """(H, W) mask or depth -> (h, w), same dtype, nearest neighbour on pixel centres.

    ``INTER_NEAREST_EXACT`` picks the source pixel whose centre is nearest the destination
    pixel centre (plain ``INTER_NEAREST`` is biased by half a pixel). Depth is never averaged:
    a mean across an object boundary is a depth no surface has.
    """
    cv2 = _cv2()
    h, w = size_hw
    if array.shape[:2] == (h, w):
        return array
    src = array.astype(np.uint8) if array.dtype == bool else array
    if src.dtype == np.float64:
        src = src.astype(np.float32)  # cv2.resize has no float64 nearest path on every build
    out = cv2.resize(src, (w, h), interpolation=cv2.INTER_NEAREST_EXACT)
    return out.astype(bool) if array.dtype == bool else out.astype(array.dtype, copy=False)


def resize_K(K: np.ndarray, from_hw: tuple[int, int], to_hw: tuple[int, int]) -> np.ndarray:
    """(3, 3) float64 K of an image of size ``from_hw`` -> K of the same camera at ``to_hw``.

    Pixel centres stay in the OpenCV convention (see :meth:`Intrinsics.resized`). K has no skew.
    """
    K = np.asarray(K, np.float64)
    if abs(K[0, 1]) > 1e-9:
        raise ValueError(f"K has skew {K[0, 1]}; resizing supports skew-free K only")
    intr = Intrinsics(int(from_hw[1]), int(from_hw[0]), K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    return intr.resized(int(to_hw[1]), int(to_hw[0])).K


def scale_boxes_xyxy(boxes: np.ndarray, from_hw: tuple[int, int], to_hw: tuple[int, int]) -> np.ndarray:
    """(N, 4) xyxy, pixel-edge convention, at ``from_hw`` -> (N, 4) float64 at ``to_hw``."""
    sy, sx = to_hw[0] / from_hw[0], to_hw[1] / from_hw[1]
    return np.asarray(boxes, np.float64).reshape(-1, 4) * np.array([sx, sy, sx, sy])
