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
