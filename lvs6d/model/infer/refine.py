"""Stereo depth refinement of predicted objects: each mesh slid along its viewing ray onto the
surface that block matching sees.

The detector reads depth from features at a sixteenth of its input resolution; a rectified pair
holds it far more precisely. After prediction, OpenCV's semi-global block matching
(:func:`lvs6d.stereo_depth.sgbm_disparity`) gives a depth map of the left view at the images'
own resolution. Each object's mesh is splatted into that view (the nearest vertex per pixel: the
surface the camera would see), and the median of (measured depth - mesh depth) over the pixels
where both exist, within the object's radius of each other, moves the object along the ray
through its centre: the centre's projection stays where the detector put it, its depth comes
from the matching. Pixels where another object or the background is seen instead fall outside
the radius and drop out; an object with fewer than ``min_pixels`` agreeing pixels is left as it
was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lvs6d.scene.transforms import project
from lvs6d.stereo_depth import SgbmParams, depth_from_disparity, sgbm_disparity


@dataclass(frozen=True)
class RefineParams:
    """``min_pixels``: agreeing pixels an object needs to move; ``max_shift_radii``: depth
    differences beyond this many radii do not count (another surface); ``scale_with_depth``:
    scale the object with its depth (its projection then stays exactly as predicted: the
    detector reads size from the image, so a depth error is a size error too); ``z_min_m``,
    ``z_max_m``: the depth range block matching searches; ``max_width_px`` (0: never): a wider
    pair is block-matched at an integer fraction of its size no wider than this, the depth read
    back at every full-size pixel (its nearest matched pixel). At 1920 x 1200 and z_min 0.25 m
    SGBM searches 688 disparities per pixel; at 960 x 600 a quarter of the pixels over half the
    disparities (the block size and speckle window scale with the width,
    :mod:`lvs6d.stereo_depth`), about 8x less work, but the box fit's points change with it
    (fitted extents up to 10 cm apart on the 1920 x 1200 test pairs), so it is off by default.
    ``focus_margin`` (0: off): the pipeline searches only the depths of the detections, from ``1 - focus_margin``
    times the nearest point of their spheres to ``1 + focus_margin`` times the farthest (within
    ``z_min_m`` .. ``z_max_m``): the work falls with the number of disparities searched (688 ->
    about 250 on the default scene at 1920 x 1200), and what lies outside that range is neither
    an object's surface nor the table under it (:func:`focus_range_m`)."""

    min_pixels: int = 30
    max_shift_radii: float = 1.0
    scale_with_depth: bool = True
    z_min_m: float = 0.25
    z_max_m: float = 3.0
    max_width_px: int = 0
    focus_margin: float = 0.3


def focus_range_m(centres_m: np.ndarray, radii_m: np.ndarray, p: RefineParams) -> tuple[float, float]:
    """(z_near, z_far) metres that block matching searches for detections with centres (N, 3) m
    and radii (N,) m: :attr:`RefineParams.focus_margin` around their spheres' depth span, within
    ``p.z_min_m`` .. ``p.z_max_m``; that whole range when focusing is off or there is no detection."""
    c, r = np.asarray(centres_m, float).reshape(-1, 3), np.asarray(radii_m, float).reshape(-1)
    if p.focus_margin <= 0 or not len(c) or not np.all(np.isfinite(c)) or not np.all(np.isfinite(r)):
        return p.z_min_m, p.z_max_m
    near = float(np.min(c[:, 2] - r)) * (1.0 - p.focus_margin)
    far = float(np.max(c[:, 2] + r)) * (1.0 + p.focus_margin)
    near, far = max(p.z_min_m, near), min(p.z_max_m, far)
    return (near, far) if near < far else (p.z_min_m, p.z_max_m)


