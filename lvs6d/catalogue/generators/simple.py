"""Simple categories: one main primitive with a few details.

ball, orange, egg, box, can, medicine_bottle, cake. Every ``make_*`` takes an rng, builds in
metres with z up in its resting pose, and returns a :class:`GeneratedObject`.
"""

from __future__ import annotations

import numpy as np

from lvs6d.catalogue import csg
from lvs6d.catalogue.generators import patterns as pat
from lvs6d.catalogue.generators.spec import GeneratedObject, finish

BALL_SIZE_M = (0.04, 0.30)
ORANGE_SIZE_M = (0.055, 0.10)
EGG_SIZE_M = (0.04, 0.085)
BOX_SIZE_M = (0.06, 0.40)
CAN_SIZE_M = (0.06, 0.20)
MEDICINE_BOTTLE_SIZE_M = (0.045, 0.13)
CAKE_SIZE_M = (0.08, 0.32)

VIVID = [(0.85, 0.1, 0.1), (0.1, 0.35, 0.8), (0.95, 0.75, 0.1), (0.1, 0.6, 0.25),
         (0.95, 0.45, 0.05), (0.55, 0.2, 0.7), (0.95, 0.95, 0.95), (0.9, 0.3, 0.55)]


def _torus(major_m: float, minor_m: float, *, segments: int = 64) -> csg.Solid:
    """Torus about z through the origin."""
    ring = csg.circle2d(minor_m, segments=12).translate((major_m, 0.0))
    return csg.lathe(ring, segments=segments)


def make_ball(rng: np.random.Generator) -> GeneratedObject:
    """A plain toy ball, a tennis ball, a basketball or a rugby ball."""
    kind = int(rng.choice(4, p=[0.35, 0.25, 0.25, 0.15]))
    if kind == 3:  # rugby / american football: pointed prolate lathe, lying along x
        length = rng.uniform(0.26, 0.30)
        half, power = length / 2, rng.uniform(0.55, 0.8)
        z = np.linspace(-half, half, 41)
        r = half * rng.uniform(0.55, 0.65) * np.clip(1 - (z / half) ** 2, 0, 1) ** power
        body = csg.lathe(np.column_stack([r, z]), segments=48).rotate((0, 90, 0))
        rmax = r.max()
        brown = rng.random() < 0.6
        skin = pat.jitter((0.45, 0.22, 0.1) if brown else (0.92, 0.92, 0.9), rng)
        laces = [csg.box((0.004, 0.025, 0.006)).translate((x, 0, rmax)) for x in
                 np.linspace(-0.035, 0.035, int(rng.integers(4, 9)))]
        laces.append(csg.box((0.08, 0.004, 0.006)).translate((0, 0, rmax)))
        trim = (0.95, 0.95, 0.95) if brown else pat.pick(rng, VIVID[:6])
        body = csg.paint(body.refine_to_length(0.012), pat.mottled(skin, rng, 0.03, 0.05))
        solid = csg.union([body, csg.paint(csg.union(laces), trim)])
        return finish(solid, BALL_SIZE_M, name="ball", base_rgb=skin, roughness=0.6)
    if kind == 0:
        r = rng.uniform(0.02, 0.11)
        body = csg.sphere(r, segments=64).scale((1, 1, rng.uniform(0.93, 1.0)))
        cols = [pat.pick(rng, VIVID) for _ in range(3)]
        style = int(rng.integers(4))
        if style == 0:
            paint = pat.constant(cols[0])
        elif style == 1:
            w = rng.uniform(0.15, 0.5) * r
            paint = pat.bands([cols[0], cols[1], cols[0]], [-w, w])
        elif style == 2:
            paint = pat.sectors([cols[0], (0.95, 0.95, 0.95), cols[1], cols[2]],
                                int(rng.choice([4, 6, 8])), offset_rad=rng.uniform(0, 6.3))
        else:
            paint = pat.bands([cols[0], cols[1]], [rng.uniform(-0.3, 0.3) * r])
        solid = csg.paint(body, paint)
        if rng.random() < 0.5:  # moulding seam ridge around the equator
            ridge = csg.paint(_torus(r * 0.995, rng.uniform(0.0008, 0.0015)), cols[0])
            solid = csg.union([solid, ridge])
        return finish(solid, BALL_SIZE_M, name="ball", base_rgb=cols[0],
                      roughness=rng.uniform(0.3, 0.7))
    if kind == 1:  # tennis ball with its seam groove
        r = rng.uniform(0.0315, 0.035)
        b = rng.uniform(0.18, 0.3)
        a = 1 - b
        t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        p = np.column_stack([a * np.cos(t) + b * np.cos(3 * t), a * np.sin(t) - b * np.sin(3 * t),
                             2 * np.sqrt(a * b) * np.sin(2 * t)])
        p *= r / np.linalg.norm(p, axis=1, keepdims=True)
        felt = pat.pick(rng, [(0.8, 0.9, 0.2), (0.75, 0.88, 0.15), (0.95, 0.5, 0.6), (0.95, 0.6, 0.1)])
        body = csg.paint(csg.sphere(r, segments=64), pat.mottled(felt, rng, 0.01, 0.08))
        seam = csg.paint(csg.tube(p, rng.uniform(0.0009, 0.0015), segments=8, closed=True),
                         (0.95, 0.95, 0.92))
        return finish(csg.difference(body, [seam]), BALL_SIZE_M, name="ball", base_rgb=felt,
                      roughness=0.9)
    # basketball: grooves on the equator, one meridian and two offset circles
    r = rng.uniform(0.09, 0.12)
    skin = pat.jitter((0.8, 0.35, 0.1), rng, 0.08)
    body = csg.paint(csg.sphere(r, segments=96), pat.mottled(skin, rng, 0.02, 0.06))
    w = rng.uniform(0.0012, 0.002)
    d = rng.uniform(0.45, 0.65) * r
    grooves = [_torus(r, w), _torus(r, w).rotate((90, 0, 0)),
               _torus(np.sqrt(r * r - d * d), w).rotate((0, 90, 0)).translate((d, 0, 0)),
               _torus(np.sqrt(r * r - d * d), w).rotate((0, 90, 0)).translate((-d, 0, 0))]
    solid = csg.difference(body, [csg.paint(csg.union(grooves), (0.08, 0.06, 0.05))])
    return finish(solid, BALL_SIZE_M, name="ball", base_rgb=skin, roughness=0.7)


