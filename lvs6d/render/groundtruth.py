"""The geometric ground-truth pass every RGB backend shares: depth, masks and BOP gt_info.

Computed from the scene's geometry with :class:`~lvs6d.render.gl_raster.IdDepthRasterizer`
(exact coverage at pixel centres, float32 camera z), never from a painter, so any RGB backend
gets identical ground truth.

Per view:

1. One full-frame pass draws the table and every object with a flat id: ``depth_m`` (camera z
   of the nearest surface; 0 where only the environment is seen) and the visible masks
   (pixels whose nearest surface is that object). Visible masks are therefore disjoint, and
   the depth at a visible pixel is that object's depth there.
2. Per object, its silhouette alone (the amodal mask) is drawn into a rectangle cropped to its
   projected bounding box, which may extend past the image. BOP's ``calc_gt_info.py`` renders
   each object into a canvas three times the image size (image at its centre); the rectangle is
   clipped to that canvas, so ``px_count_all`` and ``bbox_obj`` count the truncated part of the
   silhouette exactly as BOP does.
3. The two passes project differently (the crop has its own viewport), so an edge running
   within float rounding of a pixel centre can fall on either side of it in each. Inside the
   image the full frame decides both ways: a visible pixel the crop missed joins the amodal
   mask, and a crop pixel where the full frame drew no surface at all leaves it. So every
   amodal pixel has depth (``px_count_valid`` is the mask's pixel count) and an unoccluded
   object is wholly visible.

gt_info follows ``thodan/bop_toolkit`` ``scripts/calc_gt_info.py`` and ``misc.calc_2d_bbox``:
boxes are [x, y, w, h] with w = x_max - x_min and h = y_max - y_min (pixel indices, so a
one-pixel mask has w = h = 0); ``bbox_obj`` is taken over the enlarged canvas (x, y may be
negative, the box may pass the image border) and, like ``bbox_visib``, is [-1, -1, -1, -1]
when the object has no visible pixel; ``px_count_valid`` counts pixels of the in-image amodal
mask with depth > 0; ``visib_fract`` = px_count_visib / px_count_all, 0 when px_count_all is 0.
BOP estimates the visible mask from depth with a 15 mm tolerance because it only has rendered
depth images; here visibility is the exact id test, the tolerance-free limit of the same rule.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from lvs6d.catalogue.base import ObjectAsset
from lvs6d.render.table import table_mesh
from lvs6d.scene.data import Intrinsics, Scene

CANVAS_FACTOR = 3   # BOP renders silhouettes into a canvas 3 x the image (image at its centre)
TABLE_ID = -1       # id of the table in the full-frame pass; objects are 1..N, nothing is 0


@dataclass(frozen=True)
class GtInfo:
    """BOP ``scene_gt_info`` entry of one object in one view (pixels)."""

    bbox_obj: tuple[int, int, int, int]     # [x, y, w, h], amodal, may pass the image border
    bbox_visib: tuple[int, int, int, int]   # [x, y, w, h] of the visible mask
    px_count_all: int                       # silhouette pixels, enlarged canvas
    px_count_valid: int                     # in-image silhouette pixels with depth > 0
    px_count_visib: int                     # visible pixels
    visib_fract: float                      # px_count_visib / px_count_all (0 if no pixels)

    def to_bop(self) -> dict:
        """The JSON-ready dict of BOP's ``scene_gt_info.json``."""
        return {"bbox_obj": [int(v) for v in self.bbox_obj],
                "bbox_visib": [int(v) for v in self.bbox_visib],
                "px_count_all": int(self.px_count_all), "px_count_valid": int(self.px_count_valid),
                "px_count_visib": int(self.px_count_visib), "visib_fract": float(self.visib_fract)}


@dataclass(frozen=True, eq=False)
class ViewGroundTruth:
    """Ground truth of one camera view; object arrays follow ``scene.objects`` order.

    depth_m : (H, W) float32
        Metres along the camera z (OpenCV); 0 = no surface (the table and objects are
        surfaces, the environment is not).
    visible_masks : (N, H, W) bool
        Pixels whose nearest surface is object n; pairwise disjoint.
    amodal_masks : (N, H, W) bool
        Object n's whole silhouette inside the image, ignoring occluders; contains
        ``visible_masks[n]``.
    gt_info : tuple of N GtInfo
    obj_ids : tuple of N int
        BOP obj_id of each object.
    """

    depth_m: np.ndarray
    visible_masks: np.ndarray
    amodal_masks: np.ndarray
    gt_info: tuple[GtInfo, ...]
    obj_ids: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class FrameGroundTruth:
    """Ground truth of one stereo pair."""

    left: ViewGroundTruth
    right: ViewGroundTruth


def _bbox(rows: np.ndarray, cols: np.ndarray, x0: int, y0: int) -> tuple[int, int, int, int] | None:
    """BOP calc_2d_bbox from per-row / per-column occupancy of a mask whose (0, 0) is (x0, y0)."""
    ys, xs = np.flatnonzero(rows), np.flatnonzero(cols)
    if len(ys) == 0:
        return None
    return (int(xs[0] + x0), int(ys[0] + y0), int(xs[-1] - xs[0]), int(ys[-1] - ys[0]))


