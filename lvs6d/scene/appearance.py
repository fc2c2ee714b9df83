"""Samplers for the table's look, the lights and the procedural environment.

Colours are 0..1 sRGB triples. Ranges are chosen to resemble indoor tabletop photographs:
warm-to-neutral key lights, a sky/studio gradient that is bright overhead and darker below
the horizon, tables of wood, laminate, cloth or stone.
"""

from __future__ import annotations

import colorsys

import numpy as np

from lvs6d.color import linear_to_srgb
from lvs6d.hdri.io import yaw_matrix
from lvs6d.scene.data import Environment, Light, Table

# Base hue (0..1), saturation and value ranges per table material.
TABLE_MATERIALS: dict[str, dict] = {
    "wood": {"hue": (0.05, 0.11), "sat": (0.35, 0.75), "val": (0.25, 0.75), "rough": (0.45, 0.8),
             "scale_m": (0.01, 0.05), "strength": (0.3, 0.8)},
    "laminate": {"hue": (0.0, 1.0), "sat": (0.0, 0.35), "val": (0.45, 0.95), "rough": (0.2, 0.5),
                 "scale_m": (0.05, 0.3), "strength": (0.0, 0.15)},
    "cloth": {"hue": (0.0, 1.0), "sat": (0.2, 0.7), "val": (0.25, 0.85), "rough": (0.8, 1.0),
              "scale_m": (0.002, 0.01), "strength": (0.1, 0.4)},
    "stone": {"hue": (0.0, 0.15), "sat": (0.0, 0.2), "val": (0.3, 0.9), "rough": (0.3, 0.7),
              "scale_m": (0.02, 0.15), "strength": (0.2, 0.6)},
}


def _hsv(rng: np.random.Generator, hue, sat, val) -> tuple[float, float, float]:
    r, g, b = colorsys.hsv_to_rgb(rng.uniform(*hue) % 1.0, rng.uniform(*sat), rng.uniform(*val))
    return (float(r), float(g), float(b))


def sample_table(rng: np.random.Generator, *, size_m: tuple[float, float],
                 aspect: tuple[float, float], thickness_m: float) -> Table:
    """A table centred on the world origin with its top at z = 0."""
    names = sorted(TABLE_MATERIALS)
    material = names[int(rng.integers(len(names)))]
    p = TABLE_MATERIALS[material]
    long_side = rng.uniform(*size_m)
    short_side = long_side * rng.uniform(*aspect)
    return Table(size_xy_m=(float(long_side), float(short_side)), thickness_m=float(thickness_m),
                 color_rgb=_hsv(rng, p["hue"], p["sat"], p["val"]), material=material,
                 roughness=float(rng.uniform(*p["rough"])),
                 pattern_scale_m=float(rng.uniform(*p["scale_m"])),
                 pattern_strength=float(rng.uniform(*p["strength"])),
                 yaw_deg=float(rng.uniform(0.0, 180.0)))


def _kelvin_rgb(kelvin: float) -> tuple[float, float, float]:
    """Approximate sRGB colour of a black body (1000-12000 K), max channel 1."""
    t = kelvin / 100.0
    r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
    g = 99.4708025861 * np.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177312231 * np.log(t - 10) - 305.0447927307)
    rgb = np.clip([r, g, b], 0, 255) / 255.0
    return tuple(float(x) for x in rgb / rgb.max())


def _unit_from_angles(azimuth_rad: float, elevation_rad: float) -> np.ndarray:
    return np.array([np.cos(elevation_rad) * np.cos(azimuth_rad),
                     np.cos(elevation_rad) * np.sin(azimuth_rad), np.sin(elevation_rad)])


