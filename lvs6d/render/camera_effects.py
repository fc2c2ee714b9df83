"""A real camera's flaws applied to a rendered 8-bit sRGB image, each drawn per image and recorded.

Renderers produce a perfect pinhole image of an ideally rectified pair; a real rig's images
are not. :func:`sample_pair_effects` draws, from an explicit generator, the parameters of one
stereo pair (a plain JSON-ready dict) and :func:`apply_effects` applies them; the image is a
pure function of (rendered image, record), so a user can re-create or undo what was done. With
``CameraEffectsRanges.enabled`` False (the default) nothing is drawn and the image is returned
unchanged.

The model, in the order applied (``docs/rendering.md``), on linear RGB (sRGB decoded):

1. rectification error, right view only: the image is resampled (bilinear) through the affine
   map ``A_recorded_from_ideal`` (2 x 3, pixels, OpenCV centres): a rotation by
   ``rotation_deg`` about the principal point (cx, cy) followed by a vertical shift ``dy_px``.
   A point at ideal right pixel p appears at A @ (p, 1). Ground truth (depth, masks,
   disparity) stays that of the ideal rectified pair: the record says how the RGB departs.
2. defocus: a Gaussian blur of standard deviation ``defocus_sigma_px`` (the lens slightly out
   of focus, one depth of field for the whole image).
3. vignetting: the lens's radial fall-off, gain 1 - ``vignetting`` * rho^2 with rho the
   distance to the principal point over the distance to the farthest image corner.
4. exposure and white balance: linear values times 2^``exposure_ev`` and per-channel
   ``white_balance_rgb`` gains (green 1).
5. sensor noise in linear units, Poisson-Gaussian (shot + read): x + sqrt(``shot_noise`` * x +
   ``read_noise``^2) * N(0, 1), drawn from ``noise_seed``; then clipped to [0, 1] (saturation).
6. sRGB encoding to 8 bits, then, when ``jpeg_quality`` > 0, a JPEG encode / decode at that
   quality (OpenCV's libjpeg, 4:2:0 chroma), as a real rig's compressed frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from lvs6d.render.color import linear_to_srgb_uint8, srgb_to_linear

VIEWS = ("left", "right")


@dataclass(frozen=True)
class CameraEffectsRanges:
    """The ranges the per-image parameters are drawn from (uniformly unless said).

    enabled : apply anything at all (default False: images stay as rendered).
    exposure_ev : (lo, hi) exposure offset, stops.
    white_balance : max relative change of the red and blue gains (green stays 1).
    shot_noise : (lo, hi) shot-noise variance per unit linear signal (1 / full-well electrons
        at unit gain: 0.002 is a sensor saturating at 500 e-).
    read_noise : (lo, hi) read-noise standard deviation, linear units.
    vignetting : (lo, hi) relative fall-off at the farthest corner.
    defocus_sigma_px : (lo, hi) Gaussian blur standard deviation, pixels.
    jpeg_quality : (lo, hi) integer JPEG quality 1..100 drawn per image; (0, 0) = no JPEG.
    rectification_dy_px : max absolute vertical offset of the right view, pixels.
    rectification_rotation_deg : max absolute in-plane rotation of the right view, degrees.
    """

    enabled: bool = False
    exposure_ev: tuple[float, float] = (-0.5, 0.5)
    white_balance: float = 0.08
    shot_noise: tuple[float, float] = (0.0005, 0.004)
    read_noise: tuple[float, float] = (0.001, 0.004)
    vignetting: tuple[float, float] = (0.05, 0.35)
    defocus_sigma_px: tuple[float, float] = (0.0, 0.8)
    jpeg_quality: tuple[int, int] = (0, 0)
    rectification_dy_px: float = 0.0
    rectification_rotation_deg: float = 0.0

    def __post_init__(self) -> None:
        def rng_ok(name, lo_min, hi_max):
            lo, hi = getattr(self, name)
            if not (lo_min <= lo <= hi <= hi_max):
                raise ValueError(f"camera effects: {name} must be ({lo_min} <= lo <= hi <= {hi_max}), "
                                 f"got {getattr(self, name)}")
        rng_ok("exposure_ev", -5.0, 5.0)
        rng_ok("shot_noise", 0.0, 0.1)
        rng_ok("read_noise", 0.0, 0.1)
        rng_ok("vignetting", 0.0, 0.9)
        rng_ok("defocus_sigma_px", 0.0, 10.0)
        lo, hi = self.jpeg_quality
        if not ((lo, hi) == (0, 0) or 1 <= lo <= hi <= 100):
            raise ValueError(f"camera effects: jpeg_quality must be (0, 0) (none) or 1 <= lo <= hi <= 100, "
                             f"got {self.jpeg_quality}")
        for name, top in (("white_balance", 0.5), ("rectification_dy_px", 10.0),
                          ("rectification_rotation_deg", 5.0)):
            if not 0.0 <= getattr(self, name) <= top:
                raise ValueError(f"camera effects: {name} must be in [0, {top}], got {getattr(self, name)}")

    @classmethod
    def from_config(cls, section) -> "CameraEffectsRanges":
        """From any object carrying these field names (a config section); missing ones default."""
        return cls(**{f.name: getattr(section, f.name) for f in fields(cls) if hasattr(section, f.name)})


def _u(rng: np.random.Generator, lo_hi) -> float:
    lo, hi = lo_hi
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def sample_view_effects(rng: np.random.Generator, ranges: CameraEffectsRanges) -> dict:
    """One image's sensor / lens / JPEG parameters (a JSON-ready dict; see the module docstring)."""
    wb = ranges.white_balance
    lo, hi = ranges.jpeg_quality
    return {"exposure_ev": _u(rng, ranges.exposure_ev),
            "white_balance_rgb": [_u(rng, (1 - wb, 1 + wb)), 1.0, _u(rng, (1 - wb, 1 + wb))],
            "shot_noise": _u(rng, ranges.shot_noise), "read_noise": _u(rng, ranges.read_noise),
            "vignetting": _u(rng, ranges.vignetting),
            "defocus_sigma_px": _u(rng, ranges.defocus_sigma_px),
            "jpeg_quality": 0 if hi == 0 else int(rng.integers(lo, hi + 1)),
            "noise_seed": int(rng.integers(0, 2**31 - 1))}


