"""Repository check: outside lvs6d/dataset/, no module opens a dataset file itself.

A dataset file (docs/format.md: the dataset-level JSON files, models/, shapes/, the per-scene
JSON, rgb / depth / mask PNGs, _DONE) is read only through lvs6d.dataset (files.py, reader.py,
shape_samples.py), so each file kind has one reader. Forbidden elsewhere:

1. importing bop_io's low-level readers (load_json, load_png, load_depth, load_ply);
2. naming layout's per-file path templates (SCENE_JSON, SCENE_LVS6D, SCENE_INFO,
   DATASET_FILES, RGB_TPL, DEPTH_TPL, MASK_TPL, MASK_VISIB_TPL, MODEL_TPL, SHAPE_TPL) to build
   a path;
3. spelling a dataset file name as a string literal ("scene_gt.json", "objects.json", "_DONE", ...).

Files that are not dataset files (prediction files, HDRIs, configs, scanned source meshes,
checkpoints, caches) may be opened anywhere; ALLOWED lists the exceptions to
rules 1-2 with the reason, and each entry must still be needed, so the list cannot go stale.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

PKG = Path(__file__).resolve().parents[2] / "lvs6d"
LOW_LEVEL_READERS = {"load_json", "load_png", "load_depth", "load_ply"}
PATH_TEMPLATES = {"SCENE_JSON", "SCENE_LVS6D", "SCENE_INFO", "DATASET_FILES", "RGB_TPL", "DEPTH_TPL",
                  "MASK_TPL", "MASK_VISIB_TPL", "MODEL_TPL", "SHAPE_TPL"}
DATASET_NAME_RE = re.compile(
    r"""^/?(scene_(camera|gt|gt_info)(_right)?\.json|scene_gt_lvs6d\.json|scene_info\.json|dataset_info\.json"""
    r"""|camera(_stereo)?\.json|categories\.json|objects\.json|models/models_info\.json|_DONE"""
    r"""|models/obj_.*\.ply|shapes/obj_.*\.npz|(rgb|depth|mask|mask_visib)(_right)?/.*)$""")

# module (relative to lvs6d/) -> (rule names it may break, why those are not dataset reads)
ALLOWED = {
    "hdri/fetch.py": ({"load_json"}, "reads the HDRI download lock file of an HDRI folder"),
    "export/bop_params.py": ({"RGB_TPL", "DEPTH_TPL", "MASK_TPL", "MASK_VISIB_TPL", "SCENE_JSON"},
                             "prints the path templates as text into bop_toolkit's dataset_params entry; "
                             "opens nothing with them"),
    "export/unipr.py": ({"literal 'rgb/'"}, "names a file of the UniPR export's own output layout"),
}


def _violations(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").endswith("dataset.bop_io"):
            found |= {a.name for a in node.names} & LOW_LEVEL_READERS
        elif isinstance(node, ast.Attribute) and node.attr in LOW_LEVEL_READERS | PATH_TEMPLATES:
            found.add(node.attr)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").endswith("dataset.layout"):
            found |= {a.name for a in node.names} & PATH_TEMPLATES
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and DATASET_NAME_RE.match(node.value):
            found.add(f"literal {node.value!r}")
    return found


def _modules() -> list[Path]:
    return sorted(p for p in PKG.rglob("*.py") if "dataset" not in p.relative_to(PKG).parts[:1])


def test_no_module_outside_lvs6d_dataset_opens_a_dataset_file():
    bad = []
    for p in _modules():
        rel = p.relative_to(PKG).as_posix()
        extra = _violations(p) - ALLOWED.get(rel, (set(), ""))[0]
        if extra:
            bad.append(f"lvs6d/{rel}: {sorted(extra)}")
    assert not bad, ("read dataset files through lvs6d.dataset (files.py / reader.py):\n  "
                     + "\n  ".join(bad))


def test_every_allowed_exception_is_still_needed():
    stale = [f"lvs6d/{rel}" for rel, (names, _) in ALLOWED.items()
             if not (PKG / rel).is_file() or not (_violations(PKG / rel) & names)]
    assert not stale, f"remove from ALLOWED (no longer needed): {stale}"


def test_the_check_catches_each_kind_of_direct_read(tmp_path):
    samples = {
        "from lvs6d.dataset.bop_io import load_png\n": "load_png",
        "from lvs6d.dataset import bop_io\nbop_io.load_json('x')\n": "load_json",
        "from lvs6d.dataset import layout as L\np = L.SCENE_JSON['scene_gt']\n": "SCENE_JSON",
        "from lvs6d.dataset.layout import MODEL_TPL\n": "MODEL_TPL",
        "import json\njson.loads(open(d + '/scene_gt_right.json').read())\n": "literal '/scene_gt_right.json'",
        "x = root / 'objects.json'\n": "literal 'objects.json'",
        "done = (d / '_DONE').is_file()\n": "literal '_DONE'",
        "from lvs6d.dataset.layout import SHAPE_TPL\n": "SHAPE_TPL",
        "from lvs6d.dataset import layout\np = root / layout.SHAPE_TPL.format(obj_id=1)\n": "SHAPE_TPL",
        "import numpy as np\nz = np.load(root / 'shapes/obj_000001.npz')\n": "literal 'shapes/obj_000001.npz'",
    }
    for src, name in samples.items():
        p = tmp_path / "m.py"
        p.write_text(src)
        assert name in _violations(p), src
    p.write_text("from lvs6d.dataset.files import load_scene_gt\nmsg = 'see objects.json'\n"
                 "from lvs6d.dataset.shape_samples import load_shape_arrays, shape_path\n"
                 "z = load_shape_arrays(shape_path(root, 1), ('surface_points',))\n")
    assert not _violations(p)
