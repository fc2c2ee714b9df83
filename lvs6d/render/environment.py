"""The embedded procedural sky/studio environment: background pixels and ambient light.

A procedural :class:`~lvs6d.scene.data.Environment` is a function of the world direction d
(unit, z up) only:

- above the horizon (d_z >= 0): ``horizon_rgb`` blending into ``zenith_rgb`` as sqrt(d_z);
- below: ``horizon_rgb`` blending into ``ground_rgb`` within about 5 degrees of the horizon;
- plus a soft sun disc (radius :data:`SUN_RADIUS_DEG`) and a glow around ``sun_direction``;
- everything times ``strength``.

The environment's colours are 0..1 sRGB; radiance is returned in linear RGB. Renderers show it
where no surface is drawn (the environment is never a surface: ground-truth depth stays 0
there) and rasterisers use :func:`ambient_rgb` as their ambient term.

:func:`background_image` evaluates every pixel (float32, exact); :func:`background_srgb_uint8`
is the fast 8-bit version the rasteriser composites with: the sky and the sun's glow are smooth
(the glow's std. dev. is ~200 px at fx = 1437 px), so they are evaluated every
:data:`BACKGROUND_STEP_RAD` (4 px at fx = 1437 px) and interpolated, while the sun disc, whose
edge is sharp, is evaluated at every pixel of a window around it.

An HDRI :class:`~lvs6d.scene.data.Environment` (``kind == "hdri"``) is the equirectangular map
at ``hdri_path`` (linear RGB, :mod:`lvs6d.hdri.io` for the map convention) rotated by
``yaw_deg`` about world +z and multiplied by ``strength``: a world direction d is looked up at
``R_z(-yaw) d``, bilinearly (wrapping around in longitude), in the map box-filtered down to
about one texel per pixel when it is finer than the image (:func:`hdri_map_for`). Its ambient
term is :func:`lvs6d.hdri.lighting.analyse_hdri`'s (the map's power less its key light, which
the scene's lights carry), times ``strength``.
"""

from __future__ import annotations

import numpy as np

from lvs6d.hdri.io import directions_to_uv, yaw_matrix
from lvs6d.hdri.library import lighting_of, load_map
from lvs6d.render.color import linear_to_srgb_uint8, srgb_to_linear
from lvs6d.scene.data import Environment, Intrinsics

SUN_RADIUS_DEG = 0.6        # a little larger than the real sun (0.27 deg), so it reads as a disc
SUN_EDGE_DEG = 0.25         # width of the disc's soft edge
SUN_DISC_GAIN = 30.0        # disc radiance / sun_rgb (saturates 8-bit images, as the sun does)
SUN_GLOW_GAIN = 0.6         # peak of the glow around the disc / sun_rgb
SUN_GLOW_DEG = 8.0          # std. dev. of the glow
GROUND_BLEND = 0.08         # d_z below the horizon where the ground colour is reached (~5 deg)
BACKGROUND_STEP_RAD = 0.0028   # sky sampling step of background_srgb_uint8 (4 px at fx = 1437)
_SUN_RIM_SAMPLES = 16       # directions on the disc's rim projected to find its pixel window


def _check_kind(env: Environment) -> None:
    if env.kind not in ("procedural", "hdri"):
        raise NotImplementedError(f"environment kind {env.kind!r} is not supported by the "
                                  f"rasteriser backends (only 'procedural' and 'hdri')")
    if env.kind == "hdri" and not env.hdri_path:
        raise ValueError("an environment of kind 'hdri' needs hdri_path")


