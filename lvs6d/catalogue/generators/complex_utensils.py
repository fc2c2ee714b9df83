"""Complex categories, part 1: cutlery and scissors.

fork, spoon, knife, scissors. All lie flat on the table, length along x, z up. Flat stock is
an extruded 2D outline at least 1.6 mm thick, bent with a smooth vertical warp.
"""

from __future__ import annotations

import numpy as np

from lvs6d.catalogue import csg
from lvs6d.catalogue.generators import patterns as pat
from lvs6d.catalogue.generators.spec import GeneratedObject, finish

FORK_SIZE_M = (0.14, 0.23)
SPOON_SIZE_M = (0.11, 0.23)
KNIFE_SIZE_M = (0.16, 0.34)
SCISSORS_SIZE_M = (0.10, 0.26)

STEELS = [(0.78, 0.78, 0.8), (0.72, 0.72, 0.74), (0.85, 0.8, 0.65)]
PLASTICS = [(0.1, 0.1, 0.1), (0.85, 0.15, 0.1), (0.1, 0.3, 0.75), (0.95, 0.6, 0.1),
            (0.2, 0.6, 0.3), (0.55, 0.35, 0.2)]


def _handle_outline(xs: np.ndarray, half_width: np.ndarray) -> np.ndarray:
    """Closed (2N, 2) outline symmetric about y = 0 from half-widths along x (metres)."""
    upper = np.column_stack([xs, half_width])
    lower = np.column_stack([xs[::-1], -half_width[::-1]])
    return np.vstack([upper, lower])


def _bend(solid: csg.Solid, xs: np.ndarray, zs: np.ndarray, *, max_edge_m: float) -> csg.Solid:
    """Shear vertically by the piecewise-linear profile z(x) (metres), refined first."""
    return csg.warp(solid, lambda p: p + np.column_stack([np.zeros((len(p), 2)),
                                                          np.interp(p[:, 0], xs, zs)]),
                    max_edge_m=max_edge_m)