def make_orange(rng: np.random.Generator) -> GeneratedObject:
    """Slightly oblate, lumpy citrus with a stem scar and peel colour noise."""
    r = rng.uniform(0.029, 0.048)
    radii = np.array([r, r * rng.uniform(0.96, 1.04), r * rng.uniform(0.84, 0.98)])
    lump = pat.noise(rng, rng.uniform(0.02, 0.04))
    amp = rng.uniform(0.00015, 0.0005)  # metres of radial lumpiness

    def bumpy(p: np.ndarray) -> np.ndarray:
        return p * (1 + amp / r * lump(p))[:, None]

    body = csg.warp(csg.ellipsoid(radii, segments=64), bumpy)
    peel = pat.jitter(pat.pick(rng, [(0.95, 0.55, 0.05), (0.98, 0.45, 0.02), (0.9, 0.62, 0.1)]), rng)
    colour = pat.spots(pat.mottled(peel, rng, 0.01, 0.07), (0.7, 0.6, 0.15), rng, 0.02,
                       rng.uniform(0.0, 0.12))
    body = csg.paint(body, colour)
    top = radii[2] * 0.98
    scar = csg.paint(csg.sphere(rng.uniform(0.002, 0.004), segments=12).translate((0, 0, top + 0.001)),
                     (0.4, 0.45, 0.15))
    parts = [body, scar]
    if rng.random() < 0.5:  # a short stem stub
        parts.append(csg.paint(csg.cylinder(rng.uniform(0.002, 0.005), 0.0015, segments=12)
                               .translate((0, 0, top)), (0.35, 0.4, 0.12)))
    return finish(csg.union(parts), ORANGE_SIZE_M, name="orange", base_rgb=peel, roughness=0.65)


def make_egg(rng: np.random.Generator) -> GeneratedObject:
    """An egg lying on its side (long axis x), blunt end at +x."""
    half = rng.uniform(0.021, 0.041)
    width = half * rng.uniform(0.7, 0.84)
    k = rng.uniform(0.05, 0.22)
    s = np.linspace(-1, 1, 41)
    r = width * np.sqrt(np.clip(1 - s * s, 0, 1)) * (1 + k * s) / (1 + k * 0.3)
    body = csg.lathe(np.column_stack([r, half * s]), segments=48).rotate((0, 90, 0))
    shell = pat.pick(rng, [(0.96, 0.94, 0.88), (0.78, 0.55, 0.36), (0.88, 0.75, 0.58),
                           (0.7, 0.78, 0.72)], 0.03)
    colour = pat.mottled(shell, rng, 0.02, 0.04)
    if rng.random() < 0.35:  # speckled shell
        colour = pat.spots(colour, (0.45, 0.3, 0.2), rng, 0.004, rng.uniform(0.05, 0.2))
    return finish(csg.paint(body, colour), EGG_SIZE_M, name="egg", base_rgb=shell, roughness=0.5)


