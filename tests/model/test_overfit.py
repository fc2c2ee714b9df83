"""The VAE overfits one shape, the detector overfits one scene (test-sized settings, fixed seeds)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from lvs6d.model.infer.mesh import extract_mesh
from lvs6d.model.nets.unipr import build_unipr
from lvs6d.model.nets.vae import build_shape_vae
from lvs6d.model.train.criterion import build_criterion
from lvs6d.model.train.engine import make_optimizer
from lvs6d.model.train.targets import ShapeQueryBank, build_target_builder

pytestmark = pytest.mark.slow  # trains a model for tens of seconds


def test_vae_overfits_one_shape(tiny_dataset, test_cfg):
    import trimesh

    pytest.importorskip("mcubes")  # the model extra's marching cubes

    from lvs6d.loaders.shape_dataset import build_shape_dataset

    torch.manual_seed(0)
    ds = build_shape_dataset(tiny_dataset, seed=0, n_query=2048)  # pose-aware: a rotated item
    item = ds[3]
    vae = build_shape_vae(replace(test_cfg.vae, n_subsample=128))
    opt = torch.optim.AdamW(vae.parameters(), lr=1e-3)
    s, q, occ = item["surface_points"][None], item["query_points"][None], item["occupancy"][None]
    gen = torch.Generator().manual_seed(0)
    for _ in range(450):
        loss = vae.loss(vae(s, q, gen), occ, 1024).total
        opt.zero_grad()
        loss.backward()
        opt.step()
    vae.eval()
    with torch.no_grad():
        mean, _ = vae.encode(s)
        pred = vae.decode(mean, q)[0] > 0
    gt = occ[0] > 0.5
    iou = float((pred & gt).sum() / (pred | gt).sum())
    assert iou > 0.9, iou
    # its mesh: closed, inside the unit ball, near the item's surface points
    m = extract_mesh(vae, mean[0], 32)
    mesh = trimesh.Trimesh(m.vertices, m.faces)
    assert mesh.is_watertight and mesh.volume > 0
    # inside the ball up to one grid cell (an edge from a corner inside to one outside the ball)
    assert np.linalg.norm(m.vertices, axis=1).max() <= 1.0 + 2.0 / 31
    _, dist, _ = trimesh.proximity.closest_point(mesh, item["surface_points"].numpy()[:300])
    assert np.median(dist) < 0.05


def test_detector_overfits_one_scene(tiny_dataset, test_cfg):
    from lvs6d.loaders import ItemContents, StereoSceneDataset, collate_stereo

    torch.manual_seed(0)
    cfg = replace(test_cfg, train=replace(test_cfg.train, steps=500, lr=2e-3, warmup_steps=10, min_lr_ratio=0.01))
    model = build_unipr(cfg, vae=build_shape_vae(cfg.vae))
    crit = build_criterion(cfg, model.vae)
    ds = StereoSceneDataset(tiny_dataset, resize=tuple(cfg.detector.input_hw), n_shape_points=cfg.vae.n_surface,
                            contents=ItemContents(with_depth=cfg.detector.dense_disparity))
    batch = collate_stereo([ds[0]])
    targets = build_target_builder(cfg, model.vae, ShapeQueryBank(tiny_dataset))(batch, np.random.default_rng(0))
    opt, sched = make_optimizer(model.detector_parameters(), cfg.train)
    args = (batch["image_left"], batch["image_right"], batch["K"], batch["baseline_m"])
    model.train()
    for _ in range(cfg.train.steps):
        loss = crit(model(*args), targets, torch.Generator().manual_seed(0))["loss"]
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.detector_parameters(), 1.0)
        opt.step()
        sched.step()
    model.eval()
    with torch.no_grad():
        out = model(*args)[-1]
        det = model.postprocess(out, batch["K"], batch["baseline_m"])
    qi, ti = crit.matcher(out, targets)[0]
    n = len(targets[0]["uvd"])
    assert n >= 3 and len(ti) == n
    err_m = (det.center_m[0, qi] - targets[0]["center_m"][ti]).norm(dim=-1)
    assert err_m.max() < 0.01, err_m
    assert torch.allclose(det.scale_m[0, qi], targets[0]["scale_m"][ti], rtol=0.05)
    # the matched queries are confident, the others are not
    others = torch.ones(cfg.detector.n_queries, dtype=bool)
    others[qi] = False
    assert det.scores[0, qi].min() > det.scores[0, others].max()
