"""Medium categories, hollow vessels with real walls: cup, mug, bowl, plate.

A wall is built in 2D: the outer (r, z) silhouette minus an inward offset of it, rounded,
then revolved, so wall and base thickness are exact.
"""

from __future__ import annotations

import numpy as np

from lvs6d.catalogue import csg
from lvs6d.catalogue.generators import patterns as pat
from lvs6d.catalogue.generators.spec import GeneratedObject, finish

CUP_SIZE_M = (0.06, 0.16)
MUG_SIZE_M = (0.08, 0.17)
BOWL_SIZE_M = (0.09, 0.30)
PLATE_SIZE_M = (0.14, 0.32)


def _mirrored(outline_rz: np.ndarray) -> csg.Shape2D:
    """Region bounded by an (r, z) polyline from the axis and back, mirrored across r = 0.

    Mirroring keeps the axis inside the region, so offsets never open a gap there.
    """
    pts = np.asarray(outline_rz, dtype=np.float64)
    return csg.polygon(pts) + csg.polygon(pts * [-1.0, 1.0])


def _vessel_section(outer_rz: np.ndarray, wall_m: float, base_m: float, *,
                    round_m: float, max_edge_m: float) -> csg.Shape2D:
    """Wall section of an open vessel, to revolve.

    outer_rz : (N, 2) float, metres, the outside from the base centre (r = 0) up to the rim
        (last point); r may go back and forth (foot rings) but must end at the rim.
    The cavity is the outer silhouette extended upward and shrunk by ``wall_m``, above
    ``base_m``; corners are rounded by ``round_m``; no edge is longer than ``max_edge_m``.
    """
    outer = np.asarray(outer_rz, dtype=np.float64)
    rim_r, rim_z = outer[-1]
    closed = np.vstack([outer, [[0.0, rim_z]]])
    tall = np.vstack([outer, [[rim_r, rim_z + 1.0], [0.0, rim_z + 1.0]]])
    cavity = csg.offset(_mirrored(tall), -wall_m)
    cavity = cavity ^ csg.polygon(np.array([[-1, base_m], [1, base_m], [1, 3], [-1, 3]]))
    wall = csg.round_corners(_mirrored(closed) - cavity, round_m, segments=12)
    # drop near-collinear offset vertices (0.1 mm), then split long edges for colour bands
    return csg.densify_shape(wall.simplify(0.0001), max_edge_m)


def _two_sided(outside: pat.PointFn, inside: tuple, outer_rz: np.ndarray, wall_m: float,
               floor_m: float) -> pat.PointFn:
    """``outside`` on the outer surface, ``inside`` on the cavity surface of a vessel.

    A point is on the cavity surface when it lies more than half a wall inside the outer
    silhouette (outer_rz (N, 2), (r, z) metres, z increasing along the wall) above the floor.
    """
    zs, rs = outer_rz[:, 1], outer_rz[:, 0]
    order = np.argsort(zs, kind="stable")
    rim_z = float(zs.max())

    def colour(p: np.ndarray) -> np.ndarray:
        r_out = np.interp(p[:, 2], zs[order], rs[order])
        inner = ((np.hypot(p[:, 0], p[:, 1]) < r_out - 0.5 * wall_m) & (p[:, 2] > floor_m)
                 & (p[:, 2] < rim_z - 0.2 * wall_m))
        return np.where(inner[:, None], np.asarray(inside)[None], outside(p))

    return colour


