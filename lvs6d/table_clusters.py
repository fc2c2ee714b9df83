"""Objects on a table from a depth map's points: 3D connected components above the table, an
upright box and a hull per component.

The table is the plane z = 0 of the points' frame, z up (the world of a dataset frame, or a
support plane's own frame). Used by the SGBM baseline (:mod:`lvs6d.baselines.sgbm`) and by the
model's stereo-segment stage (:mod:`lvs6d.model.infer.segments`). Lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Cluster:
    """One component of above-table points.

    Attributes
    ----------
    points_world_m : (N, 3) float64
        Points, metres, world frame (table top z = 0, z up).
    pixels : (N, 2) int64
        (row, column) of each point in the left image.
    """

    points_world_m: np.ndarray
    pixels: np.ndarray


@dataclass(frozen=True)
class UprightBox:
    """A box standing on the table.

    Attributes
    ----------
    center_world_m : (3,) float64
        Box centre, metres, world frame.
    R_world_from_box : (3, 3) float64
        Columns: the box axes in the world (two rectangle edges, then world up).
    size_m : (3,) float64
        Extents along the box axes, metres.
    """

    center_world_m: np.ndarray
    R_world_from_box: np.ndarray
    size_m: np.ndarray


def voxel_clusters(points_world_m: np.ndarray, pixels: np.ndarray, voxel_m: float,
                   min_points: int, min_voxel_points: int = 1) -> list[Cluster]:
    """26-connected components of the voxels holding >= ``min_voxel_points`` points, largest first.

    Points in sparser voxels (isolated mismatches, streaks at depth edges) are dropped, so they
    neither form clusters nor bridge two objects.
    """
    from scipy import ndimage
    if len(points_world_m) == 0:
        return []
    ijk = np.floor(points_world_m / voxel_m).astype(np.int64)  # (N, 3) voxel indices
    ijk -= ijk.min(axis=0)
    counts_v = np.zeros(tuple(ijk.max(axis=0) + 1), np.int32)
    np.add.at(counts_v, (ijk[:, 0], ijk[:, 1], ijk[:, 2]), 1)
    labels, n = ndimage.label(counts_v >= min_voxel_points, structure=np.ones((3, 3, 3), bool))
    lab = labels[ijk[:, 0], ijk[:, 1], ijk[:, 2]]  # (N,) component of each point, 1..n
    counts = np.bincount(lab, minlength=n + 1)
    out = []
    for k in np.argsort(-counts):
        if k == 0 or counts[k] < min_points:
            continue
        sel = lab == k
        out.append(Cluster(points_world_m=points_world_m[sel], pixels=pixels[sel]))
    return out


MIN_EXTENT_M = 1e-3
"""Floor of a box's extents: points on one line (a streak of mismatches down one image column)
give a flat rectangle, and a box of zero extent is no box (the predictions file refuses it)."""


def upright_box(points_world_m: np.ndarray) -> UprightBox:
    """Minimal-area world-up-aligned box over (N, 3) world points, from the table (z = 0) up; no
    extent below :data:`MIN_EXTENT_M`."""
    import cv2
    xy_mm = (points_world_m[:, :2] * 1000.0).astype(np.float32)  # cv2 wants float32; mm keeps precision
    (cx, cy), (w, h), ang_deg = cv2.minAreaRect(xy_mm)
    a = np.deg2rad(ang_deg)
    e1 = np.array([np.cos(a), np.sin(a), 0.0])
    e2 = np.array([-np.sin(a), np.cos(a), 0.0])  # e1 x e2 = +z: a right-handed frame
    z_top = float(points_world_m[:, 2].max())
    return UprightBox(center_world_m=np.array([cx / 1000.0, cy / 1000.0, z_top / 2.0]),
                      R_world_from_box=np.stack([e1, e2, [0.0, 0.0, 1.0]], axis=1),
                      size_m=np.maximum(np.array([w / 1000.0, h / 1000.0, z_top]), MIN_EXTENT_M))


def hull_mesh_world(points_world_m: np.ndarray, max_points: int = 20000):
    """Convex hull (trimesh.Trimesh, world metres) of the points and their drops onto z = 0."""
    import trimesh
    p = points_world_m
    if len(p) > max_points:  # the hull of a subsample differs little; qhull is faster
        p = p[np.linspace(0, len(p) - 1, max_points).astype(np.int64)]
    base = p.copy()
    base[:, 2] = 0.0
    return trimesh.convex.convex_hull(np.concatenate([p, base]))
