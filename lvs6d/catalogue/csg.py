"""Constructive solid geometry building blocks on manifold3d.

Every solid here is a :class:`manifold3d.Manifold`, so unions, differences and
intersections of them stay watertight, oriented 2-manifolds. Appearance travels with the
geometry as three vertex property channels (sRGB, 0..1) that :func:`paint` sets on a part
before it is combined; manifold3d interpolates properties through booleans, so each part keeps
its colour and the faces a cutter leaves behind take the cutter's colour. :func:`to_trimesh`
turns the result into a :class:`trimesh.Trimesh` with (V, 4) uint8 vertex colours.

Units are metres throughout; 2D profiles for :func:`lathe` are (r, z) pairs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import manifold3d
import numpy as np
import trimesh

Solid = manifold3d.Manifold
Shape2D = manifold3d.CrossSection
# sRGB 0..1 as a constant or a function of (N, 3) float64 points (metres) -> (N, 3) sRGB
ColourLike = tuple[float, float, float] | Callable[[np.ndarray], np.ndarray]

NUM_COLOUR_CHANNELS = 3
DEFAULT_RGB = (0.6, 0.6, 0.6)


# ---------------------------------------------------------------- primitives


def sphere(radius_m: float, *, segments: int = 24) -> Solid:
    """Geodesic sphere about the origin; ``segments`` round up to a multiple of 4."""
    return Solid.sphere(float(radius_m), int(segments))


def ellipsoid(radii_m: Sequence[float], *, segments: int = 32) -> Solid:
    """Axis-aligned ellipsoid about the origin; radii_m : (3,) float, metres."""
    return Solid.sphere(1.0, int(segments)).scale(tuple(float(r) for r in radii_m))


def cylinder(height_m: float, radius_m: float, *, radius_top_m: float | None = None,
             segments: int = 32) -> Solid:
    """Cylinder (or cone frustum) along +z from z=0 to ``height_m``."""
    top = float(radius_m if radius_top_m is None else radius_top_m)
    return Solid.cylinder(float(height_m), float(radius_m), top, int(segments))


def box(size_m: Sequence[float]) -> Solid:
    """Axis-aligned box centred at the origin; size_m : (3,) float, metres."""
    return Solid.cube(tuple(float(s) for s in size_m), True)


def rounded_box(size_m: Sequence[float], radius_m: float, *, segments: int = 12) -> Solid:
    """Box centred at the origin with all edges rounded by ``radius_m``.

    Built as the hull of eight corner spheres, so it is convex and watertight. ``radius_m``
    is clipped to just under half the smallest side.
    """
    size = np.asarray(size_m, dtype=np.float64)
    r = float(min(radius_m, 0.499 * size.min()))
    half = size / 2.0 - r
    ball = np.asarray(Solid.sphere(r, int(segments)).to_mesh64().vert_properties)[:, :3]
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    pts = (corners[:, None, :] * half[None, None, :] + ball[None, :, :]).reshape(-1, 3)
    return Solid.hull_points(pts)


def hull(points_m: np.ndarray) -> Solid:
    """Convex hull of points_m : (N, 3) float, metres (empty if all coplanar)."""
    return Solid.hull_points(np.ascontiguousarray(points_m, dtype=np.float64))


def capsule(p0_m: Sequence[float], p1_m: Sequence[float], radius0_m: float,
            radius1_m: float | None = None, *, segments: int = 16) -> Solid:
    """Hull of a sphere at ``p0_m`` and one at ``p1_m`` (a cone-capsule if radii differ)."""
    r1 = radius0_m if radius1_m is None else radius1_m
    a = np.asarray(Solid.sphere(float(radius0_m), int(segments)).to_mesh64().vert_properties)
    b = np.asarray(Solid.sphere(float(r1), int(segments)).to_mesh64().vert_properties)
    pts = np.vstack([a[:, :3] + np.asarray(p0_m), b[:, :3] + np.asarray(p1_m)])
    return Solid.hull_points(pts)


def tube(points_m: np.ndarray, radii_m: float | np.ndarray, *, segments: int = 16) -> Solid:
    """Sweep of a sphere along a 3D polyline: the union of hulls of consecutive spheres.

    points_m : (N, 3) float, metres, N >= 2
    radii_m : float or (N,) float, metres, radius at each polyline point
    """
    pts = np.asarray(points_m, dtype=np.float64)
    radii = np.broadcast_to(np.asarray(radii_m, dtype=np.float64), (len(pts),))
    parts = [capsule(pts[i], pts[i + 1], radii[i], radii[i + 1], segments=segments)
             for i in range(len(pts) - 1)]
    return union(parts)


def loft(rings_m: np.ndarray) -> Solid:
    """Union of convex hulls of consecutive cross-section rings.

    rings_m : (K, M, 3) float, metres; each ring should be convex and roughly planar. Good
    for thick blades, leaves and fruit bodies whose sections change along a path.
    """
    rings = np.asarray(rings_m, dtype=np.float64)
    return union([hull(np.vstack([rings[i], rings[i + 1]])) for i in range(len(rings) - 1)])


# ---------------------------------------------------------------- 2D -> 3D


def polygon(points_xy: np.ndarray) -> Shape2D:
    """Cross-section from one simple polygon, points_xy : (N, 2) float, metres (any winding)."""
    pts = np.ascontiguousarray(points_xy, dtype=np.float64)
    # the Positive fill rule drops clockwise loops; orient counter-clockwise first
    area2 = np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    if area2 < 0:
        pts = np.ascontiguousarray(pts[::-1])
    return Shape2D([pts])


def circle2d(radius_m: float, *, segments: int = 32) -> Shape2D:
    """Circle about the 2D origin."""
    return Shape2D.circle(float(radius_m), int(segments))


def round_corners(shape: Shape2D, radius_m: float, *, segments: int = 16) -> Shape2D:
    """Round convex then concave corners of a 2D shape by ``radius_m`` (open then close)."""
    r = float(radius_m)
    rnd = manifold3d.JoinType.Round
    opened = shape.offset(-r, rnd, 2.0, segments).offset(r, rnd, 2.0, segments)
    return opened.offset(r, rnd, 2.0, segments).offset(-r, rnd, 2.0, segments)


def lathe(profile: Shape2D | np.ndarray, *, segments: int = 48) -> Solid:
    """Revolve a 2D (r, z) region about the z axis.

    profile : CrossSection or (N, 2) float polygon, metres, x = radius, y = height. Only the
    part at r > 0 is used, so the region may straddle the axis.
    """
    cs = profile if isinstance(profile, Shape2D) else polygon(profile)
    return Solid.revolve(cs, int(segments))


def extrude(profile: Shape2D | np.ndarray, height_m: float, *, z0_m: float = 0.0,
            n_divisions: int = 0, scale_top: tuple[float, float] = (1.0, 1.0)) -> Solid:
    """Extrude a 2D (x, y) region along +z from ``z0_m`` by ``height_m``."""
    cs = profile if isinstance(profile, Shape2D) else polygon(profile)
    solid = Solid.extrude(cs, float(height_m), int(n_divisions), 0.0, scale_top)
    return solid.translate((0.0, 0.0, float(z0_m)))


def smooth_curve(control_xy: np.ndarray, n: int) -> np.ndarray:
    """Catmull-Rom spline through control points, (K, D) -> (n, D), ends included."""
    c = np.asarray(control_xy, dtype=np.float64)
    padded = np.vstack([2 * c[0] - c[1], c, 2 * c[-1] - c[-2]])
    t = np.linspace(0.0, len(c) - 1, n)
    seg = np.minimum(t.astype(int), len(c) - 2)
    u = (t - seg)[:, None]
    p0, p1, p2, p3 = (padded[seg + k] for k in range(4))
    return 0.5 * (2 * p1 + (-p0 + p2) * u + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u**2
                  + (-p0 + 3 * p1 - 3 * p2 + p3) * u**3)


# ---------------------------------------------------------------- booleans, deformation


def union(parts: Sequence[Solid]) -> Solid:
    """Boolean union of all parts."""
    return Solid.batch_boolean(list(parts), manifold3d.OpType.Add)


def difference(base: Solid, cutters: Sequence[Solid]) -> Solid:
    """``base`` minus every cutter."""
    if not cutters:
        return base
    return Solid.batch_boolean([base, *cutters], manifold3d.OpType.Subtract)


def intersection(parts: Sequence[Solid]) -> Solid:
    """Boolean intersection of all parts."""
    return Solid.batch_boolean(list(parts), manifold3d.OpType.Intersect)


def warp(solid: Solid, fn: Callable[[np.ndarray], np.ndarray], *,
         max_edge_m: float | None = None) -> Solid:
    """Move every vertex by ``fn``: (N, 3) float metres -> (N, 3) float metres.

    Refine first (edges no longer than ``max_edge_m``) so a smooth ``fn`` gives a smooth
    surface. ``fn`` must not fold the surface onto itself (keep it close to a diffeomorphism).
    """
    if max_edge_m is not None:
        solid = solid.refine_to_length(float(max_edge_m))
    return solid.warp_batch(lambda p: np.ascontiguousarray(fn(np.asarray(p)), dtype=np.float64))


def rotation(axis: Sequence[float], angle_rad: float) -> np.ndarray:
    """(3, 3) float rotation matrix about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1 - np.cos(angle_rad)) * (k @ k)