def make_cup(rng: np.random.Generator) -> GeneratedObject:
    """A handle-less cup: glass tumbler, paper cup or stoneware beaker."""
    kind = int(rng.integers(3))
    h = rng.uniform(0.06, 0.155)
    r_top = h * rng.uniform(0.3, 0.5)
    r_bot = r_top * (rng.uniform(0.6, 0.8) if kind == 1 else rng.uniform(0.75, 1.0))
    wall = [rng.uniform(0.0025, 0.004), 0.0018, rng.uniform(0.003, 0.005)][kind]
    base = wall + (rng.uniform(0.004, 0.012) if kind == 0 else 0.002)
    bulge = rng.uniform(-0.03, 0.06) * h if kind == 2 else 0.0
    z = np.linspace(0, h, 12)
    r = r_bot + (r_top - r_bot) * z / h + bulge * np.sin(np.pi * z / h)
    outer = np.vstack([[0, 0], [r_bot - 0.002, 0], np.column_stack([r, z])[1:]])
    wall2d = _vessel_section(outer, wall, base, round_m=0.45 * wall, max_edge_m=h / 20)
    if kind == 1:  # rolled lip of a paper cup
        lip = csg.circle2d(0.0018, segments=16)
        for x in (r_top - 0.0005, -r_top + 0.0005):  # both sides of the mirrored section
            wall2d = wall2d + lip.translate((x, h - 0.0015))
    colour, main = pat.glaze(rng, h)
    if kind == 0:
        main = pat.pick(rng, [(0.85, 0.9, 0.9), (0.6, 0.75, 0.7), (0.7, 0.6, 0.45)])
        colour = pat.constant(main)
    body = csg.paint(csg.lathe(wall2d, segments=56), colour)
    return finish(body, CUP_SIZE_M, name="cup", base_rgb=main,
                  roughness=0.05 if kind == 0 else 0.4)


def make_mug(rng: np.random.Generator) -> GeneratedObject:
    """A mug: straight, tapered or barrel body with a C, D or ear handle."""
    h = rng.uniform(0.075, 0.12)
    R = h * rng.uniform(0.35, 0.5)
    taper = rng.uniform(-0.12, 0.08)
    barrel = rng.uniform(0.0, 0.06) * R
    wall = rng.uniform(0.003, 0.006)
    z = np.linspace(0, h, 14)
    r = R * (1 + taper * (z / h - 0.5)) + barrel * np.sin(np.pi * z / h)
    foot = rng.uniform(0.003, 0.008)
    outer = np.vstack([[0, 0.002], [r[0] - foot, 0.002], [r[0] - foot + 0.002, 0.0],
                       [r[0] - 0.001, 0.0], np.column_stack([r, z])[1:]])
    base = wall + rng.uniform(0.002, 0.006)
    wall2d = _vessel_section(outer, wall, base, round_m=0.45 * wall, max_edge_m=h / 20)
    colour, main = pat.glaze(rng, h)
    inside = pat.jitter(main if rng.random() < 0.5 else (0.95, 0.95, 0.93), rng, 0.02)
    body = csg.paint(csg.lathe(wall2d, segments=64), _two_sided(colour, inside, outer, wall, base * 0.5))
    # handle centreline in the xz plane, ends sunk into the wall
    kind = int(rng.integers(3))
    z_lo, z_hi = sorted(rng.uniform([0.12, 0.62], [0.35, 0.88]) * h)
    reach = h * rng.uniform(0.22, 0.38)
    thick = rng.uniform(0.0035, 0.0065)

    def r_at(zz: float) -> float:
        # handle ends sit so their round caps stop inside the wall, short of the cavity
        return float(np.interp(zz, z, r)) + thick - 0.6 * wall

    if kind == 0:  # C: half ellipse
        t = np.linspace(-np.pi / 2, np.pi / 2, 13)
        zc, hz = (z_lo + z_hi) / 2, (z_hi - z_lo) / 2
        pts = [(r_at(zc + hz * np.sin(a)) + reach * np.cos(a), zc + hz * np.sin(a)) for a in t]
    elif kind == 1:  # D: out, down, in with rounded corners
        ctrl = np.array([(r_at(z_hi), z_hi), (r_at(z_hi) + reach, z_hi + 0.01 * h),
                         (r_at(z_hi) + reach * 1.05, (z_hi + z_lo) / 2),
                         (r_at(z_lo) + reach, z_lo - 0.01 * h), (r_at(z_lo), z_lo)])
        pts = csg.smooth_curve(ctrl, 15)
    else:  # ear: small loop close to the top
        z_lo = z_hi - rng.uniform(0.25, 0.4) * h
        t = np.linspace(-np.pi / 2, np.pi / 2, 11)
        zc, hz = (z_lo + z_hi) / 2, (z_hi - z_lo) / 2
        pts = [(r_at(zc + hz * np.sin(a)) + 0.7 * reach * np.cos(a) ** 0.7, zc + hz * np.sin(a))
               for a in t]
    pts = np.asarray(pts, dtype=np.float64)
    path = np.column_stack([pts[:, 0], np.zeros(len(pts)), pts[:, 1]])
    handle = csg.tube(path, thick, segments=16).scale((1.0, rng.uniform(1.1, 1.8), 1.0))
    handle = csg.paint(handle, colour)
    solid = csg.union([body, handle])
    return finish(solid, MUG_SIZE_M, name="mug", base_rgb=main, roughness=0.3)


