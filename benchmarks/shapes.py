"""Benchmark of shape-sample labelling: labelled points per second per core, and accuracy.

Run: ``python benchmarks/shapes.py [--out benchmarks/results/shapes.json] [--pool]``.

Every inside test runs on one thread (Open3D ``nthreads=1``, ``IGL_NUM_THREADS=1``), so a
rate is per core; the process pool of ``lvs6d shapes`` runs one model per core. Query points
follow the contract: 100,000 uniform in the unit ball and 2 x 50,000 near the surface (0.005
and 0.05 of the radius). Accuracy is agreement with two references: the exact generalised
winding number of the mesh itself (3,000 of the points), and the true solid where it is known
(the analytic solid away from the thin band where facets differ from it, or the intact scan
for a scan with holes punched in it).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

# One core for everything, set before NumPy / libigl load their thread pools.
for _var in ("IGL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402  (after the thread settings)
import trimesh  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lvs6d.shapes.generate import prepare_shape, sample_prepared, sample_shape  # noqa: E402
from lvs6d.shapes.occupancy import build_occupancy  # noqa: E402
from lvs6d.shapes.winding import exact_winding_numbers  # noqa: E402

GSO = ROOT / "tests" / "assets" / "gso"
N_UNIFORM, N_NEAR = 100_000, 50_000
N_REFERENCE = 3000          # points labelled by the exact winding number per mesh
REPEATS = 3                 # timings: best of this many


class ParityOccupancy:
    """Plain ray parity (Open3D ``compute_occupancy``), the method rejected for open meshes."""

    method = "parity"

    def __init__(self, vertices, faces):
        import open3d as o3d

        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(np.asarray(vertices, np.float32)),
                                  o3d.core.Tensor(np.asarray(faces, np.uint32)))

    def __call__(self, points):
        q = self._o3d.core.Tensor(np.asarray(points, np.float32))
        return self._scene.compute_occupancy(q, nthreads=1).numpy().astype(np.uint8)


class TrimeshContains:
    """trimesh ``contains`` (ray parity through embreex when installed)."""

    method = "trimesh"

    def __init__(self, vertices, faces):
        self._mesh = trimesh.Trimesh(vertices, faces, process=False)

    def __call__(self, points):
        return self._mesh.contains(np.asarray(points, np.float64)).astype(np.uint8)


def meshes() -> dict:
    """name -> (trimesh in metres, truth), truth: (analytic inside test in the spherical
    space, half-width of the band around its surface where facets differ from it) or the
    name of the intact mesh a holed one came from, or None."""
    out = {}
    out["sphere_20k"] = (trimesh.creation.icosphere(5, radius=0.05),
                         (lambda p: np.linalg.norm(p, axis=1) - 1.0, 1e-3))
    R, r = 0.04, 0.012          # the normalised torus has radius R + r
    out["torus_20k"] = (trimesh.creation.torus(R, r, major_sections=128, minor_sections=80),
                        (lambda p: np.hypot(np.hypot(p[:, 0], p[:, 1]) - R / (R + r), p[:, 2]) - r / (R + r), 2e-3))
    for name, folder in (("gso_11pro_21k", "11pro_SL_TRX_FG"), ("gso_scissors_7k", "Diamond_Visions_Scissors_Red")):
        path = GSO / folder / "meshes" / "model.obj"
        if path.exists():
            out[name] = (trimesh.load(path, force="mesh"), None)
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.08, sections=256)
    top = cyl.face_normals[:, 2] > 0.99
    # A cylinder missing its top cap (the broken example); normalised, it has radius
    # 0.03 / h and half-height 0.04 / h, h = hypot(0.03, 0.04) = 0.05. Signed distance-like
    # function: max of the radial and axial excess.
    out["cylinder_open_1k"] = (trimesh.Trimesh(cyl.vertices, cyl.faces[~top]),
                               (lambda p: np.maximum(np.hypot(p[:, 0], p[:, 1]) - 0.6, np.abs(p[:, 2]) - 0.8), 1e-3))
    if "gso_11pro_21k" in out:
        m = out["gso_11pro_21k"][0]
        keep = np.random.default_rng(0).random(len(m.faces)) > 0.01   # 1% of faces punched out
        out["gso_11pro_holed_1pct"] = (trimesh.Trimesh(m.vertices, m.faces[keep]), "gso_11pro_21k")
    return out


def queries(shape, rng) -> np.ndarray:
    """(200000, 3) float32 query points of the contract's distribution."""
    s = sample_prepared(shape, rng, n_uniform=N_UNIFORM, n_near_per_level=N_NEAR)
    return s.query_points


def timed(fn, *args) -> tuple[float, float, object]:
    """(best wall seconds, best CPU seconds, result) over REPEATS calls."""
    best_w, best_c, out = np.inf, np.inf, None
    for _ in range(REPEATS):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn(*args)
        best_w = min(best_w, time.perf_counter() - w0)
        best_c = min(best_c, time.process_time() - c0)
    return best_w, best_c, out


