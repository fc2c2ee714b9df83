"""``lvs6d stats DIR``: what a dataset holds, per category and subset, as tables and a PNG.

Counts come from ``objects.json`` (models, seen / unseen), ``categories.json`` (subsets,
after ``lvs6d split``) and, for every complete scene, ``scene_gt{,_right}.json`` with
``scene_gt_info{,_right}.json`` (one occurrence = one object in one image of one view;
``visib_fract`` and ``px_count_visib`` from BOP's info). The PNG has three panels: left-view
occurrences per category (bars coloured by subset), the visib_fract histogram of both views,
and the histogram of model sizes (bounding-sphere radius, mm).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lvs6d.dataset import files as F
from lvs6d.dataset import layout as L
from lvs6d.dataset.bop_io import save_png
from lvs6d.dataset.files import dataset_file

VISIB_BINS = np.linspace(0.0, 1.0, 11)    # visib_fract histogram edges (the last bin holds 1.0)
MIN_VISIBLE_PX = 200                      # the LVS6D authors drop objects below this many pixels
SUBSET_RGB = {"easy": (70, 170, 90), "medium": (230, 170, 40), "hard": (210, 60, 60), None: (130, 130, 130)}
PLOT_SIZE = (1200, 800)                   # PNG width, height, px


@dataclass
class CategoryStats:
    """Per-category counts. radius_mm: (n_models,) float64 bounding-sphere radii, mm."""

    name: str
    subset: str | None
    n_models: int = 0
    n_seen: int = 0
    n_unseen: int = 0
    radius_mm: list = field(default_factory=list)
    occurrences: dict = field(default_factory=lambda: {"left": 0, "right": 0})
    small: dict = field(default_factory=lambda: {"left": 0, "right": 0})     # < MIN_VISIBLE_PX
    visib_sum: dict = field(default_factory=lambda: {"left": 0.0, "right": 0.0})


@dataclass
class DatasetStats:
    """The counts of one dataset folder.

    visib_fract : dict view -> (N,) float64 list of every occurrence's visible fraction.
    scenes / frames : dict split -> count of complete scenes / stereo pairs.
    """

    categories: dict[str, CategoryStats]
    visib_fract: dict[str, list] = field(default_factory=lambda: {"left": [], "right": []})
    scenes: dict[str, int] = field(default_factory=dict)
    frames: dict[str, int] = field(default_factory=dict)


def collect_stats(root: str | Path) -> DatasetStats:
    """Read the counts of a dataset folder (see the module docstring)."""
    from lvs6d.splits.dataset_splits import done_scenes

    root = Path(root)
    cats = {c.name: CategoryStats(c.name, c.subset) for c in F.load_categories(root)}
    objects = F.load_objects(root)
    for o in objects.values():
        c = cats.setdefault(o.category, CategoryStats(o.category, None))
        c.n_models += 1
        c.n_seen += o.split == "train"
        c.n_unseen += o.split == "test"
        c.radius_mm.append(float(o.sphere_radius_mm))
    st = DatasetStats(categories=cats)
    for split, scene_id in done_scenes(root):
        sdir = L.scene_dir(root, split, scene_id)
        st.scenes[split] = st.scenes.get(split, 0) + 1
        for view in L.VIEWS:
            gt = F.load_scene_gt(sdir, view)
            info = F.load_scene_gt_info(sdir, view)
            if view == "left":
                st.frames[split] = st.frames.get(split, 0) + len(gt)
            for im_id, entries in gt.items():
                for g, gi in zip(entries, info[im_id]):
                    o = objects.get(g.obj_id)
                    if o is None:
                        raise ValueError(f"{sdir}: obj_id {g.obj_id} of image {im_id} is not in objects.json")
                    c = cats[o.category]
                    c.occurrences[view] += 1
                    c.visib_sum[view] += float(gi.visib_fract)
                    c.small[view] += gi.px_count_visib < MIN_VISIBLE_PX
                    st.visib_fract[view].append(float(gi.visib_fract))
    return st


def visib_histogram(values) -> np.ndarray:
    """(10,) int64 counts of visib_fract in [0, 0.1), ..., [0.9, 1.0]."""
    return np.histogram(np.clip(np.asarray(values, np.float64), 0, 1), bins=VISIB_BINS)[0]


def _text(img, text, org, scale=0.45, rgb=(30, 30, 30), thick=1) -> None:
    import cv2
    cv2.putText(img, str(text), (int(org[0]), int(org[1])), cv2.FONT_HERSHEY_SIMPLEX, scale, rgb, thick,
                cv2.LINE_AA)


def _bars(img, rect, values, colours, labels, title, horizontal: bool) -> None:
    """Draw a bar chart of ``values`` (one colour per bar) into rect = (x0, y0, x1, y1) of img."""
    import cv2
    x0, y0, x1, y1 = rect
    _text(img, title, (x0, y0 - 8), 0.55, thick=1)
    cv2.rectangle(img, (x0, y0), (x1, y1), (200, 200, 200), 1)
    vmax = max(float(np.max(values)) if len(values) else 0.0, 1e-9)
    n = max(len(values), 1)
    for i, (v, col, lab) in enumerate(zip(values, colours, labels)):
        if horizontal:  # one row per bar, label on the left of the frame
            h = (y1 - y0) / n
            top, bottom = int(y0 + i * h + 0.15 * h), int(y0 + (i + 1) * h - 0.15 * h)
            cv2.rectangle(img, (x0 + 1, top), (x0 + 1 + int((x1 - x0 - 60) * v / vmax), bottom), col, -1)
            _text(img, lab, (x0 - 8 - 8 * len(lab), bottom), 0.4)
            _text(img, f"{v:g}", (x0 + 6 + int((x1 - x0 - 60) * v / vmax), bottom), 0.4)
        else:
            w = (x1 - x0) / n
            left, right = int(x0 + i * w + 0.1 * w), int(x0 + (i + 1) * w - 0.1 * w)
            top = int(y1 - (y1 - y0 - 20) * v / vmax)
            cv2.rectangle(img, (left, top), (right, y1 - 1), col, -1)
            _text(img, lab, (left, y1 + 16), 0.38)
            _text(img, f"{v:g}", (left, top - 4), 0.38)


def render_stats_png(st: DatasetStats, size: tuple[int, int] = PLOT_SIZE) -> np.ndarray:
    """(H, W, 3) uint8 RGB with the three panels of the module docstring; size = (W, H) px."""
    import cv2

    W, H = size
    img = np.full((H, W, 3), 255, np.uint8)
    cats = sorted(st.categories.values(), key=lambda c: (-c.occurrences["left"], c.name))
    _bars(img, (int(0.2 * W), 40, int(0.5 * W), H - 45), [c.occurrences["left"] for c in cats],
          [SUBSET_RGB.get(c.subset, SUBSET_RGB[None]) for c in cats], [c.name for c in cats],
          "occurrences per category (left view)", horizontal=True)
    x = int(0.2 * W)
    for sub in ("easy", "medium", "hard", None):  # legend under the panel
        cv2.rectangle(img, (x, H - 30), (x + 12, H - 18), SUBSET_RGB[sub], -1)
        _text(img, sub or "unassigned", (x + 16, H - 19), 0.4)
        x += 24 + 9 * len(sub or "unassigned")
    hl, hr = visib_histogram(st.visib_fract["left"]), visib_histogram(st.visib_fract["right"])
    vals = np.ravel(np.column_stack([hl, hr]))
    cols = [(60, 110, 200), (150, 180, 230)] * len(hl)
    labs = [f"{VISIB_BINS[i]:.1f}" if j == 0 else "" for i in range(len(hl)) for j in range(2)]
    _bars(img, (int(0.56 * W), 40, W - 20, int(0.45 * H)), vals, cols, labs,
          "visib_fract histogram (dark left, light right)", horizontal=False)
    radii = [r for c in st.categories.values() for r in c.radius_mm]
    if radii:
        edges = np.linspace(0.0, max(radii) * 1.0001, 11)
        counts = np.histogram(radii, bins=edges)[0]
        _bars(img, (int(0.56 * W), int(0.55 * H), W - 20, H - 40), counts, [(120, 90, 170)] * len(counts),
              [f"{e:.0f}" for e in edges[:-1]], "model size: bounding-sphere radius (mm)", horizontal=False)
    return img


def print_tables(st: DatasetStats, console=None) -> None:
    """Rich tables: per category, per subset, and the visibility histogram."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    if console is None:
        console = Console()
        if not console.is_terminal:
            console = Console(width=150)
    t = Table(title="per category", box=box.SIMPLE_HEAD)
    for col in ("category", "subset", "models", "seen", "unseen", "radius mm", "occ. left", "occ. right",
                "mean visib", f"< {MIN_VISIBLE_PX} px"):
        t.add_column(col, justify="left" if col in ("category", "subset") else "right", no_wrap=True)
    for c in sorted(st.categories.values(), key=lambda c: c.name):
        occ = c.occurrences["left"]
        t.add_row(c.name, c.subset or "-", str(c.n_models), str(c.n_seen), str(c.n_unseen),
                  f"{np.mean(c.radius_mm):.0f}" if c.radius_mm else "-", str(occ), str(c.occurrences["right"]),
                  f"{c.visib_sum['left'] / occ:.2f}" if occ else "-", str(c.small["left"]))
    console.print(t)
    s = Table(title="per subset", box=box.SIMPLE_HEAD)
    for col in ("subset", "categories", "models", "seen", "unseen", "occ. left", "occ. right"):
        s.add_column(col, justify="left" if col == "subset" else "right")
    for sub in ("easy", "medium", "hard", None):
        cs = [c for c in st.categories.values() if c.subset == sub]
        if cs:
            s.add_row(sub or "unassigned", str(len(cs)), *(str(sum(getattr(c, a) for c in cs))
                                                           for a in ("n_models", "n_seen", "n_unseen")),
                      str(sum(c.occurrences["left"] for c in cs)), str(sum(c.occurrences["right"] for c in cs)))
    console.print(s)
    v = Table(title="visib_fract histogram", box=box.SIMPLE_HEAD)
    v.add_column("view")
    for i in range(len(VISIB_BINS) - 1):
        v.add_column(f"{VISIB_BINS[i]:.1f}", justify="right")
    for view in ("left", "right"):
        v.add_row(view, *(str(x) for x in visib_histogram(st.visib_fract[view])))
    console.print(v)
    console.print("scenes: " + (", ".join(f"{k} {n} ({st.frames.get(k, 0)} pairs)" for k, n in st.scenes.items())
                                or "none complete"))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("stats", help="counts per category and subset, sizes, visibility (text and PNG)",
                       description="Count models, seen / unseen instances and occurrences per category "
                                   "and subset, object sizes and the visib_fract histogram of a dataset; "
                                   "print them and plot them into a PNG.")
    p.add_argument("dir", metavar="DIR", help="dataset folder")
    p.add_argument("--out", default=None, metavar="PNG", help="plot path (default DIR/stats.png)")
    p.add_argument("--no-plot", action="store_true", help="tables only")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:

    root = Path(args.dir)
    if not dataset_file(root, "objects").is_file():
        raise FileNotFoundError(f"{dataset_file(root, 'objects')}: missing (is {root} a dataset folder?)")
    st = collect_stats(root)
    print_tables(st)
    if not args.no_plot:
        out = Path(args.out) if args.out else root / "stats.png"
        save_png(out, render_stats_png(st))
        print(f"plot: {out}")
    return 0
