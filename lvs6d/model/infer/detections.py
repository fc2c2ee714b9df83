"""What prediction works on, as plain data: the stereo pair, one predicted object, and the
objects of a pair that flow through the post-processing stages (:mod:`lvs6d.model.infer.postprocess`).

Frames and units: every position is in the left camera frame (OpenCV: x right, y down, z forward),
in metres; images are (H, W, 3) uint8 with intrinsics K (3, 3) in pixels (OpenCV pixel centres).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace

import numpy as np

# A detection whose centre lies within this fraction of the larger of the two radii of a
# higher-scoring one is taken for a duplicate. A trained DETR rarely needs it; a briefly
# trained one (tiny after 25 CPU minutes) puts two or three queries on one large object, with
# radii too small for the smaller radius to reach between them. Two real objects do not
# interpenetrate, so their centres are rarely within half the larger radius.
DUPLICATE_CENTRE_FRACTION = 0.5
# The category of an object no namer has named (the naming stage off, or no latent bank).
UNNAMED = "object"


@dataclass(frozen=True, eq=False)
class StereoPair:
    """One rectified stereo pair to predict on.

    left_rgb, right_rgb (H, W, 3) uint8 of the same size; K (3, 3) float intrinsics of those
    images (pixels, OpenCV centres); baseline_m metres (the right camera at +baseline_m along
    the left camera's x axis).
    """

    left_rgb: np.ndarray
    right_rgb: np.ndarray
    K: np.ndarray
    baseline_m: float


@dataclass(frozen=True)
class PredictedObject:
    """One detected object, left camera frame (OpenCV), metres.

    score float in [0, 1]; category str; center_m (3,) float64; scale_m float (bounding-sphere
    radius); R_cam_from_obj (3, 3) float64 or None; latent (C,) float32; vertices_m (V, 3)
    float64 and faces (F, 3) int64: the mesh, empty when the occupancy has no surface (or before
    the mesh stage); R_cam_from_box (3, 3) float64 and size_m (3,) float64 metres: the object's
    box when fitted (:mod:`lvs6d.model.infer.boxfit`; None: the box is the mesh's smallest box);
    completed: the mesh, centre and radius come from the pair's own points
    (:mod:`lvs6d.model.infer.complete`), not from the detector's latent; segmented: the box,
    centre, radius and mesh (a hull) are the pair's own component of points above the table
    (:mod:`lvs6d.model.infer.segments`), which the completion and the box fit then leave alone.
    """

    score: float
    category: str
    center_m: np.ndarray
    scale_m: float
    R_cam_from_obj: np.ndarray | None
    latent: np.ndarray
    vertices_m: np.ndarray
    faces: np.ndarray
    R_cam_from_box: np.ndarray | None = None
    size_m: np.ndarray | None = None
    completed: bool = False
    segmented: bool = False

    def moved_to(self, center_m: np.ndarray, scale_m: float) -> PredictedObject:
        """This object with its centre at ``center_m`` (3,) m and its radius ``scale_m`` m, its mesh
        moved and scaled with it (a fitted box too)."""
        c, k = np.asarray(self.center_m, float), float(scale_m) / float(self.scale_m)
        new_c = np.asarray(center_m, float)
        size = None if self.size_m is None else k * np.asarray(self.size_m, float)
        return replace(self, center_m=new_c, scale_m=float(scale_m), vertices_m=new_c + k * (self.vertices_m - c),
                       size_m=size)


@dataclass(frozen=True, eq=False)
class Detections:
    """The objects of one pair between two post-processing stages: the one type every stage takes
    and returns (:class:`lvs6d.model.infer.postprocess.Stage`).

    ``objects``: :class:`PredictedObject` by descending score (a stage that changes scores sorts
    again), left camera frame, metres. Before the mesh stage an object's mesh is empty and its
    category :data:`UNNAMED`.
    """

    objects: tuple[PredictedObject, ...] = ()

    def __len__(self) -> int:
        return len(self.objects)

    def __iter__(self) -> Iterator[PredictedObject]:
        return iter(self.objects)

    def centres_m(self) -> np.ndarray:
        """(N, 3) float64 centres, metres."""
        return np.stack([o.center_m for o in self.objects]) if self.objects else np.zeros((0, 3))

    def radii_m(self) -> np.ndarray:
        """(N,) float64 bounding-sphere radii, metres."""
        return np.array([o.scale_m for o in self.objects], dtype=np.float64)

    def with_objects(self, objects: Sequence[PredictedObject]) -> Detections:
        """These detections with ``objects`` in their place."""
        return replace(self, objects=tuple(objects))

    def select(self, indices: Sequence[int]) -> Detections:
        """The objects at ``indices``, in that order."""
        return self.with_objects([self.objects[i] for i in indices])

    def limited(self, max_objects: int) -> Detections:
        """At most the first ``max_objects`` objects (the highest scores)."""
        return self if len(self.objects) <= max_objects else self.with_objects(self.objects[:max_objects])


def suppress_duplicates(centres_m: np.ndarray, scales_m: np.ndarray, order: list[int], max_objects: int,
                        fraction: float = DUPLICATE_CENTRE_FRACTION) -> list[int]:
    """Greedy, class-agnostic duplicate removal: centres (Q, 3) m, radii (Q,) m, ``order`` the
    candidates by descending score -> the kept indices (at most ``max_objects``), in that order."""
    kept: list[int] = []
    for i in order:
        if len(kept) >= max_objects:
            break
        if all(np.linalg.norm(centres_m[i] - centres_m[j]) > fraction * max(scales_m[i], scales_m[j]) for j in kept):
            kept.append(i)
    return kept


def agrees_with_detection(center_m: np.ndarray, radius_m: float, det_center_m: np.ndarray, det_radius_m: float,
                          max_radius_change: float, max_shift_radii: float) -> bool:
    """Whether a sphere found for a detection from other evidence (the pair's points: the
    completion, the stereo segments), centre (3,) m and radius m, is near enough the detection's
    own: its radius within ``max_radius_change`` x the detection's either way, its centre within
    ``max_shift_radii`` x the detection's radius of the detection's centre."""
    return (1.0 / max_radius_change <= radius_m / det_radius_m <= max_radius_change
            and float(np.linalg.norm(np.asarray(center_m) - np.asarray(det_center_m))) <= max_shift_radii * det_radius_m)


def project(points_m: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(N, 3) metres, camera frame -> (N, 2) pixels (OpenCV centres)."""
    z = np.clip(points_m[:, 2:3], 1e-6, None)
    return (points_m[:, :2] / z) @ K[:2, :2].T + K[:2, 2]


def crop_box(rgb: np.ndarray, verts: np.ndarray, c: np.ndarray, s: float, K: np.ndarray) -> np.ndarray:
    """The projected 2D box of an object (its mesh ``verts`` (V, 3) m, or without one its sphere:
    centre ``c`` (3,) m, radius ``s`` m) cut out of ``rgb`` (H, W, 3), clipped to the image."""
    pts = verts if len(verts) else c + s * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    uv = project(pts, K)
    H, W = rgb.shape[:2]
    x0, y0 = np.clip(np.floor(uv.min(0)).astype(int), 0, [W - 1, H - 1])
    x1, y1 = np.clip(np.ceil(uv.max(0)).astype(int) + 1, 1, [W, H])
    return rgb[y0:max(y1, y0 + 1), x0:max(x1, x0 + 1)]