def transform(solid: Solid, R: np.ndarray, t_m: Sequence[float] = (0.0, 0.0, 0.0)) -> Solid:
    """Apply x -> R x + t, R : (3, 3) float, t_m : (3,) float metres."""
    m = np.hstack([np.asarray(R, dtype=np.float64), np.asarray(t_m, dtype=np.float64)[:, None]])
    return solid.transform(m)


def bounds(solid: Solid) -> tuple[np.ndarray, np.ndarray]:
    """AABB (lo, hi), each (3,) float, metres."""
    b = np.asarray(solid.bounding_box(), dtype=np.float64)
    return b[:3], b[3:]


def scale_to_extent(solid: Solid, extent_m: float) -> Solid:
    """Scale uniformly about the origin so the largest AABB extent equals ``extent_m``."""
    lo, hi = bounds(solid)
    return solid.scale(float(extent_m) / float((hi - lo).max()))


def on_ground(solid: Solid) -> Solid:
    """Translate so the lowest point is at z = 0 and the AABB is centred in x, y."""
    lo, hi = bounds(solid)
    c = (lo + hi) / 2.0
    return solid.translate((-c[0], -c[1], -lo[2]))


# ---------------------------------------------------------------- colour and export


def _mesh64(solid: Solid) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    m = solid.to_mesh64()
    return (np.array(m.vert_properties, dtype=np.float64), np.array(m.tri_verts, dtype=np.uint64),
            np.array(m.merge_from_vert, dtype=np.uint64), np.array(m.merge_to_vert, dtype=np.uint64))


