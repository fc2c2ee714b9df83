"""Loading speed and storage of the two layouts of a split: the dataset folder (StereoSceneDataset)
against its webdataset shards (ShardStereoDataset); pairs/s, files and bytes per 1,000 pairs.

A split is rendered (default 10 scenes x 2 pairs at 960 x 600 and at 1920 x 1200, LVS6D's size,
scenes/small.yaml, one instance per category, the rasteriser) or taken from ``--dataset``, exported with ``lvs6d export --format
webdataset`` (timed), and both layouts are read by a torch DataLoader with 2 workers, batch 4
(``collate_stereo``), items with the visible masks (no shape points: the folder needs
``shapes/`` for them, and they cost the same in both). The default shard size, 5 pairs, deals
the 20 pairs out evenly (2 shards per worker): shards are split over the workers whole, so an
uneven deal makes one worker the epoch's bottleneck. Each row reads ``--epochs`` epochs after
one warm-up epoch, so both read from the page cache: the numbers compare decoding and the
per-file overhead, not the disk (where the shards' few large sequential reads pay off: network
file systems, object stores, HTTP). The rows are measured ``--repeats`` times, alternating, and
each keeps its best (other jobs on the machine slow some epochs down). The folder is shuffled by the DataLoader, the shards by a
shuffle buffer of 8 pairs with the shard list permuted, the realistic setting of each.

Files and bytes count what a reader needs for the split: the folder's dataset-level files and
scene folders (every file, also those the loader does not read), the shard set's tar files and
sidecars. The pairs of both layouts are checked equal (keys and a hash of each item).

The last lines scale the per-pair figures of the largest resolution to an LVS6D-size split
(``--lvs6d-pairs``, 400,000 training pairs): files, disk, and the time of one epoch at the
measured pairs/s of each layout (page cache, this machine's cores: a lower bound of what a
cold disk or a network file system gives).

    python benchmarks/loader_shards.py [--dataset DIR] [--scenes 10] [--frames 2]
                                       [--resolution 960x600 1920x1200] [--shard-size 5] [--epochs 3]
                                       [--repeats 2] [--lvs6d-pairs 400000]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import torch

from lvs6d.cli import main as lvs6d_main
from lvs6d.config.exporters import WebdatasetOptions
from lvs6d.dataset import layout
from lvs6d.dataset.files import split_folders
from lvs6d.export.webdataset import export_webdataset
from lvs6d.loaders import ItemContents, ShardStereoDataset, StereoSceneDataset, StreamOptions, collate_stereo

ROOT = Path(__file__).resolve().parents[1]
CONTENTS = ItemContents(with_masks=True, with_shape_points=False)


def _render(out: Path, scenes: int, frames: int, resolution: str) -> None:
    assert lvs6d_main(["render", "--config", str(ROOT / "scenes" / "small.yaml"), "--out", str(out),
                       "--scenes", str(scenes), "--frames-per-scene", str(frames), "--resolution", resolution,
                       "--quiet", "--set", "objects.instances_per_category=1"]) == 0


def _folder_files(root: Path, split: str) -> list[Path]:
    top = [root / rel for rel in layout.DATASET_FILES.values() if (root / rel).is_file()]
    return top + sorted(p for p in (root / split).rglob("*") if p.is_file())


def _digest(item) -> str:
    h = hashlib.sha256()

    def walk(x) -> None:
        if isinstance(x, dict):
            for k in sorted(x):
                h.update(k.encode())
                walk(x[k])
        elif isinstance(x, torch.Tensor):
            h.update(str(x.dtype).encode() + str(tuple(x.shape)).encode() + x.contiguous().numpy().tobytes())
        else:
            h.update(json.dumps(x, sort_keys=True).encode())

    walk(item)
    return h.hexdigest()


def _rate(make_loader, epochs: int) -> tuple[float, int, dict]:
    """pairs/s over ``epochs`` epochs after one warm-up epoch; (rate, pairs, {key: digest})."""
    seen: dict = {}
    for batch in make_loader(0):                      # warm-up: page cache, worker start
        pass
    n, t0 = 0, time.perf_counter()
    for epoch in range(1, epochs + 1):
        for batch in make_loader(epoch):
            n += len(batch["scene_id"])
    wall = time.perf_counter() - t0
    for batch in make_loader(0):                      # untimed: the items, to compare the layouts
        for b in range(len(batch["scene_id"])):
            one = {k: v[b] for k, v in batch.items() if k != "n_objects"}
            seen[(int(batch["scene_id"][b]), int(batch["im_id"][b]))] = _digest(one)
    return n / wall, n, seen


def measure(a, resolution: str, tmp: Path) -> dict:
    """Render (or take ``--dataset``), export, and read both layouts at ``resolution``."""
    root = Path(a.dataset) if a.dataset else tmp / f"ds_{resolution}"
    t0 = time.perf_counter()
    if not a.dataset:
        _render(root, a.scenes, a.frames, resolution)
    render_s = time.perf_counter() - t0
    assert a.split in split_folders(root), f"{root}: no split {a.split!r}"
    shards = tmp / f"shards_{resolution}"
    t0 = time.perf_counter()
    rep = export_webdataset(root, shards, split=a.split, options=WebdatasetOptions(shard_size=a.shard_size))
    export_s = time.perf_counter() - t0
    pairs = rep.n_images

    folder_ds = StereoSceneDataset(root, split=a.split, contents=CONTENTS, min_visible_px=0)

    def folder_loader(epoch: int):
        g = torch.Generator().manual_seed(epoch)
        return torch.utils.data.DataLoader(folder_ds, batch_size=a.batch, shuffle=True, generator=g,
                                           num_workers=a.workers, collate_fn=collate_stereo)

    shard_ds = ShardStereoDataset(shards / f"{a.split}-index.json", contents=CONTENTS, min_visible_px=0,
                                  stream=StreamOptions(shuffle_buffer=8, seed=0))

    def shard_loader(epoch: int):
        shard_ds.set_epoch(epoch)
        return torch.utils.data.DataLoader(shard_ds, batch_size=a.batch, num_workers=a.workers,
                                           collate_fn=collate_stereo)

    # Alternate the rows and keep each one's best: other jobs on the machine slow some epochs down.
    folder_rates, shard_rates = [], []
    for _ in range(a.repeats):
        rate, folder_n, folder_items = _rate(folder_loader, a.epochs)
        folder_rates.append(rate)
        rate, shard_n, shard_items = _rate(shard_loader, a.epochs)
        shard_rates.append(rate)
    folder_rate, shard_rate = max(folder_rates), max(shard_rates)
    same = folder_items == shard_items and len(folder_items) == pairs

    ffiles = _folder_files(root, a.split)
    fbytes = sum(p.stat().st_size for p in ffiles)
    sfiles = [p for p in shards.iterdir() if p.is_file()]
    sbytes = sum(p.stat().st_size for p in sfiles)
    totals = json.loads((shards / f"{a.split}-index.json").read_text())["totals"]
    members = totals["members"]
    member_bytes = sum(p.stat().st_size for p in ffiles if p.suffix == ".png")
    k = 1000.0 / pairs
    rows = [{"layout": "folder", "pairs_per_s": round(folder_rate, 2), "pairs_per_s_each": [round(r, 2) for r in folder_rates],
             "pairs_read": folder_n,
             "files_per_1000_pairs": round(len(ffiles) * k), "bytes_per_1000_pairs": round(fbytes * k),
             "files": len(ffiles), "bytes": fbytes},
            {"layout": "shards", "pairs_per_s": round(shard_rate, 2), "pairs_per_s_each": [round(r, 2) for r in shard_rates],
             "pairs_read": shard_n,
             "files_per_1000_pairs": round(len(sfiles) * k), "bytes_per_1000_pairs": round(sbytes * k),
             "files": len(sfiles), "bytes": sbytes}]
    print(f"workload: {pairs} pairs at {resolution} ({a.dataset or f'{a.scenes} scenes x {a.frames}'}); "
          f"DataLoader {a.workers} workers, batch {a.batch}, {a.epochs} epochs after a warm-up, best of {a.repeats}; "
          f"masks, no shape points; {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    print(f"export: {export_s:.2f} s ({pairs / export_s:.1f} pairs/s), {totals['shards']} shards of <= "
          f"{a.shard_size} pairs, {members} members ({members / pairs:.1f} per pair)")
    print(f"{'layout':>8}{'pairs/s':>10}{'files/1000 pairs':>18}{'MB/1000 pairs':>15}")
    for r in rows:
        print(f"{r['layout']:>8}{r['pairs_per_s']:>10.2f}{r['files_per_1000_pairs']:>18}"
              f"{r['bytes_per_1000_pairs'] / 1e6:>15.1f}")
    print(f"shards / folder: {shard_rate / folder_rate:.2f}x the pairs/s, {sbytes / fbytes:.3f}x the bytes "
          f"(tar headers and padding: {(sbytes - fbytes) / max(member_bytes, 1):+.1%} of the PNG bytes); "
          f"same items: {same}")
    return {"workload": {"pairs": pairs, "resolution": resolution, "dataset": a.dataset,
                         "scenes": None if a.dataset else a.scenes, "frames_per_scene": a.frames,
                         "shard_size": a.shard_size, "workers": a.workers, "batch": a.batch, "epochs": a.epochs,
                         "repeats": a.repeats, "contents": "masks, no shape points", "render_s": round(render_s, 2)},
            "export": {"wall_s": round(export_s, 3), "pairs_per_s": round(pairs / export_s, 2),
                       "shards": totals["shards"], "members": members},
            "rows": rows, "speedup_shards_over_folder": round(shard_rate / folder_rate, 3),
            "bytes_ratio_shards_over_folder": round(sbytes / fbytes, 4), "same_items": same}


def lvs6d_estimate(run: dict, n_pairs: int, shard_size: int) -> dict:
    """The run's per-pair figures scaled to ``n_pairs`` (shards of ``shard_size`` pairs: the
    per-1,000 file count of a small benchmark set is dominated by its sidecars)."""
    out: dict = {"pairs": n_pairs, "resolution": run["workload"]["resolution"], "shard_size": shard_size}
    for r in run["rows"]:
        per_pair_bytes = r["bytes_per_1000_pairs"] / 1000.0
        files = (r["files_per_1000_pairs"] / 1000.0 * n_pairs if r["layout"] == "folder"
                 else -(-n_pairs // shard_size) + 3)          # the tars, the index, meta and shapes files
        out[r["layout"]] = {"files": round(files), "bytes": round(per_pair_bytes * n_pairs),
                            "epoch_hours_at_measured_rate": round(n_pairs / r["pairs_per_s"] / 3600.0, 2)}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default=None, help="an existing dataset folder (default: render one per resolution)")
    ap.add_argument("--split", default="train")
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--frames", type=int, default=2)
    ap.add_argument("--resolution", nargs="+", default=["960x600", "1920x1200"])
    ap.add_argument("--shard-size", type=int, default=5)
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=2, help="measurements per layout, alternating (the best is kept)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--lvs6d-pairs", type=int, default=400_000, help="the split size to scale the figures to")
    ap.add_argument("--lvs6d-shard-size", type=int, default=1000, help="pairs per shard of that split")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "loader_shards.json"))
    a = ap.parse_args()
    torch.set_num_threads(1)

    with tempfile.TemporaryDirectory() as tmp:
        runs = [measure(a, res, Path(tmp)) for res in (a.resolution if not a.dataset else a.resolution[:1])]
    biggest = max(runs, key=lambda r: r["rows"][0]["bytes_per_1000_pairs"])
    est = lvs6d_estimate(biggest, a.lvs6d_pairs, a.lvs6d_shard_size)
    print(f"an LVS6D-size split ({a.lvs6d_pairs:,} pairs at {est['resolution']}, shards of {a.lvs6d_shard_size}): "
          + "; ".join(f"{lay} {est[lay]['files']:,} files, {est[lay]['bytes'] / 1e12:.2f} TB, one epoch "
                      f"{est[lay]['epoch_hours_at_measured_rate']:.1f} h at the measured pairs/s"
                      for lay in ("folder", "shards")))
    result = {"runs": runs, "lvs6d_estimate": est,
              "machine": {"cpus": os.cpu_count(), "loadavg": os.getloadavg(), "python": platform.python_version(),
                          "torch": torch.__version__}}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {a.out}")
    return 0 if all(r["same_items"] for r in runs) else 1


if __name__ == "__main__":
    raise SystemExit(main())
