"""UniPR model speed: inference seconds per scene and training steps per second, per preset.

Inference: the network on one stereo pair at the preset's input size ("network"), and the whole
``predict_pair`` on a 1920 x 1200 pair (resize, network, and marching cubes of ``--objects``
meshes at the preset's mesh resolution: "scene"). Training: forward, losses (matching, focal,
L1, KL, occupancy through the frozen VAE decoder, aux losses), backward and an AdamW step, on
synthetic targets, at the preset's batch size (``--train-batch`` overrides). Weights are random:
speed does not depend on them. Prints a table and writes benchmarks/results/model.json.

    python benchmarks/model.py [--presets tiny paper] [--device cpu|cuda] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

from lvs6d.model.infer.postprocess_config import PostprocessConfig
from lvs6d.model.infer.predict import PredictOptions, StereoPair, predict_pair
from lvs6d.model.nets.unipr import build_unipr
from lvs6d.model.presets import build_preset
from lvs6d.model.train.criterion import build_criterion
from lvs6d.model.train.engine import make_optimizer

FULL_HW = (1200, 1920)
K_FULL = np.array([[1437.195, 0, 959.5], [0, 1437.195, 599.5], [0, 0, 1.0]])  # the LVS6D camera's fx
# scene_s times the network and the meshes (and the latent-bank naming): no block matching
NETWORK_AND_MESHES = PostprocessConfig(refine="off", box_fit="off", box_refine="off")


def _sync(device):
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _timed(f, repeats, device):
    f()  # warm-up
    _sync(device)
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        _sync(device)
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def _targets(cfg, B, n_obj, g, device):
    C = cfg.vae.latent_dim
    H, W = cfg.detector.input_hw
    K_in = torch.tensor(K_FULL, dtype=torch.float32) * torch.tensor([[W / 1920], [H / 1200], [1.0]])
    n = cfg.loss.n_occ_queries
    return [{"uvd": torch.rand(n_obj, 3, generator=g).to(device) * 0.8 + 0.1,
             "log_scale": torch.randn(n_obj, generator=g).to(device) * 0.3,
             "latent_mean": torch.randn(n_obj, C, generator=g).to(device),
             "latent_logvar": torch.zeros(n_obj, C, device=device),
             "occ_points": (torch.rand(n_obj, n, 3, generator=g) * 2 - 1).to(device),
             "occ_labels": (torch.rand(n_obj, n, generator=g) > 0.7).float().to(device),
             "R_cam_from_obj": torch.eye(3, device=device).expand(n_obj, 3, 3),
             # what the proposal targets read: centres in front of the camera, radii, the input's K
             "center_m": torch.cat([torch.rand(n_obj, 2, generator=g) * 0.4 - 0.2,
                                    torch.rand(n_obj, 1, generator=g) * 0.7 + 0.5], 1).to(device),
             "scale_m": (torch.rand(n_obj, generator=g) * 0.1 + 0.05).to(device),
             "K": K_in.to(device), "baseline_m": torch.tensor(0.13, device=device),
             # what the dense disparity loss reads: a depth map of the input's size (a tilted plane)
             "depth_m": torch.linspace(0.6, 1.4, H, device=device)[:, None].expand(1, H, W).contiguous()}
            for _ in range(B)]


def bench(name, device, repeats, n_objects, train_batch, train_steps):
    cfg = build_preset(name)
    torch.manual_seed(0)
    model = build_unipr(cfg).to(device).eval()
    H, W = cfg.detector.input_hw
    g = torch.Generator().manual_seed(0)
    x = torch.rand(1, 3, H, W, generator=g).to(device)
    K = torch.tensor([[[K_FULL[0, 0] * W / 1920, 0, W / 2 - 0.5], [0, K_FULL[1, 1] * H / 1200, H / 2 - 0.5], [0, 0, 1]]],
                     dtype=torch.float32, device=device)
    b = torch.tensor([0.13], device=device)
    with torch.no_grad():
        t_net = _timed(lambda: model(x, x, K, b), repeats, device)
    rng = np.random.default_rng(0)
    left = rng.integers(0, 255, (*FULL_HW, 3), dtype=np.uint8)
    right = np.roll(left, -40, axis=1)
    t_scene = _timed(lambda: predict_pair(model, cfg, StereoPair(left, right, K_FULL, 0.13),
                                          PredictOptions(score_threshold=0.0, max_objects=n_objects, device=device,
                                                         postprocess=NETWORK_AND_MESHES)),
                     repeats, device)
    t_mesh = (t_scene - t_net) / max(n_objects, 1)
    # training
    B = train_batch or cfg.train.batch_size
    model.train()
    crit = build_criterion(cfg, model.vae)
    opt, _ = make_optimizer(model.detector_parameters(), cfg.train)
    xb = torch.rand(B, 3, H, W, generator=g).to(device)
    Kb, bb = K.expand(B, 3, 3), b.expand(B)
    targets = _targets(cfg, B, 6, g, device)

    def step():
        loss = crit(model(xb, xb, Kb, bb), targets)["loss"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.detector_parameters(), 1.0)
        opt.step()

    t_step = _timed(step, train_steps, device)
    n_params = sum(p.numel() for p in model.detector_parameters())
    return {"preset": name, "device": device, "input_hw": [H, W], "detector_params": n_params,
            "network_s": t_net, "scene_s_1920x1200": t_scene, "objects": n_objects,
            "mesh_s_per_object": t_mesh, "mesh_resolution": cfg.mesh_resolution,
            "train_batch": B, "train_steps_per_s": 1.0 / t_step, "train_step_s": t_step}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--presets", nargs="+", default=["tiny", "paper"])
    p.add_argument("--device", default="cpu")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--objects", type=int, default=8, help="meshes extracted per scene")
    p.add_argument("--train-batch", type=int, default=None)
    p.add_argument("--train-steps", type=int, default=3)
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "model.json"))
    a = p.parse_args()
    rows = [bench(n, a.device, a.repeats, a.objects, a.train_batch, a.train_steps) for n in a.presets]
    print(f"{'preset':<7} {'device':<6} {'input':>9} {'params':>8} {'network s':>10} {'scene s':>9} "
          f"{'mesh s/obj':>10} {'batch':>5} {'train steps/s':>13}")
    for r in rows:
        print(f"{r['preset']:<7} {r['device']:<6} {r['input_hw'][0]:>4}x{r['input_hw'][1]:<4} "
              f"{r['detector_params'] / 1e6:>7.1f}M {r['network_s']:>10.3f} {r['scene_s_1920x1200']:>9.3f} "
              f"{r['mesh_s_per_object']:>10.3f} {r['train_batch']:>5} {r['train_steps_per_s']:>13.3f}")
    info = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
            "note": "scene_s: predict_pair on a 1920x1200 pair, `objects` meshes at mesh_resolution"}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"info": info, "rows": rows}, indent=2) + "\n")
    print(f"-> {a.out}")


if __name__ == "__main__":
    main()
