"""A fast PNG encoder for the dataset's images (8-bit RGB / grey, 16-bit grey).

Why not OpenCV's or Pillow's: libpng tries every row filter per row, which costs ~160 ms for
a 1920 x 1200 RGB image and ~14 ms for a mask that is almost all zeros. Rendered images
compress nearly as well with one fixed filter: here every row uses PNG's "Sub" filter
(each byte minus the byte one pixel to its left, computed in numpy), then zlib. At zlib level 1
that is ~60 ms for the RGB image (~8 % larger files), ~17 ms for a depth image and ~4 ms for
a mask (measured on this 2-core machine), and zlib releases the GIL, so encoder threads run in
parallel. Output is a standard PNG (any reader decodes it) and deterministic bytes.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_FILTER_SUB = 1
_COLOR_TYPE = {1: 0, 3: 2}  # channels -> PNG colour type (grey, RGB)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode_png(image: np.ndarray, level: int = 1) -> bytes:
    """PNG bytes of (H, W) uint8 / uint16 or (H, W, 3) uint8 ``image`` at zlib ``level`` (0-9)."""
    img = np.ascontiguousarray(image)
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in _COLOR_TYPE):
        raise ValueError(f"PNG needs (H, W) or (H, W, 3) data, got shape {img.shape}")
    if img.dtype not in (np.uint8, np.uint16) or (img.ndim == 3 and img.dtype != np.uint8):
        raise ValueError(f"PNG needs uint8 (grey or RGB) or uint16 (grey), got {img.dtype} {img.shape}")
    h, w = img.shape[:2]
    channels = 1 if img.ndim == 2 else 3
    bit_depth = 8 * img.dtype.itemsize
    raw = img.astype(img.dtype.newbyteorder(">"), copy=False).view(np.uint8).reshape(h, -1)
    bpp = channels * img.dtype.itemsize          # bytes per pixel: the Sub filter's offset
    rows = np.empty((h, raw.shape[1] + 1), np.uint8)
    rows[:, 0] = _FILTER_SUB
    rows[:, 1:bpp + 1] = raw[:, :bpp]
    np.subtract(raw[:, bpp:], raw[:, :-bpp], out=rows[:, bpp + 1:])  # wraps mod 256, as PNG wants
    header = struct.pack(">IIBBBBB", w, h, bit_depth, _COLOR_TYPE[channels], 0, 0, 0)
    return (_SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(rows.tobytes(), int(level)))
            + _chunk(b"IEND", b""))
