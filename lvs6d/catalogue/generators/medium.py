"""Medium categories: multi-part lathed and hulled solids.

bottle, soap, cheese_wedge, teapot (the hollow vessels live in :mod:`.medium_vessels`).
"""

from __future__ import annotations

import numpy as np

from lvs6d.catalogue import csg
from lvs6d.catalogue.generators import patterns as pat
from lvs6d.catalogue.generators.spec import GeneratedObject, finish

BOTTLE_SIZE_M = (0.14, 0.34)
SOAP_SIZE_M = (0.05, 0.12)
CHEESE_WEDGE_SIZE_M = (0.05, 0.18)
TEAPOT_SIZE_M = (0.14, 0.32)


def make_bottle(rng: np.random.Generator) -> GeneratedObject:
    """A wine, beer, water or sauce bottle: body, shoulder, neck, lip and cap, with a label."""
    kind = int(rng.integers(4))
    H = rng.uniform(0.16, 0.33)
    R = H * [rng.uniform(0.11, 0.14), rng.uniform(0.11, 0.14), rng.uniform(0.13, 0.18),
             rng.uniform(0.16, 0.22)][kind]
    hb = H * [rng.uniform(0.5, 0.65), rng.uniform(0.5, 0.62), rng.uniform(0.6, 0.75),
              rng.uniform(0.55, 0.7)][kind]
    rn = max(0.009, R * [0.28, 0.3, 0.4, 0.35][kind] * rng.uniform(0.85, 1.15))
    neck_len = H * [rng.uniform(0.12, 0.2), rng.uniform(0.1, 0.18), rng.uniform(0.04, 0.08),
                    rng.uniform(0.04, 0.1)][kind]
    top = H - 0.012
    sh = top - neck_len - hb
    shoulder = csg.smooth_curve(np.array([(R, hb), (R * 0.97, hb + 0.35 * sh),
                                          (rn + 0.5 * (R - rn) * rng.uniform(0.3, 0.9), hb + 0.75 * sh),
                                          (rn, hb + sh)]), 16)
    punt = rng.uniform(0.005, 0.02) if kind == 0 else 0.002
    prof = [(0, punt), (R * 0.75, 0.0), (R * 0.95, 0.0), (R, 0.006), *shoulder[:-1],
            (rn, top - 0.004), (rn + 0.0015, top - 0.003), (rn + 0.0015, top), (0, top)]
    if kind == 2:  # PET ridges on the body
        n = int(rng.integers(2, 6))
        z = np.linspace(0.02, hb - 0.01, 8 * n)
        ridge = R - 0.0015 * (0.5 + 0.5 * np.cos(2 * np.pi * n * (z - 0.02) / (hb - 0.03)))
        prof = prof[:4] + list(zip(ridge, z)) + prof[4:]
    glass = pat.pick(rng, [(0.15, 0.35, 0.15), (0.35, 0.2, 0.08), (0.8, 0.85, 0.85),
                           (0.55, 0.75, 0.9), (0.9, 0.3, 0.1)])
    label = pat.pick(rng, [(0.95, 0.93, 0.85), (0.85, 0.1, 0.1), (0.1, 0.15, 0.4), (0.9, 0.8, 0.2)])
    z0 = rng.uniform(0.1, 0.35) * hb
    z1 = min(hb - 0.005, z0 + rng.uniform(0.3, 0.6) * hb)
    body = csg.lathe(csg.densify(np.asarray(prof), H / 40), segments=48)
    body = csg.paint(body, pat.bands([glass, label, glass], [z0, z1]))
    cap_rgb = pat.pick(rng, [(0.8, 0.75, 0.2), (0.9, 0.1, 0.1), (0.95, 0.95, 0.95), (0.2, 0.3, 0.8),
                             (0.6, 0.4, 0.25)])
    cap_h = rng.uniform(0.01, 0.025) if kind in (0, 2) else 0.008
    cap = csg.cylinder(cap_h, rn + 0.002, segments=40).translate((0, 0, top - cap_h + 0.0035))
    solid = csg.union([body, csg.paint(cap, cap_rgb)])
    return finish(solid, BOTTLE_SIZE_M, name="bottle", base_rgb=glass, roughness=0.1)