def mesh_depth(vertices_m: np.ndarray, K: np.ndarray, hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(pixel indices (M,) int64 into the flattened (H, W) image, depth (M,) float64 metres): the
    nearest vertex of ``vertices_m`` (V, 3) left camera frame at each pixel it covers."""
    H, W = hw
    v = np.asarray(vertices_m, float)
    v = v[v[:, 2] > 1e-6]
    if not len(v):
        return np.zeros(0, np.int64), np.zeros(0)
    uv = project(K, v)
    col, row = np.rint(uv[:, 0]).astype(np.int64), np.rint(uv[:, 1]).astype(np.int64)
    ok = (col >= 0) & (col < W) & (row >= 0) & (row < H)
    idx, z = row[ok] * W + col[ok], v[ok, 2]
    zmin = np.full(H * W, np.inf)
    np.minimum.at(zmin, idx, z)
    px = np.unique(idx)
    return px, zmin[px]


def depth_shift_m(measured_m: np.ndarray, vertices_m: np.ndarray, K: np.ndarray, radius_m: float,
                  p: RefineParams = RefineParams()) -> float | None:
    """The median (measured - mesh) depth over the pixels the mesh covers, metres, or None when
    fewer than ``p.min_pixels`` agree within ``p.max_shift_radii`` radii. ``measured_m`` (H, W)
    float, NaN where unknown."""
    px, z = mesh_depth(vertices_m, K, measured_m.shape)
    d = measured_m.reshape(-1)[px] - z
    d = d[np.isfinite(d) & (np.abs(d) < p.max_shift_radii * radius_m)]
    return float(np.median(d)) if len(d) >= p.min_pixels else None


def measured_depth_m(left_rgb: np.ndarray, right_rgb: np.ndarray, K: np.ndarray, baseline_m: float,
                     p: RefineParams = RefineParams(), z_range_m: tuple[float, float] | None = None) -> np.ndarray:
    """(H, W) float64 block-matched depth of the left view of a rectified pair (images of ``K``,
    ``baseline_m`` metres), metres, NaN where unknown (searched over ``z_range_m``, by default
    ``p.z_min_m`` .. ``p.z_max_m``; :func:`focus_range_m` gives the detections' range)."""
    z_near, z_far = z_range_m if z_range_m is not None else (p.z_min_m, p.z_max_m)

    H, W = left_rgb.shape[:2]
    k = max(1, -(-W // int(p.max_width_px))) if p.max_width_px > 0 else 1   # ceil(W / max_width)
    if k > 1:
        from lvs6d.loaders.resize import resize_image, resize_K, resize_nearest

        h, w = max(H // k, 1), max(W // k, 1)
        left_rgb, right_rgb = resize_image(left_rgb, (h, w)), resize_image(right_rgb, (h, w))
        K = resize_K(np.asarray(K, float), (H, W), (h, w))
    fx = float(K[0, 0])
    disp = sgbm_disparity(left_rgb, right_rgb, fx, baseline_m, SgbmParams(z_min_m=z_near, z_max_m=z_far))
    depth = depth_from_disparity(disp, fx, baseline_m)
    if k == 1:
        return depth
    return resize_nearest(depth, (H, W))           # every full-size pixel: its nearest matched pixel


def refine_objects(objects: list, measured: np.ndarray, K: np.ndarray, p: RefineParams = RefineParams()) -> list:
    """``objects`` (:class:`~lvs6d.model.infer.detections.PredictedObject`, left camera frame) moved along
    their viewing rays onto ``measured`` (H, W) depth of the left view (:func:`measured_depth_m`,
    images of ``K``); objects without a mesh or without enough agreeing pixels are returned
    unchanged."""
    if not objects:
        return []
    out = []
    for o in objects:
        shift = depth_shift_m(measured, o.vertices_m, K, o.scale_m, p) if len(o.vertices_m) else None
        if shift is None:
            out.append(o)
            continue
        c = np.asarray(o.center_m, float)
        k = (c[2] + shift) / c[2]                    # along the ray: the centre's projection stays put
        out.append(o.moved_to(c * k, o.scale_m * k if p.scale_with_depth else o.scale_m))
    return out


def build_refiner(kind: str):
    """Factory: ``f(objects, measured_depth_m, K) -> objects`` for ``kind`` "none" or "stereo"."""
    if kind == "none":
        return lambda objects, *_: list(objects)
    if kind == "stereo":
        return refine_objects
    raise ValueError(f"refinement must be 'none' or 'stereo', got {kind!r}")
