"""``lvs6d sample``: sample tabletop scenes and write them as JSON (no rendering)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lvs6d.commands.config_args import add_config_args, config_from_args
from lvs6d.config import check_seed


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sample", help="sample scenes (objects, table, cameras) as JSON",
                       description="Sample tabletop scenes and write OUT/scene_SCENE.json per scene.")
    add_config_args(p)
    p.add_argument("--scenes", type=int, default=10, help="number of scenes (default 10)")
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    p.add_argument("--frames-per-scene", type=int, default=None, help="rig poses per scene")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lvs6d.catalogue import build_catalogue
    from lvs6d.scene.io import save_scene
    from lvs6d.scene.sampler import sample_scene, split_keys

    check_seed(args.seed)
    extra = {"scene": {"frames_per_scene": args.frames_per_scene}} if args.frames_per_scene else {}
    cfg = config_from_args(args, extra)
    if args.scenes < 1:
        raise ValueError(f"--scenes: must be at least 1, got {args.scenes}")
    catalogue = build_catalogue(cfg.objects)
    split_keys(cfg, catalogue)   # no usable object: fail before the output folder exists
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    n_obj = 0
    for i in range(args.scenes):
        scene = sample_scene(cfg, catalogue, args.seed, i)
        save_scene(out / f"scene_{i:06d}.json", scene)
        n_obj += len(scene.objects)
        print(f"scene {i:06d}: {len(scene.objects)} objects ({scene.dropped} dropped), "
              f"{len(scene.frames)} frames, {scene.info['timings']['total_s']:.2f} s")
    dt = time.perf_counter() - t0
    print(f"wrote {args.scenes} scenes ({n_obj} objects) to {out} in {dt:.1f} s "
          f"({dt / args.scenes:.2f} s per scene)")
    return 0
