"""The table as render geometry and its procedural surface texture.

Geometry (shared by the ground-truth pass and every rasteriser): a box of ``size_xy_m`` by
``thickness_m`` centred on the world origin in x, y, its top face the plane z = 0 and the rest
below. Each face has its own four vertices so that it can carry its own texture coordinates.

Texture: one square tile, seamless, that covers :func:`tile_size_m` metres and repeats over
the table. It is generated from the table's colour, ``material``, ``pattern_scale_m`` (the
period of the pattern: ring spacing, weave pitch, vein spacing), ``pattern_strength`` and
``yaw_deg`` (the grain direction), with a generator seeded from those fields so that the same
table always looks the same. Seamlessness comes from building every pattern out of Fourier
modes with a whole number of cycles per tile.
"""

from __future__ import annotations

import json
import zlib
from functools import lru_cache

import numpy as np
import trimesh

from lvs6d.render.color import linear_to_srgb, srgb_to_linear, to_uint8
from lvs6d.scene.data import Table

PERIODS_PER_TILE = 8       # pattern periods across one texture tile
TILE_PX = 512              # texture tile side, pixels


# (normal axis, sign, tangent axis 1, tangent axis 2) per face, with t1 x t2 = the normal, so
# the quad (-,-), (+,-), (+,+), (-,+) in (t1, t2) runs counter-clockwise seen from outside.
_FACES = ((0, 1, 1, 2), (0, -1, 2, 1), (1, 1, 2, 0), (1, -1, 0, 2), (2, 1, 0, 1), (2, -1, 1, 0))
_QUAD = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)


def table_mesh(table: Table) -> trimesh.Trimesh:
    """The table box, world frame.

    Returns
    -------
    trimesh.Trimesh
        24 vertices ((24, 3) float64, metres, world frame; vertices 4f .. 4f + 3 belong to face
        f of +x, -x, +y, -y, +z (the top), -z) and 12 outward-facing triangles. The top face is
        z = 0, the bottom z = -thickness_m.
    """
    half = np.array([0.5 * table.size_xy_m[0], 0.5 * table.size_xy_m[1], 0.5 * table.thickness_m])
    centre = np.array([0.0, 0.0, -0.5 * table.thickness_m])
    vertices, faces = [], []
    for f, (axis, sign, a1, a2) in enumerate(_FACES):
        quad = np.tile(centre, (4, 1))
        quad[:, axis] += sign * half[axis]
        quad[:, a1] += _QUAD[:, 0] * half[a1]
        quad[:, a2] += _QUAD[:, 1] * half[a2]
        vertices.append(quad)
        faces += [[4 * f, 4 * f + 1, 4 * f + 2], [4 * f, 4 * f + 2, 4 * f + 3]]
    return trimesh.Trimesh(np.concatenate(vertices), np.array(faces), process=False)


def tile_size_m(table: Table) -> float:
    """Side of one texture tile on the table, metres."""
    return PERIODS_PER_TILE * float(table.pattern_scale_m)


def table_uv(table: Table) -> np.ndarray:
    """Texture coordinates of the vertices of :func:`table_mesh`, in its vertex order.

    Returns
    -------
    (24, 2) float64
        In tiles (1.0 = one tile; the texture repeats). On the top and bottom faces the tile's
        u axis runs along the grain, the world x axis turned by ``yaw_deg`` about z; the sides
        use (x or y, z), so the pattern wraps over the edge continuously enough.
    """
    v = table_mesh(table).vertices
    c, s = np.cos(np.deg2rad(table.yaw_deg)), np.sin(np.deg2rad(table.yaw_deg))
    uv = np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]], axis=1)
    for f, (axis, _, _, _) in enumerate(_FACES):
        if axis != 2:
            other = 1 - axis                     # x faces run along y, y faces along x
            uv[4 * f:4 * f + 4] = v[4 * f:4 * f + 4][:, [other, 2]]
    return uv / tile_size_m(table)


