"""Complex categories, part 3: organic and figurative shapes.

banana, pineapple, toy_figure, teddy_bear. Curved bodies are lofted rings along a path;
figures are unions of ellipsoids and swept limbs with a random pose.
"""

from __future__ import annotations

import numpy as np

from lvs6d.catalogue import csg
from lvs6d.catalogue.generators import patterns as pat
from lvs6d.catalogue.generators.spec import GeneratedObject, finish

BANANA_SIZE_M = (0.13, 0.27)
PINEAPPLE_SIZE_M = (0.18, 0.42)
TOY_FIGURE_SIZE_M = (0.06, 0.22)
TEDDY_BEAR_SIZE_M = (0.12, 0.45)

SKIN = [(0.96, 0.8, 0.69), (0.87, 0.67, 0.5), (0.63, 0.45, 0.3), (0.42, 0.28, 0.18)]
CLOTH = [(0.8, 0.1, 0.1), (0.1, 0.3, 0.75), (0.1, 0.55, 0.25), (0.95, 0.8, 0.1), (0.5, 0.2, 0.6),
         (0.15, 0.15, 0.18), (0.95, 0.95, 0.95), (0.95, 0.5, 0.1)]


def _frame_rings(path: np.ndarray, radii_a: np.ndarray, radii_b: np.ndarray, up: np.ndarray,
                 profile: np.ndarray) -> np.ndarray:
    """Cross-section rings along a path, (K, M, 3).

    path : (K, 3) metres; radii_a / radii_b : (K,) semi-axes along the side and ``up``
    directions; up : (3,) a direction never parallel to the path; profile : (M, 2) unit ring
    in (side, up) coordinates.
    """
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    side = np.cross(up[None, :], tangent)
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    upv = np.cross(tangent, side)
    return (path[:, None, :] + profile[None, :, 0:1] * radii_a[:, None, None] * side[:, None, :]
            + profile[None, :, 1:2] * radii_b[:, None, None] * upv[:, None, :])


def make_banana(rng: np.random.Generator) -> GeneratedObject:
    """A banana lying on its side: ridged, curved, with a stalk and a dark tip."""
    chord = rng.uniform(0.13, 0.23)
    bend = np.radians(rng.uniform(35, 80))
    rho = chord / (2 * np.sin(bend / 2))
    r_max = chord * rng.uniform(0.085, 0.12) / 2
    ridges, ridge_amp = int(rng.choice([4, 5, 5, 6])), rng.uniform(0.03, 0.08)
    s = np.linspace(0, 1, 36)
    ang = -bend / 2 + bend * s
    path = np.column_stack([rho * np.sin(ang), rho * (1 - np.cos(ang)), np.zeros_like(s)])
    peak = rng.uniform(0.4, 0.6)
    shape = np.where(s < peak, np.sin(np.pi / 2 * s / peak), np.sin(np.pi / 2 * (1 - s) / (1 - peak)))
    radius = r_max * np.maximum(shape, 0.0) ** 0.55
    radius = np.maximum(radius, 0.004)  # metres; blunt ends, never a zero ring
    radius[-1] = 0.003
    # stalk: straight on from the start, thin, with a wider cut end
    t0 = path[1] - path[0]
    t0 /= np.linalg.norm(t0)
    stalk_len = rng.uniform(0.015, 0.035)
    ks = np.linspace(1, 0, 6)[:-1]
    stalk = path[0] - np.outer(ks * stalk_len, t0)
    stalk_r = np.full(len(ks), rng.uniform(0.0035, 0.005))
    stalk_r[0] *= 1.3
    path = np.vstack([stalk, path])
    radius = np.concatenate([stalk_r, radius])
    m = 5 * ridges
    theta = np.linspace(0, 2 * np.pi, m, endpoint=False)
    prof = np.column_stack([np.cos(theta), np.sin(theta)]) * (1 + ridge_amp * np.cos(ridges * theta))[:, None]
    rings = _frame_rings(path, radius, radius * rng.uniform(0.9, 1.0), np.array([0, 0, 1.0]), prof)
    banana = csg.loft(rings).refine_to_length(chord / 25)
    ripe = rng.uniform(0, 1)
    peel = pat.mix((0.55, 0.7, 0.15), (0.98, 0.85, 0.2), np.array([min(1.0, ripe * 1.6)]))[0]
    stem_rgb, tip_rgb = (0.45, 0.45, 0.2), (0.15, 0.1, 0.05)
    x0, x1 = path[len(ks), 0], path[-1, 0]
    field = pat.noise(rng, 0.02)
    spots = max(0.0, ripe - 0.6) * 2.0

    def colour(p: np.ndarray) -> np.ndarray:
        u = (p[:, 0] - x0) / (x1 - x0)
        out = pat.mix(peel, stem_rgb, np.clip(-u * 4 + 0.3, 0, 1))
        out = out * (1 - np.clip((u - 0.96) * 25, 0, 1))[:, None] + \
            np.clip((u - 0.96) * 25, 0, 1)[:, None] * np.asarray(tip_rgb)[None]
        dark = np.clip((field(p) - 1.0 + spots) * 2, 0, 1) * (spots > 0)
        return pat.mix(np.zeros(3), (0.35, 0.22, 0.08), dark) + out * (1 - dark)[:, None]

    return finish(csg.paint(banana, colour), BANANA_SIZE_M, name="banana", base_rgb=tuple(peel),
                  roughness=0.55)