def make_box(rng: np.random.Generator) -> GeneratedObject:
    """A carton, shoebox, gift box or small box with a printed panel / lid / ribbon."""
    kind = int(rng.integers(4))
    if kind == 0:   # standing carton (cereal, tea, juice)
        h = rng.uniform(0.12, 0.36)
        size = np.array([h * rng.uniform(0.35, 0.75), h * rng.uniform(0.12, 0.35), h])
    elif kind == 1:  # shoebox, lying flat
        w = rng.uniform(0.26, 0.38)
        size = np.array([w, w * rng.uniform(0.5, 0.7), w * rng.uniform(0.3, 0.42)])
    elif kind == 2:  # gift box, roughly cubic
        w = rng.uniform(0.08, 0.3)
        size = w * np.array([1.0, rng.uniform(0.7, 1.0), rng.uniform(0.5, 1.0)])
    else:           # small flat box (matches, tea lights, phone)
        w = rng.uniform(0.06, 0.14)
        size = w * np.array([1.0, rng.uniform(0.45, 0.8), rng.uniform(0.15, 0.4)])
    radius = rng.uniform(0.001, 0.004) if kind != 2 else 0.001
    base = pat.pick(rng, VIVID + [(0.75, 0.6, 0.42), (0.3, 0.3, 0.32)])
    accent = pat.pick(rng, VIVID)
    body = csg.rounded_box(size, radius, segments=16).refine_to_length(size.max() / 24)
    body = body.translate((0, 0, size[2] / 2))
    parts = []
    if kind == 0:  # printed front band
        z0, z1 = sorted(rng.uniform(0.2, 0.8, size=2) * size[2])
        paint = pat.bands([base, accent, base], [z0, max(z1, z0 + 0.02)])
    else:
        paint = pat.constant(base)
    parts.append(csg.paint(body, paint))
    if kind == 1:  # overhanging lid
        lid_h = size[2] * rng.uniform(0.15, 0.3)
        lid = csg.rounded_box(size * [1, 1, 0] + [0.004, 0.004, lid_h], radius, segments=16)
        parts.append(csg.paint(lid.translate((0, 0, size[2] + 0.001 - lid_h / 2)), accent))
    if kind == 2:  # ribbon cross and a bow
        t, rw = 0.0015, rng.uniform(0.08, 0.15) * size[0]
        ribbons = [csg.box((size[0] + 2 * t, rw, size[2] + 2 * t)).translate((0, 0, size[2] / 2)),
                   csg.box((rw, size[1] + 2 * t, size[2] + 2 * t)).translate((0, 0, size[2] / 2))]
        loop = csg.ellipsoid((rw * 1.2, rw * 0.5, rw * 0.5), segments=16)
        ribbons += [loop.rotate((0, -25, a)).translate((0.9 * rw * np.cos(np.radians(a)),
                                                        0.9 * rw * np.sin(np.radians(a)), size[2]))
                    for a in (0.0, 180.0)]
        parts.append(csg.paint(csg.union(ribbons), accent))
    return finish(csg.union(parts), BOX_SIZE_M, name="box", base_rgb=base,
                  roughness=rng.uniform(0.4, 0.8))


def _label_colour(rng: np.random.Generator, z0: float, z1: float, metal: tuple, label: tuple,
                  stripe: tuple) -> pat.PointFn:
    """Metal ends with a label band between z0 and z1 (metres) carrying one stripe."""
    s0 = rng.uniform(z0, z1)
    s1 = min(s0 + rng.uniform(0.05, 0.25) * (z1 - z0), z1)
    return pat.bands([metal, label, stripe, label, metal], [z0, s0, s1, z1])