def _periodic_noise(rng: np.random.Generator, n: int, max_cycles_u: float,
                    max_cycles_v: float) -> np.ndarray:
    """(n, n) float32 seamless noise, zero mean, unit std, with at most the given cycles per
    tile along u (columns) and v (rows): white noise low-passed in the Fourier domain."""
    import scipy.fft
    # The real-input transform: half the spectrum (the filter is symmetric), ~4x faster than
    # numpy's complex fft2, and equal to it to ~1e-16.
    spec = scipy.fft.rfft2(rng.standard_normal((n, n)))                # (n, n // 2 + 1)
    fu, fv = np.fft.rfftfreq(n) * n, np.abs(np.fft.fftfreq(n) * n)     # cycles per tile
    keep = (fu[None, :] <= max_cycles_u) & (fv[:, None] <= max_cycles_v)
    out = scipy.fft.irfft2(spec * keep, s=(n, n))
    return ((out - out.mean()) / (out.std() + 1e-12)).astype(np.float32)


def _pattern(material: str, rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, n) float32 height-like pattern, roughly in [-1, 1], u along the grain."""
    p = PERIODS_PER_TILE
    t = np.arange(n, dtype=np.float32) / n * p                          # periods, 0..p
    u, v = t[None, :], t[:, None]
    if material == "wood":   # growth rings across the grain, wobbling, plus fine streaks
        wobble = _periodic_noise(rng, n, 2, 3)
        rings = np.sin(2 * np.pi * (v + 0.2 * wobble))
        streaks = _periodic_noise(rng, n, 3, 24 * p)
        return 0.7 * np.sign(rings) * np.abs(rings) ** 0.6 + 0.3 * np.clip(streaks, -2, 2) / 2
    if material == "cloth":  # plain weave: threads alternating over and under, plus fibres
        weave = np.cos(2 * np.pi * u) * np.cos(2 * np.pi * v)
        fibres = _periodic_noise(rng, n, 8 * p, 8 * p)
        return 0.7 * weave + 0.3 * np.clip(fibres, -2, 2) / 2
    if material == "stone":  # marble: veins along a turbulent field, plus grains
        turb = sum(_periodic_noise(rng, n, 2 ** k, 2 ** k) / 2 ** k for k in range(1, 6))
        veins = 1.0 - 2.0 * np.abs(np.sin(np.pi * (0.5 * (u + v) + 0.8 * turb)))
        grains = _periodic_noise(rng, n, 16 * p, 16 * p)
        return 0.75 * veins + 0.25 * np.clip(grains, -2, 2) / 2
    # laminate (and anything else): faint mottling with a fine speckle
    mottle = _periodic_noise(rng, n, 4, 4)
    speckle = _periodic_noise(rng, n, 32 * p, 32 * p)
    return 0.6 * np.clip(mottle, -2, 2) / 2 + 0.4 * np.clip(speckle, -2, 2) / 2


def _texture_from_json(table_json: str, size_px: int) -> np.ndarray:
    d = json.loads(table_json)
    rng = np.random.default_rng(zlib.crc32(table_json.encode()))
    h = _pattern(d["material"], rng, size_px)                           # (S, S)
    base = srgb_to_linear(d["color_rgb"])                               # (3,) linear
    k = 0.6 * float(d["pattern_strength"])
    # Darker pattern parts get a more saturated tint (late wood, veins, thread shadows):
    # scale each channel by (1 + k h) to a power that grows from red to blue.
    gain = np.clip(1.0 + k * h, 0.05, 3.0)[..., None] ** np.array([1.0, 1.15, 1.35], np.float32)
    return to_uint8(linear_to_srgb(base[None, None, :] * gain))


_cached_texture = lru_cache(maxsize=32)(_texture_from_json)


def table_texture(table: Table, size_px: int = TILE_PX) -> np.ndarray:
    """One seamless tile of the table's surface.

    Returns
    -------
    (size_px, size_px, 3) uint8
        sRGB; columns run along the grain (texture u), rows across it (texture v). The same
        table gives the same image (cached).
    """
    key = json.dumps({k: table.to_dict()[k] for k in
                      ("color_rgb", "material", "pattern_strength", "pattern_scale_m")},
                     sort_keys=True)
    img = _cached_texture(key, int(size_px))
    img.setflags(write=False)
    return img