def make_pineapple(rng: np.random.Generator) -> GeneratedObject:
    """A pineapple: scaly spiral body and a crown of lofted leaves."""
    hb = rng.uniform(0.12, 0.22)
    rb = hb * rng.uniform(0.32, 0.45)
    p = rng.uniform(2.2, 3.5)
    z = np.linspace(0, hb, 40)
    r = rb * np.clip(1 - np.abs(2 * z / hb - 1) ** p, 0, 1) ** (1 / p)
    r = np.maximum(r, rb * np.array([0.55 if zz < hb / 2 else 0.35 for zz in z]))
    body = csg.lathe(np.vstack([[0, 0], np.column_stack([r, z]), [0, hb]]), segments=48)
    body = body.refine_to_length(rb / 10)  # ~6 vertices per wavelength of the scale pattern
    n1, n2 = 8, 13  # the two spiral families (parastichies) of a pineapple
    k1, k2 = 2 * np.pi * rng.uniform(3.0, 4.0) / hb, 2 * np.pi * rng.uniform(2.0, 3.0) / hb
    amp = rb * rng.uniform(0.025, 0.045)

    def eyes(q: np.ndarray) -> np.ndarray:
        th = np.arctan2(q[:, 1], q[:, 0])
        return 0.5 * (np.cos(n1 * th + k1 * q[:, 2]) + np.cos(n2 * th - k2 * q[:, 2]))

    def scaly(q: np.ndarray) -> np.ndarray:
        rr = np.hypot(q[:, 0], q[:, 1])
        taper = np.clip(rr / (0.5 * rb), 0, 1)  # no displacement near the axis
        scale = 1 + amp * eyes(q) * taper / np.maximum(rr, 1e-9)
        return q * np.column_stack([scale, scale, np.ones(len(q))])

    body = csg.warp(body, scaly)
    gold, brown = pat.jitter((0.85, 0.62, 0.2), rng, 0.08), pat.jitter((0.4, 0.3, 0.12), rng, 0.05)
    green = pat.jitter((0.45, 0.5, 0.15), rng, 0.05)
    tint = rng.uniform(0, 0.6)

    def skin(q: np.ndarray) -> np.ndarray:
        e = np.clip(0.5 + 0.7 * eyes(q), 0, 1)
        base = pat.mix(green, gold, np.clip(1 - tint + q[:, 2] / hb * 0.3, 0, 1))
        return np.asarray(brown)[None] * (1 - e)[:, None] + base * e[:, None]

    parts = [csg.paint(body, skin)]
    top = hb - 0.003
    leaf_rgb = pat.jitter((0.25, 0.45, 0.2), rng, 0.06)
    core = csg.ellipsoid((0.35 * rb, 0.35 * rb, 0.02), segments=24).translate((0, 0, top + 0.005))
    parts.append(csg.paint(core, leaf_rgb))
    n_leaves = int(rng.integers(18, 34))
    crown_h = rng.uniform(0.6, 1.1) * hb
    golden = np.pi * (3 - np.sqrt(5))
    leaf_prof = np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 8, endpoint=False)),
                                 np.sin(np.linspace(0, 2 * np.pi, 8, endpoint=False))])
    leaves = []
    for i in range(n_leaves):
        frac = i / (n_leaves - 1)  # 0 = outer, long and spread; 1 = inner, short and upright
        psi = i * golden + rng.uniform(-0.2, 0.2)
        elev = np.radians(20 + 65 * frac + rng.uniform(-8, 8))
        length = crown_h * (1.0 - 0.55 * frac) * rng.uniform(0.8, 1.1) / np.sin(max(elev, 0.5))
        length = min(length, 1.3 * crown_h)
        droop = rng.uniform(0.0, 0.5) * (1 - frac)
        t = np.linspace(0, 1, 7)
        out = np.array([np.cos(psi), np.sin(psi), 0.0])
        path = (np.outer(length * t * np.cos(elev), out)
                + np.outer(length * (t * np.sin(elev) - droop * t**2 * np.cos(elev)), [0, 0, 1.0]))
        path += [0.2 * rb * np.cos(psi), 0.2 * rb * np.sin(psi), top + 0.004]
        width = rng.uniform(0.009, 0.015) * (1 - 0.85 * t)
        thick = np.full(len(t), 0.0009)  # semi-axis: leaves are 1.8 mm thick
        # in-plane normal at the base: the width then lies across the leaf's vertical plane
        up = -out * np.sin(elev) + np.array([0, 0, 1.0]) * np.cos(elev)
        leaves.append(csg.loft(_frame_rings(path, width, thick, up, leaf_prof)))
    parts.append(csg.paint(csg.union(leaves), leaf_rgb))
    return finish(csg.union(parts), PINEAPPLE_SIZE_M, name="pineapple", base_rgb=gold, roughness=0.7)


