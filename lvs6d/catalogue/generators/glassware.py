"""Categories made of glass, clear plastic or metal: the objects a depth sensor misses.

Drinking glass, wine glass, glass jar and plastic bottle are hollow with modelled walls (the
wall, base and stem thicknesses of real ones), so a path tracer's refraction crosses the
thickness of real geometry; frying pan and saucepan are metal vessels with a handle.
``PREFERRED_MATERIAL`` names the material kind (:mod:`lvs6d.scene.materials`) each category
is made of; the generated :class:`~lvs6d.catalogue.base.Material` carries the opaque stand-in
(low roughness, metallic for metal) a renderer without materials uses.

Sizes are the largest bounding-box extent of real ones (tumblers 8-15 cm tall, wine glasses
15-24 cm, jars 8-18 cm, PET bottles 15-32 cm, pans with handle 30-50 cm).
"""

from __future__ import annotations

import numpy as np

from lvs6d.catalogue import csg
from lvs6d.catalogue.generators import patterns as pat
from lvs6d.catalogue.generators.medium_vessels import _vessel_section
from lvs6d.catalogue.generators.spec import GeneratedObject, finish

DRINKING_GLASS_SIZE_M = (0.07, 0.16)
WINE_GLASS_SIZE_M = (0.14, 0.25)
GLASS_JAR_SIZE_M = (0.07, 0.19)
PLASTIC_BOTTLE_SIZE_M = (0.14, 0.33)
FRYING_PAN_SIZE_M = (0.28, 0.52)
SAUCEPAN_SIZE_M = (0.2, 0.4)

# category -> material kind of lvs6d.scene.materials it is made of
PREFERRED_MATERIAL = {"drinking_glass": "glass", "wine_glass": "glass", "glass_jar": "glass",
                      "plastic_bottle": "plastic", "frying_pan": "metal", "saucepan": "metal"}

_CLEAR = (0.92, 0.95, 0.95)   # sRGB stand-in colour of clear glass for opaque renderers


def make_drinking_glass(rng: np.random.Generator) -> GeneratedObject:
    """A tumbler or highball: straight or tapered wall 1.5-3 mm, heavy base 5-15 mm."""
    h = rng.uniform(0.075, 0.155)
    r_top = h * rng.uniform(0.28, 0.45)
    r_bot = r_top * rng.uniform(0.75, 1.0)
    wall = rng.uniform(0.0015, 0.003)
    base = rng.uniform(0.005, 0.015)
    z = np.linspace(0.0, h, 10)
    r = r_bot + (r_top - r_bot) * z / h
    outer = np.vstack([[0.0, 0.0], [r_bot - 0.0015, 0.0], np.column_stack([r, z])[1:]])
    section = _vessel_section(outer, wall, base, round_m=0.45 * wall, max_edge_m=h / 16)
    body = csg.paint(csg.lathe(section, segments=64), pat.constant(_CLEAR))
    return finish(body, DRINKING_GLASS_SIZE_M, name="drinking_glass", base_rgb=_CLEAR, roughness=0.02)


def make_wine_glass(rng: np.random.Generator) -> GeneratedObject:
    """A stemmed glass: round or tulip bowl (1-1.5 mm wall), solid stem, flat foot."""
    foot_r = rng.uniform(0.032, 0.045)
    foot_t = rng.uniform(0.002, 0.004)
    stem_h = rng.uniform(0.06, 0.1)
    stem_r = rng.uniform(0.003, 0.005)
    bowl_h = rng.uniform(0.07, 0.12)
    bowl_r = bowl_h * rng.uniform(0.4, 0.55)
    rim_r = bowl_r * rng.uniform(0.7, 0.95)      # tulip: the rim narrower than the belly
    wall = rng.uniform(0.0012, 0.0018)
    z0 = foot_t + stem_h
    t = np.linspace(0.0, 1.0, 16)
    belly = 0.45
    rr = np.where(t < belly, bowl_r * np.sin(0.5 * np.pi * t / belly),
                  bowl_r + (rim_r - bowl_r) * ((t - belly) / (1 - belly)) ** 2)
    rr = np.maximum(rr, stem_r + 0.001)
    bowl_outer = np.column_stack([rr, z0 + bowl_h * t])
    # the bowl's wall: its outer silhouette minus the same shrunk by the wall, above the stem top
    outer = np.vstack([[0.0, z0], bowl_outer])
    section = _vessel_section(outer, wall, z0 + 0.004, round_m=0.45 * wall, max_edge_m=bowl_h / 16)
    stem = np.array([[0.0, 0.0], [foot_r, 0.0], [foot_r, foot_t * 0.6], [foot_r * 0.5, foot_t],
                     [stem_r * 1.6, foot_t + 0.003], [stem_r, foot_t + 0.008], [stem_r, z0 - 0.004],
                     [stem_r + 0.002, z0 + 0.001], [0.0, z0 + 0.001]])
    solid = csg.union([csg.lathe(section, segments=64), csg.lathe(stem, segments=48)])
    solid = csg.paint(solid, pat.constant(_CLEAR))
    return finish(solid, WINE_GLASS_SIZE_M, name="wine_glass", base_rgb=_CLEAR, roughness=0.02)