def make_bowl(rng: np.random.Generator) -> GeneratedObject:
    """A bowl on a foot ring; superelliptic wall from deep to shallow, flared or not."""
    R = rng.uniform(0.05, 0.145)
    h = R * rng.uniform(0.35, 0.8)
    n = rng.uniform(1.6, 3.2)
    foot_r, foot_h = R * rng.uniform(0.3, 0.5), rng.uniform(0.004, 0.01)
    t = np.linspace(0, 1, 24)
    zz = foot_h + h * t
    rr = R * (1 - (1 - t) ** n) ** (1 / n)
    rr = np.maximum(rr, foot_r * (1 - t))
    flare = rng.uniform(0.0, 0.08) * R * t**4
    wall = rng.uniform(0.003, 0.006)
    outer = np.vstack([[0, foot_h], [foot_r - 0.004, foot_h], [foot_r - 0.004, 0.0], [foot_r, 0.0],
                       [foot_r + 0.001, foot_h + 0.002], np.column_stack([rr + flare, zz])[3:]])
    wall2d = _vessel_section(outer, wall, foot_h + wall, round_m=0.45 * wall, max_edge_m=R / 15)
    colour, main = pat.glaze(rng, foot_h + h)
    if rng.random() < 0.5:  # a different glaze inside
        colour = _two_sided(colour, pat.pick(rng, [main, (0.95, 0.95, 0.93)], 0.02), outer, wall,
                            foot_h + 0.5 * wall)
    body = csg.paint(csg.lathe(wall2d, segments=64), colour)
    return finish(body, BOWL_SIZE_M, name="bowl", base_rgb=main, roughness=0.3)


def make_plate(rng: np.random.Generator) -> GeneratedObject:
    """A dinner, side or soup plate: flat well, sloped rim, foot ring, a rim band."""
    R = rng.uniform(0.072, 0.158)
    deep = rng.random() < 0.25
    well = R * rng.uniform(0.45, 0.7)
    h = R * (rng.uniform(0.18, 0.3) if deep else rng.uniform(0.08, 0.15))
    t = rng.uniform(0.003, 0.005)
    foot_r, foot_h = well * rng.uniform(0.7, 0.95), rng.uniform(0.002, 0.004)
    rim = csg.smooth_curve(np.array([(well, foot_h), (well + 0.35 * (R - well), foot_h + 0.5 * h),
                                     (well + 0.7 * (R - well), foot_h + 0.85 * h), (R, foot_h + h)]), 14)
    outer = np.vstack([[0, foot_h], [foot_r - 0.004, foot_h], [foot_r - 0.003, 0.0], [foot_r, 0.0],
                       [foot_r + 0.002, foot_h], rim])
    wall2d = _vessel_section(outer, t, foot_h + t, round_m=0.45 * t, max_edge_m=R / 20)
    white = pat.jitter((0.95, 0.95, 0.93), rng, 0.03)
    if rng.random() < 0.5:
        white = pat.pick(rng, pat.GLAZES)
    band = pat.pick(rng, pat.GLAZES)
    b0 = well + rng.uniform(0.5, 0.85) * (R - well)
    bw = rng.uniform(0.003, 0.012)

    def colour(p: np.ndarray) -> np.ndarray:
        rr = np.hypot(p[:, 0], p[:, 1])
        on = (rr > b0) & (rr < b0 + bw) if bw > 0.004 else np.zeros(len(p), bool)
        return np.where(on[:, None], np.asarray(band)[None], np.asarray(white)[None])

    body = csg.paint(csg.lathe(wall2d, segments=72), colour)
    return finish(body, PLATE_SIZE_M, name="plate", base_rgb=white, roughness=0.25)