def _limb(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, r0: float, r1: float) -> csg.Solid:
    """A two-segment limb (shoulder, elbow, wrist) as one swept tube."""
    path = np.vstack([csg.smooth_curve(np.vstack([p0, p1, p2]), 7)])
    return csg.tube(path, np.linspace(r0, r1, len(path)), segments=14)


def make_toy_figure(rng: np.random.Generator) -> GeneratedObject:
    """A standing toy figure: head, torso, posed arms and legs, maybe a hat or a stand."""
    H = rng.uniform(0.06, 0.21)
    head_r = H * rng.uniform(0.08, 0.15)
    leg_len = H * rng.uniform(0.38, 0.46)
    torso_len = H - leg_len - 2.1 * head_r
    hip_w = H * rng.uniform(0.05, 0.07)
    limb_r = max(0.0018, H * rng.uniform(0.028, 0.04))
    shoulder_w = hip_w * rng.uniform(1.3, 1.7)
    skin, shirt, pants = pat.pick(rng, SKIN), pat.pick(rng, CLOTH), pat.pick(rng, CLOTH)
    shoe = pat.pick(rng, [(0.1, 0.08, 0.06), (0.3, 0.2, 0.1), (0.9, 0.9, 0.9)])
    parts = []
    z_hip = leg_len
    stride = np.radians(rng.uniform(-20, 20))
    for s in (-1.0, 1.0):
        swing = s * stride
        knee = np.array([s * hip_w, -np.sin(swing) * leg_len / 2, z_hip - np.cos(swing) * leg_len / 2])
        ankle = np.array([s * hip_w * 1.05, -np.sin(swing * 0.6) * leg_len,
                          z_hip - np.cos(swing * 0.6) * leg_len])
        ankle[2] = max(ankle[2], limb_r * 1.2)
        parts.append(csg.paint(_limb(np.array([s * hip_w, 0, z_hip + limb_r]), knee, ankle,
                                     limb_r * 1.15, limb_r), pants))
        foot = csg.rounded_box((2.2 * limb_r, 4.0 * limb_r, 1.6 * limb_r), 0.6 * limb_r, segments=8)
        foot = foot.translate((ankle[0], ankle[1] - 1.0 * limb_r, ankle[2] - 0.3 * limb_r))
        parts.append(csg.paint(foot, shoe))
    torso = csg.rounded_box((2 * shoulder_w + limb_r, 1.4 * hip_w + limb_r, torso_len + limb_r),
                            0.45 * (1.4 * hip_w + limb_r), segments=12)
    z_torso = z_hip + torso_len / 2
    lower = pat.bands([pants, shirt], [z_hip + torso_len * rng.uniform(0.15, 0.35)])
    parts.append(csg.paint(torso.translate((0, 0, z_torso)), lower))
    z_sh = z_hip + torso_len - limb_r
    for s in (-1.0, 1.0):
        abduct = np.radians(rng.uniform(5, 70))
        fwd = np.radians(rng.uniform(-30, 60))
        bend = np.radians(rng.uniform(0, 80))
        arm_len = H * rng.uniform(0.3, 0.38)
        d1 = np.array([s * np.sin(abduct), -np.cos(abduct) * np.sin(fwd), -np.cos(abduct) * np.cos(fwd)])
        sh = np.array([s * shoulder_w, 0, z_sh])
        elbow = sh + d1 * arm_len / 2
        d2 = d1 * np.cos(bend) + np.array([0, -1.0, 0]) * np.sin(bend)
        wrist = elbow + d2 / np.linalg.norm(d2) * arm_len / 2
        wrist[2] = max(wrist[2], 2 * limb_r)
        parts.append(csg.paint(_limb(sh, elbow, wrist, limb_r, limb_r * 0.9), shirt))
        parts.append(csg.paint(csg.sphere(limb_r * 1.25, segments=12).translate(tuple(wrist)), skin))
    z_head = z_hip + torso_len + 0.9 * head_r + 0.2 * limb_r
    neck = csg.cylinder(0.6 * head_r, 0.45 * head_r, segments=16)
    neck = neck.translate((0, 0, z_hip + torso_len - 0.2 * head_r))
    head_axes = np.array([head_r, head_r * 0.95, head_r * rng.uniform(1.0, 1.15)])
    head = csg.ellipsoid(head_axes, segments=24)
    parts += [csg.paint(neck, skin), csg.paint(head.translate((0, 0, z_head)), skin)]
    for s in (-1.0, 1.0):  # eyes
        eye = csg.sphere(0.13 * head_r, segments=8)
        eye = eye.translate((s * 0.35 * head_r, -0.88 * head_r, z_head + 0.15 * head_r))
        parts.append(csg.paint(eye, (0.05, 0.05, 0.05)))
    extra = int(rng.integers(3))
    hat_rgb = pat.pick(rng, CLOTH + [(0.3, 0.2, 0.1)])
    if extra == 1:  # hat: brim and crown
        brim = csg.cylinder(0.12 * head_r, 1.4 * head_r, segments=32)
        brim = brim.translate((0, 0, z_head + 0.55 * head_r))
        crown = csg.cylinder(rng.uniform(0.5, 1.0) * head_r, 0.85 * head_r, segments=32).translate(
            (0, 0, z_head + 0.6 * head_r))
        parts += [csg.paint(brim, hat_rgb), csg.paint(crown, hat_rgb)]
    elif extra == 2:  # hair cap
        hair = csg.intersection([csg.ellipsoid(1.08 * head_axes, segments=24),
                                 csg.box((3 * head_r,) * 3).translate((0, 0.9 * head_r, 1.2 * head_r))])
        parts.append(csg.paint(hair.translate((0, 0, z_head)), hat_rgb))
    if rng.random() < 0.35:  # round display stand
        sole_z = 0.1 * limb_r  # bottom of the feet: ankle height 1.2 r minus 1.1 r
        stand = csg.cylinder(0.004, H * rng.uniform(0.2, 0.3), segments=40).translate((0, 0, sole_z - 0.0035))
        parts.append(csg.paint(stand, pat.pick(rng, [(0.1, 0.1, 0.1), (0.2, 0.3, 0.7)])))
    return finish(csg.union(parts), TOY_FIGURE_SIZE_M, name="toy_figure", base_rgb=shirt, roughness=0.4)


