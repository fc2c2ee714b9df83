"""Shape completion: each detection's mesh from the pair's own points of it, by a completing VAE.

The detector places an object (centre, bounding-sphere radius) but its shape latent is a guess
from image features. The pair's block matching has measured the object's visible side. A shape
VAE whose encoder was trained on simulated single views (``vae.partial_fraction``,
:mod:`lvs6d.shapes.partial`) turns those points into the whole shape:

1. the object's points: the left view's block-matched pixels within ``window_radii`` x its radius
   of its centre, each pixel going to the detection it is nearest to in radii, the ones within
   ``min_height_m`` of the support plane (the table) left out;
2. expressed in the *completion frame*, the detection's sphere enlarged by the VAE's
   ``partial_margin`` (so that an object a little off its detected sphere still fits the unit
   ball), encoded (the posterior mean), decoded on a grid and meshed (marching cubes at the
   VAE's iso-level, :func:`~lvs6d.model.infer.mesh.extract_meshes`), its largest connected part
   kept (strays mesh as islands);
3. the object's new centre and radius are the mesh's (the centre of its bounding box, the
   farthest vertex from it: the dataset's sphere convention); ``passes`` > 1 repeats 1-2 in the
   frame of the previous pass's sphere.

A segmented object (:mod:`lvs6d.model.infer.segments`: its mesh is already its own points'),
an object with fewer than ``min_points`` points, one whose completed mesh is empty, or whose
completion disagrees with its detection beyond ``max_radius_change`` / ``max_shift_radii``
(points of something else: a neighbour, the table), keeps what it had. The support plane is the
box fit's (:func:`~lvs6d.model.infer.boxfit.frame_support_plane`, same parameters and seed, so
the same plane).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from lvs6d.model.infer.boxfit import BoxFitParams, frame_support_plane, points_near
from lvs6d.model.infer.detections import agrees_with_detection
from lvs6d.model.infer.mesh import extract_meshes
from lvs6d.model.io.checkpoint import load_vae
from lvs6d.shapes.normalise import sphere_frame


@dataclass(frozen=True)
class CompletionParams:
    """How :func:`complete_objects` gathers points and completes (lengths in metres)."""

    min_points: int = 50
    """Block-matched points an object needs (fewer: it keeps the detector's mesh)."""
    window_radii: float = 1.1
    """Points within this many radii of the detected centre are the object's candidates."""
    max_points: int = 4096
    """At most this many points are encoded per object (a seeded subsample)."""
    passes: int = 1
    """Completions per object, each in the frame of the previous one's sphere (2 measured the same
    on 120 development pairs, at twice the time: docs/model.md)."""
    max_radius_change: float = 1.25
    """A completion whose radius is more than this factor off the detection's (either way) is
    not taken."""
    max_shift_radii: float = 1.0
    """Nor one whose centre moved more than this many of the detection's radii."""
    seed: int = 0
    """Seed of the subsample."""


class ShapeCompleter:
    """A completing shape VAE and what its checkpoint says about meshing.

    ``vae``: a shape VAE trained with ``vae.partial_fraction`` > 0; ``cfg``: its checkpoint's
    :class:`~lvs6d.model.config.ModelConfig` (``vae.partial_margin``, ``mesh_resolution``,
    ``mesh_iso_logit``); ``device``: where the VAE runs.
    """

    def __init__(self, vae, cfg, device: str = "cpu") -> None:
        if cfg.vae.partial_fraction <= 0:
            raise ValueError("this shape VAE was not trained on partial views (vae.partial_fraction is 0): "
                             "it cannot complete a pair's points")
        self.vae = vae.eval()
        self.cfg = cfg
        self.margin = float(cfg.vae.partial_margin)
        self.device = device

    @torch.no_grad()
    def meshes(self, points_frame: list[np.ndarray]) -> list:
        """Meshes (vertices in the completion frame) of each (N_i, 3) point set, one batch."""
        latents = torch.stack([self.vae.encode(torch.as_tensor(p, dtype=torch.float32, device=self.device)[None])[0][0]
                               for p in points_frame])
        return extract_meshes(self.vae, latents, int(self.cfg.mesh_resolution), float(self.cfg.mesh_iso_logit))


def object_points(depth_m: np.ndarray, K: np.ndarray, centres_m: np.ndarray, radii_m: np.ndarray,
                  params: CompletionParams, plane=None, min_height_m: float = 0.0) -> list[np.ndarray]:
    """Each object's block-matched points (N_i, 3), camera frame, metres: within
    ``window_radii`` of its sphere, nearer to it (in radii) than to any other's, and more than
    ``min_height_m`` above ``plane`` when a plane is given."""
    out = []
    c_all, r_all = np.asarray(centres_m, float), np.asarray(radii_m, float)
    for i, (c, r) in enumerate(zip(c_all, r_all)):
        pts = points_near(depth_m, K, c, params.window_radii * float(r))
        d = np.linalg.norm(pts - c, axis=1) / r
        pts = pts[d < params.window_radii]
        if len(pts) and len(c_all) > 1:
            # squared distances to every centre in squared radii, (N, M), by one product: an
            # (N, M, 3) difference array is the stage's largest cost on a 1920 x 1200 pair
            sq = (np.einsum("ij,ij->i", pts, pts)[:, None] - 2.0 * pts @ c_all.T
                  + np.einsum("ij,ij->i", c_all, c_all)[None]) / (r_all * r_all)[None]
            pts = pts[np.argmin(sq, axis=1) == i]
        if plane is not None and len(pts):
            pts = pts[plane.height_m(pts) > min_height_m]
        out.append(pts)
    return out


def largest_part(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The connected part of a mesh with the most faces (vertices (V, 3), faces (F, 3) -> the same,
    reindexed): a completion's strays (a neighbour's or the table's points) mesh as islands."""
    n = len(vertices)
    if len(faces) == 0:
        return vertices, faces
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    n_parts, label = connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)),
                                          directed=False)
    if n_parts == 1:
        return vertices, faces
    part = label[faces[:, 0]]
    keep = faces[part == np.bincount(part).argmax()]
    used = np.unique(keep)
    remap = np.full(n, -1, np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[keep]


def complete_objects(objects: list, depth_m: np.ndarray, K: np.ndarray, completer: ShapeCompleter,
                     params: CompletionParams = CompletionParams(),
                     plane_params: BoxFitParams = BoxFitParams()) -> list:
    """``objects`` (:class:`~lvs6d.model.infer.detections.PredictedObject`, left camera frame) with
    completed meshes, centres and radii where the pair has their points; see the module docstring."""
    if not objects:
        return []
    depth = np.asarray(depth_m, np.float64)
    K = np.asarray(K, float)
    centres = np.stack([np.asarray(o.center_m, float) for o in objects])
    radii = np.array([float(o.scale_m) for o in objects])
    plane = frame_support_plane(depth, K, centres, radii, plane_params)
    out = list(objects)
    det_c, det_r = centres.copy(), radii.copy()
    sub = np.random.default_rng(params.seed)
    for _ in range(max(1, params.passes)):
        pts = object_points(depth, K, centres, radii, params, plane, plane_params.min_height_m)
        todo = [i for i, p in enumerate(pts) if len(p) >= params.min_points and not out[i].segmented]
        if not todo:
            break
        frames = []
        for i in todo:
            p = pts[i]
            if len(p) > params.max_points:
                p = p[sub.choice(len(p), params.max_points, replace=False)]
            frames.append((p - centres[i]) / (completer.margin * radii[i]))
        for i, m in zip(todo, completer.meshes(frames)):
            if m.empty:
                continue
            verts, faces = largest_part(centres[i] + completer.margin * radii[i] * m.vertices, m.faces)
            frame = sphere_frame(verts, faces)          # the dataset's convention
            c, r = np.array(frame.centre_m), frame.radius_m
            if not agrees_with_detection(c, r, det_c[i], det_r[i], params.max_radius_change, params.max_shift_radii):
                continue
            out[i] = replace(out[i], center_m=c, scale_m=r, vertices_m=verts, faces=faces,
                             R_cam_from_box=None, size_m=None, completed=True)
            centres[i], radii[i] = c, r
    return out


def build_completer(checkpoint, device: str = "cpu") -> ShapeCompleter:
    """Factory: the :class:`ShapeCompleter` of a ``lvs6d train-vae`` checkpoint trained on partial
    views (ValueError naming the file otherwise)."""
    vae, cfg, _ = load_vae(checkpoint)
    try:
        return ShapeCompleter(vae.to(device), cfg, device)
    except ValueError as e:
        raise ValueError(f"{checkpoint}: {e}") from None
