"""Dense UV proposals: targets, selection of the decoder's first reference points, losses."""

from __future__ import annotations

import torch

from lvs6d.model.nets.proposals import UVProposals, proposal_losses, proposal_targets

H, W, NV, NU = 112, 168, 8, 12


def _targets():
    K = torch.tensor([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])
    uvd = torch.tensor([[0.20, 0.30, 0.40], [0.71, 0.62, 0.25], [0.93, 0.11, 0.80]])
    one = {"uvd": uvd, "center_m": torch.tensor([[0.0, 0.0, 0.8]] * 3), "scale_m": torch.tensor([0.05, 0.1, 0.02]),
           "K": K}
    empty = {"uvd": torch.zeros(0, 3), "center_m": torch.zeros(0, 3), "scale_m": torch.zeros(0), "K": K}
    return [one, empty]


def test_targets_mark_each_centre_cell():
    targets = _targets()
    t = proposal_targets(targets, (H, W), NV, NU)
    assert t["heat"].shape == (2, NV, NU) and t["offset"].shape == (2, 2, NV, NU)
    assert int(t["mask"][0].sum()) == 3 and not t["mask"][1].any() and float(t["heat"][1].max()) == 0.0
    assert torch.equal(t["heat"][0] >= 1.0, t["mask"][0])
    assert float(t["heat"].max()) <= 1.0 and float(t["heat"].min()) >= 0.0
    assert float(t["offset"][t["mask"][:, None].expand_as(t["offset"])].abs().max()) <= 0.5 + 1e-6
    # the centre cell plus its offset is the centre's projection, in normalised units
    iy, ix = torch.nonzero(t["mask"][0], as_tuple=True)
    u = (ix + 0.5 + t["offset"][0, 0, iy, ix]) / NU
    v = (iy + 0.5 + t["offset"][0, 1, iy, ix]) / NV
    got = sorted(zip(u.tolist(), v.tolist(), t["disp"][0, iy, ix].tolist()))
    want = sorted(map(tuple, targets[0]["uvd"].tolist()))
    assert torch.allclose(torch.tensor(got), torch.tensor(want), atol=1e-5)


def test_neighbour_cells_regress_their_nearest_centre():
    targets = _targets()
    t = proposal_targets(targets, (H, W), NV, NU, radius=1)
    assert torch.equal(t["mask"] & t["reg_mask"], t["mask"]) and int(t["reg_mask"][0].sum()) > 3
    assert not t["reg_mask"][1].any()
    assert float(t["offset"].abs().max()) <= 1.5 + 1e-6
    uvd = targets[0]["uvd"]
    iy, ix = torch.nonzero(t["reg_mask"][0], as_tuple=True)
    u = (ix + 0.5 + t["offset"][0, 0, iy, ix]) / NU
    v = (iy + 0.5 + t["offset"][0, 1, iy, ix]) / NV
    cell_uv = torch.stack([(ix + 0.5) / NU, (iy + 0.5) / NV], -1)
    for k in range(len(ix)):
        # every regression cell points at a true centre, the nearest one, with that centre's disparity
        err = (uvd[:, :2] - torch.stack([u[k], v[k]])).abs().sum(-1)
        j = int(err.argmin())
        assert float(err[j]) < 1e-5 and float(t["disp"][0, iy[k], ix[k]]) == float(uvd[j, 2])
        scaled = (uvd[:, :2] - cell_uv[k]) * torch.tensor([NU, NV])
        assert j == int((scaled ** 2).sum(-1).argmin())
    # radius 0: CenterNet's centre cells only
    t0 = proposal_targets(targets, (H, W), NV, NU, radius=0)
    assert torch.equal(t0["reg_mask"], t0["mask"])


def test_perfect_dense_outputs_select_the_centres_first_and_score_low_loss():
    targets = _targets()
    t = proposal_targets(targets, (H, W), NV, NU)
    head = UVProposals(dim=16, n_queries=10, tpv_u=NU, tpv_v=NV)
    logit = torch.where(t["mask"], torch.tensor(8.0), torch.log(t["heat"].clamp(1e-4, 0.9)) - 4.0)
    perfect = {"heat_logits": logit, "offset": t["offset"], "disp": t["disp"]}
    q, ref = head.select(perfect, torch.randn(2, 16, NV, NU))
    assert q.shape == (2, 10, 16) and ref.shape == (2, 10, 3)
    assert float(ref.min()) >= 0.0 and float(ref.max()) <= 1.0
    # the three centres are the three best proposals of image 0
    first = sorted(map(tuple, ref[0, :3].tolist()))
    assert torch.allclose(torch.tensor(first), torch.tensor(sorted(map(tuple, targets[0]["uvd"].tolist()))), atol=1e-5)
    good = proposal_losses(perfect, t, 3.0)
    with torch.no_grad():
        bad = proposal_losses(head(torch.randn(2, 16, NV, NU)), t, 3.0)
    assert all(torch.isfinite(v) for v in bad.values())
    assert float(good["loss_offset"]) < 1e-6 and float(good["loss_disp"]) < 1e-6
    assert float(good["loss_heat"]) < float(bad["loss_heat"])


def test_gradients_reach_the_head_and_the_plane():
    targets = _targets()
    head = UVProposals(dim=16, n_queries=10, tpv_u=NU, tpv_v=NV)
    plane = torch.randn(2, 16, NV, NU, requires_grad=True)
    dense = head(plane)
    q, _ = head.select(dense, plane)
    loss = sum(proposal_losses(dense, proposal_targets(targets, (H, W), NV, NU), 3.0).values()) + q.square().mean()
    loss.backward()
    assert plane.grad is not None and float(plane.grad.abs().sum()) > 0
    assert all(p.grad is not None for p in head.parameters())


def test_too_many_queries_for_the_plane_is_refused():
    import pytest

    with pytest.raises(ValueError, match="UV cells"):
        UVProposals(dim=16, n_queries=NU * NV + 1, tpv_u=NU, tpv_v=NV)