def make_teddy_bear(rng: np.random.Generator) -> GeneratedObject:
    """A sitting teddy bear: body, head with muzzle and ears, arms, legs with foot pads."""
    H = rng.uniform(0.15, 0.55)
    fur = pat.pick(rng, [(0.6, 0.4, 0.2), (0.75, 0.6, 0.4), (0.35, 0.22, 0.12), (0.9, 0.88, 0.82),
                         (0.8, 0.55, 0.6), (0.55, 0.55, 0.58)])
    pad = tuple(min(1.0, 0.3 + 0.8 * c) for c in fur)
    dark = (0.06, 0.04, 0.03)
    bw, bd, bh = H * rng.uniform(0.14, 0.19), H * rng.uniform(0.12, 0.16), H * rng.uniform(0.18, 0.23)
    zb = bh
    head_r = H * rng.uniform(0.15, 0.2)
    zh = zb + bh * 0.85 + head_r * 0.8
    fur_fn = pat.mottled(fur, rng, 0.01, 0.1)
    belly = rng.random() < 0.5

    def body_colour(p: np.ndarray) -> np.ndarray:
        base = fur_fn(p)
        if not belly:
            return base
        front = (p[:, 1] < -0.55 * bd) & (np.abs(p[:, 0]) < 0.6 * bw)
        return np.where(front[:, None], np.asarray(pad)[None], base)

    parts = [csg.paint(csg.ellipsoid((bw, bd, bh), segments=32).translate((0, 0, zb)), body_colour)]
    parts.append(csg.paint(csg.sphere(head_r, segments=32).translate((0, 0, zh)), fur_fn))
    mz = (head_r * rng.uniform(0.38, 0.5), head_r * rng.uniform(0.3, 0.45), head_r * rng.uniform(0.3, 0.38))
    muzzle_c = (0, -head_r * 0.78, zh - head_r * 0.25)
    parts.append(csg.paint(csg.ellipsoid(mz, segments=20).translate(muzzle_c), pad))
    nose = csg.ellipsoid((mz[0] * 0.4, mz[1] * 0.35, mz[2] * 0.3), segments=12)
    parts.append(csg.paint(nose.translate((0, muzzle_c[1] - mz[1] * 0.85, muzzle_c[2] + mz[2] * 0.45)), dark))
    for s in (-1.0, 1.0):
        eye = csg.sphere(head_r * 0.09, segments=10)
        parts.append(csg.paint(eye.translate((s * head_r * 0.35, -head_r * 0.86, zh + head_r * 0.22)), dark))
        ea = np.radians(rng.uniform(30, 50))
        er = head_r * rng.uniform(0.28, 0.4)
        ear_c = (s * head_r * 0.95 * np.sin(ea), 0.0, zh + head_r * 0.95 * np.cos(ea))
        ear = csg.ellipsoid((er, er * 0.4, er), segments=16)
        parts.append(csg.paint(ear.translate(ear_c), fur_fn))
        inner = csg.ellipsoid((er * 0.6, er * 0.2, er * 0.6), segments=12)
        parts.append(csg.paint(inner.translate((ear_c[0] * 0.98, -er * 0.3, ear_c[2] * 0.99)), pad))
        # arm: from the shoulder, out and forward, paw at the end
        arm_r = H * rng.uniform(0.045, 0.06)
        sh = np.array([s * bw * 0.75, -bd * 0.1, zb + bh * 0.55])
        reach = np.array([s * bw * rng.uniform(1.0, 1.4), -bd * rng.uniform(0.5, 1.2),
                          zb - bh * rng.uniform(-0.2, 0.5)])
        mid = 0.5 * (sh + reach) + [s * bw * 0.15, 0, 0]
        parts.append(csg.paint(_limb(sh, mid, reach, arm_r, arm_r * 1.1), fur_fn))
        # leg: sitting, pointing forward, with a round foot pad
        leg_r = H * rng.uniform(0.06, 0.075)
        hip = np.array([s * bw * 0.55, -bd * 0.2, leg_r])
        foot = np.array([s * bw * rng.uniform(0.6, 0.95), -bd - H * rng.uniform(0.08, 0.14), leg_r * 1.05])
        parts.append(csg.paint(csg.tube(np.vstack([hip, foot]), [leg_r, leg_r * 1.1], segments=16), fur_fn))
        sole = csg.ellipsoid((leg_r * 0.85, leg_r * 0.25, leg_r * 0.85), segments=16)
        parts.append(csg.paint(sole.translate(tuple(foot + [0, -leg_r * 0.95, 0.0])), pad))
    if rng.random() < 0.5:  # ribbon bow at the neck
        ribbon = pat.pick(rng, CLOTH)
        # a torus hugging the body's elliptical section at 80 % of its half-height
        ring = csg.lathe(csg.circle2d(H * 0.015, segments=10).translate((bw * 0.6, 0.0)), segments=40)
        parts.append(csg.paint(ring.scale((1.0, bd / bw, 1.0)).translate((0, 0, zb + bh * 0.8)), ribbon))
    return finish(csg.union(parts), TEDDY_BEAR_SIZE_M, name="teddy_bear", base_rgb=fur, roughness=0.9)
