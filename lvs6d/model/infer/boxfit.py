"""Support-plane box fitting: each named object's box from the table it rests on, the stereo
points above that table and its category's proportions.

A briefly trained shape decoder regresses thin and flat objects (plates, keyboards, cutlery)
towards round blobs: their meshes' boxes are cubes of about the right radius, and a cube
scores a 3D IoU near 0.1 against a plate's box whatever its centre. The pair itself holds what
is missing:

1. **The support plane.** LVS6D objects rest on a tabletop. RANSAC on the block-matched points of
   the whole left view finds the dominant plane (its normal to within 0.3 degrees, median, on
   the development splits), refitted by least squares to its inliers, oriented so that the
   camera is above it; a plane whose normal points down the image (a large object's face turned
   to the camera) is passed over for the next.
2. **Each object's points above it.** The block-matched points within the object's bounding
   sphere and more than ``min_height_m`` above the plane: the object's visible surface.
3. **The box.** One axis along the plane normal, the other two the principal axes of those
   points projected onto the plane; the extents measured along them (2nd to 98th percentile in
   the plane, the 95th percentile height) are blended, geometrically, with the category's
   proportions (:func:`extent_prior_of`: the geometric mean over the training instances of
   their sorted model extents in bounding-sphere radii) times the predicted radius, assigned to
   the three axes in the order that best matches the measurement (an upright bottle, a bottle on
   its side). The box then rests on the plane: its centre moves along the normal to half its
   vertical extent above it, unless that would move it by more than ``max_lift_radii`` radii (an
   object on another object).
4. **The mesh** is mapped onto that box: its own smallest box's axes onto the fitted axes, largest
   to largest, each scaled to the fitted extent.

A frame whose plane cannot be found, or whose objects' centres do not lie above it
(:func:`plane_supports`), and an object with fewer than ``min_points`` points or without a
prior for its category, keep the network's boxes; a segmented object keeps the box of its own
component of points (:mod:`lvs6d.model.infer.segments`). The RANSAC draws come from a generator seeded
per pair (``seed``): the same pair gives the same boxes in any process.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lvs6d.boxes3d import Box3D, box_from_points, min_volume_box_axes
from lvs6d.dataset.files import load_objects
from lvs6d.stereo_depth import backproject, pixel_points

# What the box fit does with the completed objects (BoxFitParams.completed).
COMPLETED = ("points", "mesh", "fit")


@dataclass(frozen=True)
class BoxFitParams:
    """How :func:`fit_boxes` fits (lengths in metres).

    ``plane_inlier_m``: RANSAC inlier distance; ``plane_iterations``, ``plane_samples``: RANSAC
    draws and the points they are drawn from; ``min_height_m``: points closer to the plane are the
    plane's; ``min_points``: points an object needs; ``prior_weight``: the prior's share of the
    geometric blend (1: the category's proportions alone, 0: the measurement alone);
    ``max_lift_radii``: the largest move onto the plane, in radii; ``seed``: of the RANSAC draws;
    ``max_normal_down``, ``plane_attempts``: :func:`fit_support_plane`'s test of a plane and the
    planes it tries; ``completed``: what becomes of the objects whose meshes the completion made
    from the pair's points (:data:`COMPLETED`): ``points`` (the default) gives them the box of
    their points above the plane (:func:`fit_box` with ``completed_prior_weight`` as the prior's
    share; the category still assigns the measured spans to its axes and floors each at 0.3 of
    its expected extent) and keeps their meshes (:func:`box_completed`), ``mesh`` leaves them as
    they are (their boxes the meshes' smallest), ``fit`` fits them as the detector's objects (the
    mesh mapped onto the box)."""

    plane_inlier_m: float = 0.01
    plane_iterations: int = 300
    plane_samples: int = 20_000
    min_height_m: float = 0.004
    min_points: int = 20
    prior_weight: float = 0.5
    max_lift_radii: float = 1.0
    seed: int = 0
    max_normal_down: float = 0.2
    plane_attempts: int = 3
    completed: str = "points"
    completed_prior_weight: float = 0.0

    def __post_init__(self) -> None:
        if self.completed not in COMPLETED:
            raise ValueError(f"BoxFitParams.completed must be one of {list(COMPLETED)}, got {self.completed!r}")


@dataclass(frozen=True)
class SupportPlane:
    """The plane ``normal . p + offset_m = 0`` (camera frame, metres), ``normal`` (3,) unit, the
    camera on its positive side; ``n_inliers`` the RANSAC inliers it was refitted to."""

    normal: np.ndarray
    offset_m: float
    n_inliers: int

    def height_m(self, points_m: np.ndarray) -> np.ndarray:
        """(N,) signed heights of (N, 3) points above the plane, metres."""
        return np.asarray(points_m, float) @ self.normal + self.offset_m


def _ransac_plane(pts: np.ndarray, rng: np.random.Generator, params: BoxFitParams):
    """(normal (3,), offset, inlier mask (N,)) of the plane with the most inliers among
    ``params.plane_iterations`` draws, refitted to them, the origin on its positive side; None
    when no draw was non-degenerate."""
    # the draws one at a time (the generator's stream), then every hypothesis scored at once
    tri = pts[np.stack([rng.choice(len(pts), 3, replace=False) for _ in range(params.plane_iterations)])]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])                       # (I, 3)
    length = np.linalg.norm(normals, axis=1)
    ok = length >= 1e-12
    if not ok.any():
        return None
    normals[ok] /= length[ok, None]
    offsets = -np.einsum("ij,ij->i", normals, tri[:, 0])
    counts = np.full(len(tri), -1)
    for s in range(0, len(tri), 50):      # (N, 50) distances at a time
        part = np.abs(pts @ normals[s:s + 50].T + offsets[s:s + 50]) < params.plane_inlier_m
        counts[s:s + 50] = np.where(ok[s:s + 50], np.count_nonzero(part, axis=0), -1)
    i = int(np.argmax(counts))            # the first of the most inliers
    n, d = normals[i], float(offsets[i])
    inl = np.abs(pts @ n + d) < params.plane_inlier_m
    if int(inl.sum()) >= 3:  # least squares: the smallest principal axis of the inliers
        centre = pts[inl].mean(axis=0)
        n = np.linalg.svd(pts[inl] - centre, full_matrices=False)[2][2]
        d = -float(n @ centre)
        inl = np.abs(pts @ n + d) < params.plane_inlier_m
    if d < 0:  # the camera (the origin) at height d > 0
        n, d = -n, -d
    return n, float(d), inl


def fit_support_plane(points_m: np.ndarray, rng: np.random.Generator,
                      params: BoxFitParams = BoxFitParams()) -> SupportPlane | None:
    """The support plane of ``points_m`` (N, 3) camera frame (OpenCV: y down the image): the
    dominant plane by RANSAC (draws from ``rng``), refitted to its inliers, provided its normal
    does not point down the image (``normal[1] <= params.max_normal_down``: a camera held upright
    sees a table's normal point up the image, or at it from straight above). A plane that fails
    (an object's face turned to the camera) gives its inliers up and the next plane is tried, up
    to ``params.plane_attempts`` planes. None with fewer than 3 points or no such plane."""
    pts = np.asarray(points_m, float).reshape(-1, 3)
    if len(pts) > params.plane_samples:
        pts = pts[rng.choice(len(pts), params.plane_samples, replace=False)]
    for _ in range(params.plane_attempts):
        if len(pts) < 3:
            return None
        found = _ransac_plane(pts, rng, params)
        if found is None:
            return None
        n, d, inl = found
        if n[1] <= params.max_normal_down:
            return SupportPlane(normal=n, offset_m=d, n_inliers=int(inl.sum()))
        pts = pts[~inl]
    return None


def plane_supports(plane: SupportPlane, centres_m: np.ndarray, radii_m: np.ndarray) -> bool:
    """Whether the objects (centres (N, 3), radii (N,) m) stand on ``plane``: at least half of
    their centres lie within two radii of it (a wall or an object's side found in place of the
    table fails; a predicted centre a little behind the table, as a depth error puts it, counts)."""
    h = plane.height_m(np.asarray(centres_m, float).reshape(-1, 3))
    r = np.asarray(radii_m, float).reshape(-1)
    return bool(len(h)) and float(np.mean(np.abs(h) <= 2.0 * r)) >= 0.5


def extent_prior_of(root: str | Path, split: str = "train") -> dict[str, tuple[float, float, float]]:
    """Category -> its proportions: the geometric mean, over the dataset's ``split`` instances
    (``objects.json``; all instances when none is marked so), of the model extents sorted
    largest first, divided by the bounding-sphere radius (dimensionless, each in (0, 2])."""

    objects = load_objects(root)
    chosen = [o for o in objects.values() if o.split == split] or list(objects.values())
    logs: dict[str, list] = {}
    for o in chosen:
        if o.size_mm is None or not o.sphere_radius_mm:
            continue
        e = np.sort(np.asarray(o.size_mm, float))[::-1] / float(o.sphere_radius_mm)
        if np.all(e > 0):
            logs.setdefault(o.category, []).append(np.log(e))
    return {c: tuple(float(x) for x in np.exp(np.mean(v, axis=0))) for c, v in sorted(logs.items())}


def fit_box(points_m: np.ndarray, plane: SupportPlane, center_m: np.ndarray, radius_m: float,
            prior: np.ndarray, params: BoxFitParams = BoxFitParams()) -> Box3D | None:
    """The box of one object from its points above the plane (:mod:`module docstring <lvs6d.model.infer.boxfit>`).

    ``points_m`` (N, 3): the block-matched points near the object (those outside its sphere or
    within ``min_height_m`` of the plane are dropped here); ``center_m`` (3,), ``radius_m``: its
    predicted sphere; ``prior`` (3,): its category's sorted extents in radii. None with fewer than
    ``params.min_points`` points. The box's third axis is the plane normal."""
    c = np.asarray(center_m, float)
    pts = np.asarray(points_m, float).reshape(-1, 3)
    h = plane.height_m(pts)
    keep = (np.linalg.norm(pts - c, axis=1) < radius_m) & (h > params.min_height_m)
    if int(keep.sum()) < params.min_points:
        return None
    pts, h = pts[keep], h[keep]
    n = plane.normal
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    xy = np.stack([pts @ u, pts @ v], axis=1)
    xy -= xy.mean(axis=0)
    E = np.linalg.eigh(np.cov(xy.T))[1]              # columns: minor, major principal axis
    a1 = E[0, 1] * u + E[1, 1] * v
    R = np.stack([a1, np.cross(n, a1), n], axis=1)   # a right-handed frame, third axis up
    spans = [float(np.subtract(*np.percentile(xy @ E[:, k], [98, 2]))) for k in (1, 0)]
    measured = np.maximum(np.array(spans + [float(np.percentile(h, 95))]), 1e-4)
    expected = np.asarray(prior, float) * radius_m
    perm = min(itertools.permutations(range(3)),
               key=lambda p: float(np.sum(np.log(expected[list(p)] / measured) ** 2)))
    exp_ax = expected[list(perm)]
    w = params.prior_weight
    size = np.exp(w * np.log(exp_ax) + (1 - w) * np.log(np.maximum(measured, 0.3 * exp_ax)))
    lift = size[2] / 2 - float(plane.height_m(c[None])[0])
    centre = c + lift * n if abs(lift) <= params.max_lift_radii * radius_m else c
    return Box3D(center_m=centre, size_m=size, R_cam_from_box=R)


def mesh_onto_box(vertices_m: np.ndarray, box: Box3D) -> np.ndarray:
    """(V, 3) vertices mapped from their own smallest box onto ``box``: that box's axes onto the
    fitted ones, largest extent to largest, each scaled to the fitted extent (camera frame, m)."""
    v = np.asarray(vertices_m, float).reshape(-1, 3)
    if len(v) < 4:
        return v
    own = box_from_points(v, min_volume_box_axes(v))
    local = (v - own.center_m) @ own.R_cam_from_box   # coordinates along the mesh's own box axes
    src, dst = np.argsort(-own.size_m), np.argsort(-box.size_m)
    out = np.zeros_like(local)
    for i, j in zip(src, dst):
        out[:, j] = local[:, i] * (box.size_m[j] / max(own.size_m[i], 1e-9))
    return box.center_m + out @ box.R_cam_from_box.T


def plane_points(depth_m: np.ndarray, K: np.ndarray, rng: np.random.Generator,
                  params: BoxFitParams) -> np.ndarray:
    """(N, 3) points of the valid pixels of ``depth_m`` (H, W) for :func:`fit_support_plane`:
    ``params.plane_samples`` of them drawn from ``rng`` where there are more (the draw
    fit_support_plane would make on all of them), only those backprojected."""
    flat = np.flatnonzero(np.isfinite(depth_m) & (depth_m > 0))
    if len(flat) > params.plane_samples:
        flat = flat[rng.choice(len(flat), params.plane_samples, replace=False)]
    rows, cols = np.divmod(flat, depth_m.shape[1])
    return pixel_points(rows, cols, depth_m.reshape(-1)[flat], K)


def points_near(depth_m: np.ndarray, K: np.ndarray, center_m: np.ndarray, radius_m: float) -> np.ndarray:
    """(N, 3) points of the valid pixels of ``depth_m`` (H, W) in the image window that holds
    every point of the sphere (``center_m`` (3,), ``radius_m``; the whole image when the camera
    is within a radius of its depth) and within its depth range, in row-major pixel order."""
    H, W = depth_m.shape
    x, y, z = (float(t) for t in center_m)
    r0, r1, c0, c1 = 0, H, 0, W
    if z - radius_m > 1e-6:   # x / z over the sphere's cube is extreme at the cube's corners
        zs = (z - radius_m, z + radius_m)
        us = [K[0, 0] * xx / zz + K[0, 2] for xx in (x - radius_m, x + radius_m) for zz in zs]
        vs = [K[1, 1] * yy / zz + K[1, 2] for yy in (y - radius_m, y + radius_m) for zz in zs]
        c0, c1 = max(0, int(np.floor(min(us))) - 1), min(W, int(np.ceil(max(us))) + 2)
        r0, r1 = max(0, int(np.floor(min(vs))) - 1), min(H, int(np.ceil(max(vs))) + 2)
        if c0 >= c1 or r0 >= r1:
            return np.zeros((0, 3))
    Kw = K.copy()
    Kw[0, 2] -= c0
    Kw[1, 2] -= r0
    pts, _ = backproject(depth_m[r0:r1, c0:c1], Kw)
    return pts[np.abs(pts[:, 2] - z) < radius_m]


def frame_support_plane(depth_m: np.ndarray, K: np.ndarray, centres_m: np.ndarray, radii_m: np.ndarray,
                        params: BoxFitParams = BoxFitParams()) -> SupportPlane | None:
    """The support plane of a frame's block-matched depth (H, W) metres, its RANSAC drawn from
    ``params.seed`` (so every caller gets the same plane), provided the objects (centres (N, 3),
    radii (N,) m) stand on it (:func:`plane_supports`); None otherwise."""
    rng = np.random.default_rng(params.seed)
    plane = fit_support_plane(plane_points(depth_m, K, rng, params), rng, params)
    if plane is None or not plane_supports(plane, np.asarray(centres_m, float), np.asarray(radii_m, float)):
        return None
    return plane


def box_completed(obj, box: Box3D):
    """A completed object (:class:`~lvs6d.model.infer.detections.PredictedObject`) given ``box``
    and its mesh kept: its centre becomes the box's (the dataset's centre is its model's box
    centre, and the lvs6d protocol scores the box about ``center_m``), its radius the farthest
    mesh vertex from that centre (the dataset's sphere convention; the unipr grid then holds the
    whole mesh)."""
    v = np.asarray(obj.vertices_m, float).reshape(-1, 3)
    c = np.asarray(box.center_m, float)
    r = float(np.linalg.norm(v - c, axis=1).max()) if len(v) else float(obj.scale_m)
    return replace(obj, center_m=c, scale_m=r, R_cam_from_box=box.R_cam_from_box, size_m=box.size_m)


def fit_boxes(objects: list, measured_m: np.ndarray, K: np.ndarray, prior: dict[str, np.ndarray],
              params: BoxFitParams = BoxFitParams()) -> list:
    """``objects`` (:class:`~lvs6d.model.infer.detections.PredictedObject`, named, left camera frame) with
    the boxes fitted on ``measured_m`` (H, W) depth of the left view (metres, NaN unknown; images
    of ``K``): ``R_cam_from_box``, ``size_m``, the centre on the plane and the mesh mapped onto
    the box (a completed object: ``params.completed``). Objects without a category prior or
    enough points, and every object of a frame without a supporting plane, are returned
    unchanged."""

    if not objects:
        return []
    depth = np.asarray(measured_m, np.float64)
    K = np.asarray(K, float)
    plane = frame_support_plane(depth, K, np.stack([o.center_m for o in objects]),
                                np.array([o.scale_m for o in objects]), params)
    if plane is None:
        return list(objects)
    out = []
    completed_params = replace(params, prior_weight=params.completed_prior_weight)
    for o in objects:
        if o.segmented:      # boxed by its own component of points (lvs6d.model.infer.segments)
            out.append(o)
            continue
        completed = o.completed and params.completed != "fit"
        if completed and params.completed == "mesh":
            out.append(o)
            continue
        p = prior.get(o.category)
        c = np.asarray(o.center_m, float)
        box = None if p is None else fit_box(points_near(depth, K, c, float(o.scale_m)), plane, c,
                                             float(o.scale_m), p, completed_params if completed else params)
        if box is None:
            out.append(o)
            continue
        if completed:
            out.append(box_completed(o, box))
            continue
        verts = mesh_onto_box(o.vertices_m, box) if len(o.faces) else o.vertices_m
        out.append(replace(o, center_m=box.center_m, vertices_m=verts, R_cam_from_box=box.R_cam_from_box,
                           size_m=box.size_m))
    return out


FITS = ("plane", "none")


def build_box_fitter(kind: str, params: BoxFitParams = BoxFitParams()):
    """Factory: ``f(objects, measured_m, K, prior) -> objects`` for ``kind`` "plane" or "none"."""
    if kind == "none":
        return lambda objects, *_: list(objects)
    if kind == "plane":
        return lambda objects, measured_m, K, prior: fit_boxes(objects, measured_m, K, prior, params)
    raise ValueError(f"box fit must be one of {list(FITS)}, got {kind!r}")
