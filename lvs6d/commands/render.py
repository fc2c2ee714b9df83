"""``lvs6d render``: the main job. Sample, render and write a dataset folder."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from lvs6d.commands.config_args import add_config_args, config_from_args, parse_size
from lvs6d.config import check_seed
from lvs6d.config.renderers import RENDERERS
from lvs6d.dataset import layout as L
from lvs6d.dataset import shards as S
from lvs6d.dataset.runlock import live_holders
from lvs6d.executors import build_executor, default_workers


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("render", help="render a stereo dataset (the main job)",
                       description="Render N scenes x K stereo pairs with full ground truth into "
                                   "OUT, following the lvs6d dataset contract. Rerunning over the "
                                   "same folder resumes it.")
    add_config_args(p)
    p.add_argument("--out", required=True, help="dataset folder")
    p.add_argument("--scenes", type=int, default=10, help="number of scenes in the run (default 10)")
    p.add_argument("--frames-per-scene", type=int, default=None, help="stereo pairs per scene")
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    p.add_argument("--renderer", choices=RENDERERS.choices("auto"), default=None,
                   help="RGB backend (default: config render.renderer, 'auto'): "
                        + "; ".join(f"{n}: {d}" for n, d in RENDERERS.docs()))
    p.add_argument("--gl", choices=("auto", "osmesa", "egl"), default=None,
                   help="OpenGL platform of the pyrender backend and the ground-truth pass")
    p.add_argument("--split", choices=("train", "val", "test"), default=None,
                   help="split folder; test renders only unseen instances (default: output.split, train)")
    p.add_argument("--shard", default="0/1", metavar="I/N",
                   help="render only scenes with index = I mod N (N machines, no coordination)")
    p.add_argument("--resolution", default=None, metavar="WxH",
                   help="image size; the intrinsics are scaled to match")
    p.add_argument("--shapes", action="store_true",
                   help="also write shapes/obj_OBJID.npz for each scene's objects as it goes")
    p.add_argument("--workers", type=int, default=None,
                   help="scenes rendered at once, one process each (local default 1: in this "
                        "process; ray default: one per CPU of the cluster; 0: one per core)")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="where scenes run: local processes, or Ray tasks (the 'ray' extra)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="Ray cluster to join (with --executor ray; default: start a local one)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def parse_shard(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"--shard: expected I/N (e.g. 0/4), got {text!r}")
    i, n = int(m.group(1)), int(m.group(2))
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(f"--shard: expected 0 <= I < N, got {i}/{n}")
    return i, n


def resolution_overrides(text: str, camera_cfg) -> dict:
    """Camera overrides for ``--resolution WxH``: size and intrinsics scaled together."""
    from lvs6d.scene.rig import build_rig
    size = parse_size(text)
    if size is None:
        raise ValueError(f"--resolution: expected WxH (e.g. 960x600), got {text!r}")
    w, h = size
    k = build_rig(camera_cfg).intrinsics.resized(w, h)
    return {"width_px": w, "height_px": h, "fx_px": k.fx, "fy_px": k.fy, "cx_px": k.cx, "cy_px": k.cy}


def remove_if_unwritten(root: Path) -> bool:
    """Remove ``root``, a folder this run created, when it holds no scene (done, unfinished or
    being written) and no other live run claims it: a run that failed before its first scene
    leaves nothing behind. True when it was removed."""
    import shutil


    if not root.is_dir():
        return False
    shards = root / L.SHARDS_DIR
    if shards.is_dir() and any(S.parse_shard_name(p.name) for p in shards.iterdir()):
        return False        # output.layout webdataset: shards written before the failure
    for d in root.iterdir():
        found = L.list_split(root, d.name) if d.is_dir() else None
        if found and (found.done or found.unfinished or found.temporary):
            return False
    try:
        if live_holders(root):
            return False
    except (OSError, ValueError):
        return False
    shutil.rmtree(root, ignore_errors=True)
    return True


def run(args: argparse.Namespace) -> int:
    from lvs6d.pipeline import RunParts, render_dataset

    check_seed(args.seed)   # before anything is written: dataset_info.json records it
    extra: dict = {}
    if args.frames_per_scene is not None:
        extra.setdefault("scene", {})["frames_per_scene"] = args.frames_per_scene
    if args.renderer:
        extra.setdefault("render", {})["renderer"] = args.renderer
    if args.gl:
        extra.setdefault("render", {})["gl"] = args.gl
    if args.split:
        extra.setdefault("output", {})["split"] = args.split
    cfg = config_from_args(args, extra)
    if args.resolution:
        extra["camera"] = resolution_overrides(args.resolution, cfg.camera)
        cfg = config_from_args(args, extra)
    if args.scenes < 1:
        raise ValueError(f"--scenes: must be at least 1, got {args.scenes}")
    shard = parse_shard(args.shard)
    if args.workers is not None and args.workers < 0:
        raise ValueError(f"--workers: must be 0 (one per core) or more, got {args.workers}")
    if args.workers is None:
        workers = 1 if args.executor == "local" else None  # ray: one per CPU of the cluster
    else:
        workers = args.workers or (default_workers() if args.executor == "local" else None)
    executor = build_executor(args.executor, workers=workers, address=args.address)

    # The objects the split samples from, before anything is written: an empty or all-bad
    # asset folder fails here, naming the folder, instead of at scene 0 in a new dataset folder.
    from lvs6d.catalogue import build_catalogue
    from lvs6d.scene.sampler import split_keys
    catalogue = build_catalogue(cfg.objects)
    split_keys(cfg, catalogue)

    from lvs6d.render import build_renderer
    out = Path(args.out)
    created = not out.exists()
    renderer = build_renderer(cfg.render, cfg.camera)
    print(f"lvs6d render: renderer {renderer.name}"
          + (f" ({cfg.render.renderer} picked it)" if cfg.render.renderer == "auto" else "")
          + f", {cfg.camera.width_px}x{cfg.camera.height_px}, {args.scenes} scenes x "
            f"{cfg.scene.frames_per_scene} pairs, shard {shard[0]}/{shard[1]}, "
            f"{workers or 'one per CPU'} worker{'' if workers == 1 else 's'} ({args.executor}), out {args.out}")
    try:
        if args.quiet:
            report = render_dataset(out, cfg, args.seed, args.scenes, shard=shard, shapes=args.shapes,
                                    parts=RunParts(renderer=renderer, catalogue=catalogue, executor=executor))
        else:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
            with Progress(TextColumn("[bold]render"), BarColumn(), MofNCompleteColumn(),
                          TextColumn("pairs {task.fields[rate]}/s"), TimeElapsedColumn(),
                          TextColumn("ETA"), TimeRemainingColumn()) as bar:
                task = bar.add_task("render", total=None, rate="-")

                def progress(done, total):
                    el = bar.tasks[task].elapsed or 1e-9
                    bar.update(task, completed=done, total=total, rate=f"{done / el:.2f}")

                report = render_dataset(out, cfg, args.seed, args.scenes, shard=shard, shapes=args.shapes,
                                        progress=progress,
                                        parts=RunParts(renderer=renderer, catalogue=catalogue, executor=executor))
    except BaseException:
        if created:
            remove_if_unwritten(out)
        raise
    finally:
        renderer.close()
    rate = report.pairs / report.seconds if report.seconds else 0.0
    stages = ", ".join(f"{k} {v:.1f} s" for k, v in report.stage_s.items() if k != "total")
    print(f"done: {len(report.done)} scenes written, {len(report.skipped)} already complete; "
          f"{report.pairs} pairs in {report.seconds:.1f} s ({rate:.2f} pairs/s)" + (f"; {stages}" if stages else ""))
    if report.shards is not None:
        print(report.shards.summary)
        for line in report.shards.notes:
            print(f"  note: {line}")
    if report.problems:
        print(f"{len(report.problems)} bad asset(s) or HDRI(s) met (skipped or used without texture):")
        for line in report.problems:
            print(f"  {line}")
    return 0
