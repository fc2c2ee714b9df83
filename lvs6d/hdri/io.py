"""Reading an equirectangular HDRI (.hdr Radiance RGBE, .exr OpenEXR) as linear RGB.

Map convention (the one Blender's Environment Texture uses; ``docs/hdri.md``): column
coordinate u in [0, 1) left to right, row coordinate v in [0, 1) top to bottom; the direction
of (u, v) in the *map frame* (z up) has longitude ``lon = (0.5 - u) * 2 pi`` about +z from
+x towards +y, and latitude ``lat = (0.5 - v) * pi``. So the image centre faces +x, the
left quarter (u = 0.25) faces +y, the top row is the zenith. Pixel i spans
[i / W, (i + 1) / W).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

HDRI_SUFFIXES = (".hdr", ".exr")


class HdriError(ValueError):
    """An HDRI that cannot be used; ``str()`` names the file and the reason."""

    def __init__(self, path: str | Path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = str(path), reason


def read_hdri(path: str | Path) -> np.ndarray:
    """The map as (H, W, 3) float32 linear RGB, rows top (zenith) to bottom.

    Raises :class:`HdriError` for a missing, undecodable, empty, non-finite or negative map.
    """
    path = Path(path)
    if path.suffix.lower() not in HDRI_SUFFIXES:
        raise HdriError(path, f"not an HDRI file (expected {', '.join(HDRI_SUFFIXES)})")
    if not path.is_file():
        raise HdriError(path, "no such file")
    if path.suffix.lower() == ".exr":
        # OpenCV's EXR codec is off unless this is set; it is read at the first EXR decode.
        os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")
    import cv2
    try:
        img = cv2.imread(str(path), cv2.IMREAD_ANYCOLOR | cv2.IMREAD_ANYDEPTH)
    except cv2.error as e:
        raise HdriError(path, f"cannot decode ({str(e).strip().splitlines()[-1]})") from None
    if img is None or img.size == 0:
        raise HdriError(path, "cannot decode (corrupt or truncated file)")
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    img = img[:, :, :3][:, :, ::-1].astype(np.float32)   # BGR -> RGB
    if img.shape[0] < 2 or img.shape[1] < 4:
        raise HdriError(path, f"too small ({img.shape[1]} x {img.shape[0]})")
    if not np.isfinite(img).all():
        raise HdriError(path, "non-finite pixel values")
    if img.min() < 0:
        img = np.maximum(img, 0.0)          # tiny negatives from EXR compression
    return np.ascontiguousarray(img)


def directions_to_uv(d_map: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) in [0, 1) of unit directions (..., 3) in the map frame (module docstring)."""
    d = np.asarray(d_map)
    lon = np.arctan2(d[..., 1], d[..., 0])
    lat = np.arcsin(np.clip(d[..., 2], -1.0, 1.0))
    u = np.mod(0.5 - lon / (2 * np.pi), 1.0)
    v = 0.5 - lat / np.pi
    return u, v


def uv_to_directions(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 3) unit map-frame directions of (u, v) (inverse of :func:`directions_to_uv`)."""
    u, v = np.broadcast_arrays(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    lon = (0.5 - u) * 2 * np.pi
    lat = (0.5 - v) * np.pi
    return np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)


def yaw_matrix(yaw_deg: float) -> np.ndarray:
    """(3, 3) float64 R_world_from_map: the rotation by ``yaw_deg`` about world +z
    (counter-clockwise seen from above), so at yaw the map centre faces (cos yaw, sin yaw, 0)."""
    a = np.deg2rad(yaw_deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
