"""Complex categories, part 2: devices with many repeated parts.

keyboard, laptop, clock. Key grids follow real layouts (ANSI rows, tenkeyless and numpad
clusters) at a 19 mm-ish pitch; clocks show a random time.
"""

from __future__ import annotations

import numpy as np

from lvs6d.catalogue import csg
from lvs6d.catalogue.generators import patterns as pat
from lvs6d.catalogue.generators.spec import GeneratedObject, finish

KEYBOARD_SIZE_M = (0.27, 0.49)
LAPTOP_SIZE_M = (0.27, 0.45)
CLOCK_SIZE_M = (0.08, 0.32)

DARK = [(0.08, 0.08, 0.09), (0.2, 0.2, 0.22), (0.35, 0.35, 0.38)]
LIGHT = [(0.92, 0.92, 0.9), (0.8, 0.8, 0.82), (0.85, 0.82, 0.74)]

# ANSI rows as key widths in units (1u = one key pitch); None is a gap
_FUNCTION_ROW = [1, None, 1, 1, 1, 1, None, 1, 1, 1, 1, None, 1, 1, 1, 1]  # gaps of 0.5u..
_MAIN_ROWS = [
    [1] * 13 + [2],
    [1.5] + [1] * 12 + [1.5],
    [1.75] + [1] * 11 + [2.25],
    [2.25] + [1] * 10 + [2.75],
    [1.25, 1.25, 1.25, 6.25, 1.25, 1.25, 1.25, 1.25],
]


def _key_rects(n_rows: int, cluster: str) -> list[tuple[float, float, float, int]]:
    """Keys as (x_u, y_u, width_u, role): left edge and row in units, row 0 at the front.

    role: 0 plain, 1 accent (escape, enter, space). cluster: "compact", "tkl" or "full".
    """
    rows = _MAIN_ROWS[-n_rows:] if n_rows <= 5 else _MAIN_ROWS
    keys = []
    for r, widths in enumerate(reversed(rows)):
        x = 0.0
        for w in widths:
            role = 1 if (r == 0 and w > 4) or (r == 2 and w == 2.25) else 0
            keys.append((x, float(r), w, role))
            x += w
    if n_rows == 6:  # function row above a small gap
        x = 0.0
        for i, w in enumerate(_FUNCTION_ROW):
            if w is None:
                x += 0.5
                continue
            keys.append((x, 5.25, 1.0, 1 if i == 0 else 0))
            x += 1.0
    if cluster in ("tkl", "full"):
        x0 = 15.25
        for r in (3, 4):  # insert / home / page block
            keys += [(x0 + c, float(r), 1.0, 0) for c in range(3)]
        keys += [(x0 + 1, 1.0, 1.0, 0), (x0, 0.0, 1.0, 0), (x0 + 1, 0.0, 1.0, 0), (x0 + 2, 0.0, 1.0, 0)]
    if cluster == "full":
        x0 = 18.5
        for r in range(1, 5):
            keys += [(x0 + c, float(r), 1.0, 0) for c in range(4)]
        keys += [(x0, 0.0, 2.0, 0), (x0 + 2, 0.0, 1.0, 0), (x0 + 3, 0.0, 1.0, 1)]
    return keys


def _keycap(w_m: float, d_m: float, h_m: float, top_inset_m: float) -> csg.Solid:
    """A keycap frustum: hull of its base rectangle and a smaller top, base at z = 0."""
    x, y, i = w_m / 2, d_m / 2, top_inset_m
    pts = np.array([[sx * x, sy * y, 0.0] for sx in (-1, 1) for sy in (-1, 1)] +
                   [[sx * (x - i), sy * (y - i), h_m] for sx in (-1, 1) for sy in (-1, 1)])
    return csg.hull(pts)