def rectification_matrix(dy_px: float, rotation_deg: float, cx: float, cy: float) -> np.ndarray:
    """(2, 3) float64 affine, ideal right pixel -> recorded pixel: rotate by ``rotation_deg``
    about (cx, cy) (positive: counter-clockwise on screen, i.e. from +x towards -y), shift by
    ``dy_px`` down (+v)."""
    t = math.radians(rotation_deg)
    c, s = math.cos(t), math.sin(t)
    R = np.array([[c, s], [-s, c]])   # image y points down: counter-clockwise on screen
    centre = np.array([cx, cy])
    offset = centre - R @ centre + np.array([0.0, dy_px])
    return np.hstack([R, offset[:, None]])


def sample_pair_effects(rng: np.random.Generator, ranges: CameraEffectsRanges, cx: float,
                        cy: float) -> dict | None:
    """The record of one stereo pair: {"left": view, "right": view, "rectification": {...}}, or
    None when ``ranges.enabled`` is False (nothing is drawn from ``rng`` then).

    cx, cy : principal point (pixels), the centre of the right view's rotation.
    """
    if not ranges.enabled:
        return None
    left = sample_view_effects(rng, ranges)
    right = sample_view_effects(rng, ranges)
    dy = _u(rng, (-ranges.rectification_dy_px, ranges.rectification_dy_px))
    rot = _u(rng, (-ranges.rectification_rotation_deg, ranges.rectification_rotation_deg))
    A = rectification_matrix(dy, rot, cx, cy)
    return {"left": left, "right": right,
            "rectification": {"dy_px": dy, "rotation_deg": rot, "cx": float(cx), "cy": float(cy),
                              "A_recorded_from_ideal": [float(x) for x in A.ravel()]}}


def _vignette_gain(h: int, w: int, strength: float, cx: float, cy: float) -> np.ndarray:
    """(H, W, 1) float32 gain 1 - strength * rho^2 (rho = 1 at the farthest corner)."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = (u - cx) ** 2 + (v - cy) ** 2
    corners = [(x - cx) ** 2 + (y - cy) ** 2 for x in (0, w - 1) for y in (0, h - 1)]
    return (1.0 - strength * r2 / max(corners))[..., None].astype(np.float32)


def apply_view_effects(image_srgb: np.ndarray, effects: dict, *, cx: float, cy: float,
                       rectification: dict | None = None) -> np.ndarray:
    """One image with ``effects`` (a :func:`sample_view_effects` record) applied.

    image_srgb : (H, W, 3) uint8 sRGB, as rendered. cx, cy : principal point, pixels.
    rectification : the pair's rectification record, for the right view (None: left view).
    Returns (H, W, 3) uint8 sRGB.
    """
    import cv2

    img = np.asarray(image_srgb)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"camera effects need an (H, W, 3) uint8 image, got {img.dtype} {img.shape}")
    h, w = img.shape[:2]
    x = srgb_to_linear(img)                                   # (H, W, 3) float32 linear
    if rectification is not None:
        A = np.asarray(rectification["A_recorded_from_ideal"], np.float64).reshape(2, 3)
        if not np.allclose(A, [[1, 0, 0], [0, 1, 0]]):
            x = cv2.warpAffine(x, A, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    sigma = float(effects["defocus_sigma_px"])
    if sigma > 0:
        x = cv2.GaussianBlur(x, (0, 0), sigmaX=sigma, sigmaY=sigma, borderType=cv2.BORDER_REFLECT)
    if effects["vignetting"] > 0:
        x = x * _vignette_gain(h, w, float(effects["vignetting"]), cx, cy)
    gain = (2.0 ** float(effects["exposure_ev"])) * np.asarray(effects["white_balance_rgb"], np.float32)
    x = x * gain.astype(np.float32)
    shot, read = float(effects["shot_noise"]), float(effects["read_noise"])
    if shot > 0 or read > 0:
        noise_rng = np.random.default_rng(int(effects["noise_seed"]))
        std = np.sqrt(shot * np.clip(x, 0.0, None) + read * read)
        x = x + std * noise_rng.standard_normal(x.shape, dtype=np.float32)
    out = linear_to_srgb_uint8(np.clip(x, 0.0, 1.0))
    q = int(effects["jpeg_quality"])
    if q > 0:
        ok, buf = cv2.imencode(".jpg", out[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, q])
        if not ok:
            raise RuntimeError("camera effects: OpenCV could not JPEG-encode the image")
        out = cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1].copy()
    return out


def apply_pair_effects(left_srgb: np.ndarray, right_srgb: np.ndarray, record: dict | None, *,
                       cx: float, cy: float) -> tuple[np.ndarray, np.ndarray]:
    """Both views with a :func:`sample_pair_effects` record applied (unchanged when None)."""
    if record is None:
        return left_srgb, right_srgb
    return (apply_view_effects(left_srgb, record["left"], cx=cx, cy=cy),
            apply_view_effects(right_srgb, record["right"], cx=cx, cy=cy,
                               rectification=record["rectification"]))


def build_camera_effects(section) -> CameraEffectsRanges:
    """Factory: the ranges of a config section (``render.camera_effects_*`` style fields)."""
    return CameraEffectsRanges.from_config(section)