def make_soap(rng: np.random.Generator) -> GeneratedObject:
    """A soap bar: superelliptic pillow with rounded edges and an engraved top."""
    a = rng.uniform(0.025, 0.055)
    b = a * rng.uniform(0.5, 0.8)
    h = rng.uniform(0.018, 0.035)
    e = rng.uniform(2.2, 5.0)  # superellipse exponent: 2 oval ... 5 rounded rectangle
    edge = rng.uniform(0.4, 1.0) * h / 2
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    c, s = np.cos(ang), np.sin(ang)
    unit = np.column_stack([np.sign(c) * np.abs(c) ** (2 / e), np.sign(s) * np.abs(s) ** (2 / e)])
    rings = []
    for th in np.linspace(-np.pi / 2, np.pi / 2, 11):
        shrink = edge * (1 - np.cos(th))
        xy = unit * [a - shrink, b - shrink]
        rings.append(np.column_stack([xy, np.full(len(xy), h / 2 + h / 2 * np.sin(th))]))
    bar = csg.hull(np.vstack(rings)).refine_to_length(a / 10)
    tint = pat.pick(rng, [(0.95, 0.9, 0.75), (0.85, 0.95, 0.85), (0.95, 0.8, 0.85), (0.8, 0.85, 0.95),
                          (0.95, 0.95, 0.95), (0.6, 0.4, 0.25)])
    bar = csg.paint(bar, pat.mottled(tint, rng, 0.02, 0.04))
    deep = tuple(0.85 * v for v in tint)
    if rng.random() < 0.6:  # shallow oval or rectangular recess with a raised logo bar
        w = rng.uniform(0.4, 0.7)
        cut = csg.ellipsoid((a * w, b * w, 0.003), segments=32).translate((0, 0, h + 0.003 - 0.0008))
        bar = csg.difference(bar, [csg.paint(cut, deep)])
    else:  # engraved grooves
        n = int(rng.integers(1, 4))
        grooves = [csg.capsule((-0.5 * a, y, h + 0.0002), (0.5 * a, y, h + 0.0002), 0.0009, segments=12)
                   for y in np.linspace(-0.3 * b, 0.3 * b, n)]
        bar = csg.difference(bar, [csg.paint(csg.union(grooves), deep)])
    return finish(bar, SOAP_SIZE_M, name="soap", base_rgb=tint, roughness=0.5)


def make_cheese_wedge(rng: np.random.Generator) -> GeneratedObject:
    """A wedge cut from a wheel: rind on the arc and flat faces, maybe Swiss holes."""
    R = rng.uniform(0.05, 0.16)
    h = R * rng.uniform(0.3, 0.6)
    alpha = np.radians(rng.uniform(25, 65))
    t = np.linspace(-alpha / 2, alpha / 2, 16)
    # the sector overshoots in r and z so the bevelled lathe alone defines those surfaces
    outline = np.vstack([[0, 0], np.column_stack([np.cos(t), np.sin(t)]) * 1.1 * R])
    bevel = rng.uniform(0.002, 0.006)
    wedge = csg.extrude(csg.round_corners(csg.polygon(outline), 0.0015), h + 0.002, z0_m=-0.001)
    wedge = csg.intersection([wedge, csg.lathe(np.array([(0, 0), (R - bevel, 0), (R, bevel), (R, h - bevel),
                                                          (R - bevel, h), (0, h)]), segments=96)])
    paste = pat.pick(rng, [(0.98, 0.85, 0.4), (0.95, 0.75, 0.25), (0.96, 0.92, 0.75), (0.95, 0.6, 0.15)])
    rind = pat.pick(rng, [(0.8, 0.55, 0.2), (0.75, 0.1, 0.08), (0.2, 0.2, 0.2), (0.9, 0.8, 0.5)])
    rt = rng.uniform(0.002, 0.005)

    def colour(p: np.ndarray) -> np.ndarray:
        outer = (np.hypot(p[:, 0], p[:, 1]) > R - rt) | (p[:, 2] < rt) | (p[:, 2] > h - rt)
        return np.where(outer[:, None], np.asarray(rind)[None], np.asarray(paste)[None])

    wedge = csg.paint(wedge.refine_to_length(R / 12), colour)
    holes = []
    for _ in range(int(rng.integers(0, 12)) if rng.random() < 0.6 else 0):
        # centre near a cut face (within +-0.6 radius of it) so every hole opens to the outside
        rr, side = rng.uniform(0.3, 0.8) * R, float(rng.choice([-1.0, 1.0]))
        hr = rng.uniform(0.002, min(0.009, 0.2 * h))
        along = np.array([np.cos(alpha / 2), side * np.sin(alpha / 2)])
        inward = np.array([np.sin(alpha / 2), -side * np.cos(alpha / 2)])
        xy = rr * along + rng.uniform(-0.5, 0.6) * hr * inward
        ctr = (xy[0], xy[1], rng.uniform(0.3, 0.7) * h)
        holes.append(csg.sphere(hr, segments=16).translate(ctr))
    if holes:
        dark = tuple(0.9 * v for v in paste)
        wedge = csg.difference(wedge, [csg.paint(csg.union(holes), dark)])
    return finish(wedge, CHEESE_WEDGE_SIZE_M, name="cheese_wedge", base_rgb=paste, roughness=0.7)