def make_can(rng: np.random.Generator) -> GeneratedObject:
    """A drinks can (necked, domed base), a ribbed food tin or a flat tuna tin."""
    kind = int(rng.integers(3))
    metal = pat.jitter((0.78, 0.78, 0.8), rng, 0.04)
    label, stripe = pat.pick(rng, VIVID), pat.pick(rng, VIVID)
    if kind == 0:
        R, H = rng.uniform(0.026, 0.034), rng.uniform(0.095, 0.17)
        neck = rng.uniform(0.8, 0.88) * R
        prof = [(0, 0.008), (0.8 * R, 0.0), (0.9 * R, 0.0), (R, 0.012), (R, 0.88 * H),
                (neck, H - 0.004), (neck, H), (neck - 0.002, H), (neck - 0.003, H - 0.003),
                (0, H - 0.003)]
        z0, z1 = 0.012, 0.88 * H
    else:
        R = rng.uniform(0.033, 0.055) if kind == 2 else rng.uniform(0.03, 0.05)
        H = rng.uniform(0.03, 0.05) if kind == 2 else rng.uniform(0.07, 0.16)
        lip = 0.0012
        z = np.linspace(0.006, H - 0.006, 60)
        ribs = int(rng.integers(0, 8)) if kind == 1 else 0
        wall = R - 0.0008 * (0.5 + 0.5 * np.cos(2 * np.pi * ribs * (z - 0.006) / (H - 0.012)))
        wall = wall if ribs else np.full_like(z, R)
        prof = [(0, 0.002), (R - 0.002, 0.002), (R - 0.002, 0.0), (R + lip, 0.0),
                (R + lip, 0.005), *zip(wall, z), (R + lip, H - 0.005), (R + lip, H),
                (R - 0.002, H), (R - 0.002, H - 0.002), (0, H - 0.002)]
        z0, z1 = 0.006, H - 0.006
    body = csg.lathe(csg.densify(np.asarray(prof, dtype=float), H / 25), segments=48)
    body = csg.paint(body, _label_colour(rng, z0, z1, metal, label, stripe))
    if kind == 0:  # ring pull tab
        tab = csg.rounded_box((0.02, 0.01, 0.0012), 0.0005, segments=8)
        body = csg.union([body, csg.paint(tab.translate((0.005, 0, H - 0.0028)), metal)])
    return finish(body, CAN_SIZE_M, name="can", base_rgb=label, roughness=0.3, metallic=0.7)


def make_medicine_bottle(rng: np.random.Generator) -> GeneratedObject:
    """A pill bottle with a snap or ridged screw cap and a paper label."""
    R, Hb = rng.uniform(0.014, 0.03), rng.uniform(0.035, 0.1)
    shoulder = rng.uniform(0.0, 0.35) * R
    neck = R * rng.uniform(0.7, 0.95) if shoulder > 0.1 * R else R * 0.95
    top = Hb + shoulder
    prof = np.array([(0, 0), (R - 0.002, 0), (R, 0.002), (R, Hb), (neck, top), (neck, top + 0.004),
                     (0, top + 0.004)])
    body_rgb = pat.pick(rng, [(0.6, 0.3, 0.05), (0.95, 0.95, 0.93), (0.9, 0.9, 0.9), (0.3, 0.4, 0.6)])
    label = pat.jitter((0.96, 0.96, 0.94), rng, 0.02)
    z0, z1 = sorted(rng.uniform(0.1, 0.9, size=2) * Hb)
    z1 = max(z1, z0 + 0.3 * Hb)
    body = csg.lathe(prof, segments=48).refine_to_length(Hb / 15)
    body = csg.paint(body, pat.bands([body_rgb, label, body_rgb], [z0, min(z1, Hb)]))
    cap_h = rng.uniform(0.012, 0.025)
    cap_r = neck + rng.uniform(0.001, 0.004)
    n_ridges = int(rng.integers(20, 48))
    a = np.linspace(0, 2 * np.pi, 4 * n_ridges, endpoint=False)
    depth = 0.0006 if rng.random() < 0.7 else 0.0
    outline = np.column_stack([np.cos(a), np.sin(a)]) * (cap_r - depth * (np.cos(n_ridges * a) > 0))[:, None]
    cap = csg.extrude(outline, cap_h, z0_m=top + 0.0005)
    top_disc = csg.cylinder(0.002, cap_r - 0.001, segments=48).translate((0, 0, top + cap_h - 0.0005))
    cap = csg.union([cap, top_disc])
    cap_rgb = pat.pick(rng, [(0.95, 0.95, 0.95), (0.9, 0.2, 0.15), (0.15, 0.35, 0.75), (0.1, 0.1, 0.1)])
    solid = csg.union([body, csg.paint(cap, cap_rgb)])
    return finish(solid, MEDICINE_BOTTLE_SIZE_M, name="medicine_bottle", base_rgb=body_rgb,
                  roughness=0.3)


