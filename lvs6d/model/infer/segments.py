"""Stereo segments: each detection matched to the pair's own 3D component of points above the
support plane, and boxed and meshed by it where the detection owns it.

The detector and the completion see an object through a sphere: its points are those within
``window_radii`` of a centre that is off by a fraction of a radius, so a sphere too small cuts
the object and one too large takes in the table's edge or a neighbour. The pair's block matching
separates objects by itself where they stand apart: the points above the table fall into
connected components, one per free-standing object (the SGBM baseline's whole method,
:mod:`lvs6d.baselines.sgbm`, with the known camera pose; here the plane is the frame's own,
:func:`~lvs6d.model.infer.boxfit.frame_support_plane`). Per pair:

1. the support plane; the block-matched points between ``min_height_m`` and ``max_height_m``
   above it, in the plane's frame (z up from the table), split into 26-connected components of
   ``voxel_m`` voxels holding at least ``min_voxel_points`` points (:func:`~lvs6d.table_clusters.voxel_clusters`),
   components under ``min_cluster_points`` dropped;
2. each detection's component: the one holding most of the component points within
   ``window_radii`` x its radius of its centre;
3. a component claimed by several detections goes to the best-scoring one whose window holds
   ``dominant_share`` of it (the others are its duplicates or its parts); where none does, it is
   two or more touching objects the detector tells apart, and with ``split_shared`` its points are
   shared among the claimants, each to the nearest centre in radii; each part of
   ``min_cluster_points`` becomes its claimant's component below (only the radius check applies to it);
   a detection is *segmented* when it owns its component, the component holds at
   least ``min_object_share`` of those points, lies at least ``min_cluster_share`` within the
   window (a component that is mostly outside is two objects touching, or an object and the
   wall), and its box's radius is within ``max_radius_change`` of the detection's. It then takes
   the component's upright box (the points' minimal-area rectangle on the plane, from the plane
   to the highest point: the unseen underside rests on the table) as its centre, axes and extents,
   the convex hull of the points and their drops onto the plane as its mesh, and the farthest
   hull vertex from the centre as its radius. The completion and the box fit leave it as it is;
4. with ``new_score`` > 0, a component that no detection's window holds ``new_max_share`` of
   becomes a new, unnamed detection of score ``new_score`` x n / (n + n_ref) (n its points, n_ref
   0.2 % of the image's pixels: the baseline's score), its latent zero: the naming stage names it.

A frame without a support plane, or whose objects do not stand on it, is left as it is.
Positions are in the left camera frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lvs6d.model.infer.boxfit import BoxFitParams, SupportPlane, frame_support_plane
from lvs6d.model.infer.detections import UNNAMED, PredictedObject, agrees_with_detection
from lvs6d.stereo_depth import backproject
from lvs6d.table_clusters import Cluster, hull_mesh_world, upright_box, voxel_clusters


@dataclass(frozen=True)
class SegmentParams:
    """How :func:`segment_objects` finds and assigns the components (lengths in metres)."""

    min_height_m: float = 0.005
    """Points nearer the plane are the table's (5 mm clears its matching noise at 1 m)."""
    max_height_m: float = 0.5
    """Points higher above it are no tabletop object's."""
    voxel_m: float = 0.01
    """Voxel side of the components (1 cm: objects a centimetre apart stay apart)."""
    min_voxel_points: int = 3
    """Voxels with fewer points count as empty (stray matches do not bridge two objects)."""
    min_cluster_points: int = 100
    """Smallest component kept, points."""
    window_radii: float = 1.1
    """A detection's candidate points lie within this many radii of its centre."""
    min_object_share: float = 0.6
    """Its component holds at least this share of its candidate component points."""
    min_cluster_share: float = 0.5
    """And lies at least this share within its window."""
    max_radius_change: float = 1.5
    """The component's radius is within this factor of the detection's, either way."""
    max_shift_radii: float = 10.0
    """The component's box centre lies within this many of the detection's radii of its centre (the
    detector is trusted to be near its object; a component far off it is a neighbour merged in)."""
    dominant_share: float = 0.8
    """A component claimed by several detections goes to the best-scoring one whose window holds
    this share of it (none: to no one)."""
    split_shared: bool = True
    """A component several detections claim, none dominantly, is split among them: each point goes
    to the claimant whose centre is nearest in radii (touching objects the detector tells apart)."""
    new_score: float = 0.0
    """Score factor of the components no detection covers, added as new detections (0: none)."""
    new_max_share: float = 0.2
    """A component is covered when some detection's window holds this share of it."""


