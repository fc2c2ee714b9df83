"""The detector's UVD space: normalised image position and disparity <-> metres in the left camera.

Coordinates are normalised to [0, 1]: ``u_n = (u + 0.5) / W`` and ``v_n = (v + 0.5) / H``
(OpenCV pixel centres, so 0 and 1 are the image edges and ``2 u_n - 1`` is the ``grid_sample``
coordinate with ``align_corners=False``); ``d_n = (d - d_min) / (d_max - d_min)`` with the
disparity d = fx * B / z in pixels and [d_min, d_max] the disparities of [z_max_m, z_min_m].
A point at normalised (u, v, d) shows in the right view at u - d (pixels), same v.
"""

from __future__ import annotations

import torch


def disparity_range_px(K: torch.Tensor, baseline_m: torch.Tensor, z_min_m: float,
                       z_max_m: float) -> tuple[torch.Tensor, torch.Tensor]:
    """K (B, 3, 3), baseline (B,) -> (d_min, d_max) (B,) pixels: disparities at z_max_m and z_min_m."""
    fb = K[:, 0, 0] * baseline_m
    return fb / z_max_m, fb / z_min_m


def normalised_disparity(z_m: torch.Tensor, K: torch.Tensor, baseline_m: torch.Tensor, z_min_m: float,
                         z_max_m: float) -> torch.Tensor:
    """Depths z (B, ...) metres -> normalised disparity d_n (B, ...) (not clamped); K (B, 3, 3), baseline (B,)."""
    shape = (-1,) + (1,) * (z_m.dim() - 1)
    d_min, d_max = disparity_range_px(K, baseline_m, z_min_m, z_max_m)
    d = (K[:, 0, 0] * baseline_m).view(shape) / z_m
    return (d - d_min.view(shape)) / (d_max - d_min).view(shape)


def camera_to_uvd(points_m: torch.Tensor, K: torch.Tensor, baseline_m: torch.Tensor, image_hw: tuple[int, int],
                  z_min_m: float, z_max_m: float) -> torch.Tensor:
    """points (B, N, 3) metres, left camera frame -> (B, N, 3) normalised (u, v, d)."""
    H, W = image_hw
    x, y, z = points_m.unbind(-1)
    z = z.clamp(min=1e-6)
    fx, fy = K[:, 0, 0, None], K[:, 1, 1, None]
    cx, cy = K[:, 0, 2, None], K[:, 1, 2, None]
    u = fx * x / z + cx
    v = fy * y / z + cy
    return torch.stack([(u + 0.5) / W, (v + 0.5) / H, normalised_disparity(z, K, baseline_m, z_min_m, z_max_m)], -1)


def uvd_to_camera(uvd: torch.Tensor, K: torch.Tensor, baseline_m: torch.Tensor, image_hw: tuple[int, int],
                  z_min_m: float, z_max_m: float) -> torch.Tensor:
    """(B, N, 3) normalised (u, v, d) -> (B, N, 3) metres, left camera frame (z = fx B / d)."""
    H, W = image_hw
    fx, fy = K[:, 0, 0, None], K[:, 1, 1, None]
    cx, cy = K[:, 0, 2, None], K[:, 1, 2, None]
    d_min, d_max = disparity_range_px(K, baseline_m, z_min_m, z_max_m)
    u = uvd[..., 0] * W - 0.5
    v = uvd[..., 1] * H - 0.5
    d = (d_min[:, None] + uvd[..., 2] * (d_max - d_min)[:, None]).clamp(min=1e-6)
    z = fx * baseline_m[:, None] / d
    return torch.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], -1)


def right_view_u(uvd: torch.Tensor, K: torch.Tensor, baseline_m: torch.Tensor, image_w: int,
                 z_min_m: float, z_max_m: float) -> torch.Tensor:
    """Normalised u in the right view of normalised (u, v, d): uvd (B, ..., 3) -> (B, ...)."""
    d_min, d_max = disparity_range_px(K, baseline_m, z_min_m, z_max_m)
    shape = (-1,) + (1,) * (uvd.dim() - 2)
    d_px = d_min.view(shape) + uvd[..., 2] * (d_max - d_min).view(shape)
    return uvd[..., 0] - d_px / image_w


def inverse_sigmoid(x: torch.Tensor, eps: float = 1e-5) -> torch.Tensor:
    """logit of x clamped to [eps, 1 - eps] (Deformable DETR's reference refinement)."""
    x = x.clamp(eps, 1 - eps)
    return torch.log(x / (1 - x))


SCALE_REF_M = 0.1
"""The log-scale head predicts log(scale_m / SCALE_REF_M): 0 is a 10 cm bounding-sphere radius."""