def make_teapot(rng: np.random.Generator) -> GeneratedObject:
    """A teapot: lathed body and lid with knob, tapered spout and looped handle."""
    H = rng.uniform(0.09, 0.16)
    R = H * rng.uniform(0.5, 0.75)
    rb, rt = R * rng.uniform(0.55, 0.8), R * rng.uniform(0.4, 0.65)
    zmax = rng.uniform(0.3, 0.55) * H
    body_prof = csg.smooth_curve(np.array([(rb, 0.0), (0.9 * R, 0.5 * zmax), (R, zmax),
                                           (0.85 * R, 0.5 * (zmax + H)), (rt, H)]), 20)
    prof = np.vstack([[0, 0], body_prof, [0, H]])
    body = csg.lathe(prof, segments=64).refine_to_length(H / 10)
    dome = rng.uniform(0.1, 0.3) * H
    # lid underside dips into the body top so the two never share a surface
    lid_prof = [(0, H - 0.004)] + [(rt * 1.06 * np.cos(a), H + 0.001 + dome * np.sin(a))
                                  for a in np.linspace(0, np.pi / 2, 10)]
    lid = csg.lathe(np.array(lid_prof), segments=64)
    knob_r = rng.uniform(0.006, 0.012)
    knob = csg.ellipsoid((knob_r, knob_r, knob_r * rng.uniform(0.7, 1.3)), segments=20)
    knob = knob.translate((0, 0, H + dome + knob_r * 0.5))
    # spout: from the lower body on +x, curving up and out
    def r_body(zz: float) -> float:  # body radius at height zz, minus a margin to sink parts in
        return float(np.interp(zz, body_prof[:, 1], body_prof[:, 0])) - 0.004

    s0 = np.array([r_body(0.3 * H), 0, 0.3 * H])
    reach, rise = R * rng.uniform(0.5, 0.9), H * rng.uniform(0.55, 0.9)
    ctrl = np.array([s0, s0 + [0.45 * reach, 0, 0.2 * rise], s0 + [0.8 * reach, 0, 0.6 * rise],
                     s0 + [reach, 0, rise]])
    path = csg.smooth_curve(ctrl, 9)
    r0, r1 = rng.uniform(0.012, 0.02), rng.uniform(0.005, 0.008)
    spout = csg.tube(path, np.linspace(r0, r1, len(path)), segments=16)
    bore = csg.capsule(path[-1] + [0, 0, 0.004], path[-2] + [0, 0, 0.0], 0.7 * r1, segments=12)
    # handle on -x
    z_hi, z_lo = H * rng.uniform(0.75, 0.95), H * rng.uniform(0.15, 0.35)
    hreach = R * rng.uniform(0.45, 0.75)
    hctrl = np.array([(-r_body(z_hi), z_hi), (-R - 0.6 * hreach, z_hi + 0.08 * H),
                      (-R - hreach, 0.5 * (z_hi + z_lo)), (-R - 0.4 * hreach, z_lo), (-r_body(z_lo), z_lo)])
    hp = csg.smooth_curve(hctrl, 12)
    handle = csg.tube(np.column_stack([hp[:, 0], np.zeros(len(hp)), hp[:, 1]]),
                      rng.uniform(0.005, 0.008), segments=14).scale((1, rng.uniform(1.0, 1.6), 1))
    colour, main = pat.glaze(rng, H)
    accent = pat.pick(rng, pat.GLAZES)
    parts = [csg.paint(body, colour), csg.paint(lid, main), csg.paint(knob, accent),
             csg.paint(spout, main), csg.paint(handle, main)]
    solid = csg.difference(csg.union(parts), [csg.paint(bore, (0.2, 0.2, 0.2))])
    return finish(solid, TEAPOT_SIZE_M, name="teapot", base_rgb=main, roughness=0.3)