@dataclass(frozen=True)
class TableFrame:
    """The support plane's frame: ``origin_m`` (3,) on the plane, ``R_cam_from_table`` (3, 3) whose
    columns are two in-plane axes and the plane normal (camera frame)."""

    origin_m: np.ndarray
    R_cam_from_table: np.ndarray

    @staticmethod
    def of(plane: SupportPlane) -> TableFrame:
        n = np.asarray(plane.normal, float)
        u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        return TableFrame(origin_m=-float(plane.offset_m) * n, R_cam_from_table=np.stack([u, np.cross(n, u), n], axis=1))

    def to_table(self, points_cam_m: np.ndarray) -> np.ndarray:
        """(N, 3) camera-frame points -> the table frame (z: height above the plane)."""
        return (np.asarray(points_cam_m, float) - self.origin_m) @ self.R_cam_from_table

    def to_cam(self, points_table_m: np.ndarray) -> np.ndarray:
        """(N, 3) table-frame points -> the camera frame."""
        return np.asarray(points_table_m, float) @ self.R_cam_from_table.T + self.origin_m


def table_components(depth_m: np.ndarray, K: np.ndarray, frame: TableFrame,
                     params: SegmentParams = SegmentParams()) -> list[Cluster]:
    """The components of the block-matched points (depth (H, W) metres, NaN unknown; K (3, 3))
    above the plane, largest first; their points in the table frame."""
    pts_cam, pix = backproject(np.asarray(depth_m, float), np.asarray(K, float))
    pts = frame.to_table(pts_cam)
    keep = (pts[:, 2] > params.min_height_m) & (pts[:, 2] < params.max_height_m)
    return voxel_clusters(pts[keep], pix[keep], params.voxel_m, params.min_cluster_points, params.min_voxel_points)


def _segmented(obj: PredictedObject, cluster: Cluster, frame: TableFrame) -> PredictedObject:
    """``obj`` boxed and meshed by its component (see the module docstring, step 3)."""
    box = upright_box(cluster.points_world_m)
    hull = hull_mesh_world(cluster.points_world_m)
    centre = frame.to_cam(box.center_world_m[None])[0]
    verts = frame.to_cam(np.asarray(hull.vertices, float))
    radius = float(np.linalg.norm(verts - centre, axis=1).max())
    return replace(obj, center_m=centre, scale_m=radius, vertices_m=verts, faces=np.asarray(hull.faces, np.int64),
                   R_cam_from_box=frame.R_cam_from_table @ box.R_world_from_box, size_m=np.asarray(box.size_m, float),
                   completed=False, segmented=True)


def _split(comp: Cluster, claim: np.ndarray, centres_table_m: np.ndarray, radii_m: np.ndarray,
           min_points: int) -> dict[int, Cluster]:
    """``comp`` shared among the detections ``claim``: each point to the claimant nearest in units of
    its radius; the parts of at least ``min_points`` points, by detection index. (Moving the centres
    to their parts' means and sharing again, k-means fashion, did worse on the 100-pair development
    split: unipr AP 0.54 / 0.56 / 0.28 -> 0.49 / 0.53 / 0.25.)"""
    pts = comp.points_world_m
    d = np.linalg.norm(pts[:, None, :] - centres_table_m[claim][None], axis=2) / radii_m[claim][None]
    nearest = d.argmin(axis=1)
    return {int(i): Cluster(pts[nearest == j], comp.pixels[nearest == j]) for j, i in enumerate(claim)
            if np.count_nonzero(nearest == j) >= min_points}