def bench_mesh(name, mesh, truth, intact_shapes) -> list[dict]:
    shape = prepare_shape(mesh)
    v, f = shape.vertices, shape.faces
    q = queries(shape, np.random.default_rng(1))
    # Reference 1: the exact generalised winding number of this very mesh, on a subset.
    sub = np.random.default_rng(2).choice(len(q), N_REFERENCE, replace=False)
    exact = (np.abs(exact_winding_numbers(v, f, q[sub])) > 0.5).astype(np.uint8)
    # Reference 2: the true solid: analytic (off the facet band), or the intact scan.
    true_idx, true_occ, true_kind = None, None, ""
    if isinstance(truth, tuple):
        sdf, band = truth
        d = sdf(q.astype(np.float64))
        true_idx = np.flatnonzero(np.abs(d) > band)
        true_occ, true_kind = (d[true_idx] < 0).astype(np.uint8), f"analytic, |d| > {band:g}"
    elif isinstance(truth, str):
        intact = intact_shapes[truth]
        # Holes dropped no extreme vertex, so both live in the same normalised frame.
        assert np.isclose(intact.frame.radius_m, shape.frame.radius_m)
        true_idx = np.arange(len(q))
        true_occ, true_kind = intact.field(q), "intact scan"
    rows = []
    methods = ["rays"] if shape.check.closed else ["capped", "winding"]
    methods += ["parity"] + (["trimesh"] if trimesh.ray.has_embree else [])
    for method in methods:
        if method == "parity":
            field = ParityOccupancy(v, f)
        elif method == "trimesh":
            field = TrimeshContains(v, f)
        else:
            field = build_occupancy(v, f, method=method)
        wall, cpu, occ = timed(field, q)
        rows.append({"mesh": name, "faces": int(len(f)), "closed": bool(shape.check.closed),
                     "method": method, "points": int(len(q)), "seconds": wall, "cpu_seconds": cpu,
                     "points_per_s": len(q) / wall, "points_per_cpu_s": len(q) / max(cpu, 1e-9),
                     "acc_exact": float(np.mean(occ[sub] == exact)), "n_exact": N_REFERENCE,
                     "acc_true": None if true_idx is None else float(np.mean(occ[true_idx] == true_occ)),
                     "n_true": 0 if true_idx is None else int(len(true_idx)), "true": true_kind})
    # End to end: sample_shape as lvs6d shapes runs it (prepare, check, cross-check, sample,
    # label, orient normals).
    wall, cpu, _ = timed(lambda: sample_shape(mesh, np.random.default_rng(3)))
    rows.append({"mesh": name, "faces": int(len(f)), "closed": bool(shape.check.closed),
                 "method": f"sample_shape: {shape.field.method}", "points": len(q),
                 "seconds": wall, "cpu_seconds": cpu, "points_per_s": len(q) / wall,
                 "points_per_cpu_s": len(q) / max(cpu, 1e-9), "acc_exact": None, "n_exact": 0,
                 "acc_true": None, "n_true": 0, "true": ""})
    intact_shapes[name] = shape
    return rows


def bench_pool(n_models: int = 16) -> list[dict]:
    """Models per second of write_shapes with 1 and 2 workers (20k-face sphere copies)."""
    from lvs6d.shapes.dataset_shapes import write_shapes

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "models").mkdir()
        m = trimesh.creation.icosphere(5, radius=50.0)           # mm
        for i in range(1, n_models + 1):
            m.export(Path(tmp) / "models" / f"obj_{i:06d}.ply")
        for workers in (1, 2):
            t0 = time.perf_counter()
            res = write_shapes(tmp, seed=0, workers=workers, overwrite=True)
            dt = time.perf_counter() - t0
            assert all(r.status == "written" for r in res)
            rows.append({"workers": workers, "models": n_models, "seconds": dt,
                         "points_per_s": n_models * (N_UNIFORM + 2 * N_NEAR) / dt})
    return rows


def versions() -> dict:
    out = {"python": platform.python_version(), "numpy": np.__version__, "trimesh": trimesh.__version__,
           "machine": platform.machine(), "cpus": os.cpu_count()}
    for mod in ("open3d", "igl", "embreex"):
        try:
            out[mod] = getattr(__import__(mod), "__version__", "installed")
        except ImportError:
            out[mod] = None
    try:
        out["cpu"] = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        out["cpu"] = platform.processor()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "shapes.json"))
    ap.add_argument("--pool", action="store_true", help="also time write_shapes with 1 and 2 workers")
    ap.add_argument("--only", default=None, help="comma-separated mesh names")
    args = ap.parse_args(argv)
    rows, intact = [], {}
    for name, (mesh, truth) in meshes().items():
        if args.only and name not in args.only.split(","):
            continue
        rows += bench_mesh(name, mesh, truth, intact)
    print(f"{'mesh':21s} {'faces':>6s} {'closed':>6s} {'method':20s} {'Mpts/s/core':>11s} "
          f"{'vs exact GWN':>12s} {'vs true solid':>13s}  true solid")
    for r in rows:
        e = f"{100 * r['acc_exact']:11.3f}%" if r["acc_exact"] is not None else " " * 12
        t = f"{100 * r['acc_true']:12.3f}%" if r["acc_true"] is not None else " " * 13
        print(f"{r['mesh']:21s} {r['faces']:6d} {str(r['closed']):>6s} {r['method']:20s} "
              f"{r['points_per_s'] / 1e6:11.2f} {e} {t}  {r['true']}")
    pool = bench_pool() if args.pool else []
    for r in pool:
        print(f"pool: {r['workers']} workers, {r['models']} models of 20k faces: {r['seconds']:.2f} s, "
              f"{r['points_per_s'] / 1e6:.2f} M labelled points/s in all")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"versions": versions(), "rows": rows, "pool": pool,
                               "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