def _smooth_bump(x: np.ndarray, x0: float, x1: float) -> np.ndarray:
    """0 before x0, 1 after x1, smoothstep between."""
    t = np.clip((x - x0) / (x1 - x0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def make_fork(rng: np.random.Generator) -> GeneratedObject:
    """A fork with 2-4 tines, tapered handle and a bent profile."""
    L = rng.uniform(0.15, 0.22)
    n_tines = int(rng.choice([2, 3, 4], p=[0.1, 0.3, 0.6]))
    head_len = L * rng.uniform(0.3, 0.38)
    tine_len = head_len * rng.uniform(0.5, 0.7)
    head_w = rng.uniform(0.009, 0.013) * (0.8 if n_tines == 2 else 1.0)
    neck_w = rng.uniform(0.0025, 0.0035)
    end_w = rng.uniform(0.006, 0.0095)
    x_neck = L - head_len - L * rng.uniform(0.05, 0.1)
    ctrl = np.array([(0, end_w * 0.8), (0.05 * L, end_w), (0.35 * x_neck, end_w * rng.uniform(0.65, 0.9)),
                     (x_neck, neck_w), (L - head_len, head_w * 0.95), (L - tine_len, head_w), (L, head_w)])
    prof = csg.smooth_curve(ctrl, 40)
    outline = csg.polygon(_handle_outline(prof[:, 0], np.maximum(prof[:, 1], neck_w * 0.9)))
    gap = rng.uniform(0.0015, 0.0025)
    pitch = 2 * head_w / n_tines
    slots = []
    for i in range(1, n_tines):
        y = -head_w + i * pitch
        x0 = L - tine_len
        slot = csg.polygon(np.array([(x0, y - gap / 2), (L + 0.01, y - gap / 2),
                                     (L + 0.01, y + gap / 2), (x0, y + gap / 2)]))
        slots.append(slot + csg.circle2d(gap / 2, segments=12).translate((x0, y)))
    for s in slots:
        outline = outline - s
    outline = csg.round_corners(outline, min(0.0007, 0.3 * (pitch - gap)), segments=8)
    t = rng.uniform(0.0018, 0.003)
    fork = csg.extrude(outline, t, z0_m=-t / 2)
    lift_tip, lift_end = rng.uniform(0.006, 0.016), rng.uniform(0.003, 0.012)
    xs = np.linspace(0, L, 30)
    zs = lift_end * (1 - _smooth_bump(xs, 0, x_neck)) + lift_tip * _smooth_bump(xs, x_neck, L)
    fork = _bend(fork, xs, zs, max_edge_m=0.004)
    steel = pat.pick(rng, STEELS, 0.03)
    if rng.random() < 0.3:  # plastic-handled fork
        handle = pat.pick(rng, PLASTICS)
        fork = csg.paint(fork, pat.bands([handle, steel], [x_neck * 0.8], axis=0))
        return finish(fork, FORK_SIZE_M, name="fork", base_rgb=steel, roughness=0.25, metallic=0.8)
    return finish(csg.paint(fork, steel), FORK_SIZE_M, name="fork", base_rgb=steel,
                  roughness=0.2, metallic=1.0)


def make_spoon(rng: np.random.Generator) -> GeneratedObject:
    """A tea, table or soup spoon: ellipsoidal bowl shell and a rising handle."""
    L = rng.uniform(0.12, 0.22)
    bl = L * rng.uniform(0.3, 0.4)
    bw = bl * rng.uniform(0.55, 0.85)
    depth = bw * rng.uniform(0.15, 0.28)
    t = rng.uniform(0.0016, 0.0025)
    cx = L - bl / 2
    inner_axes = np.array([bl / 2 - t, bw / 2 - t, depth - t])
    inner = csg.ellipsoid(inner_axes, segments=48)
    # outer skin: the cavity offset outward by t along its normals (always valid for a
    # convex body, unlike shrinking the semi-axes, which thins the wall between the axes)
    pts = np.array(inner.to_mesh64().vert_properties)[:, :3]
    normals = pts / inner_axes**2
    outer = csg.hull(pts + t * normals / np.linalg.norm(normals, axis=1, keepdims=True))
    lower = csg.box((bl + 0.01, bw + 0.01, depth + 0.01)).translate((0, 0, -(depth + 0.01) / 2))
    bowl = csg.difference(csg.intersection([outer, lower]), [inner]).translate((cx, 0, 0))
    x_join = L - bl + 0.8 * t  # handle stops inside the bowl's back wall
    neck_w, end_w = rng.uniform(0.0025, 0.004), rng.uniform(0.005, 0.01)
    ctrl = np.array([(0, end_w * 0.7), (0.06 * L, end_w), (0.5 * x_join, end_w * rng.uniform(0.55, 0.85)),
                     (x_join - 0.012, neck_w), (x_join, neck_w * 1.3)])
    prof = csg.smooth_curve(ctrl, 30)
    outline = csg.round_corners(csg.polygon(_handle_outline(prof[:, 0], prof[:, 1])), 0.001, segments=8)
    # top sits 0.4 mm above the rim plane so the two never share a face
    handle = csg.extrude(outline, t, z0_m=-t + 0.0004)
    rise = rng.uniform(0.008, 0.02)
    xs = np.linspace(0, x_join, 30)
    zs = rise * (1 - _smooth_bump(xs, 0.1 * x_join, x_join))
    handle = _bend(handle, xs, zs, max_edge_m=0.004)
    steel = pat.pick(rng, STEELS, 0.03)
    spoon = csg.paint(csg.union([bowl, handle]), steel)
    return finish(spoon, SPOON_SIZE_M, name="spoon", base_rgb=steel, roughness=0.2, metallic=1.0)


def make_knife(rng: np.random.Generator) -> GeneratedObject:
    """A table knife (rounded, maybe serrated), chef's knife (riveted handle) or bread knife."""
    kind = int(rng.choice(3, p=[0.45, 0.35, 0.2]))
    L = [rng.uniform(0.18, 0.24), rng.uniform(0.22, 0.33), rng.uniform(0.26, 0.33)][kind]
    hl = L * [rng.uniform(0.42, 0.5), rng.uniform(0.36, 0.45), rng.uniform(0.38, 0.45)][kind]
    bh = [rng.uniform(0.014, 0.02), rng.uniform(0.032, 0.05), rng.uniform(0.024, 0.032)][kind]
    t = rng.uniform(0.0017, 0.0025)
    x0, xs = hl - 0.01, np.linspace(hl - 0.01, L, 40)
    u = (xs - x0) / (L - x0)
    spine = np.full_like(xs, bh / 2)
    edge = np.full_like(xs, -bh / 2)
    if kind == 1:  # belly curving up into a point, spine dropping to meet it
        tip_y = bh * (0.5 - rng.uniform(0.1, 0.35))
        edge = -bh / 2 + (tip_y - 0.0006 + bh / 2) * np.clip((u - 0.45) / 0.55, 0, 1) ** 2
        spine = bh / 2 - (bh / 2 - tip_y) * np.clip((u - 0.7) / 0.3, 0, 1) ** 2
    else:
        edge = -bh / 2 + bh * 0.4 * np.clip((u - 0.7) / 0.3, 0, 1) ** 2
    blade = csg.polygon(np.vstack([np.column_stack([xs, spine]), np.column_stack([xs[::-1], edge[::-1]])]))
    if kind == 0 or kind == 2:
        blade = csg.round_corners(blade, [bh * 0.3, 0, bh * 0.2][kind], segments=16)
    if kind == 2 or (kind == 0 and rng.random() < 0.5):  # serrations along the edge
        r, step = rng.uniform(0.0012, 0.002), rng.uniform(0.003, 0.005)
        xc = np.arange(hl + 0.01, L - 0.02, step)
        ec = np.interp(xc, xs, edge)
        for x, e in zip(xc, ec):
            blade = blade - csg.circle2d(r, segments=10).translate((x, e - 0.5 * r))
    else:
        blade = csg.round_corners(blade, 0.0005, segments=8)
    steel = pat.pick(rng, STEELS, 0.03)
    parts = [csg.paint(csg.extrude(blade, t, z0_m=-t / 2), steel)]
    if kind == 0:  # stock handle: a flattened tube
        hx = np.linspace(0.004, hl, 12)
        hr = rng.uniform(0.004, 0.006) * (1 + 0.25 * np.sin(np.pi * hx / hl) - 0.1 * hx / hl)
        handle = csg.tube(np.column_stack([hx, np.zeros_like(hx), np.zeros_like(hx)]), hr, segments=20)
        handle = handle.scale((1.0, rng.uniform(1.4, 1.9), 1.0))
        rgb = steel if rng.random() < 0.6 else pat.pick(rng, PLASTICS)
        parts.append(csg.paint(handle, rgb))
    else:
        hh, ht = rng.uniform(0.018, 0.026), rng.uniform(0.012, 0.018)
        handle = csg.rounded_box((hl, hh, ht), min(ht, hh) * 0.45, segments=16).translate((hl / 2, 0, 0))
        wood = pat.pick(rng, PLASTICS + [(0.45, 0.28, 0.15), (0.6, 0.4, 0.25)])
        parts.append(csg.paint(handle.refine_to_length(0.01), pat.mottled(wood, rng, 0.03, 0.08)))
        bolster = csg.rounded_box((0.012, max(hh, bh) * 0.95, ht * 0.8), 0.003, segments=12)
        parts.append(csg.paint(bolster.translate((hl, 0, 0)), steel))
        n_riv = int(rng.integers(2, 4))
        for x in np.linspace(0.2, 0.8, n_riv) * hl:
            rivet = csg.cylinder(ht + 0.0006, 0.0025, segments=16).translate((x, 0, -ht / 2 - 0.0003))
            parts.append(csg.paint(rivet, steel))
    return finish(csg.union(parts), KNIFE_SIZE_M, name="knife", base_rgb=steel, roughness=0.25,
                  metallic=0.9)


def make_scissors(rng: np.random.Generator) -> GeneratedObject:
    """Scissors: two stacked blades on a pivot screw, ring handles, some opening angle."""
    L = rng.uniform(0.11, 0.25)
    lb = L * rng.uniform(0.45, 0.6)          # blade length from the pivot
    wb = rng.uniform(0.12, 0.18) * lb         # blade width at the pivot
    t = rng.uniform(0.0016, 0.0024)           # blade thickness
    ring_a = (L - lb) * rng.uniform(0.35, 0.45)
    ring_b = ring_a * rng.uniform(0.6, 1.0)
    ring_w = rng.uniform(0.004, 0.007)
    ring_t = rng.uniform(0.005, 0.008)
    hand_x = -(L - lb) + ring_a                # ring centre x
    hand_y = ring_b + rng.uniform(0.001, 0.004)
    open_deg = rng.uniform(0.0, 28.0)
    steel = pat.pick(rng, STEELS, 0.03)
    plastic = pat.pick(rng, PLASTICS)
    tip_w = rng.uniform(0.0012, 0.004)

    def half(sign: float, z0: float) -> csg.Solid:
        def ring_in_shape() -> csg.Shape2D:  # the finger hole
            return csg.circle2d(1.0, segments=40).scale((ring_a - ring_w, ring_b - ring_w)).translate(
                (hand_x, -sign * hand_y))

        xs = np.linspace(-0.006, lb, 24)
        back = wb * (1 - (xs + 0.006) / (lb + 0.006)) + tip_w * (xs + 0.006) / (lb + 0.006)
        pts = np.vstack([np.column_stack([xs, sign * back * 0.5]),
                         np.column_stack([xs[::-1], -sign * np.full(len(xs), wb * 0.15)[::-1]])])
        blade = csg.round_corners(csg.polygon(pts), 0.0008, segments=8)
        shank = csg.polygon(np.array([(0.004, -sign * 0.003), (0.004, sign * 0.004),
                                      (hand_x + 0.3 * ring_a, -sign * hand_y + sign * 0.8 * ring_b),
                                      (hand_x, -sign * hand_y + sign * 0.6 * ring_b)]))
        metal = csg.extrude(blade + shank - ring_in_shape(), t, z0_m=z0)
        ring_out = csg.circle2d(1.0, segments=40).scale((ring_a, ring_b)).translate((hand_x, -sign * hand_y))
        ring_in = ring_in_shape()
        grip_shape = (ring_out + csg.offset(shank, 0.0015)) ^ csg.polygon(
            np.array([(-1, -1), (-0.012, -1), (-0.012, 1), (-1, 1)]))
        grip = csg.extrude(grip_shape - ring_in, ring_t, z0_m=z0 + t / 2 - ring_t / 2)
        part = csg.union([csg.paint(metal, steel), csg.paint(grip, plastic)])
        return part.rotate((0, 0, sign * open_deg / 2))

    lower = half(1.0, 0.0)
    upper = half(-1.0, t - 0.0002)  # overlap 0.2 mm so the stack is one solid
    screw = csg.paint(csg.cylinder(2 * t + 0.001, rng.uniform(0.0025, 0.0035), segments=20)
                      .translate((0, 0, -0.0005)), steel)
    solid = csg.union([lower, upper, screw])
    return finish(solid, SCISSORS_SIZE_M, name="scissors", base_rgb=plastic, roughness=0.3,
                  metallic=0.6)
