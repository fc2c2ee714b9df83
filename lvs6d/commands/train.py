"""``lvs6d train DIR --vae VAE.pt``: train the UniPR detector with the frozen shape VAE."""

from __future__ import annotations

import argparse

from lvs6d.commands.train_vae import add_model_args, model_config, require_model_extra


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the UniPR detector (needs the model extra)",
                       description="Train the stereo triplane detector on DIR/SPLIT with the frozen VAE of "
                                   "--vae; writes OUT/checkpoint.pt (VAE inside) and OUT/log.csv.")
    p.add_argument("dir", help="dataset folder (with shapes/)")
    p.add_argument("--vae", required=True, help="checkpoint of lvs6d train-vae")
    p.add_argument("--split", default="train", help="split folder (default train)")
    p.add_argument("--max-frames", type=int, default=None, help="train on the first N frames only")
    add_model_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    cfg = model_config(args, "train")   # a bad --set fails before torch is loaded
    require_model_extra("lvs6d train", args.threads)
    from lvs6d.model.train.engine import TrainRun, train_detector

    res = train_detector(args.dir, args.out, cfg, vae_checkpoint=args.vae, split=args.split, max_frames=args.max_frames,
                         run=TrainRun(resume=args.resume, device=args.device, progress=None if args.quiet else print))
    print(f"train: {res.steps} steps in {res.seconds:.1f} s, loss {res.last_losses.get('loss', float('nan')):.4f} "
          f"-> {res.checkpoint}")
    return 0