def sample_environment(rng: np.random.Generator) -> Environment:
    """A procedural sky/studio gradient with a sun direction."""
    studio = rng.uniform() < 0.5
    if studio:  # neutral greys, soft
        top = rng.uniform(0.6, 1.0)
        zenith = _hsv(rng, (0, 1), (0.0, 0.08), (top, top))
        horizon = _hsv(rng, (0, 1), (0.0, 0.1), (0.4 * top, 0.9 * top))
        ground = _hsv(rng, (0, 1), (0.0, 0.15), (0.1, 0.35))
    else:  # outdoor-like sky
        zenith = _hsv(rng, (0.55, 0.64), (0.35, 0.7), (0.55, 0.95))
        horizon = _hsv(rng, (0.08, 0.6), (0.05, 0.3), (0.75, 1.0))
        ground = _hsv(rng, (0.05, 0.3), (0.1, 0.5), (0.15, 0.45))
    sun = _unit_from_angles(rng.uniform(0, 2 * np.pi), np.deg2rad(rng.uniform(20, 70)))
    return Environment(kind="procedural", zenith_rgb=zenith, horizon_rgb=horizon, ground_rgb=ground,
                       sun_direction=tuple(float(x) for x in sun),
                       sun_rgb=_kelvin_rgb(rng.uniform(4500, 6500)),
                       strength=float(rng.uniform(0.6, 1.4)), yaw_deg=float(rng.uniform(0, 360)))


def sample_lights(rng: np.random.Generator, environment: Environment) -> tuple[Light, ...]:
    """A key light along the environment's sun and a dimmer fill point light."""
    sun = -np.asarray(environment.sun_direction)
    key = Light(kind="directional", color_rgb=environment.sun_rgb,
                intensity=float(rng.uniform(2.0, 5.0)),
                direction=tuple(float(x) for x in sun))
    fill_dir = _unit_from_angles(rng.uniform(0, 2 * np.pi), np.deg2rad(rng.uniform(30, 80)))
    fill = Light(kind="point", color_rgb=_kelvin_rgb(rng.uniform(2700, 6500)),
                 intensity=float(rng.uniform(2.0, 8.0)),
                 position_m=tuple(float(x) for x in fill_dir * rng.uniform(1.0, 2.0)))
    return (key, fill)


def sample_hdri_environment(rng: np.random.Generator, library, split: str,
                            strength_range: tuple[float, float]) -> Environment:
    """An HDRI environment: a map of ``split`` drawn uniformly, a yaw in [0, 360) degrees and a
    strength (``strength_range`` x the map's exposure, :mod:`lvs6d.hdri.lighting`).

    library : :class:`lvs6d.hdri.library.HdriLibrary`. A map that does not decode is skipped
    (reported once by the library) and another drawn from the same stream, so the choice is
    still a function of the stream and the files. The procedural fields hold the map's
    summary: band colours (zenith = upper band, ...) and ``sun_direction`` / ``sun_rgb`` =
    the key light's direction (world, after the yaw) and colour, all sRGB at this strength.
    """

    names = list(library.names_for(split))
    while names:
        name = names[int(rng.integers(len(names)))]
        lighting = library.lighting(name)
        if lighting is not None:
            break
        names.remove(name)
    else:
        raise ValueError(f"render.hdri_dir: no {split} HDRI of {library.root} decodes "
                         f"({len(library.problems)} corrupt)")
    yaw = float(rng.uniform(0.0, 360.0))
    strength = float(rng.uniform(*strength_range)) * lighting.exposure
    key = yaw_matrix(yaw) @ lighting.key_direction_map
    key_rgb = np.asarray(lighting.key_irradiance_rgb)
    sun_rgb = key_rgb / key_rgb.max() if key_rgb.max() > 0 else np.ones(3)

    def srgb(c):
        return tuple(float(x) for x in np.clip(linear_to_srgb(np.asarray(c, np.float32) * strength), 0, 1))

    zen, hor, gnd = lighting.band_rgb
    return Environment(kind="hdri", zenith_rgb=srgb(zen), horizon_rgb=srgb(hor), ground_rgb=srgb(gnd),
                       sun_direction=tuple(float(x) for x in key / np.linalg.norm(key)),
                       sun_rgb=tuple(float(x) for x in np.clip(linear_to_srgb(sun_rgb.astype(np.float32)), 0, 1)),
                       strength=strength, yaw_deg=yaw, hdri_path=str(library.path_of(name)))


def hdri_lights(environment: Environment, lighting) -> tuple[Light, ...]:
    """The rasteriser's key light of an HDRI environment: one directional light along
    ``environment.sun_direction`` with the key region's irradiance times the strength (none
    when the map has no bright region). Path tracers light from the map and ignore it."""
    e = np.asarray(lighting.key_irradiance_rgb) * environment.strength
    if e.max() <= 0:
        return ()
    return (Light(kind="directional", color_rgb=environment.sun_rgb, intensity=float(e.max()),
                  direction=tuple(float(-x) for x in environment.sun_direction)),)