def make_glass_jar(rng: np.random.Generator) -> GeneratedObject:
    """A preserving jar: 2.5-4 mm glass wall, a threaded neck and a metal screw lid."""
    h = rng.uniform(0.07, 0.16)
    R = rng.uniform(0.03, 0.055)
    neck_r = R * rng.uniform(0.75, 0.92)
    wall = rng.uniform(0.0025, 0.004)
    neck_h = rng.uniform(0.008, 0.015)
    sh = rng.uniform(0.01, 0.02)
    body_top = h - neck_h
    outer = np.vstack([[0.0, 0.0], [R - 0.004, 0.0], [R, 0.004], [R, body_top - sh],
                       csg.smooth_curve(np.array([(R, body_top - sh), (R, body_top), (neck_r, body_top)]), 6)[1:],
                       [neck_r, h]])
    section = _vessel_section(outer, wall, wall + 0.002, round_m=0.45 * wall, max_edge_m=h / 16)
    body = csg.paint(csg.lathe(section, segments=64), pat.constant(_CLEAR))
    thread = csg.lathe(np.array([[neck_r - 0.001, body_top + 0.3 * neck_h], [neck_r + 0.0012, body_top + 0.4 * neck_h],
                                 [neck_r + 0.0012, body_top + 0.5 * neck_h], [neck_r - 0.001, body_top + 0.6 * neck_h]]),
                       segments=64)
    lid_rgb = pat.pick(rng, [(0.8, 0.78, 0.72), (0.7, 0.15, 0.12), (0.85, 0.7, 0.3), (0.2, 0.25, 0.3)])
    lid_h = neck_h + 0.004
    lid = csg.difference(csg.cylinder(lid_h, neck_r + 0.003, segments=64),
                         [csg.cylinder(lid_h - 0.0015, neck_r + 0.0015, segments=64).translate((0, 0, -0.001))])
    lid = csg.paint(lid.translate((0.0, 0.0, h - lid_h + 0.0015)), pat.constant(lid_rgb))
    solid = csg.union([body, csg.paint(thread, pat.constant(_CLEAR)), lid])
    return finish(solid, GLASS_JAR_SIZE_M, name="glass_jar", base_rgb=_CLEAR, roughness=0.03)


def make_plastic_bottle(rng: np.random.Generator) -> GeneratedObject:
    """A PET water bottle: 0.3-0.5 mm wall (modelled at 0.8 mm, the thinnest the meshing keeps
    watertight), ridged body, petaloid-free flat base, narrow neck and a coloured cap."""
    H = rng.uniform(0.15, 0.31)
    R = H * rng.uniform(0.13, 0.18)
    rn = rng.uniform(0.011, 0.014)
    hb = H * rng.uniform(0.55, 0.7)
    top = H - 0.02
    n = int(rng.integers(2, 6))
    z = np.linspace(0.012, hb, 8 * n)
    ridge = R - 0.0015 * (0.5 + 0.5 * np.cos(2 * np.pi * n * (z - 0.012) / (hb - 0.012)))
    shoulder = csg.smooth_curve(np.array([(R, hb), (R * 0.95, hb + 0.4 * (top - hb)),
                                          (rn + 0.4 * (R - rn), hb + 0.75 * (top - hb)), (rn, top - 0.01)]), 12)
    outer = np.vstack([[0.0, 0.0], [R - 0.006, 0.0], [R, 0.008], np.column_stack([ridge, z]), shoulder[1:],
                       [rn, top]])
    section = _vessel_section(outer, 0.0008, 0.0015, round_m=0.0003, max_edge_m=H / 30)
    body = csg.paint(csg.lathe(section, segments=56), pat.constant(_CLEAR))
    cap_rgb = pat.pick(rng, [(0.15, 0.35, 0.8), (0.95, 0.95, 0.95), (0.1, 0.6, 0.3), (0.85, 0.15, 0.1)])
    cap = csg.cylinder(0.02, rn + 0.0025, segments=40).translate((0.0, 0.0, top - 0.004))
    solid = csg.union([body, csg.paint(cap, pat.constant(cap_rgb))])
    return finish(solid, PLASTIC_BOTTLE_SIZE_M, name="plastic_bottle", base_rgb=_CLEAR, roughness=0.05)


