"""Detector targets on a real rendered frame: the shape frame maps back onto the posed surface."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lvs6d.model.nets.uvd import uvd_to_camera
from lvs6d.model.nets.vae import build_shape_vae
from lvs6d.model.train.targets import ShapeQueryBank, TargetSpec, build_targets


@pytest.mark.parametrize("pose_aware,normalisation", [(True, "sphere"), (False, "sphere"), (True, "cube"), (False, "cube")])
def test_shape_frame_maps_back_to_the_camera(tiny_dataset, test_cfg, pose_aware, normalisation, monkeypatch):
    from lvs6d.loaders import StereoSceneDataset, collate_stereo

    hw = tuple(test_cfg.detector.input_hw)
    ds = StereoSceneDataset(tiny_dataset, resize=hw, n_shape_points=256)
    batch = collate_stereo([ds[0]])
    vae = build_shape_vae(test_cfg.vae).eval()
    seen = {}
    real_encode = vae.encode

    def encode(points, generator=None):  # record what the real encoder is given
        seen["points"] = points.clone()
        return real_encode(points, generator)

    monkeypatch.setattr(vae, "encode", encode)
    spec = TargetSpec(image_hw=hw, z_min_m=0.25, z_max_m=3.0, pose_aware=pose_aware, normalisation=normalisation,
                      n_occ_queries=200)
    t = build_targets(batch, spec, vae=vae, bank=ShapeQueryBank(tiny_dataset), rng=np.random.default_rng(0))[0]
    obj = batch["objects"][0]
    n = len(obj["obj_id"])
    assert n > 0 and t["latent_mean"].shape == (n, test_cfg.vae.latent_dim)
    p = seen["points"].double()                                                  # (N, P, 3) shape frame
    Rc = torch.eye(3, dtype=torch.float64).expand(n, 3, 3) if pose_aware else obj["R_cam_from_obj"].double()
    cam = t["center_m"].double()[:, None] + t["scale_m"].double()[:, None, None] * (p @ Rc.transpose(1, 2))
    want = obj["center_m"].double()[:, None] + obj["scale_m"].double()[:, None, None] * obj["shape_points"].double()
    assert torch.allclose(cam, want, atol=1e-5)
    if normalisation == "cube":
        side = p.amax(1) - p.amin(1)
        assert torch.allclose(side.amax(-1), torch.ones(n, dtype=torch.float64), atol=1e-5)
    else:
        assert (p.norm(dim=-1) <= 1 + 1e-5).all()
    # uvd targets decode back to the centres; occupancy labels are the stored ones, in the frame
    back = uvd_to_camera(t["uvd"][None], batch["K"], batch["baseline_m"], hw, 0.25, 3.0)[0]
    assert torch.allclose(back, t["center_m"], atol=1e-5)
    assert t["occ_points"].shape == (n, 200, 3) and 0 < t["occ_labels"].mean() < 1


def test_latent_cache_gives_what_the_encoder_gives(tiny_dataset, test_cfg, monkeypatch):
    """One batched encoder call equals encoding each image alone; the second epoch's targets come
    from the cache (no encoder call) and equal the first's."""
    from lvs6d.loaders import StereoSceneDataset, collate_stereo
    from lvs6d.model.train.targets import LatentCache

    hw = tuple(test_cfg.detector.input_hw)
    ds = StereoSceneDataset(tiny_dataset, resize=hw, n_shape_points=256)
    items = [ds[i] for i in range(min(3, len(ds)))]
    vae = build_shape_vae(test_cfg.vae).eval()
    spec = TargetSpec(image_hw=hw, z_min_m=0.25, z_max_m=3.0, pose_aware=True, normalisation="sphere",
                      n_occ_queries=0)
    kw = dict(vae=vae, bank=None, rng=np.random.default_rng(0))
    alone = [build_targets(collate_stereo([it]), spec, **kw)[0] for it in items]
    cache = LatentCache()
    batched = build_targets(collate_stereo(items), spec, latent_cache=cache, **kw)
    n_objects = sum(len(t["uvd"]) for t in batched)
    assert n_objects > 1 and len(cache) == n_objects
    for a, b in zip(alone, batched):
        assert torch.allclose(a["latent_mean"], b["latent_mean"], atol=1e-5)
        assert torch.allclose(a["latent_logvar"], b["latent_logvar"], atol=1e-5)
    calls = []
    monkeypatch.setattr(vae, "encode", lambda *a, **k: calls.append(1))
    again = build_targets(collate_stereo(items[::-1]), spec, latent_cache=cache, **kw)
    assert not calls
    for a, b in zip(batched[::-1], again):
        assert torch.equal(a["latent_mean"], b["latent_mean"]) and torch.equal(a["latent_logvar"], b["latent_logvar"])