def make_keyboard(rng: np.random.Generator) -> GeneratedObject:
    """A desktop keyboard: compact, tenkeyless or full, low-profile or mechanical keys."""
    cluster = str(rng.choice(["compact", "tkl", "full"]))
    n_rows = int(rng.choice([5, 6], p=[0.3, 0.7]))
    u = rng.uniform(0.0182, 0.0195)
    mech = rng.random() < 0.5
    keys = _key_rects(n_rows, cluster)
    width_u = max(k[0] + k[2] for k in keys)
    depth_u = max(k[1] for k in keys) + 1
    margin = rng.uniform(0.006, 0.02)
    W, D = width_u * u + 2 * margin, depth_u * u + 2 * margin + rng.uniform(0.0, 0.02)
    h_front, h_back = rng.uniform(0.012, 0.02), rng.uniform(0.02, 0.032)
    slope = (h_back - h_front) / D
    base = csg.rounded_box((W, D, 2 * h_back), rng.uniform(0.003, 0.008), segments=12)
    base = csg.intersection([base, csg.box((W + 0.01, D + 0.01, h_back)).translate((0, 0, h_back / 2))])
    # tilt the top: heights scale linearly from the front (y = -D/2) to the back
    base = csg.warp(base, lambda p: p * np.column_stack([np.ones((len(p), 2)),
                    (h_front + slope * (p[:, 1] + D / 2))[:, None] / h_back]))
    body_rgb, key_rgb = (pat.pick(rng, DARK), pat.pick(rng, DARK + LIGHT))
    accent = pat.pick(rng, DARK + LIGHT + [(0.8, 0.3, 0.1), (0.2, 0.4, 0.7)])
    cap_h = rng.uniform(0.007, 0.011) if mech else rng.uniform(0.002, 0.004)
    gap = rng.uniform(0.001, 0.0025) if mech else rng.uniform(0.002, 0.004)
    inset = cap_h * 0.25 if mech else 0.0005
    x_left, y_front = -W / 2 + margin, -D / 2 + margin
    plain, accents = [], []
    for x_u, y_u, w_u, role in keys:
        cx, cy = x_left + (x_u + w_u / 2) * u, y_front + (y_u + 0.5) * u
        sink = 0.001 + slope * u  # keep the cap base below the tilted top everywhere
        z0 = h_front + slope * (cy + D / 2) - sink
        cap = _keycap(w_u * u - gap, u - gap, cap_h + sink, inset).translate((cx, cy, z0))
        (accents if role else plain).append(cap)
    parts = [csg.paint(base, body_rgb), csg.paint(csg.union(plain), key_rgb),
             csg.paint(csg.union(accents), accent)]
    feet = [csg.cylinder(0.003, 0.005, segments=12).translate((sx * (W / 2 - 0.02), sy * 0.35 * D, -0.002))
            for sx in (-1, 1) for sy in (-1, 1)]
    parts.append(csg.paint(csg.union(feet), (0.1, 0.1, 0.1)))
    return finish(csg.union(parts), KEYBOARD_SIZE_M, name="keyboard", base_rgb=body_rgb, roughness=0.5)


