"""The fast PNG encoder: any reader decodes exactly what was written."""

import io

import cv2
import numpy as np
import pytest
from PIL import Image

from lvs6d.dataset.png import encode_png


@pytest.mark.parametrize("shape, dtype", [((37, 53), np.uint8), ((37, 53, 3), np.uint8), ((37, 53), np.uint16)])
@pytest.mark.parametrize("level", [0, 1, 9])
def test_round_trip_with_opencv_and_pillow(shape, dtype, level):
    rng = np.random.default_rng(0)
    img = rng.integers(0, np.iinfo(dtype).max + 1, shape, dtype=dtype)
    img[5:20, 10:30] = 0  # runs, as in masks
    data = encode_png(img, level)
    cv = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img.ndim == 3:
        cv = cv[:, :, ::-1]
    np.testing.assert_array_equal(cv, img)
    pil = np.asarray(Image.open(io.BytesIO(data)))
    np.testing.assert_array_equal(pil.astype(dtype), img)
    assert encode_png(img, level) == data  # deterministic bytes


def test_compresses_masks_and_rejects_bad_input():
    m = np.zeros((1200, 1920), np.uint8)
    m[500:700, 800:1100] = 255
    assert len(encode_png(m)) < 20_000
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((4, 4), np.float32))
    with pytest.raises(ValueError, match="shape"):
        encode_png(np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((4, 4, 3), np.uint16))


def _idat(data: bytes) -> bytes:
    """The IDAT payload of a PNG with one IDAT chunk (what encode_png writes)."""
    i = data.index(b"IDAT")
    n = int.from_bytes(data[i - 4:i], "big")
    return data[i + 4:i + 4 + n]


@pytest.mark.parametrize("level", [1, 6])
def test_leading_zero_rows_give_the_bytes_of_one_zlib_call(level):
    """The cached compressor states for leading zero rows change no byte: the IDAT is exactly
    zlib.compress of the filtered rows, for zero prefixes below, at and past the cache step."""
    import zlib

    from lvs6d.dataset.png import ZERO_ROWS_STEP, encode_mask_png

    rng = np.random.default_rng(7)
    h, w = 3 * ZERO_ROWS_STEP + 9, 203
    for first in (0, ZERO_ROWS_STEP - 1, ZERO_ROWS_STEP, 2 * ZERO_ROWS_STEP + 5, h):
        mask = np.zeros((h, w), bool)
        mask[first:first + 40, 30:150] = rng.random((min(40, h - first), 120)) < 0.7
        for img in (mask.astype(np.uint8) * 255, (mask * rng.integers(1, 65535, (h, w))).astype(np.uint16)):
            data = encode_png(img, level)
            idat = _idat(data)
            assert zlib.compress(zlib.decompress(idat), level) == idat
            np.testing.assert_array_equal(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED), img)
        # The boolean mask path writes the very bytes of the 0 / 255 image.
        assert encode_mask_png(mask, level) == encode_png(mask.astype(np.uint8) * 255, level)
    with pytest.raises(ValueError, match="bool"):
        encode_mask_png(np.zeros((4, 4), np.uint8))
