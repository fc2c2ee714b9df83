"""How hard a category is, measured from its geometry: five measures and one score in [0, 1].

Per instance (a mesh in metres, model frame), from ``n_samples`` points drawn uniformly by
area on its surface, R being the bounding-sphere radius about the AABB centre:

- ``concavity``      1 - V / V_hull. Cavities and gaps between parts (a bowl, a fork's tines).
- ``irregularity``   surface detail at the scale r = ``curvature_radius`` x R: the mean over the
                     samples of |H_r| R / (pi r^2), where H_r is the discrete mean-curvature
                     measure (Cohen-Steiner & Morvan) of the surface inside the ball of radius r
                     about the sample. A sphere scores 1 exactly (its cap in that ball has area
                     pi r^2 and H = 1 / R); creases, rims and small parts score more. The
                     measure is signed inside the ball, so bumps much smaller than r and scan
                     noise cancel, and both faces of a thin wall cancel (a cup is not "detailed").
- ``thinness``       1 - V / (4/3 pi R^3): how much of its bounding sphere the object leaves
                     empty: flat, elongated and spindly objects score near 1, a ball 0.
- ``part_diversity`` the interdecile range (90th - 10th percentile) of log(t / w) over the
                     samples, where t is the thickness along the inward normal (first hit of a
                     ray cast inwards) and w the width of the convex hull in that direction. A
                     convex solid has t / w near 1 everywhere (0, whatever its aspect ratio);
                     an object made of thick and thin parts (a teddy bear's ears, a clock's
                     hands) spreads it out.

Per category, with k >= 2 instances:

- ``spread``         the mean symmetric Chamfer distance (mean nearest-neighbour distance, both
                     ways, halved) over all pairs of instances, with every instance's samples
                     scaled per axis into [-1, 1]^3 (its AABB). The per-axis scaling takes out
                     aspect ratio (boxes of every proportion are one shape) and leaves
                     structural variety (round, square and alarm clocks). 0 for one instance.

The category's other measures are the means over its instances. Each measure is then
normalised across the categories scored together by rank, (rank - 1) / (n - 1) with ties
sharing their mean rank: the measures have different units and heavy tails, and ranks make
each count equally. The score is the weighted mean of the normalised measures (``WEIGHTS``:
equal, 0.2 each), min-max rescaled over the categories so the simplest is 0 and the most
complex 1 (all 0.5 when they are indistinguishable). Scores are therefore relative to the
set of categories scored together. ``docs/splits.md`` has the measured table.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from lvs6d.optional import optional_import
from lvs6d.shapes.sampling import sample_surface

INSTANCE_MEASURES = ("concavity", "irregularity", "thinness", "part_diversity")
MEASURES = INSTANCE_MEASURES + ("spread",)
# Equal weights: each measure captures a different way a shape is hard to reconstruct, and
# the procedural labels are separated without tuning them (docs/splits.md).
WEIGHTS: dict[str, float] = {m: 0.2 for m in MEASURES}

N_SAMPLES = 1024            # surface samples per instance; the measures vary < 2% beyond this
CURVATURE_RADIUS = 0.05     # ball radius of the curvature measure, fraction of R
RAY_OFFSET = 1e-4           # thickness rays start this far inside (fraction of R; > float32 eps)
MIN_RELATIVE_THICKNESS = 1e-3  # t / w is clipped here so that log stays finite


@dataclass(frozen=True)
class ShapeMeasures:
    """The measures of one instance.

    concavity, irregularity, thinness, part_diversity : float
        Dimensionless, see the module docstring.
    cube_points : (N, 3) float32
        Surface samples scaled per axis into [-1, 1]^3 (AABB), for the category's spread.
    """

    concavity: float
    irregularity: float
    thinness: float
    part_diversity: float
    cube_points: np.ndarray = field(repr=False)

    def as_dict(self) -> dict[str, float]:
        return {m: float(getattr(self, m)) for m in INSTANCE_MEASURES}


@dataclass(frozen=True)
class CategoryComplexity:
    """The complexity of one category.

    measures : dict[str, float]
        Raw values of ``MEASURES`` (instance measures averaged over the instances).
    normalised : dict[str, float]
        Rank-normalised values in [0, 1] across the categories scored together.
    score : float
        Weighted mean of ``normalised``, min-max rescaled over the categories, in [0, 1].
    """

    category: str
    n_instances: int
    measures: dict[str, float]
    normalised: dict[str, float]
    score: float


def _curvature_in_balls(vertices: np.ndarray, edges: np.ndarray, signed_weight: np.ndarray,
                        centres: np.ndarray, radius: float) -> np.ndarray:
    """Sum of signed edge curvature (0.5 x length x dihedral angle) inside balls about centres.

    vertices (V, 3) float64 m; edges (E, 2) int; signed_weight (E,) float64, 0.5 x angle
    (rad), positive on convex edges; centres (N, 3) float64 m; radius m. Returns (N,) float64,
    metres. Each edge is cut into pieces of at most radius / 4 and a piece counts when its
    midpoint is inside the ball (the clipped length, to within that resolution).
    """
    from scipy.spatial import cKDTree

    if len(edges) == 0:
        return np.zeros(len(centres))
    a, b = vertices[edges[:, 0]], vertices[edges[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    n_piece = np.maximum(1, np.ceil(length / (0.25 * radius)).astype(np.int64))
    owner = np.repeat(np.arange(len(edges)), n_piece)                       # (S,)
    first = np.cumsum(n_piece) - n_piece
    frac = (np.arange(len(owner)) - first[owner] + 0.5) / n_piece[owner]     # (S,) in (0, 1)
    mids = a[owner] + (b - a)[owner] * frac[:, None]                         # (S, 3) m
    piece_weight = (signed_weight * length / n_piece)[owner]                 # (S,) m
    pairs = cKDTree(centres).sparse_distance_matrix(cKDTree(mids), radius, output_type="coo_matrix")
    return np.bincount(pairs.row, weights=piece_weight[pairs.col], minlength=len(centres))


def _inward_thickness(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray,
                      normals: np.ndarray, offset: float) -> np.ndarray:
    """(N,) float64 m: distance from each point along -normal to the next surface (inf: none)."""
    o3d = optional_import("open3d", purpose="complexity scores (ray casting)", package="Open3D",
                          pip="open3d-cpu==0.20.0")
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)),
                        o3d.core.Tensor(faces.astype(np.uint32)))
    origins = points - offset * normals
    rays = np.concatenate([origins, -normals], axis=1).astype(np.float32)    # (N, 6)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
    return t + offset


def measure_shape(mesh, rng: np.random.Generator, *, n_samples: int = N_SAMPLES,
                  curvature_radius: float = CURVATURE_RADIUS) -> ShapeMeasures:
    """The four instance measures of one mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Metres (any unit works: every measure is scale-free), closed and outward-oriented
        (an open scan gets approximate volumes). Re-centred on its AABB centre here.
    rng : numpy.random.Generator
        Draws the surface samples.
    n_samples : int
        Surface samples (>= 16).
    curvature_radius : float
        Ball radius of ``irregularity``, fraction of the bounding-sphere radius.

    Returns
    -------
    ShapeMeasures
    """
    import trimesh
    from scipy.spatial import ConvexHull


    if n_samples < 16:
        raise ValueError(f"n_samples must be >= 16, got {n_samples}")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    v = v - 0.5 * (v.min(0) + v.max(0))                                      # model frame: AABB centre
    # Merge vertices split at seams so that face adjacency (the curvature) sees every edge.
    m = trimesh.Trimesh(v, np.asarray(mesh.faces), process=True, validate=False)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    radius = float(np.linalg.norm(v, axis=1).max())
    if not radius > 0:
        raise ValueError("cannot measure a mesh of zero size")
    try:
        hull = ConvexHull(v)
    except Exception as e:  # scipy's QhullError: flat or degenerate vertex sets
        raise ValueError(f"cannot measure a flat or degenerate mesh ({type(e).__name__})") from None
    volume = abs(float(m.volume))
    concavity = 1.0 - min(volume / hull.volume, 1.0)
    thinness = 1.0 - min(volume / (4.0 / 3.0 * np.pi * radius ** 3), 1.0)

    s = sample_surface(v, f, n_samples, rng)                                  # points (N, 3) m
    r = curvature_radius * radius
    signed = 0.5 * m.face_adjacency_angles * np.where(m.face_adjacency_convex, 1.0, -1.0)
    bent = m.face_adjacency_angles > 1e-6                                     # flat edges add 0
    h = _curvature_in_balls(v, m.face_adjacency_edges[bent], signed[bent], s.points, r)
    irregularity = float(np.mean(np.abs(h)) * radius / (np.pi * r * r))

    t = _inward_thickness(v, f, s.points, s.normals, RAY_OFFSET * radius)     # (N,) m
    hv = v[hull.vertices]                                                     # (H, 3) m
    width = np.concatenate([np.ptp(n @ hv.T, axis=1)                          # hull width along n
                            for n in np.array_split(s.normals, max(1, len(hv) * len(s.normals) // 2**22))])
    rel = np.where(np.isfinite(t), t / np.maximum(width, 1e-12), 1.0)         # miss: as convex
    log_rel = np.log(np.clip(rel, MIN_RELATIVE_THICKNESS, 1.0))
    p10, p90 = np.percentile(log_rel, [10, 90])

    half = 0.5 * np.maximum(v.max(0) - v.min(0), 1e-12 * radius)
    cube = (s.points / half).astype(np.float32)
    return ShapeMeasures(concavity=float(concavity), irregularity=irregularity,
                         thinness=float(thinness), part_diversity=float(p90 - p10), cube_points=cube)


def category_spread(point_sets: Sequence[np.ndarray]) -> float:
    """Mean symmetric Chamfer distance over all pairs of instances (0 for fewer than two).

    point_sets : sequence of (N_i, 3) float, the instances' ``cube_points`` ([-1, 1]^3).
    """
    from scipy.spatial import cKDTree

    trees = [cKDTree(p) for p in point_sets]
    d = [0.5 * (trees[j].query(point_sets[i])[0].mean() + trees[i].query(point_sets[j])[0].mean())
         for i in range(len(trees)) for j in range(i + 1, len(trees))]
    return float(np.mean(d)) if d else 0.0


def rank_normalise(values: Sequence[float]) -> np.ndarray:
    """(n,) float64 in [0, 1]: (rank - 1) / (n - 1), ties at their mean rank; 0.5 when n == 1."""
    from scipy.stats import rankdata

    x = np.asarray(values, dtype=np.float64)
    if len(x) <= 1:
        return np.full(len(x), 0.5)
    return (rankdata(x, method="average") - 1.0) / (len(x) - 1.0)


def score_categories(per_category: Mapping[str, Sequence[ShapeMeasures]], *,
                     weights: Mapping[str, float] = WEIGHTS) -> dict[str, CategoryComplexity]:
    """Combine the instance measures into one score per category.

    Parameters
    ----------
    per_category : mapping str -> sequence of ShapeMeasures
        Every category with at least one measured instance.
    weights : mapping str -> float
        Weight of each of ``MEASURES`` (>= 0, not all 0; missing ones count 0).

    Returns
    -------
    dict str -> CategoryComplexity
        In sorted category order.
    """
    unknown = set(weights) - set(MEASURES)
    if unknown:
        raise ValueError(f"unknown measures in weights: {sorted(unknown)}; known: {MEASURES}")
    w = np.array([float(weights.get(m, 0.0)) for m in MEASURES])
    if (w < 0).any() or not w.sum() > 0:
        raise ValueError(f"weights must be >= 0 and not all 0, got {dict(weights)}")
    cats = sorted(per_category)
    empty = [c for c in cats if not per_category[c]]
    if empty:
        raise ValueError(f"categories without measured instances: {empty}")
    raw = {c: {m: float(np.mean([getattr(s, m) for s in per_category[c]])) for m in INSTANCE_MEASURES}
           for c in cats}
    for c in cats:
        raw[c]["spread"] = category_spread([s.cube_points for s in per_category[c]])
    norm = np.stack([rank_normalise([raw[c][m] for c in cats]) for m in MEASURES], axis=1)  # (C, M)
    combined = norm @ w / w.sum()                                                            # (C,)
    lo, hi = (combined.min(), combined.max()) if len(cats) else (0.0, 0.0)
    score = (combined - lo) / (hi - lo) if hi - lo > 1e-12 else np.full(len(cats), 0.5)
    return {c: CategoryComplexity(category=c, n_instances=len(per_category[c]), measures=raw[c],
                                  normalised={m: float(x) for m, x in zip(MEASURES, norm[i])},
                                  score=float(score[i]))
            for i, c in enumerate(cats)}


def measure_rng(seed: int, name: str) -> np.random.Generator:
    """The generator of one instance's samples, from (seed, a stable name) only (crc32)."""
    return np.random.default_rng([int(seed), zlib.crc32(str(name).encode("utf-8"))])


def score_catalogue(catalogue, *, seed: int, n_samples: int = N_SAMPLES,
                    weights: Mapping[str, float] = WEIGHTS) -> dict[str, CategoryComplexity]:
    """Factory: the complexity of every category of a :class:`~lvs6d.catalogue.base.Catalogue`.

    Instance samples come from ``measure_rng(seed, str(key))``, so scores do not depend on
    the order in which instances are measured.
    """
    per: dict[str, list[ShapeMeasures]] = {}
    for key in catalogue.keys():
        mesh = catalogue.load(key).mesh
        per.setdefault(key.category, []).append(
            measure_shape(mesh, measure_rng(seed, str(key)), n_samples=n_samples))
    return score_categories(per, weights=weights)