def hdri_map_for(path: str, max_width_px: int | None = None) -> np.ndarray:
    """(H, W, 3) float32 linear map of ``path``, box-filtered to at most ``max_width_px``
    columns (kept 2:1) when it is wider: a texel per pixel or more avoids aliasing. The last
    downsampled map is kept (a run uses one image size)."""
    import cv2

    img = load_map(str(path))
    if max_width_px is None or img.shape[1] <= max_width_px:
        return img
    w = int(max_width_px)
    key = (str(path), w)
    hit = _DOWNSAMPLED.get(key)
    if hit is None:
        hit = cv2.resize(img, (w, max(1, img.shape[0] * w // img.shape[1])), interpolation=cv2.INTER_AREA)
        _DOWNSAMPLED.clear()
        _DOWNSAMPLED[key] = hit
    return hit


_DOWNSAMPLED: dict = {}


def _texel_per_pixel_width(K: Intrinsics) -> int:
    """Map width with about one texel per pixel at the image centre: 2 pi f texels around."""
    return int(np.ceil(2 * np.pi * max(K.fx, K.fy)))


def _hdri_pixel_maps(env: Environment, R_world_from_cam: np.ndarray, K: Intrinsics,
                     w_map: int, h_map: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) float32 map column and row (``cv2.remap`` coordinates: texel i at i) seen by
    each pixel centre of a camera: ray (x, y, 1) -> map frame -> (u, v) -> texels."""
    R = (yaw_matrix(env.yaw_deg).T @ R_world_from_cam).astype(np.float32)     # map <- camera
    x = ((np.arange(K.width_px) - K.cx) / K.fx).astype(np.float32)[None, :]   # (1, W)
    y = ((np.arange(K.height_px) - K.cy) / K.fy).astype(np.float32)[:, None]  # (H, 1)
    # The map-frame ray components are linear in (x, y, 1); no normalisation is needed for
    # the two angles.
    dx, dy, dz = (R[i, 0] * x + R[i, 1] * y + R[i, 2] for i in range(3))     # (H, W) each
    lon = np.arctan2(dy, dx)
    lat = np.arctan2(dz, np.hypot(dx, dy))
    mx = (np.float32(0.5) - lon * np.float32(1 / (2 * np.pi))) * np.float32(w_map) - np.float32(0.5)
    my = (np.float32(0.5) - lat * np.float32(1 / np.pi)) * np.float32(h_map) - np.float32(0.5)
    np.clip(my, 0.0, h_map - 1.0, out=my)          # no wrap over the poles
    return mx.astype(np.float32), my.astype(np.float32)


_SRGB_MAP: dict = {}


def _hdri_srgb_map(env: Environment, max_width_px: int) -> np.ndarray:
    """(h, w, 3) uint8 sRGB of the map times ``env.strength`` (the last one kept)."""
    key = (str(env.hdri_path), float(env.strength), int(max_width_px))
    hit = _SRGB_MAP.get(key)
    if hit is None:
        hit = linear_to_srgb_uint8(hdri_map_for(env.hdri_path, max_width_px) * np.float32(env.strength))
        _SRGB_MAP.clear()
        _SRGB_MAP[key] = hit
    return hit


def _hdri_radiance(env: Environment, d_world: np.ndarray, max_width_px: int | None = None) -> np.ndarray:
    """(..., 3) float32 linear radiance of an HDRI environment along (..., 3) world directions."""
    import cv2

    img = hdri_map_for(env.hdri_path, max_width_px)
    h, w = img.shape[:2]
    d = np.asarray(d_world, dtype=np.float64)
    shape = d.shape[:-1]
    d_map = d.reshape(-1, 3) @ yaw_matrix(env.yaw_deg)          # rows: R^T d, world -> map
    u, v = directions_to_uv(d_map)
    # Texel i has its centre at u = (i + 0.5) / W; remap puts texel i at coordinate i.
    n = len(d_map)
    cols = 1024                                                   # remap's maps: < 32767 rows and columns
    pad = -n % cols
    mx = np.pad(u * w - 0.5, (0, pad)).astype(np.float32).reshape(-1, cols)
    my = np.pad(np.clip(v * h - 0.5, 0.0, h - 1.0), (0, pad)).astype(np.float32).reshape(-1, cols)
    out = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP).reshape(-1, 3)[:n]
    return (out * np.float32(env.strength)).reshape(*shape, 3)


def _sky_from_elevation(env: Environment, sin_elev: np.ndarray) -> np.ndarray:
    """(..., 3) float32 linear sky without the sun, from (...,) float32 d_z = sin(elevation)."""
    zen, hor, gnd = (srgb_to_linear(c) for c in (env.zenith_rgb, env.horizon_rgb, env.ground_rgb))
    sin_elev = np.asarray(sin_elev, dtype=np.float32)
    up = np.sqrt(np.clip(sin_elev, 0.0, 1.0))                            # 0 at/below horizon
    down = np.clip(sin_elev * np.float32(-1.0 / GROUND_BLEND), 0.0, 1.0)  # 0 at/above horizon
    down = down * down * (3.0 - 2.0 * down)                               # smoothstep
    # At most one of (up, down) is nonzero, so one blend formula covers both hemispheres.
    out = np.multiply.outer(up, zen - hor)
    out += np.multiply.outer(down, gnd - hor)
    out += hor
    return out
def _sun(env: Environment, cos_angle: np.ndarray) -> np.ndarray:
    """(..., 3) float32 linear sun disc + glow from (...,) cosine of the angle to the sun."""
    theta2 = np.maximum(2.0 * (1.0 - cos_angle), 0.0)                       # ~ angle^2, rad^2
    r0 = np.deg2rad(SUN_RADIUS_DEG - SUN_EDGE_DEG)
    r1 = np.deg2rad(SUN_RADIUS_DEG)
    disc = np.clip((r1 * r1 - theta2) / (r1 * r1 - r0 * r0), 0.0, 1.0)
    glow = np.exp(-theta2 / (2.0 * np.deg2rad(SUN_GLOW_DEG) ** 2))
    w = (SUN_DISC_GAIN * disc + SUN_GLOW_GAIN * glow).astype(np.float32)
    return w[..., None] * srgb_to_linear(env.sun_rgb)


def radiance(env: Environment, directions_world: np.ndarray, *, sun: bool = True) -> np.ndarray:
    """Environment radiance seen along world directions.

    Parameters
    ----------
    env : Environment
        ``kind`` "procedural" or "hdri" (see the module docstring).
    directions_world : (..., 3) float
        Unit directions in the world frame (z up), from the scene outwards.
    sun : bool
        Include the sun disc and glow.

    Returns
    -------
    (..., 3) float32
        Linear RGB radiance.
    """
    _check_kind(env)
    if env.kind == "hdri":
        return _hdri_radiance(env, directions_world)
    d = np.asarray(directions_world, dtype=np.float32)
    out = _sky_from_elevation(env, d[..., 2])
    if sun:
        s = np.asarray(env.sun_direction, dtype=np.float32)
        out = out + _sun(env, d @ (s / np.linalg.norm(s)))
    return out * np.float32(env.strength)


def background_image(env: Environment, T_world_from_cam: np.ndarray,
                     intrinsics: Intrinsics) -> np.ndarray:
    """The environment as seen through a camera, one ray per pixel centre.

    Parameters
    ----------
    env : Environment
        ``kind`` "procedural" or "hdri" (see the module docstring).
    T_world_from_cam : (4, 4) float64
        Camera pose, OpenCV camera frame -> world, metres.
    intrinsics : Intrinsics
        Pixel (i, j) has its centre at (u, v) = (i, j).

    Returns
    -------
    (H, W, 3) float32
        Linear RGB radiance.
    """
    _check_kind(env)
    K = intrinsics
    R = np.asarray(T_world_from_cam, dtype=np.float64)[:3, :3]
    x = ((np.arange(K.width_px) - K.cx) / K.fx).astype(np.float32)[None, :]   # (1, W)
    y = ((np.arange(K.height_px) - K.cy) / K.fy).astype(np.float32)[:, None]  # (H, 1)
    if env.kind == "hdri":
        import cv2
        img = hdri_map_for(env.hdri_path, _texel_per_pixel_width(K))
        mx, my = _hdri_pixel_maps(env, R, K, img.shape[1], img.shape[0])
        out = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        return out * np.float32(env.strength)
    inv_norm = 1.0 / np.sqrt(x * x + y * y + 1.0)                           # (H, W)
    # Only two components of the world ray are needed: its z, and its cosine to the sun.
    # Both are linear in the camera ray (x, y, 1), so no (H, W, 3) array is formed.
    rz = R[2].astype(np.float32)
    sin_elev = (rz[0] * x + rz[1] * y + rz[2]) * inv_norm                   # (H, W)
    out = _sky_from_elevation(env, sin_elev)
    s = np.asarray(env.sun_direction, dtype=np.float64)
    s_cam = (R.T @ (s / np.linalg.norm(s))).astype(np.float32)               # sun in the camera
    cos_sun = (s_cam[0] * x + s_cam[1] * y + s_cam[2]) * inv_norm
    if np.any(cos_sun > np.cos(np.deg2rad(5 * SUN_GLOW_DEG))):               # skip when far away
        out += _sun(env, cos_sun)
    out *= np.float32(env.strength)
    return out


def _sun_window(env: Environment, R_world_from_cam: np.ndarray, K: Intrinsics,
                margin_px: float) -> tuple[int, int, int, int] | None:
    """Pixel box (x0, y0, x1, y1), end-exclusive, that holds the sun disc plus ``margin_px``,
    or ``None`` when no pixel of the image sees the disc."""
    s = R_world_from_cam.T @ np.asarray(env.sun_direction, dtype=np.float64)
    s /= np.linalg.norm(s)                                                 # sun, camera frame
    e1 = np.cross(s, [1.0, 0.0, 0.0] if abs(s[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(s, e1)
    a = np.deg2rad(SUN_RADIUS_DEG)
    phi = np.linspace(0.0, 2.0 * np.pi, _SUN_RIM_SAMPLES, endpoint=False)[:, None]
    rim = np.cos(a) * s + np.sin(a) * (np.cos(phi) * e1 + np.sin(phi) * e2)   # (16, 3)
    if rim[:, 2].min() < 0.05:     # > 87 deg off the optical axis: outside any pinhole image
        return None
    u = K.fx * rim[:, 0] / rim[:, 2] + K.cx
    v = K.fy * rim[:, 1] / rim[:, 2] + K.cy
    # The rim polygon is inscribed in the projected disc, ~2% of its radius inside: margin_px.
    x0, x1 = max(int(np.floor(u.min() - margin_px)), 0), min(int(np.ceil(u.max() + margin_px)) + 1, K.width_px)
    y0, y1 = max(int(np.floor(v.min() - margin_px)), 0), min(int(np.ceil(v.max() + margin_px)) + 1, K.height_px)
    return (x0, y0, x1, y1) if x0 < x1 and y0 < y1 else None


def background_srgb_uint8(env: Environment, T_world_from_cam: np.ndarray, intrinsics: Intrinsics,
                          step_px: int | None = None) -> np.ndarray:
    """:func:`background_image` encoded as 8-bit sRGB, fast.

    The sky and glow are evaluated at the centre of every ``step_px`` x ``step_px`` block and
    interpolated bilinearly (in sRGB); the pixels within ``step_px + 2`` of the sun disc are
    evaluated exactly. Against the exact image codes differ by <= 2 (measured; the largest
    errors are right at the horizon, where the sky's sqrt(d_z) blend is steep).

    Parameters
    ----------
    env : Environment
        ``kind`` "procedural" or "hdri" (see the module docstring).
    T_world_from_cam : (4, 4) float64
        Camera pose, OpenCV camera frame -> world, metres.
    intrinsics : Intrinsics
        Pixel (i, j) has its centre at (u, v) = (i, j).
    step_px : int | None
        Sampling step of the sky, pixels (1 = every pixel); default: the pixels in
        :data:`BACKGROUND_STEP_RAD` at the focal length, at least 1.

    Returns
    -------
    (H, W, 3) uint8
        sRGB.
    """
    import cv2
    _check_kind(env)
    if env.kind == "hdri":
        # The map is encoded to 8-bit sRGB once per (map, strength) and the pixels interpolate
        # its codes: on the 1k studio map >= 98% of pixels within 1 code of the exact image,
        # 99% within 3; the rest at lamp edges, where sRGB and linear interpolation differ.
        K = intrinsics
        srgb = _hdri_srgb_map(env, _texel_per_pixel_width(K))
        mx, my = _hdri_pixel_maps(env, np.asarray(T_world_from_cam, dtype=np.float64)[:3, :3], K,
                                  srgb.shape[1], srgb.shape[0])
        return cv2.remap(srgb, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    K = intrinsics
    s = max(1, int(min(K.fx, K.fy) * BACKGROUND_STEP_RAD)) if step_px is None else int(step_px)
    w, h = -(-K.width_px // s), -(-K.height_px // s)
    # Low-resolution pixel i samples the ray of u = s i + (s - 1) / 2, the centre of its block:
    # where cv2.resize (INTER_LINEAR, pixel-centre aligned) puts it when scaling by exactly s.
    coarse = Intrinsics(w, h, K.fx / s, K.fy / s, (K.cx - 0.5 * (s - 1)) / s, (K.cy - 0.5 * (s - 1)) / s)
    low = linear_to_srgb_uint8(background_image(env, T_world_from_cam, coarse))   # (h, w, 3)
    out = cv2.resize(low, (w * s, h * s), interpolation=cv2.INTER_LINEAR)[:K.height_px, :K.width_px]
    out = np.ascontiguousarray(out)
    box = _sun_window(env, np.asarray(T_world_from_cam, dtype=np.float64)[:3, :3], K, s + 2.0)
    if box is not None:
        x0, y0, x1, y1 = box
        win = Intrinsics(x1 - x0, y1 - y0, K.fx, K.fy, K.cx - x0, K.cy - y0)
        out[y0:y1, x0:x1] = linear_to_srgb_uint8(background_image(env, T_world_from_cam, win))
    return out


def _fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) float64 nearly uniform unit directions."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5.0 ** 0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def ambient_rgb(env: Environment, n_directions: int = 1024) -> np.ndarray:
    """Ambient light for rasterisers: the environment's mean radiance over all directions.

    HDRI: the map's power less its key light, as uniform radiance (:mod:`lvs6d.hdri.lighting`).
    The sun is left out (backends add it as a directional light). A diffuse surface lit by a
    uniform environment of radiance L reflects albedo * L, which is how rasterisers (pyrender:
    ``base_color * ambient_light``) apply it.

    Returns
    -------
    (3,) float64
        Linear RGB.
    """
    _check_kind(env)
    if env.kind == "hdri":
        return np.asarray(lighting_of(str(env.hdri_path)).ambient_rgb, dtype=np.float64) * env.strength
    return radiance(env, _fibonacci_sphere(n_directions), sun=False).mean(axis=0).astype(np.float64)
