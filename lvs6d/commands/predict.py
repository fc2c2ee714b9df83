"""``lvs6d predict``: objects, meshes and an overlay from a stereo pair (or a dataset split).

After the network, the detections go through the post-processing pipeline
(:mod:`lvs6d.model.infer.postprocess`), each stage switched by ``--set postprocess.STAGE=auto|on|off``
and its parameters set by ``--set postprocess.KEY=VALUE``
(:class:`~lvs6d.model.infer.postprocess_config.PostprocessConfig`); the older flags map onto the
same options (:data:`FLAG_OPTIONS`). The stages that run are printed before the prediction.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from lvs6d.commands.train_vae import require_model_extra
from lvs6d.image_files import read_rgb
from lvs6d.model.config import MAX_MESH_RESOLUTION
from lvs6d.model.infer.postprocess_config import SECTION, parse_postprocess_sets, postprocess_config
from lvs6d.model.infer.refine import RefineParams
from lvs6d.model.io.bundled import build_bundled, bundled_checkpoint
from lvs6d.stereo_depth import SgbmParams, check_disparity_range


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
    p.add_argument("--mesh-resolution", type=int, default=None,
                   help="marching-cubes cells per axis (postprocess.mesh_resolution; default: the model's)")
    p.add_argument("--clip-checkpoint", default=None, help="local open_clip weights: name objects with CLIP")
    p.add_argument("--clip-model", default="ViT-B-32", help="open_clip architecture of --clip-checkpoint")
    p.add_argument("--classifier", default=None,
                   help="checkpoint of lvs6d train-classifier: name objects with the closed-set box classifier")
    p.add_argument("--shape-checkpoint", default=None,
                   help="checkpoint of lvs6d train-vae trained on single views (vae.partial_fraction > 0): "
                        "complete each object's block-matched points into its mesh (postprocess.complete; "
                        "default: the bundled tiny_shape.pt when predicting with the bundled model; 'none': no "
                        "completion)")
    p.add_argument("--refine", default=None, choices=("none", "stereo"),
                   help="stereo (default; postprocess.refine=on): slide each object along its viewing ray onto "
                        "the pair's block-matched depth (OpenCV SGBM at the images' resolution); none "
                        "(postprocess.refine=off): the network's own placement")
    p.add_argument("--box-refine", default=None, choices=("none", "head"),
                   help="head (default; postprocess.box_refine=auto): a classifier that regresses box corrections "
                        "(the bundled one does) moves each object across the image and rescales it before the "
                        "stereo refinement; none (postprocess.box_refine=off): the detector's spheres")
    p.add_argument("--box-fit", default=None, choices=("none", "plane"),
                   help="plane (default; postprocess.box_fit=auto): fit each named object's box on the pair's "
                        "support plane, its block-matched points and its category's proportions (a classifier "
                        "with an extent prior, as the bundled one), the mesh mapped onto it; none "
                        "(postprocess.box_fit=off): the mesh's box")
    p.add_argument("--stereo-max-width", type=int, default=None, metavar="W",
                   help="block-match a pair wider than W pixels at a fraction of its size no wider than W "
                        "(postprocess.stereo_max_width_px; 0, the default: at its own size). At 1920 x 1200, 960 "
                        "makes the matching about 8x cheaper and moves the fitted boxes a little (docs/model.md, "
                        "'Speed')")
    p.add_argument("--set", action="append", default=[], metavar="postprocess.KEY=VALUE",
                   help="a post-processing option (repeatable): postprocess.STAGE=auto|on|off for the stages "
                        "duplicates, meshes, box_refine, refine, free_space, complete, naming, box_fit "
                        "(auto: run when the checkpoint "
                        "can; on: an error when it cannot), or a stage's parameter, e.g. "
                        "postprocess.box_fit_prior_weight=0.3; lvs6d describe lists them all")
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--max-image-px", type=int, default=MAX_IMAGE_PX,
                   help=f"refuse images whose longer side is above this many pixels (default {MAX_IMAGE_PX}; "
                        "time and memory grow with the pixel count)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the outputs of an earlier run in --out (predictions.json, meshes/, overlay.png, "
                        "overlays/; nothing else there is touched); without it such a folder is refused")
    p.set_defaults(func=run)


# Image sizes a pair may have: the shorter side at least MIN_IMAGE_PX (block matching and the
# network's resize need some pixels), the longer at most --max-image-px (default MAX_IMAGE_PX:
# a 12000 x 8000 pair ran 6.5 minutes at 6.3 GB).
MIN_IMAGE_PX = 32
MAX_IMAGE_PX = 4096
# What predict writes into --out (lvs6d.model.infer.outputs): files, and folders with their file names.
OUTPUT_FILES = ("predictions.json", "overlay.png")
OUTPUT_FOLDERS = {"meshes": re.compile(r"\d{6,}_\d{6,}_\d{3,}\.obj"), "overlays": re.compile(r"\d{6,}_\d{6,}\.png")}
# The flags that set a post-processing option: argparse destination -> (flag, option, {flag value: option value}).
FLAG_OPTIONS = {
    "refine": ("--refine", "refine", {"none": "off", "stereo": "on"}),
    "box_refine": ("--box-refine", "box_refine", {"none": "off", "head": "auto"}),
    "box_fit": ("--box-fit", "box_fit", {"none": "off", "plane": "auto"}),
    "stereo_max_width": ("--stereo-max-width", "stereo_max_width_px", None),
    "mesh_resolution": ("--mesh-resolution", "mesh_resolution", None),
}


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


def earlier_outputs(out: Path) -> list[str]:
    """The outputs of an earlier ``predict`` in ``out`` (:data:`OUTPUT_FILES`, the known files
    of :data:`OUTPUT_FOLDERS`), as names relative to it."""
    if not out.is_dir():
        return []
    found = [n for n in OUTPUT_FILES if (out / n).is_file()]
    for folder, pattern in OUTPUT_FOLDERS.items():
        if (out / folder).is_dir() and any(pattern.fullmatch(p.name) for p in (out / folder).iterdir()):
            found.append(f"{folder}/")
    return found


def clear_outputs(out: Path) -> None:
    """Remove what :func:`earlier_outputs` finds (and the folders, when that empties them); any
    other file in ``out`` stays."""
    for n in OUTPUT_FILES:
        (out / n).unlink(missing_ok=True)
    for folder, pattern in OUTPUT_FOLDERS.items():
        d = out / folder
        if not d.is_dir():
            continue
        for p in d.iterdir():
            if pattern.fullmatch(p.name) and p.is_file():
                p.unlink()
        if not any(d.iterdir()):
            d.rmdir()


def check_out(out: Path, overwrite: bool) -> None:
    """``--out``: a folder (or nothing yet) without an earlier run's outputs, unless ``overwrite``."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: not a folder")
    found = earlier_outputs(out)
    if found and not overwrite:
        raise ValueError(f"--out {out}: holds the outputs of an earlier run ({', '.join(found)}), which would stay "
                         "beside the new ones; pass --overwrite to replace them, or give another folder")