def make_laptop(rng: np.random.Generator) -> GeneratedObject:
    """A laptop: base with key grid and trackpad, lid hinged open at a random angle."""
    W = rng.uniform(0.28, 0.4)
    D = W * rng.uniform(0.64, 0.72)
    hb, tl = rng.uniform(0.01, 0.02), rng.uniform(0.004, 0.008)
    shell = pat.pick(rng, [(0.75, 0.75, 0.77), (0.2, 0.2, 0.22), (0.55, 0.55, 0.58), (0.8, 0.72, 0.65)])
    r = rng.uniform(0.002, 0.006)
    base = csg.rounded_box((W, D, hb), min(r, hb * 0.45), segments=12).translate((0, 0, hb / 2))
    base = csg.paint(base, shell)
    # keyboard well and keys
    cols, rows = int(rng.integers(13, 16)), 6
    pitch = min((W - 0.04) / cols, 0.0195)
    kw, kd = cols * pitch, rows * pitch * 0.95
    ky = D / 2 - 0.02 - kd / 2
    well = csg.box((kw + 0.004, kd + 0.004, 0.004)).translate((0, ky, hb - 0.0008 + 0.002))
    key_rgb = pat.pick(rng, DARK + LIGHT[:1])
    keys = []
    for i in range(rows):
        y = ky - kd / 2 + (i + 0.5) * kd / rows
        if i == 0:  # space row: a long bar in the middle
            bar = csg.box((5 * pitch - 0.003, kd / rows - 0.003, 0.0012))
            keys.append(bar.translate((0, y, hb - 0.0007)))
            xs = [(-kw / 2 + (c + 0.5) * pitch) for c in list(range(4)) + list(range(cols - 4, cols))]
        else:
            xs = [(-kw / 2 + (c + 0.5) * pitch) for c in range(cols)]
        # key tops 0.1 mm under the deck plane so no face is shared with it
        cap = csg.box((pitch - 0.003, kd / rows - 0.003, 0.0012))
        keys += [cap.translate((x, y, hb - 0.0007)) for x in xs]
    pad_w, pad_d = W * rng.uniform(0.25, 0.4), (ky - kd / 2 + D / 2) * rng.uniform(0.55, 0.75)
    pad = csg.box((pad_w, pad_d, 0.002))
    pad = pad.translate((0, -D / 2 + (ky - kd / 2 + D / 2) / 2, hb - 0.0003 + 0.001))  # 0.3 mm deep
    base = csg.difference(base, [csg.paint(well, tuple(0.7 * c for c in shell)),
                                 csg.paint(pad, tuple(min(1.0, 1.08 * c) for c in shell))])
    parts = [base, csg.paint(csg.union(keys), key_rgb)]
    # lid, built closed on top of the base (inner face down), then rotated about the hinge
    bezel = rng.uniform(0.006, 0.015)
    screen_rgb = pat.jitter((0.05, 0.06, 0.08), rng, 0.02)

    def lid_colour(p: np.ndarray) -> np.ndarray:
        screen = ((p[:, 2] < hb + 0.0006 + 0.0002) & (np.abs(p[:, 0]) < W / 2 - bezel)
                  & (np.abs(p[:, 1]) < D / 2 - bezel))
        return np.where(screen[:, None], np.asarray(screen_rgb)[None], np.asarray(shell)[None])

    lid = csg.rounded_box((W, D, tl), min(r, tl * 0.45), segments=12).translate((0, 0, hb + 0.0004 + tl / 2))
    lid = csg.paint(lid.refine_to_length(W / 45), lid_colour)
    angle = 0.0 if rng.random() < 0.15 else rng.uniform(95.0, 135.0)
    R = csg.rotation((1, 0, 0), -np.radians(angle))
    pivot = np.array([0.0, D / 2 - r, hb])
    lid = csg.transform(lid.translate(tuple(-pivot)), R, pivot)
    hinge = csg.cylinder(W * 0.8, max(tl, 0.005), segments=20).rotate((0, 90, 0))
    parts += [lid, csg.paint(hinge.translate((-0.4 * W, pivot[1], pivot[2])), tuple(0.8 * c for c in shell))]
    foot = csg.cylinder(0.0025, 0.004, segments=12)
    feet = [foot.translate((sx * (W / 2 - 0.025), sy * (D / 2 - 0.02), -0.0015))
            for sx in (-1, 1) for sy in (-1, 1)]
    parts.append(csg.paint(csg.union(feet), (0.1, 0.1, 0.1)))
    return finish(csg.union(parts), LAPTOP_SIZE_M, name="laptop", base_rgb=shell, roughness=0.35,
                  metallic=0.5)


def _hands_and_marks(rng: np.random.Generator, dial_r: float, z_dial: float, ink: tuple) -> list:
    """Hour markers, hour / minute (/ second) hands and the axle, in the dial frame (z out)."""
    parts = []
    n_marks = int(rng.choice([4, 12]))
    dot = rng.random() < 0.4
    for k in range(n_marks):
        a = 2 * np.pi * k / n_marks
        c = 0.82 * dial_r * np.array([np.sin(a), np.cos(a)])
        if dot:
            m = csg.cylinder(0.0012, 0.035 * dial_r, segments=10).translate((c[0], c[1], z_dial - 0.0004))
        else:
            big = k % 3 == 0
            m = csg.box((0.025 * dial_r * (1.6 if big else 1), 0.12 * dial_r, 0.0012))
            m = m.rotate((0, 0, -np.degrees(a))).translate((c[0], c[1], z_dial + 0.0002))
        parts.append(csg.paint(m, ink))
    hour, minute = rng.uniform(0, 12), rng.uniform(0, 60)
    specs = [(hour / 12, 0.5, 0.06, 0.0008), (minute / 60, 0.78, 0.04, 0.0022)]
    if rng.random() < 0.4:
        specs.append((rng.uniform(0, 1), 0.85, 0.018, 0.0036))
    for i, (turn, length, width, lift) in enumerate(specs):
        w = max(0.0015, width * dial_r)
        hand = csg.box((w, length * dial_r, 0.0012)).translate((0, length * dial_r / 2 - 0.1 * dial_r,
                                                                z_dial + lift + 0.0006))
        rgb = (0.8, 0.1, 0.1) if i == 2 else ink
        parts.append(csg.paint(hand.rotate((0, 0, -360.0 * turn)), rgb))
    axle = csg.cylinder(specs[-1][3] + 0.0018, max(0.0025, 0.04 * dial_r), segments=16)
    parts.append(csg.paint(axle.translate((0, 0, z_dial - 0.0005)), ink))
    return parts


