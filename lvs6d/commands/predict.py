"""``lvs6d predict``: objects, meshes and an overlay from a stereo pair (or a dataset split)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lvs6d.commands.train_vae import require_model_extra


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("predict", help="run a UniPR checkpoint on a stereo pair or a dataset split",
                       description="One pair: --left L --right R --K fx,0,cx,0,fy,cy,0,0,1 --baseline B. "
                                   "Writes OUT/predictions.json (lvs6d-predictions, for lvs6d eval), "
                                   "OUT/meshes/*.obj (metres, left camera frame) and OUT/overlay.png. "
                                   "With --dataset DIR: every frame of --split, one predictions file.")
    p.add_argument("--checkpoint", default=None,
                   help="checkpoint of lvs6d train (default: the trained tiny model that ships with lvs6d, "
                        "with its box classifier naming the objects; see lvs6d/model/weights/MODEL_CARD.md)")
    p.add_argument("--names", default="auto", choices=("auto", "bank", "classifier"),
                   help="how objects are named without --classifier / --clip-checkpoint: the bundled box "
                        "classifier when predicting with the bundled model (auto), or the nearest training "
                        "latent of the checkpoint (bank)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--left", help="left image (PNG / JPEG)")
    p.add_argument("--right", help="right image, rectified with the left")
    p.add_argument("--K", help="left intrinsics of the given images, row-major: fx,0,cx,0,fy,cy,0,0,1")
    p.add_argument("--baseline", type=float, help="stereo baseline, metres")
    p.add_argument("--dataset", help="instead of a pair: predict every frame of DIR/SPLIT")
    p.add_argument("--split", default="test", help="with --dataset (default test)")
    p.add_argument("--max-frames", type=int, default=None, help="with --dataset: the first N frames")
    p.add_argument("--score-threshold", type=float, default=None, help="minimum confidence (default: the model's)")
    p.add_argument("--max-objects", type=int, default=100)
    p.add_argument("--mesh-resolution", type=int, default=None, help="marching-cubes cells per axis")
    p.add_argument("--clip-checkpoint", default=None, help="local open_clip weights: name objects with CLIP")
    p.add_argument("--clip-model", default="ViT-B-32", help="open_clip architecture of --clip-checkpoint")
    p.add_argument("--classifier", default=None,
                   help="checkpoint of lvs6d train-classifier: name objects with the closed-set box classifier")
    p.add_argument("--refine", default="stereo", choices=("none", "stereo"),
                   help="stereo (default): slide each object along its viewing ray onto the pair's "
                        "block-matched depth (OpenCV SGBM at the images' resolution); none: the network's "
                        "own placement")
    p.add_argument("--box-refine", default="head", choices=("none", "head"),
                   help="head (default): a classifier that regresses box corrections (the bundled one "
                        "does) moves each object across the image and rescales it before the stereo "
                        "refinement; none: the detector's spheres")
    p.add_argument("--box-fit", default="plane", choices=("none", "plane"),
                   help="plane (default): fit each named object's box on the pair's support plane, its "
                        "block-matched points and its category's proportions (a classifier with an "
                        "extent prior, as the bundled one), the mesh mapped onto it; none: the mesh's box")
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (default: torch's choice)")
    p.set_defaults(func=run)


def parse_K(text: str) -> np.ndarray:
    """"fx,0,cx,0,fy,cy,0,0,1" -> (3, 3) float64; ValueError on anything else."""
    try:
        vals = [float(x) for x in text.replace(" ", "").split(",")]
    except ValueError:
        raise ValueError(f"--K {text!r}: expected 9 comma-separated numbers fx,0,cx,0,fy,cy,0,0,1") from None
    if len(vals) != 9:
        raise ValueError(f"--K {text!r}: expected 9 numbers, got {len(vals)}")
    K = np.asarray(vals).reshape(3, 3)
    if not np.isfinite(K).all():
        raise ValueError(f"--K {text!r}: every number must be finite (no nan or inf)")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise ValueError(f"--K {text!r}: the focal lengths fx, fy must be > 0")
    if not np.array_equal(K[2], [0.0, 0.0, 1.0]):
        raise ValueError(f"--K {text!r}: the last row must be 0,0,1")
    return K


def parse_baseline(value: float) -> float:
    """``--baseline`` in metres: finite and > 0; ValueError otherwise."""
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"--baseline {value}: must be a finite distance > 0 metres")
    return float(value)


def run(args: argparse.Namespace) -> int:
    if args.classifier and args.clip_checkpoint:
        raise ValueError("give one of --classifier and --clip-checkpoint: both name the objects")
    if not args.dataset:   # the pair's arguments, before torch or the checkpoint is loaded
        missing = [f"--{k}" for k in ("left", "right", "K", "baseline") if getattr(args, k) is None]
        if missing:
            raise ValueError(f"give {', '.join(missing)} (or --dataset DIR)")
        K, baseline_m = parse_K(args.K), parse_baseline(args.baseline)
    require_model_extra("lvs6d predict", args.threads)
    from lvs6d.model.checkpoint import load_unipr
    from lvs6d.model.outputs import write_pair_outputs
    from lvs6d.model.predict import PredictOptions, StereoPair, clip_namer, load_rgb, predict_pair

    from lvs6d.model.bundled import bundled_checkpoint, build_bundled

    bundled = args.checkpoint is None
    model, cfg, state = load_unipr(build_bundled("detector") if bundled else args.checkpoint)
    model.to(args.device)
    namer = None
    if not (args.classifier or args.clip_checkpoint):
        if args.names == "classifier":
            args.classifier = str(build_bundled("classifier"))
        elif args.names == "auto" and bundled:
            shipped = bundled_checkpoint("classifier")   # None: this install ships no classifier
            args.classifier = str(shipped) if shipped is not None else None
    if args.clip_checkpoint:
        names = sorted(set((state["extra"].get("category_names") or {}).values()))
        namer = clip_namer(args.clip_checkpoint, args.clip_model, names)
    if args.classifier:
        from lvs6d.model.checkpoint import load_classifier
        from lvs6d.model.classifier import ClassifierNamer

        cls, cls_cfg, cls_state = load_classifier(args.classifier)
        namer = ClassifierNamer(cls, cls_state["extra"]["category_names"], cls_cfg["input_hw"], device=args.device,
                                extent_prior=cls_state["extra"].get("extent_prior"))
    options = PredictOptions(score_threshold=args.score_threshold, max_objects=args.max_objects,
                             mesh_resolution=args.mesh_resolution, namer=namer, device=args.device,
                             refine=args.refine, box_refine=args.box_refine == "head", box_fit=args.box_fit)
    if args.dataset:
        from lvs6d.model.dataset_predict import predict_dataset

        path, n_frames, n_obj = predict_dataset(model, cfg, args.dataset, args.split, args.out,
                                                max_frames=args.max_frames, options=options,
                                                extra=state["extra"])
        print(f"predict: {n_frames} frames, {n_obj} objects -> {path}")
        return 0
    left, right = load_rgb(args.left), load_rgb(args.right)
    objects = predict_pair(model, cfg, StereoPair(left, right, K, baseline_m), options, extra=state["extra"])
    path = write_pair_outputs(args.out, objects, left, K, dataset=str(Path(args.left).parent))
    for o in objects:
        c = np.round(o.center_m, 3).tolist()
        box = "" if o.size_m is None else f" box_m {np.round(o.size_m, 3).tolist()}"
        print(f"  {o.category:<16} score {o.score:.2f} center_m {c} scale_m {o.scale_m:.3f}{box} faces {len(o.faces)}")
    print(f"predict: {len(objects)} objects -> {path}, {Path(args.out) / 'overlay.png'}")
    return 0
