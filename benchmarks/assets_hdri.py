"""Scanned assets and HDRIs: preparation (cold), the cache (warm), decimation, HDRI decoding,
and the HDRI background of a frame against the procedural one.

Workload: the six GSO test models (5.6k-20.7k faces) and the 1k studio HDRI of
tests/assets (the test assets shipped with the project). Prints a table and writes benchmarks/results/assets_hdri.json.

    python benchmarks/assets_hdri.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

ASSETS = Path(__file__).resolve().parents[1] / "tests" / "assets"


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "assets_hdri.json"))
    a = p.parse_args()
    from lvs6d.catalogue import build_catalogue
    from lvs6d.catalogue.prepare import decimate_textured, read_source_mesh
    from lvs6d.config import ObjectsConfig
    from lvs6d.hdri.io import read_hdri
    from lvs6d.hdri.lighting import analyse_hdri
    from lvs6d.render.environment import background_srgb_uint8
    from lvs6d.scene.data import Environment, Intrinsics
    from lvs6d.scene.transforms import look_at_opencv

    rows = {}
    gso = ASSETS / "gso"
    n = len(list(gso.glob("*/meshes/model.obj")))

    def cold():
        cfg = ObjectsConfig.of(catalogue="gso", gso={"dir": str(gso)}, cache_dir=tempfile.mkdtemp(prefix="lvs6d-bench-"))
        build_catalogue(cfg).keys()
    rows["prepare_cold_s_per_asset"] = _best(cold, a.repeats) / n
    cache = tempfile.mkdtemp(prefix="lvs6d-bench-")
    cfg = ObjectsConfig.of(catalogue="gso", gso={"dir": str(gso)}, cache_dir=cache)
    build_catalogue(cfg).keys()

    def warm():
        c = build_catalogue(cfg)
        for k in c.keys():
            c.load(k)
    rows["catalogue_warm_s_per_asset"] = _best(warm, a.repeats) / n
    src = read_source_mesh(gso / "11pro_SL_TRX_FG" / "meshes" / "model.obj")
    d = gso / "BIA_Cordon_Bleu_White_Porcelain_Utensil_Holder_900028"
    tex = read_source_mesh(d / "meshes" / "model.obj", [d / "materials" / "textures"])
    rows["decimate_20706_to_5000_untextured_s"] = _best(lambda: decimate_textured(src.mesh, 5000), a.repeats)
    rows["decimate_14542_to_5000_textured_s"] = _best(lambda: decimate_textured(tex.mesh, 5000), a.repeats)
    hdri = ASSETS / "hdri" / "studio_small_03_1k.hdr"
    rows["hdri_1k_decode_s"] = _best(lambda: read_hdri(hdri), a.repeats)
    img = read_hdri(hdri)
    rows["hdri_1k_analyse_s"] = _best(lambda: analyse_hdri(img), a.repeats)
    T = look_at_opencv(np.array([0.0, -0.8, 0.6]), np.zeros(3), up_world=np.array([0.0, 0.0, 1.0]))
    env_h = Environment("hdri", (0.5,) * 3, (0.5,) * 3, (0.5,) * 3, (0.0, 0.0, 1.0), (1.0,) * 3,
                        strength=0.3, yaw_deg=40.0, hdri_path=str(hdri))
    env_p = Environment("procedural", (0.3, 0.5, 0.9), (0.9, 0.85, 0.8), (0.3, 0.2, 0.1),
                        (0.3, 0.5, 0.8), (1.0, 0.95, 0.9))
    for w, h in ((1920, 1200), (960, 600)):
        s = w / 1920
        K = Intrinsics(w, h, 1437.195 * s, 1437.195 * s, 955.626 * s, 592.371 * s)
        background_srgb_uint8(env_h, T, K)                      # the map loaded once
        rows[f"background_hdri_{w}x{h}_s"] = _best(lambda: background_srgb_uint8(env_h, T, K), a.repeats)
        rows[f"background_procedural_{w}x{h}_s"] = _best(lambda: background_srgb_uint8(env_p, T, K), a.repeats)
    print(f"{'measure':<42} {'seconds':>10}")
    for k, v in rows.items():
        print(f"{k:<42} {v:>10.4f}")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"workload": "6 GSO test models, studio_small_03_1k.hdr",
                                       "repeats": a.repeats, "best_of_repeats_s": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