def make_clock(rng: np.random.Generator) -> GeneratedObject:
    """A desk clock standing upright, dial facing -y: round on a foot, alarm with bells, square."""
    kind = int(rng.integers(3))
    R = [rng.uniform(0.045, 0.12), rng.uniform(0.04, 0.07), rng.uniform(0.045, 0.13)][kind]
    depth = R * rng.uniform(0.3, 0.6)
    rim = R * rng.uniform(0.06, 0.15)
    rec = min(depth * 0.3, rng.uniform(0.002, 0.006))
    body_rgb = pat.pick(rng, [(0.75, 0.1, 0.1), (0.1, 0.1, 0.1), (0.8, 0.8, 0.8), (0.2, 0.35, 0.7),
                              (0.55, 0.35, 0.2), (0.85, 0.7, 0.3)])
    dial_rgb = pat.pick(rng, [(0.96, 0.96, 0.94), (0.93, 0.9, 0.8), (0.1, 0.1, 0.1)], 0.02)
    ink = (0.95, 0.95, 0.95) if dial_rgb[0] < 0.5 else (0.05, 0.05, 0.05)
    dial_r = R - rim
    z_dial = depth - rec

    def face_colour(p: np.ndarray) -> np.ndarray:
        on_dial = (np.hypot(p[:, 0], p[:, 1]) < dial_r - 0.0002) & (p[:, 2] > z_dial - 0.0005)
        return np.where(on_dial[:, None], np.asarray(dial_rgb)[None], np.asarray(body_rgb)[None])

    if kind == 2:  # square case with a round dial recess
        body = csg.rounded_box((2 * R, 2 * R, depth), rng.uniform(0.002, 0.01), segments=12)
        body = body.translate((0, 0, depth / 2))
        body = csg.difference(body, [csg.cylinder(rec + 0.01, dial_r, segments=64).translate((0, 0, z_dial))])
    else:
        bev = min(rim * 0.5, depth * 0.2)
        prof = np.array([(0, 0), (R - bev, 0), (R, bev), (R, depth - bev * 0.5), (R - bev * 0.5, depth),
                         (dial_r, depth), (dial_r, z_dial), (0, z_dial)])
        body = csg.lathe(csg.densify(prof, R / 10), segments=64)
    body = csg.paint(body.refine_to_length(R / 6), face_colour)
    parts = [body] + _hands_and_marks(rng, dial_r, z_dial, ink)
    metal = pat.pick(rng, [(0.8, 0.8, 0.8), (0.85, 0.7, 0.3)])
    if kind == 0:  # foot block under the disc
        fw, fh = R * rng.uniform(0.7, 1.2), R * rng.uniform(0.12, 0.25)
        foot = csg.rounded_box((fw, fh + 0.2 * R, depth * 1.1), 0.003, segments=10)
        parts.append(csg.paint(foot.translate((0, -R + 0.1 * R - fh / 2 + 0.05 * R, depth / 2)), body_rgb))
    elif kind == 1:  # twin bells, hammer and two legs
        br = R * rng.uniform(0.35, 0.5)
        for s in (-1, 1):
            a = np.radians(s * rng.uniform(30, 45))
            c = (R - 0.3 * br) * np.array([np.sin(a), np.cos(a)])  # base disc sunk in the case
            half_space = csg.box((3 * br,) * 3).translate((0, -1.5 * br, 0))
            bell = csg.difference(csg.sphere(br, segments=24), [half_space])  # dome up
            bell = bell.rotate((0, 0, -np.degrees(a))).translate((c[0], c[1], depth * 0.4))
            leg = csg.capsule((s * 0.55 * R, -0.75 * R, depth * 0.4), (s * 0.85 * R, -1.2 * R, depth * 0.4),
                              0.06 * R, segments=12)
            parts += [csg.paint(bell, metal), csg.paint(leg, metal)]
        parts.append(csg.paint(csg.capsule((0, R * 0.95, depth * 0.4), (0, R * 1.35, depth * 0.4),
                                           0.035 * R, segments=10), metal))
    solid = csg.union(parts).rotate((90, 0, 0))  # dial normal +z -> -y, 12 o'clock up
    return finish(solid, CLOCK_SIZE_M, name="clock", base_rgb=body_rgb, roughness=0.4)