def silhouette_rect(vertices_cam: np.ndarray, K: np.ndarray, width_px: int, height_px: int,
                    near_m: float) -> tuple[int, int, int, int] | None:
    """Pixel rectangle holding an object's silhouette, clipped to BOP's enlarged canvas.

    Parameters
    ----------
    vertices_cam : (V, 3) float64
        Mesh vertices in the camera frame (OpenCV), metres.
    K : (3, 3) float64
        OpenCV camera matrix.
    width_px, height_px : int
        Image size; the canvas spans [-W, 2W) x [-H, 2H) in image pixel coordinates.
    near_m : float
        Near clipping distance; an object reaching it may project anywhere: whole canvas.

    Returns
    -------
    (x0, y0, w, h) ints or None
        None when the rectangle misses the canvas.
    """
    W, H = width_px, height_px
    lo_x, hi_x = -(CANVAS_FACTOR // 2) * W, (CANVAS_FACTOR // 2 + 1) * W
    lo_y, hi_y = -(CANVAS_FACTOR // 2) * H, (CANVAS_FACTOR // 2 + 1) * H
    Z = vertices_cam[:, 2]
    if len(Z) == 0 or Z.max() <= near_m:
        return None
    if Z.min() <= near_m:
        x0, x1, y0, y1 = lo_x, hi_x, lo_y, hi_y
    else:
        u = K[0, 0] * vertices_cam[:, 0] / Z + K[0, 2]
        v = K[1, 1] * vertices_cam[:, 1] / Z + K[1, 2]
        # Pixel i is covered when its centre u = i is; keep one pixel of margin for rounding.
        x0, x1 = int(np.floor(u.min())) - 1, int(np.ceil(u.max())) + 2
        y0, y1 = int(np.floor(v.min())) - 1, int(np.ceil(v.max())) + 2
        x0, x1, y0, y1 = max(x0, lo_x), min(x1, hi_x), max(y0, lo_y), min(y1, hi_y)
    if x1 <= x0 or y1 <= y0:
        return None
    return (x0, y0, x1 - x0, y1 - y0)


class GroundTruthPass:
    """Renders :class:`ViewGroundTruth`; holds one GL context and the uploaded meshes.

    Parameters
    ----------
    gl : str
        "auto" | "osmesa" | "egl" (see :mod:`lvs6d.render.gl_context`).
    near_m, far_m : float
        Clipping distances along the camera z, metres.
    """

    def __init__(self, *, gl: str = "auto", near_m: float = 0.05, far_m: float = 10.0):
        from lvs6d.render.gl_context import GLContext
        from lvs6d.render.gl_raster import IdDepthRasterizer
        self._context = GLContext(gl)
        self._raster = IdDepthRasterizer(self._context, near_m=near_m, far_m=far_m)
        self.near_m, self.far_m = float(near_m), float(far_m)
        self._table: tuple[object, object] | None = None   # (Table, its mesh)

    def _table_mesh(self, table):
        if self._table is None or self._table[0] is not table:
            self._table = (table, table_mesh(table))
        return self._table[1]

    def view(self, scene: Scene, assets: Mapping[int, ObjectAsset], T_world_from_cam: np.ndarray,
             intrinsics: Intrinsics) -> ViewGroundTruth:
        """Ground truth of ``scene`` seen from a camera.

        Parameters
        ----------
        scene : Scene
        assets : Mapping[int, ObjectAsset]
            obj_id -> asset, for every obj_id in ``scene.objects``.
        T_world_from_cam : (4, 4) float64
            Camera pose, OpenCV camera frame -> world, metres.
        intrinsics : Intrinsics
            OpenCV pixel centres; the image is ``width_px`` x ``height_px``.
        """
        W, H, K = intrinsics.width_px, intrinsics.height_px, intrinsics.K
        T_cam_from_world = np.linalg.inv(np.asarray(T_world_from_cam, dtype=np.float64))
        missing = sorted({o.obj_id for o in scene.objects} - set(assets))
        if missing:
            raise KeyError(f"no asset given for obj_id(s) {missing}")
        meshes = [assets[o.obj_id].mesh for o in scene.objects]
        poses = [T_cam_from_world @ o.T_world_from_obj for o in scene.objects]   # (4, 4) each
        N = len(meshes)

        # 1. Full frame: table + objects with flat ids -> depth and visible masks.
        items = [(self._table_mesh(scene.table), T_cam_from_world, TABLE_ID)]
        items += [(m, T, n + 1) for n, (m, T) in enumerate(zip(meshes, poses))]
        depth_m, ids = self._raster.draw(items, K, (0, 0, W, H))       # (H, W) f32 (0: none), i16

        visible = np.zeros((N, H, W), dtype=bool)
        amodal = np.zeros((N, H, W), dtype=bool)
        # Visible pixel count per object in one sweep (index 0 table, 1 nothing, n + 2 object n),
        # so that each object's masks are then handled within its rectangle only.
        counts = np.bincount((ids - TABLE_ID).ravel(), minlength=N + 2)
        infos = []
        for n, (mesh, T) in enumerate(zip(meshes, poses)):
            # 2. The object's silhouette alone, in its (possibly out-of-image) rectangle.
            X = np.asarray(mesh.vertices) @ T[:3, :3].T + T[:3, 3]       # (V, 3) camera frame
            rect = silhouette_rect(X, K, W, H, self.near_m)
            count_all, bbox_obj = 0, None
            region = (0, 0, 0, 0)                                          # x0, y0, x1, y1
            if rect is not None:
                x0, y0, w, h = rect
                _, sil_ids = self._raster.draw([(mesh, T, 1)], K, rect, with_depth=False)
                sil = sil_ids != 0                                         # (h, w) bool
                region = (max(x0, 0), max(y0, 0), min(x0 + w, W), min(y0 + h, H))
                rx0, ry0, rx1, ry1 = region
                if rx1 > rx0 and ry1 > ry0:
                    # The crop has its own projection, so float rounding can put an edge that
                    # runs through a pixel centre on the other side of it than the full frame
                    # did, either way. Inside the image the full frame decides: a pixel where
                    # it drew no surface at all (ids 0, depth 0) is not on this object either.
                    # (The other way round, below: visible pixels the crop missed are added.)
                    sil[ry0 - y0:ry1 - y0, rx0 - x0:rx1 - x0] &= ids[ry0:ry1, rx0:rx1] != 0
                    amodal[n, ry0:ry1, rx0:rx1] = sil[ry0 - y0:ry1 - y0, rx0 - x0:rx1 - x0]
                count_all = int(sil.sum())
                if count_all:
                    bbox_obj = _bbox(sil.any(axis=1), sil.any(axis=0), x0, y0)
            rx0, ry0, rx1, ry1 = region
            vis_r = ids[ry0:ry1, rx0:rx1] == n + 1
            count_visib = int(counts[n + 2])
            if int(vis_r.sum()) != count_visib:                            # not all in the rect
                rx0, ry0, rx1, ry1 = 0, 0, W, H
                vis_r = ids == n + 1
            visible[n, ry0:ry1, rx0:rx1] = vis_r
            am_r = amodal[n, ry0:ry1, rx0:rx1]                             # a view
            # Enforce visible <= amodal pixel-for-pixel: the full and the cropped pass could
            # only disagree through float rounding of an edge running through a pixel centre.
            extra = vis_r & ~am_r
            n_extra = int(extra.sum())
            if n_extra:
                am_r |= extra
                count_all += n_extra
                ex = _bbox(extra.any(axis=1), extra.any(axis=0), rx0, ry0)
                if bbox_obj is None:
                    bbox_obj = ex
                else:   # widen the box by the added pixels
                    lo_x, lo_y = min(bbox_obj[0], ex[0]), min(bbox_obj[1], ex[1])
                    hi_x = max(bbox_obj[0] + bbox_obj[2], ex[0] + ex[2])
                    hi_y = max(bbox_obj[1] + bbox_obj[3], ex[1] + ex[3])
                    bbox_obj = (lo_x, lo_y, hi_x - lo_x, hi_y - lo_y)
            bbox_visib = _bbox(vis_r.any(axis=1), vis_r.any(axis=0), rx0, ry0) if count_visib else None
            if not count_visib:
                bbox_obj = None          # BOP leaves bbox_obj at [-1, -1, -1, -1] too
            count_valid = int((depth_m[ry0:ry1, rx0:rx1][am_r] > 0).sum())
            infos.append(GtInfo(
                bbox_obj=bbox_obj or (-1, -1, -1, -1), bbox_visib=bbox_visib or (-1, -1, -1, -1),
                px_count_all=count_all, px_count_valid=count_valid, px_count_visib=count_visib,
                visib_fract=float(count_visib / count_all) if count_all > 0 else 0.0))
        return ViewGroundTruth(depth_m=depth_m, visible_masks=visible, amodal_masks=amodal,
                               gt_info=tuple(infos), obj_ids=tuple(o.obj_id for o in scene.objects))

    def frame(self, scene: Scene, frame_index: int,
              assets: Mapping[int, ObjectAsset]) -> FrameGroundTruth:
        """Ground truth of both views of ``scene.frames[frame_index]``."""
        frame, rig = scene.frames[frame_index], scene.rig
        return FrameGroundTruth(
            left=self.view(scene, assets, frame.T_world_from_cam(rig, "left"), rig.intrinsics),
            right=self.view(scene, assets, frame.T_world_from_cam(rig, "right"), rig.intrinsics))

    def close(self) -> None:
        self._raster.close()
        self._context.delete()

    def __enter__(self) -> "GroundTruthPass":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def build_groundtruth_pass(render_cfg, camera_cfg) -> GroundTruthPass:
    """A :class:`GroundTruthPass` from ``RenderConfig`` (gl) and ``CameraConfig`` (near, far)."""
    return GroundTruthPass(gl=render_cfg.gl, near_m=camera_cfg.near_m, far_m=camera_cfg.far_m)
