"""``lvs6d sim-export`` and ``lvs6d sim-check``: a scene to MuJoCo / URDF, and the settle check.

``sim-export DATASET/SPLIT/SCENE[:IMID]`` exports a ground-truth frame; ``sim-export
PRED.json --dataset DATASET [--scene S --im I]`` exports predicted meshes placed with that
frame's camera pose; a line per object on stderr tells its collision pieces and time.
``sim-check DIR`` simulates ``DIR/scene.xml`` for 2 s in MuJoCo and
exits 1 when an object moves >= 5 mm or turns >= 2 degrees.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lvs6d.config import check_seed
from lvs6d.dataset.bop_io import save_png
from lvs6d.sim.collision import METHODS, CollisionOptions
from lvs6d.sim.collision_cache import build_piece_cache
from lvs6d.sim.export import CLEARANCE_M, FORMATS, export_scene
from lvs6d.sim.predicted import load_predicted_scene
from lvs6d.sim.scene import load_gt_scene, parse_scene_ref
from lvs6d.sim.settle import DURATION_S, MAX_ROTATION_DEG, MAX_TRANSLATION_MM, settle
from lvs6d.sim.snapshot import choose_gl_backend, render_snapshot


def register(sub: argparse._SubParsersAction) -> None:

    p = sub.add_parser("sim-export", help="export a scene (ground truth or predicted) to MJCF or URDF",
                       description="Write the table and every object of a frame as simulator bodies: "
                                   "visual meshes, convex collision pieces (coacd capped per object, cached), mass "
                                   "from volume x density, or as a shell for an open scan.")
    p.add_argument("source", metavar="SCENE_OR_PREDICTION",
                   help="DATASET/SPLIT/SCENE[:IMID] (ground truth) or a predictions JSON")
    p.add_argument("--format", choices=FORMATS, default="mjcf")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--collision", choices=METHODS, default="auto",
                   help="coacd decomposition, one convex hull, or coacd when installed (default)")
    p.add_argument("--collision-timeout-s", type=float, default=CollisionOptions.timeout_s,
                   help="seconds coacd may take per object; then that object gets its convex hull "
                        "(default %(default)s)")
    p.add_argument("--collision-max-faces", type=int, default=CollisionOptions.max_faces,
                   help="decimate each mesh to this many faces before coacd, 0: never (default %(default)s)")
    p.add_argument("--clearance-mm", type=float, default=CLEARANCE_M * 1000.0,
                   help="gap between each object and the table top at the start, mm (default %(default)s)")
    p.add_argument("--dataset", default=None, help="dataset folder of a predictions file (camera pose, table); without it the "
                        "table plane is estimated from the predicted meshes")
    p.add_argument("--scene", type=int, default=None, help="scene_id of the predicted frame (default: first)")
    p.add_argument("--im", type=int, default=None, help="im_id of the predicted frame (default: first)")
    p.add_argument("--seed", type=int, default=0, help="seed of coacd and the coverage samples")
    p.set_defaults(func=run_export)

    c = sub.add_parser("sim-check", help="simulate an exported MJCF scene in MuJoCo; fail if objects move",
                       description="Load DIR/scene.xml in MuJoCo, simulate, report per object translation "
                                   "(mm) and rotation (deg); exit 1 beyond the tolerances.")
    c.add_argument("dir", metavar="DIR")
    c.add_argument("--duration-s", type=float, default=DURATION_S)
    c.add_argument("--max-translation-mm", type=float, default=MAX_TRANSLATION_MM)
    c.add_argument("--max-rotation-deg", type=float, default=MAX_ROTATION_DEG)
    c.add_argument("--snapshot", default=None, metavar="PNG", help="also render the settled scene to PNG")
    c.set_defaults(func=run_check)


def _stderr_line(line: str) -> None:
    import sys
    print(line, file=sys.stderr, flush=True)


def run_export(args: argparse.Namespace) -> int:

    check_seed(args.seed)
    collision = CollisionOptions(method=args.collision, timeout_s=args.collision_timeout_s,
                                 max_faces=args.collision_max_faces, seed=args.seed)
    src = str(args.source)
    if src.endswith(".json"):
        scene = load_predicted_scene(src, args.dataset, args.scene, args.im)
    else:
        root, split, scene_id, im_id = parse_scene_ref(src)
        scene = load_gt_scene(root, split, scene_id, im_id)
    res = export_scene(scene, args.out, fmt=args.format, collision=collision,
                       clearance_m=args.clearance_mm / 1000.0, seed=args.seed, cache=build_piece_cache(),
                       progress=_stderr_line)
    for o in res.manifest["objects"]:
        cov = o["coverage"]
        print(f"{o['name']:<34} {o['collision']:>5} x{o['n_pieces']:<2} {o['mass_kg'] * 1000:8.1f} g "
              f"({o['mass_method']})  volume ratio {cov['volume_ratio']:.3f}  covered {cov['covered_fraction']:.3f}")
    print(f"wrote {res.path}")
    return 0


def run_check(args: argparse.Namespace) -> int:
    if args.snapshot:
        choose_gl_backend()   # before MuJoCo's first import: the GL backend is fixed then
    from lvs6d.sim.mjcf import SCENE_FILE

    xml = Path(args.dir) / SCENE_FILE
    if not xml.is_file():
        raise FileNotFoundError(f"{xml}: missing (export with --format mjcf)")
    rep = settle(xml, args.duration_s, args.max_translation_mm, args.max_rotation_deg)
    for b in rep.bodies:
        bad = b.translation_mm >= rep.max_translation_mm or b.rotation_deg >= rep.max_rotation_deg
        print(f"{b.name:<34} moved {b.translation_mm:7.2f} mm  turned {b.rotation_deg:6.2f} deg"
              f"{'  FAIL' if bad else ''}")
    print(f"{'settled' if rep.ok else 'NOT settled'} after {rep.duration_s:g} s "
          f"(limits {rep.max_translation_mm:g} mm, {rep.max_rotation_deg:g} deg)")
    if args.snapshot:
        save_png(args.snapshot, render_snapshot(xml, settle_s=rep.duration_s))
        print(f"snapshot: {args.snapshot}")
    return 0 if rep.ok else 1
