"""The box classifier's pooling (RoIAlign in plain PyTorch) and projected sphere boxes."""

from __future__ import annotations

import pytest
import torch

from lvs6d.model.classifier import crop_pool, sphere_box_xyxy


def test_crop_pool_is_the_mean_of_bilinear_samples_in_each_bin():
    torch.manual_seed(0)
    # a map that is linear in x and y: a bilinear sample is exact, so each bin's mean is the
    # value at the bin centre (in cell coordinates, pixel centres at i + 0.5)
    h, w, stride = 6, 8, 4.0
    yy, xx = torch.meshgrid(torch.arange(h) + 0.5, torch.arange(w) + 0.5, indexing="ij")
    feat = torch.stack([xx, yy, 2 * xx - yy]).float()                              # (3, h, w)
    box = torch.tensor([[4.0, 6.0, 20.0, 18.0]])                                    # pixels
    got = crop_pool(feat, box, stride=stride, out=2)
    bx = box[0] / stride
    for i in range(2):
        for j in range(2):
            cx = bx[0] + (j + 0.5) / 2 * (bx[2] - bx[0])
            cy = bx[1] + (i + 0.5) / 2 * (bx[3] - bx[1])
            assert torch.allclose(got[0, :, i, j], torch.tensor([cx, cy, 2 * cx - cy]), atol=1e-5)


def test_sphere_box_is_the_projected_extent():
    K = torch.tensor([[500.0, 0, 320], [0, 400.0, 240], [0, 0, 1]])
    box = sphere_box_xyxy(torch.tensor([[0.1, -0.05, 1.0]]), torch.tensor([0.2]), K)
    assert torch.allclose(box, torch.tensor([[370 - 100.0, 220 - 80.0, 370 + 100.0, 220 + 80.0]]))