def paint(solid: Solid, colour: ColourLike) -> Solid:
    """Set the solid's colour channels; ``colour`` is sRGB 0..1 or a function of position.

    A callable receives (N, 3) float64 vertex positions in metres and returns (N, 3) sRGB.
    Booleans made afterwards interpolate these channels, so paint each part before combining.
    """
    props, tris, mfrom, mto = _mesh64(solid)
    pos = props[:, :3]
    rgb = colour(pos) if callable(colour) else np.broadcast_to(np.asarray(colour, float), pos.shape)
    rgb = np.clip(np.asarray(rgb, dtype=np.float64).reshape(len(pos), 3), 0.0, 1.0)
    mesh = manifold3d.Mesh64(np.ascontiguousarray(np.hstack([pos, rgb])), tris, mfrom, mto)
    return Solid(mesh)


def to_trimesh(solid: Solid,
               color_fn: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None
               ) -> trimesh.Trimesh:
    """Convert to a trimesh with (V, 4) uint8 sRGB vertex colours.

    Vertices that manifold3d split only because their colours differ are merged back (the
    merge vectors), so the result is watertight by index. ``color_fn`` (optional) maps
    vertices (V, 3) metres, vertex normals (V, 3) and painted colours (V, 3) sRGB 0..1 to
    final (V, 3) sRGB 0..1 colours.
    """
    if solid.status() != manifold3d.Error.NoError or solid.is_empty():
        raise ValueError(f"cannot convert an empty or invalid solid (status {solid.status()})")
    props, tris, mfrom, mto = _mesh64(solid)
    rep = np.arange(len(props), dtype=np.int64)
    rep[mfrom.astype(np.int64)] = mto.astype(np.int64)
    faces = rep[tris.astype(np.int64)]
    used, inverse = np.unique(faces, return_inverse=True)
    faces = inverse.reshape(-1, 3)
    vertices = props[used, :3]
    if props.shape[1] >= 3 + NUM_COLOUR_CHANNELS:
        rgb = props[used, 3:3 + NUM_COLOUR_CHANNELS]
    else:
        rgb = np.broadcast_to(np.asarray(DEFAULT_RGB), vertices.shape)
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if color_fn is not None:
        rgb = color_fn(vertices, np.asarray(mesh.vertex_normals), np.asarray(rgb))
    rgba = np.full((len(vertices), 4), 255, dtype=np.uint8)
    rgba[:, :3] = np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)
    mesh.visual = trimesh.visual.ColorVisuals(mesh=mesh, vertex_colors=rgba)
    return mesh