def read_pair(left: str, right: str, max_px: int) -> tuple[np.ndarray, np.ndarray]:
    """The two images of ``--left`` and ``--right``, each checked (:mod:`lvs6d.image_files`:
    size from the header, truncation), of one size and not the same picture."""

    imgs = [read_rgb(p, min_px=MIN_IMAGE_PX, max_px=max_px, max_flag="--max-image-px") for p in (left, right)]
    (hl, wl), (hr, wr) = imgs[0].shape[:2], imgs[1].shape[:2]
    if (hl, wl) != (hr, wr):
        raise ValueError(f"{right}: {wr} x {hr} pixels, but the left image {left} is {wl} x {hl} (a rectified pair "
                         "has one size)")
    if np.array_equal(imgs[0], imgs[1]):
        raise ValueError(f"{right}: the same picture as the left image {left} (zero disparity everywhere, no "
                         "depth to see); give the right view of the pair")
    return imgs[0], imgs[1]


def postprocess_options(args: argparse.Namespace):
    """The :class:`~lvs6d.model.infer.postprocess_config.PostprocessConfig` of the arguments: the
    flags of :data:`FLAG_OPTIONS`, then ``--set postprocess.KEY=VALUE``; ConfigError naming the
    dotted key for a bad value, ValueError when a flag and a ``--set`` give the same option."""

    sets = parse_postprocess_sets(args.set)
    values = {}
    for dest, (flag, key, mapping) in FLAG_OPTIONS.items():
        v = getattr(args, dest, None)
        if v is None:
            continue
        if key in sets:
            raise ValueError(f"{flag} {v} and --set {SECTION}.{key}={sets[key]}: give one of them")
        values[key] = mapping[v] if mapping else v
    return postprocess_config(sets, postprocess_config(values))


def check_stereo(K: np.ndarray, k_text: str, baseline_m: float, hw: tuple[int, int], left: str, rp=None) -> None:
    """K and the baseline against the image (``hw`` pixels): the principal point inside it, and
    the disparities of the depths block matching searches (``rp``: a
    :class:`~lvs6d.model.infer.refine.RefineParams`, default its defaults) within its width."""

    H, W = hw
    for name, c, n, side in (("cx", K[0, 2], W, "width"), ("cy", K[1, 2], H, "height")):
        if not -0.5 <= c <= n - 0.5:
            raise ValueError(f"--K {k_text!r}: {name} {c:g} lies outside the {n}-px {side} of {left} "
                             f"(-0.5 .. {n - 0.5:g}); is K that of another image size?")
    rp = rp or RefineParams()
    try:
        check_disparity_range(float(K[0, 0]), baseline_m, W, SgbmParams(z_min_m=rp.z_min_m, z_max_m=rp.z_max_m))
    except ValueError as e:
        raise ValueError(f"--baseline {baseline_m:g} m with --K fx {K[0, 0]:g} px: {e} {left}; is the baseline "
                         "in metres (e.g. 0.13, not 13) and K that of these images?") from None


