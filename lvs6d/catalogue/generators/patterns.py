"""Procedural colour patterns for vertex colours.

Patterns are functions of position, built from parameters drawn from an rng up front, so
painting is deterministic and vectorised. Colours are sRGB floats in 0..1.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

RGB = tuple[float, float, float]
PointFn = Callable[[np.ndarray], np.ndarray]


def noise(rng: np.random.Generator, wavelength_m: float, *, n_waves: int = 12) -> PointFn:
    """A smooth random field: points (N, 3) metres -> (N,) float, roughly in [-1, 1].

    A sum of plane waves with random directions, wavelengths around ``wavelength_m`` and
    random phases (cheap, isotropic-ish, no lattice artefacts at this scale).
    """
    dirs = rng.normal(size=(n_waves, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    k = 2 * np.pi / (wavelength_m * rng.uniform(0.6, 1.6, size=n_waves))  # rad / m
    phase = rng.uniform(0, 2 * np.pi, size=n_waves)
    gain = 1.0 / np.sqrt(n_waves / 2.0)

    def field(points: np.ndarray) -> np.ndarray:
        return gain * np.sin(points @ (dirs * k[:, None]).T + phase).sum(axis=1)

    return field


def jitter(rgb: Sequence[float], rng: np.random.Generator, amount: float = 0.06) -> RGB:
    """A random variant of ``rgb``: per-channel and brightness jitter of about ``amount``."""
    c = np.asarray(rgb, dtype=np.float64)
    c = c * rng.uniform(1 - amount, 1 + amount) + rng.normal(0, amount / 2, size=3)
    return tuple(float(v) for v in np.clip(c, 0.0, 1.0))


def pick(rng: np.random.Generator, palette: Sequence[RGB], amount: float = 0.05) -> RGB:
    """A jittered colour drawn uniformly from ``palette``."""
    return jitter(palette[int(rng.integers(len(palette)))], rng, amount)


def mix(a: Sequence[float], b: Sequence[float], t: np.ndarray) -> np.ndarray:
    """Per-point blend: t (N,) in 0..1 -> (N, 3) sRGB, ``a`` at 0 and ``b`` at 1."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)[:, None]
    return (1 - t) * np.asarray(a, float)[None] + t * np.asarray(b, float)[None]


def mottled(base: Sequence[float], rng: np.random.Generator, wavelength_m: float,
            strength: float) -> PointFn:
    """``base`` with smooth brightness noise of relative ``strength``."""
    field = noise(rng, wavelength_m)

    def colour(points: np.ndarray) -> np.ndarray:
        return np.asarray(base, float)[None] * (1 + strength * field(points))[:, None]

    return colour


def bands(colours: Sequence[RGB], edges: Sequence[float], axis: int = 2) -> PointFn:
    """Piecewise-constant bands along ``axis``: colours[i] between edges[i-1] and edges[i].

    edges : (len(colours) - 1,) increasing coordinates, metres.
    """
    table = np.asarray(colours, dtype=np.float64)
    cuts = np.asarray(edges, dtype=np.float64)

    def colour(points: np.ndarray) -> np.ndarray:
        return table[np.searchsorted(cuts, points[:, axis])]

    return colour


def sectors(colours: Sequence[RGB], n: int, *, offset_rad: float = 0.0) -> PointFn:
    """``n`` azimuthal sectors about z, cycling through ``colours`` (beach-ball gores)."""
    table = np.asarray(colours, dtype=np.float64)

    def colour(points: np.ndarray) -> np.ndarray:
        ang = np.mod(np.arctan2(points[:, 1], points[:, 0]) + offset_rad, 2 * np.pi)
        return table[(ang / (2 * np.pi) * n).astype(int) % n % len(table)]

    return colour


def spots(base: PointFn, spot_rgb: Sequence[float], rng: np.random.Generator,
          wavelength_m: float, coverage: float) -> PointFn:
    """Overlay soft spots of ``spot_rgb`` covering roughly ``coverage`` (0..1) of the surface."""
    field = noise(rng, wavelength_m)
    level = float(np.interp(coverage, [0.0, 0.5, 1.0], [1.6, 0.0, -1.6]))

    def colour(points: np.ndarray) -> np.ndarray:
        t = np.clip((field(points) - level) * 4.0, 0.0, 1.0)
        return mix(np.zeros(3), spot_rgb, t) + base(points) * (1 - t)[:, None]

    return colour


def constant(rgb: Sequence[float]) -> PointFn:
    """A pattern that is one colour everywhere."""
    c = np.asarray(rgb, dtype=np.float64)

    def colour(points: np.ndarray) -> np.ndarray:
        return np.broadcast_to(c, (len(points), 3))

    return colour


# ceramic glazes, sRGB
GLAZES = [(0.95, 0.95, 0.93), (0.15, 0.2, 0.35), (0.75, 0.2, 0.15), (0.3, 0.5, 0.35),
          (0.9, 0.8, 0.55), (0.2, 0.2, 0.2), (0.55, 0.7, 0.85), (0.85, 0.55, 0.3)]


def glaze(rng: np.random.Generator, height_m: float) -> tuple[PointFn, tuple]:
    """A ceramic glaze: plain, one band, or dipped two-tone, along z up to ``height_m``.

    Returns (pattern, main colour sRGB).
    """
    a, b = pick(rng, GLAZES), pick(rng, GLAZES)
    style = int(rng.integers(3))
    if style == 0:
        return constant(a), a
    if style == 1:
        z0 = rng.uniform(0.3, 0.8) * height_m
        return bands([a, b, a], [z0, z0 + rng.uniform(0.05, 0.15) * height_m]), a
    return bands([b, a], [rng.uniform(0.15, 0.5) * height_m]), a
