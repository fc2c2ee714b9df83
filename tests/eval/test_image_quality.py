"""PSNR and SSIM against their definitions on images whose answer is known in closed form."""

import numpy as np
import pytest

from lvs6d.eval.image_quality import mse, psnr, ssim


def _image(seed=0, shape=(60, 80, 3)):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:shape[0], 0:shape[1]]
    base = (96 + 60 * np.sin(x / 7.0) + 40 * np.cos(y / 5.0))[..., None] + rng.normal(0, 8, shape)
    return np.clip(base, 0, 255).astype(np.uint8)


def test_psnr_of_identical_images_is_infinite_and_of_a_known_error_is_the_formula():
    img = _image()
    assert psnr(img, img) == float("inf")
    assert ssim(img, img) == pytest.approx(1.0)
    # A checkerboard of +-d on mid-grey: every pixel is off by exactly d, MSE = d^2.
    for d in (1, 3, 10):
        ref = np.full((40, 50), 128, np.uint8)
        sign = np.where((np.add.outer(np.arange(40), np.arange(50)) % 2) == 0, 1, -1)
        noisy = (ref.astype(int) + d * sign).astype(np.uint8)
        assert mse(noisy, ref) == pytest.approx(d * d)
        assert psnr(noisy, ref) == pytest.approx(10 * np.log10(255.0 ** 2 / d ** 2))
    # Stacks pool the squared error over all images.
    a, b = _image(1), _image(2)
    assert mse(np.stack([a, a]), np.stack([a, b])) == pytest.approx(mse(a, b) / 2)


def test_gaussian_noise_gives_the_psnr_of_its_variance():
    rng = np.random.default_rng(3)
    ref = np.full((300, 400), 120.0)
    sigma = 5.0
    noisy = ref + rng.normal(0, sigma, ref.shape)
    assert psnr(noisy, ref) == pytest.approx(10 * np.log10(255.0 ** 2 / sigma ** 2), abs=0.05)


def test_ssim_of_flat_images_is_the_luminance_term_and_falls_with_noise():
    # Flat images: no variance, so SSIM is (2 a b + C1) / (a^2 + b^2 + C1), C1 = (0.01 * 255)^2.
    c1 = (0.01 * 255) ** 2
    for a, b in ((100, 100), (100, 120), (30, 200)):
        x, y = np.full((20, 20), a, np.uint8), np.full((20, 20), b, np.uint8)
        assert ssim(x, y) == pytest.approx((2 * a * b + c1) / (a * a + b * b + c1))
    ref = _image(4)
    rng = np.random.default_rng(5)
    scores = [ssim(np.clip(ref + rng.normal(0, s, ref.shape), 0, 255), ref) for s in (1, 4, 16, 64)]
    assert all(s1 > s2 for s1, s2 in zip(scores, scores[1:])), scores
    assert scores[0] > 0.95 and scores[-1] < 0.5
    noisy = np.clip(ref + rng.normal(0, 8, ref.shape), 0, 255)
    assert ssim(noisy, ref) == pytest.approx(ssim(ref, noisy))


def test_bad_input_names_the_problem():
    with pytest.raises(ValueError, match="differ in shape"):
        psnr(np.zeros((4, 4)), np.zeros((4, 5)))
    with pytest.raises(ValueError, match="smaller than the 11-pixel window"):
        ssim(np.zeros((8, 30)), np.zeros((8, 30)))
    with pytest.raises(ValueError, match="expected an"):
        ssim(np.zeros((2, 20, 20, 3)), np.zeros((2, 20, 20, 3)))