def run(args: argparse.Namespace) -> int:

    if args.classifier and args.clip_checkpoint:
        raise ValueError("give one of --classifier and --clip-checkpoint: both name the objects")
    if args.mesh_resolution is not None and not 2 <= args.mesh_resolution <= MAX_MESH_RESOLUTION:
        raise ValueError(f"--mesh-resolution {args.mesh_resolution}: must be 2 to {MAX_MESH_RESOLUTION} "
                         "(marching-cubes cells per axis)")
    if args.max_image_px < MIN_IMAGE_PX:
        raise ValueError(f"--max-image-px {args.max_image_px}: must be at least {MIN_IMAGE_PX}")
    if args.stereo_max_width is not None and args.stereo_max_width < 0:
        raise ValueError(f"--stereo-max-width {args.stereo_max_width}: must be 0 (the pair's own size) or more pixels")
    postprocess = postprocess_options(args)
    out = Path(args.out)
    check_out(out, args.overwrite)
    if not args.dataset:   # the pair's arguments, before torch or the checkpoint is loaded
        missing = [f"--{k}" for k in ("left", "right", "K", "baseline") if getattr(args, k) is None]
        if missing:
            raise ValueError(f"give {', '.join(missing)} (or --dataset DIR)")
        K, baseline_m = parse_K(args.K), parse_baseline(args.baseline)
        if args.checkpoint is not None and not Path(args.checkpoint).is_file():
            raise FileNotFoundError(f"{args.checkpoint}: no such checkpoint")
        left, right = read_pair(args.left, args.right, args.max_image_px)
        check_stereo(K, args.K, baseline_m, left.shape[:2], args.left, postprocess.refine_params())
    if args.shape_checkpoint not in (None, "none") and not Path(args.shape_checkpoint).is_file():
        raise FileNotFoundError(f"{args.shape_checkpoint}: no such shape checkpoint")
    require_model_extra("lvs6d predict", args.threads)
    from lvs6d.model.infer.naming import build_namer, clip_namer
    from lvs6d.model.infer.outputs import write_pair_outputs
    from lvs6d.model.infer.postprocess import build_postprocess
    from lvs6d.model.infer.predict import PredictOptions, StereoPair, predict_pair
    from lvs6d.model.io.checkpoint import load_unipr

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
        from lvs6d.model.infer.naming import ClassifierNamer
        from lvs6d.model.io.checkpoint import load_classifier

        cls, cls_cfg, cls_state = load_classifier(args.classifier)
        namer = ClassifierNamer(cls, cls_state["extra"]["category_names"], cls_cfg["input_hw"], device=args.device,
                                extent_prior=cls_state["extra"].get("extent_prior"))
    namer = build_namer(namer, state["extra"])
    completer = None
    shape_ckpt = args.shape_checkpoint
    if shape_ckpt is None and bundled:
        shipped = bundled_checkpoint("shape")   # None: this install ships no shape model
        shape_ckpt = str(shipped) if shipped is not None else None
    if shape_ckpt not in (None, "none"):
        from lvs6d.model.infer.complete import build_completer

        completer = build_completer(shape_ckpt, args.device)
    plan = build_postprocess(postprocess, completer).plan(namer)   # a stage switched on that cannot run: refused here
    print("post-processing: " + ", ".join(str(s) for s in plan))
    options = PredictOptions(score_threshold=args.score_threshold, max_objects=args.max_objects, namer=namer,
                             device=args.device, postprocess=postprocess, completer=completer)
    if args.dataset:
        from lvs6d.model.infer.dataset_predict import predict_dataset

        if args.overwrite:
            clear_outputs(out)
        path, n_frames, n_obj = predict_dataset(model, cfg, args.dataset, args.split, args.out,
                                                max_frames=args.max_frames, options=options,
                                                extra=state["extra"])
        print(f"predict: {n_frames} frames, {n_obj} objects -> {path}")
        return 0
    objects = predict_pair(model, cfg, StereoPair(left, right, K, baseline_m), options, extra=state["extra"])
    if args.overwrite:
        clear_outputs(out)   # only now: a run that fails before here leaves the earlier outputs as they were
    path = write_pair_outputs(args.out, objects, left, K, dataset=str(Path(args.left).parent))
    for o in objects:
        c = np.round(o.center_m, 3).tolist()
        box = "" if o.size_m is None else f" box_m {np.round(o.size_m, 3).tolist()}"
        print(f"  {o.category:<16} score {o.score:.2f} center_m {c} scale_m {o.scale_m:.3f}{box} faces {len(o.faces)}")
    print(f"predict: {len(objects)} objects -> {path}, {Path(args.out) / 'overlay.png'}")
    return 0