def segment_objects(objects: list[PredictedObject], depth_m: np.ndarray, K: np.ndarray,
                    params: SegmentParams = SegmentParams(),
                    plane_params: BoxFitParams = BoxFitParams()) -> list[PredictedObject]:
    """``objects`` (by descending score, left camera frame) with the segmented ones boxed and
    meshed by their components, and with ``params.new_score`` > 0 the uncovered components
    appended as new detections (module docstring). The plane is the box fit's (same parameters,
    same seed: the same plane)."""
    if not objects:
        return []
    depth = np.asarray(depth_m, np.float64)
    K = np.asarray(K, float)
    centres = np.stack([np.asarray(o.center_m, float) for o in objects])
    radii = np.array([float(o.scale_m) for o in objects])
    plane = frame_support_plane(depth, K, centres, radii, plane_params)
    if plane is None:
        return list(objects)
    frame = TableFrame.of(plane)
    comps = table_components(depth, K, frame, params)
    if not comps:
        return list(objects)
    pts = np.concatenate([c.points_world_m for c in comps])
    label = np.concatenate([np.full(len(c.points_world_m), k) for k, c in enumerate(comps)])
    size = np.array([len(c.points_world_m) for c in comps])
    c_table = frame.to_table(centres)
    counts = np.zeros((len(objects), len(comps)), np.int64)     # component points in each window
    for i, (c, r) in enumerate(zip(c_table, radii)):
        inside = np.einsum("ij,ij->i", pts - c, pts - c) < (params.window_radii * r) ** 2
        counts[i] = np.bincount(label[inside], minlength=len(comps))
    own = counts.argmax(axis=1)
    # a component claimed by several detections goes to the best-scoring one whose window holds
    # ``dominant_share`` of it (the others are its duplicates or parts), else to none
    owner = np.full(len(comps), -1)
    parts: dict[int, Cluster] = {}          # detection -> its part of a split component
    for k in range(len(comps)):
        claim = np.flatnonzero(own == k)
        if len(claim) == 1:
            owner[k] = claim[0]
        elif len(claim) > 1:
            big = claim[counts[claim, k] >= params.dominant_share * size[k]]
            owner[k] = big.min() if len(big) else -1      # objects come by descending score
            if owner[k] < 0 and params.split_shared:
                parts.update(_split(comps[k], claim, c_table, radii, params.min_cluster_points))
    out = list(objects)

    def take(i: int, cluster: Cluster) -> None:
        """Detection ``i`` boxed and meshed by ``cluster``, where that agrees with its sphere."""
        seg = _segmented(objects[i], cluster, frame)
        if agrees_with_detection(seg.center_m, seg.scale_m, objects[i].center_m, radii[i],
                                 params.max_radius_change, params.max_shift_radii):
            out[i] = seg

    for i, part in parts.items():
        take(i, part)
    for i, k in enumerate(own):
        n_i = counts[i].sum()
        if n_i == 0 or owner[k] != i:
            continue
        if counts[i, k] < params.min_object_share * n_i or counts[i, k] < params.min_cluster_share * size[k]:
            continue
        take(i, comps[k])
    if params.new_score > 0:
        n_ref = 0.002 * depth.size
        latent = np.zeros_like(np.asarray(objects[0].latent, np.float32))
        for k, comp in enumerate(comps):
            if np.any(counts[:, k] >= params.new_max_share * size[k]):
                continue
            blank = PredictedObject(score=float(params.new_score * size[k] / (size[k] + n_ref)), category=UNNAMED,
                                    center_m=np.zeros(3), scale_m=1.0, R_cam_from_obj=None, latent=latent,
                                    vertices_m=np.zeros((0, 3)), faces=np.zeros((0, 3), np.int64))
            out.append(_segmented(blank, comp, frame))
        out.sort(key=lambda o: -o.score)
    return out


def build_segmenter(params: SegmentParams = SegmentParams(), plane_params: BoxFitParams = BoxFitParams()):
    """Factory: ``f(objects, depth_m, K) -> objects`` of :func:`segment_objects` with these parameters."""
    return lambda objects, depth_m, K: segment_objects(objects, depth_m, K, params, plane_params)
