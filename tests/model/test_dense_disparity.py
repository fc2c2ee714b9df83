"""Dense disparity supervision of the UV plane: targets from depth maps, the loss, the wiring."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lvs6d.model.nets.dense_disparity import DenseDisparityHead, dense_disparity_loss, dense_disparity_targets
from lvs6d.model.nets.uvd import camera_to_uvd

K = torch.tensor([[[100.0, 0, 80], [0, 100.0, 50], [0, 0, 1]]])
BASE = torch.tensor([0.13])


def test_plane_gives_its_disparity_everywhere():
    depth = torch.full((1, 1, 100, 160), 1.2)
    disp, valid = dense_disparity_targets(depth, K, BASE, 10, 16, 0.25, 3.0)
    want = camera_to_uvd(torch.tensor([[[0.0, 0.0, 1.2]]]), K, BASE, (100, 160), 0.25, 3.0)[0, 0, 2]
    assert disp.shape == (1, 10, 16) and valid.all()
    assert torch.allclose(disp, want.expand_as(disp), atol=1e-5)


def test_background_and_out_of_range_cells_are_left_out():
    depth = torch.full((1, 1, 100, 160), 1.0)
    depth[..., :, :80] = 0.0         # left half: no surface (HDRI background)
    depth[..., :50, 80:] = 5.0       # top right: beyond z_max
    disp, valid = dense_disparity_targets(depth, K, BASE, 10, 16, 0.25, 3.0)
    assert not valid[0, :, :8].any() and not valid[0, :5, 8:].any() and valid[0, 5:, 8:].all()
    # a cell with a mix of two depths averages the disparities of its valid pixels only
    depth = torch.zeros(1, 1, 10, 10)
    depth[..., :, :6] = 0.5
    depth[..., :, 6:8] = 1.0
    disp, valid = dense_disparity_targets(depth, K, BASE, 1, 1, 0.25, 3.0)
    d = camera_to_uvd(torch.tensor([[[0.0, 0.0, 0.5], [0.0, 0.0, 1.0]]]), K, BASE, (10, 10), 0.25, 3.0)[0, :, 2]
    assert valid.item() and disp.item() == pytest.approx(float(0.75 * d[0] + 0.25 * d[1]), abs=1e-5)


def test_loss_is_zero_at_the_target_and_trains_the_plane():
    torch.manual_seed(0)
    head = DenseDisparityHead(16)
    plane = torch.randn(2, 16, 6, 8, requires_grad=True)
    pred = head(plane)
    assert pred.shape == (2, 6, 8) and ((pred > 0) & (pred < 1)).all()
    target = torch.rand(2, 6, 8)
    valid = torch.rand(2, 6, 8) > 0.3
    assert dense_disparity_loss(target, target, valid).item() == 0.0
    loss = dense_disparity_loss(pred, target, valid)
    loss.backward()
    assert loss.item() > 0 and plane.grad.abs().sum() > 0
    # nothing valid: zero, and still differentiable
    assert dense_disparity_loss(pred, target, torch.zeros_like(valid)).item() == 0.0


def test_real_frame_targets_and_the_model_output(tiny_dataset, test_cfg):
    """On a rendered frame: most cells have a valid target in [0, 1], not all the same; the
    model's head gives a map of the plane's size that the criterion trains."""
    from lvs6d.loaders import ItemContents, StereoSceneDataset, collate_stereo
    from lvs6d.model.nets.unipr import build_unipr
    from lvs6d.model.nets.vae import build_shape_vae
    from lvs6d.model.train.criterion import build_criterion
    from lvs6d.model.train.targets import build_target_builder

    d = test_cfg.detector
    assert d.dense_disparity  # the tiny preset (and so the test config) trains with it
    ds = StereoSceneDataset(tiny_dataset, resize=tuple(d.input_hw), n_shape_points=256,
                            contents=ItemContents(with_depth=True))
    batch = collate_stereo([ds[0]])
    disp, valid = dense_disparity_targets(batch["depth_left"], batch["K"], batch["baseline_m"], d.tpv_v, d.tpv_u,
                                          d.z_min_m, d.z_max_m)
    assert valid.float().mean() > 0.3 and (disp[valid] >= 0).all() and (disp[valid] <= 1).all()
    assert disp[valid].std() > 0  # objects and a tilted table: not one depth
    model = build_unipr(test_cfg, vae=build_shape_vae(test_cfg.vae))
    out = model(batch["image_left"], batch["image_right"], batch["K"], batch["baseline_m"])
    assert out[-1]["dense_disparity"].shape == (1, d.tpv_v, d.tpv_u)
    targets = build_target_builder(test_cfg, model.vae, None)(batch, np.random.default_rng(0))
    losses = build_criterion(test_cfg, model.vae)(out, targets)
    assert losses["loss_depth"] > 0
    losses["loss"].backward()
    assert model.dense_disparity.head[0].weight.grad.abs().sum() > 0
    # without depth in the batch the criterion says what is missing
    no_depth = [{k: v for k, v in t.items() if k != "depth_m"} for t in targets]
    with pytest.raises(ValueError, match="with_depth=True"):
        build_criterion(test_cfg, model.vae)(out, no_depth)
