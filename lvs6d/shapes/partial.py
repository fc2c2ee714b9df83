"""Simulated single views of a shape: what a stereo pair's points of one object look like.

A pair's block-matched points of an object cover only its side facing the camera, carry depth
noise along the viewing rays and a few stray points, and sit in a frame that is the detector's
sphere (its centre and radius off by the detector's error). The shape VAE's encoder learns to
complete such points (``vae.partial_fraction``) when its training items are drawn this way:

- :func:`visible_points`: the surface points a camera sees from a direction within
  ``max_view_deg`` of +z (the camera frame's optical axis), at ``5 .. 25`` radii: facing it and
  not hidden, by hidden point removal (Katz, Tal and Basri, SIGGRAPH 2007: the points on the
  convex hull of their spherical flip about the camera), then moved along their rays by Gaussian
  depth noise and joined by the strays a pair's matching gives: copies of the silhouette spilt
  outward across the rays (edge fattening), what is left of the table under the object after its
  plane is cut away, and a few points anywhere;
- :func:`completion_frame`: the frame the points are then expressed in, a sphere whose centre is
  off by a Gaussian error and whose radius is off by a factor, enlarged by a margin so that the
  whole object stays inside its unit ball;
- :func:`completion_queries`: query points uniform in that frame's ball with their occupancy (the
  stored labels inside the object's own ball, empty outside it).

All in the spherical voxel space (units of the object's bounding-sphere radius); every sampler
takes an explicit ``np.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError


@dataclass(frozen=True)
class PartialViewParams:
    """How a single view is simulated (units: the object's sphere radius)."""

    max_view_deg: float = 35.0
    """Largest angle between the viewing direction and +z."""
    distance: tuple[float, float] = (5.0, 25.0)
    """Camera distance from the centre, uniform in this range."""
    hpr_exponent: float = 2.5
    """Hidden point removal's flip radius: 10^exponent x the farthest point's distance."""
    depth_sigma: tuple[float, float] = (0.005, 0.04)
    """Per view, the standard deviation of the depth noise along the rays, uniform in this range."""
    lateral_sigma: float = 0.005
    """Standard deviation of the isotropic noise on top."""
    outlier_fraction: float = 0.05
    """Largest share of points replaced by strays uniform in the ball of radius 1.2."""
    table_fraction: float = 0.2
    """Largest share (of the visible count) of support-plane points added, in half the views: what
    is left of a table after its plane is cut away (the plane's own error lifts some of it)."""
    table_height: float = 0.15
    """Those points lie up to this far above the plane that touches the object from below."""
    halo_fraction: float = 0.15
    """Largest share of points copied from the silhouette outward across the rays: block
    matching's edge fattening, the object's depth spilt onto the pixels beside it."""
    halo_width: float = 0.15
    """How far across the ray such a copy moves, at most."""
    centre_sigma: float = 0.08
    """Standard deviation per axis of the frame's centre error."""
    max_centre_error: float = 0.25
    """Longest centre error (longer draws are shortened to it)."""
    radius_factor: tuple[float, float] = (0.85, 1.2)
    """The estimated radius over the true one, log-uniform in this range."""


@dataclass(frozen=True)
class PartialViews:
    """Which training items are single views, and of what kind: ``fraction`` of them (0: none),
    in a completion frame of ``margin`` radii, simulated with ``view``."""

    fraction: float = 0.0
    margin: float = 1.3
    view: PartialViewParams = PartialViewParams()

    def __post_init__(self) -> None:
        if not 0.0 <= self.fraction <= 1.0 or self.margin < 1.0:
            raise ValueError(f"partial views: fraction must be in [0, 1] and margin >= 1, got {self.fraction}, "
                             f"{self.margin}")


def _view(rng: np.random.Generator, p: PartialViewParams) -> np.ndarray:
    """(3,) camera centre: a direction within ``max_view_deg`` of -z, at a sampled distance."""
    cos_max = np.cos(np.radians(p.max_view_deg))
    cz = rng.uniform(cos_max, 1.0)
    phi = rng.uniform(0.0, 2.0 * np.pi)
    sz = np.sqrt(max(0.0, 1.0 - cz * cz))
    forward = np.array([sz * np.cos(phi), sz * np.sin(phi), cz])
    return -forward * rng.uniform(*p.distance)


def visible_points(points: np.ndarray, normals: np.ndarray, rng: np.random.Generator,
                   params: PartialViewParams = PartialViewParams()) -> np.ndarray:
    """The noisy points of one simulated view.

    Parameters
    ----------
    points : (N, 3) float
        Surface points, spherical voxel space, in the pose the camera sees them in.
    normals : (N, 3) float
        Their outward unit normals.
    rng : numpy.random.Generator
    params : PartialViewParams

    Returns
    -------
    (M, 3) float64
        The visible points with noise and outliers, M >= 1 (the nearest point when the view
        sees nothing else).
    """
    pts = np.asarray(points, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    cam = _view(rng, params)
    rel = pts - cam                                                        # (N, 3)
    dist = np.linalg.norm(rel, axis=1)
    facing = np.einsum("ij,ij->i", nrm, rel) < 0.0
    # Hidden point removal: flip about a sphere round the camera; the visible points are the
    # hull vertices of the flipped set together with the camera itself (the origin here).
    radius = dist.max() * 10.0 ** params.hpr_exponent
    flipped = rel + 2.0 * (radius - dist)[:, None] * rel / dist[:, None]
    try:
        hull = ConvexHull(np.vstack([flipped, np.zeros((1, 3))]))
        on_hull = np.zeros(len(pts) + 1, dtype=bool)
        on_hull[hull.vertices] = True
        seen = on_hull[:-1] & facing
    except QhullError:
        seen = facing
    if not seen.any():
        seen[np.argmin(dist)] = True
    vis, rays = pts[seen], rel[seen] / dist[seen, None]
    sigma = rng.uniform(*params.depth_sigma)
    vis = vis + rays * rng.normal(0.0, sigma, (len(vis), 1)) + rng.normal(0.0, params.lateral_sigma, vis.shape)
    vis = np.vstack([vis, _halo(pts[seen], nrm[seen], rays, rng, params), _table(pts, cam, len(vis), rng, params)])
    n_out = int(rng.uniform(0.0, params.outlier_fraction) * len(vis))
    if n_out:
        d = rng.normal(size=(n_out, 3))
        d *= (1.2 * rng.uniform(0.0, 1.0, (n_out, 1)) ** (1.0 / 3.0)) / np.linalg.norm(d, axis=1, keepdims=True)
        vis[rng.choice(len(vis), n_out, replace=False)] = d
    return vis


def _halo(points: np.ndarray, normals: np.ndarray, rays: np.ndarray, rng: np.random.Generator,
          params: PartialViewParams) -> np.ndarray:
    """(H, 3) copies of silhouette points (normal nearly across the ray) moved outward across the ray."""
    grazing = np.abs(np.einsum("ij,ij->i", normals, rays)) < 0.3
    n = int(rng.uniform(0.0, params.halo_fraction) * len(points))
    if n == 0 or not grazing.any():
        return np.zeros((0, 3))
    idx = rng.choice(np.flatnonzero(grazing), n)
    out = normals[idx] - np.einsum("ij,ij->i", normals[idx], rays[idx])[:, None] * rays[idx]   # across the ray
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)
    return points[idx] + out * rng.uniform(0.0, params.halo_width, (n, 1))


def _table(points: np.ndarray, cam: np.ndarray, n_visible: int, rng: np.random.Generator,
           params: PartialViewParams) -> np.ndarray:
    """(T, 3) points of a support plane under the object, seen from the camera's side, in half the views."""
    n = int(rng.uniform(0.0, params.table_fraction) * n_visible) if rng.random() < 0.5 else 0
    if n == 0:
        return np.zeros((0, 3))
    up = -cam / np.linalg.norm(cam)                       # from the object towards the camera
    d = rng.normal(size=3)
    d -= (d @ up) * up
    d /= max(np.linalg.norm(d), 1e-9)
    tilt = np.radians(rng.uniform(10.0, 70.0))            # 90 degrees less the camera's elevation
    normal = np.cos(tilt) * up + np.sin(tilt) * d         # the plane's normal, on the camera's side
    base = float((points @ normal).min())
    e1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    rad = 1.1 * np.sqrt(rng.uniform(0.0, 1.0, n))
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    h = base + rng.uniform(0.0, params.table_height, n)
    out = (rad * np.cos(ang))[:, None] * e1 + (rad * np.sin(ang))[:, None] * e2 + h[:, None] * normal
    return out[np.linalg.norm(out, axis=1) < 1.1]         # what a window of 1.1 radii keeps


def completion_frame(rng: np.random.Generator, margin: float,
                     params: PartialViewParams = PartialViewParams()) -> tuple[np.ndarray, float]:
    """A detector-like frame: ``(centre (3,), radius)`` in the object's sphere units, the
    centre off by ``centre_sigma`` per axis (at most ``max_centre_error``), the radius the true
    one times a log-uniform factor, times ``margin``. A point maps as ``(p - centre) / radius``."""
    t = rng.normal(0.0, params.centre_sigma, 3)
    n = float(np.linalg.norm(t))
    if n > params.max_centre_error:
        t *= params.max_centre_error / n
    lo, hi = params.radius_factor
    factor = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    return t, float(margin) * factor


def completion_queries(uniform_points: np.ndarray, uniform_occupancy: np.ndarray, n: int,
                       centre: np.ndarray, radius: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` query points uniform in the completion frame's unit ball, and their occupancy.

    A draw that falls inside the object's own ball (where only stored points have labels) is
    replaced by one of ``uniform_points`` (the stored uniform queries, uniform in that ball, so
    the result stays uniform); one outside it is empty.

    Parameters
    ----------
    uniform_points : (U, 3) float
        Stored uniform query points, object's sphere units (in the item's pose).
    uniform_occupancy : (U,) {0, 1}
    n : int
    centre, radius
        The frame of :func:`completion_frame`.
    rng : numpy.random.Generator

    Returns
    -------
    points (n, 3) float64 in the completion frame, occupancy (n,) float32
    """
    d = rng.normal(size=(n, 3))
    q = d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0.0, 1.0, (n, 1)) ** (1.0 / 3.0)
    occ = np.zeros(n, dtype=np.float32)
    inside = np.linalg.norm(q * radius + centre, axis=1) < 1.0
    k = int(inside.sum())
    if k:
        pick = rng.integers(0, len(uniform_points), k)
        q[inside] = (np.asarray(uniform_points, dtype=np.float64)[pick] - centre) / radius
        occ[inside] = np.asarray(uniform_occupancy)[pick]
    return q, occ