def _handle(rng: np.random.Generator, attach_r: float, attach_z: float, length: float,
            rise: float, thick: float) -> csg.Solid:
    """A straight, slightly rising handle along +x from a vessel wall at radius ``attach_r``."""
    x = np.linspace(attach_r - 0.004, attach_r + length, 8)
    zz = attach_z + rise * ((x - x[0]) / length) ** 1.5
    path = np.column_stack([x, np.zeros_like(x), zz])
    return csg.tube(path, thick, segments=16).scale((1.0, rng.uniform(1.3, 1.8), 0.7))


def make_frying_pan(rng: np.random.Generator) -> GeneratedObject:
    """A frying pan: flat base, flared 3-4 mm wall, a long straight handle."""
    R = rng.uniform(0.1, 0.15)
    h = rng.uniform(0.035, 0.055)
    wall = rng.uniform(0.003, 0.004)
    flare = rng.uniform(0.01, 0.025)
    t = np.linspace(0.0, 1.0, 10)
    outer = np.vstack([[0.0, 0.0], [R - flare - 0.006, 0.0],
                       np.column_stack([R - flare + flare * t ** 0.7, 0.004 + (h - 0.004) * t])])
    section = _vessel_section(outer, wall, wall + 0.001, round_m=0.45 * wall, max_edge_m=R / 12)
    body = csg.lathe(section, segments=72)
    handle = _handle(rng, R - 0.004, h * 0.75, rng.uniform(0.15, 0.22), rng.uniform(0.01, 0.03),
                     rng.uniform(0.007, 0.01))
    grey = pat.jitter((0.62, 0.62, 0.64), rng, 0.03)
    grip = pat.pick(rng, [(0.1, 0.1, 0.1), (0.35, 0.2, 0.1), grey])
    solid = csg.union([csg.paint(body, pat.constant(grey)), csg.paint(handle, pat.constant(grip))])
    return finish(solid, FRYING_PAN_SIZE_M, name="frying_pan", base_rgb=grey, roughness=0.25, metallic=1.0)


def make_saucepan(rng: np.random.Generator) -> GeneratedObject:
    """A saucepan: straight 2.5-3.5 mm wall, rolled rim, a handle."""
    R = rng.uniform(0.07, 0.1)
    h = R * rng.uniform(0.7, 1.1)
    wall = rng.uniform(0.0025, 0.0035)
    outer = np.array([[0.0, 0.0], [R - 0.006, 0.0], [R, 0.006], [R, h]])
    section = _vessel_section(outer, wall, wall + 0.002, round_m=0.45 * wall, max_edge_m=h / 12)
    lip = csg.circle2d(0.0025, segments=16)
    section = section + lip.translate((R - 0.0005, h - 0.002)) + lip.translate((-R + 0.0005, h - 0.002))
    body = csg.lathe(section, segments=72)
    handle = _handle(rng, R - 0.002, h * 0.85, rng.uniform(0.12, 0.18), rng.uniform(0.01, 0.03),
                     rng.uniform(0.006, 0.009))
    grey = pat.jitter((0.7, 0.7, 0.72), rng, 0.03)
    solid = csg.union([csg.paint(body, pat.constant(grey)), csg.paint(handle, pat.constant(grey))])
    return finish(solid, SAUCEPAN_SIZE_M, name="saucepan", base_rgb=grey, roughness=0.2, metallic=1.0)


# category -> (make, size range, complexity): registered in lvs6d.catalogue.generators
CATEGORIES = {
    "drinking_glass": (make_drinking_glass, DRINKING_GLASS_SIZE_M, "medium"),
    "wine_glass": (make_wine_glass, WINE_GLASS_SIZE_M, "complex"),
    "glass_jar": (make_glass_jar, GLASS_JAR_SIZE_M, "medium"),
    "plastic_bottle": (make_plastic_bottle, PLASTIC_BOTTLE_SIZE_M, "medium"),
    "frying_pan": (make_frying_pan, FRYING_PAN_SIZE_M, "medium"),
    "saucepan": (make_saucepan, SAUCEPAN_SIZE_M, "medium"),
}