def make_cake(rng: np.random.Generator) -> GeneratedObject:
    """A layered round or square cake, iced or naked, maybe cut, with berries or candles."""
    R, h = rng.uniform(0.045, 0.14), rng.uniform(0.045, 0.12)
    square = rng.random() < 0.3
    n_layers = int(rng.integers(1, 4))
    sponge = pat.pick(rng, [(0.9, 0.75, 0.45), (0.4, 0.22, 0.12), (0.95, 0.85, 0.6), (0.85, 0.5, 0.55)])
    cream = pat.pick(rng, [(0.97, 0.95, 0.9), (0.95, 0.75, 0.8), (0.55, 0.3, 0.18), (0.98, 0.9, 0.6)])
    icing_t = rng.uniform(0.003, 0.008)
    naked = rng.random() < 0.4
    edges, cols = [], []
    for i in range(n_layers):
        edges += [h * (i + 1) / (n_layers + 0.3) - 0.003, h * (i + 1) / (n_layers + 0.3)]
        cols += [sponge, cream]
    layered = pat.bands([*cols, sponge, cream], [*edges, h - icing_t])
    coat = cream if rng.random() < 0.5 else pat.pick(rng, [(0.97, 0.95, 0.9), (0.5, 0.28, 0.15)])
    if square:
        body = csg.rounded_box((2 * R, 2 * R, 2 * h), rng.uniform(0.003, 0.01), segments=16)
        body = csg.intersection([body, csg.box((3 * R, 3 * R, h)).translate((0, 0, h / 2))])
    else:
        rr = rng.uniform(0.003, 0.012)
        corner = [(R - rr + rr * np.cos(t), h - rr + rr * np.sin(t)) for t in np.linspace(0, np.pi / 2, 8)]
        body = csg.lathe(np.array([(0, 0), (R, 0), *corner, (0, h)]), segments=64)
    body = body.refine_to_length(min(R, h) / 6)
    if naked:
        body = csg.paint(body, layered)
    else:
        drip = pat.noise(rng, 0.03)
        drip_len = rng.uniform(0.1, 0.4) * h

        def iced(p: np.ndarray) -> np.ndarray:
            side = np.hypot(p[:, 0], p[:, 1]) > 0.97 * R if not square else \
                np.maximum(abs(p[:, 0]), abs(p[:, 1])) > 0.97 * R
            low = p[:, 2] < h - drip_len * (0.5 + 0.5 * drip(p))
            out = np.broadcast_to(np.asarray(cream, float), p.shape).copy()
            out[side & low] = coat  # side coating below the drips
            return out

        body = csg.paint(body, iced if rng.random() < 0.5 else pat.constant(cream))
    parts, cutters = [body], []
    gap = (0.0, 0.0)
    if rng.random() < 0.4:  # a slice taken out
        a0, da = rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(30, 70))
        t = np.linspace(a0, a0 + da, 12)
        wedge = np.vstack([[0, 0], np.column_stack([np.cos(t), np.sin(t)]) * 2 * R])
        cutters.append(csg.paint(csg.extrude(wedge, 3 * h, z0_m=-h), layered))
        gap = (a0 - 0.3, a0 + da + 0.3)
    top = pat.pick(rng, [(0.8, 0.05, 0.1), (0.3, 0.1, 0.4), (0.95, 0.95, 0.95), (0.95, 0.7, 0.2)])
    n_dec = int(rng.integers(0, 13))
    angles = np.mod(np.linspace(0, 2 * np.pi, n_dec, endpoint=False) + rng.uniform(0, 1), 2 * np.pi)
    angles = [a for a in angles if not (gap[0] <= a <= gap[1] or gap[0] <= a + 2 * np.pi <= gap[1])]
    candles = rng.random() < 0.3
    ring = 0.72 * R
    for a in angles:
        c = (ring * np.cos(a), ring * np.sin(a))
        if candles:
            ch = rng.uniform(0.03, 0.06)
            stick = csg.cylinder(ch, 0.003, segments=12).translate((c[0], c[1], h - 0.004))
            flame = csg.ellipsoid((0.003, 0.003, 0.007), segments=12).translate((c[0], c[1], h + ch + 0.001))
            parts += [csg.paint(stick, pat.pick(rng, VIVID)), csg.paint(flame, (1.0, 0.8, 0.2))]
        else:
            br = rng.uniform(0.005, 0.011)
            parts.append(csg.paint(csg.sphere(br, segments=16).translate((c[0], c[1], h + 0.5 * br)), top))
    solid = csg.difference(csg.union(parts), cutters)
    return finish(solid, CAKE_SIZE_M, name="cake", base_rgb=cream if not naked else sponge,
                  roughness=0.8)
