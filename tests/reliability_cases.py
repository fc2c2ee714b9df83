"""The reliability table: bad input, the command line, and what lvs6d does with it.

Each :class:`Case` of :data:`CASES` is one row of ``docs/reliability.md``.
``tests/test_reliability.py`` runs every case through ``lvs6d.cli.main`` in an empty scratch
folder (after the case's ``build`` made its input files there) and checks the exit status, the
message and what must or must not be left behind; it also checks that the doc is the table
rendered from these cases. After adding or changing a case, regenerate the doc:

    .venv/bin/python tests/reliability_cases.py --write

Adding a case is one entry in :data:`CASES` (plus a builder when it needs files). Not collected
by pytest: the name does not start with ``test_``.
"""

from __future__ import annotations

import atexit
import functools
import json
import re
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from testdata import GSO, HDRI, UNTEXTURED

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "reliability.md"

# A render small enough for a test (one 160 x 100 pair of one or two of four boxes and balls);
# "$SMALL" in a case's argv stands for these arguments.
SMALL = ("--resolution", "160x100", "--frames-per-scene", "1", "--renderer", "pyrender", "--quiet",
         "--set", "scene.objects_min=1", "--set", "scene.objects_max=2",
         "--set", "objects.categories=[box,ball]", "--set", "objects.instances_per_category=2")
ANY = "…"   # in a case's message: any text


@dataclass(frozen=True)
class Case:
    """One bad input and what ``lvs6d`` must do with it.

    id : short name, the test id.
    input : the input in words (Markdown), as the doc shows it.
    argv : the command line after ``lvs6d``; paths are relative to the scratch folder, "$SMALL"
        stands for :data:`SMALL`.
    exit : the exit status: 0 done, 1 checked and found a problem, 2 refused.
    says : the message, one line; "…" stands for any text. With exit 2 it must be the last line
        of stderr (the CLI's ``lvs6d COMMAND: error: ...``), else any line of the output.
    absent : paths that must not exist afterwards (nothing half-written).
    present : paths that must exist afterwards.
    build : makes the input files in the scratch folder (given as its argument).
    needs : modules the command needs (an optional extra); the case is skipped without them.
    slow : marks the test slow (the fast lane skips it).
    """

    id: str
    input: str
    argv: tuple[str, ...]
    exit: int
    says: str
    absent: tuple[str, ...] = ()
    present: tuple[str, ...] = ()
    build: Callable[[Path], None] | None = None
    needs: tuple[str, ...] = ()
    slow: bool = False

    def command(self) -> list[str]:
        """The argv given to ``lvs6d.cli.main``."""
        out = []
        for a in self.argv:
            out += list(SMALL) if a == "$SMALL" else [a]
        return out

    def pattern(self) -> re.Pattern:
        """``says`` as a regular expression ("…": any text)."""
        return re.compile(".*?".join(re.escape(part) for part in self.says.split(ANY)))


# -- builders: each makes a case's input files under the scratch folder ------------------------

def folders(*names: str) -> Callable[[Path], None]:
    """A builder making empty folders."""
    def build(tmp: Path) -> None:
        for n in names:
            (tmp / n).mkdir(parents=True, exist_ok=True)
    return build


def files(texts: dict[str, str]) -> Callable[[Path], None]:
    """A builder writing text files (path -> content)."""
    def build(tmp: Path) -> None:
        for name, text in texts.items():
            p = tmp / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text)
    return build


def copy_gso(tmp: Path, model: str, as_name: str | None = None) -> Path:
    """Copy a GSO test model to ``tmp/gso/NAME`` (writable); its ``model.obj``."""
    dst = tmp / "gso" / (as_name or model)
    shutil.copytree(GSO / model, dst, copy_function=shutil.copyfile)
    for p in [dst, *dst.rglob("*")]:            # the shared test data is read-only
        p.chmod(0o755 if p.is_dir() else 0o644)
    return dst / "meshes" / "model.obj"


def gso_cut_in_half(tmp: Path) -> None:
    obj = copy_gso(tmp, "Diamond_Visions_Scissors_Red", "Cut_Scissors")
    data = obj.read_bytes()
    obj.write_bytes(data[: len(data) // 2])    # half the vertices, the faces gone


def gso_untextured(tmp: Path) -> None:
    copy_gso(tmp, UNTEXTURED)                   # its model.mtl names a texture that is not there


def hdri_corrupt(tmp: Path) -> None:
    (tmp / "hdri").mkdir()
    (tmp / "hdri" / "bad.hdr").write_bytes(b"#?RADIANCE\n" + bytes(range(256)) * 8)


def hdri_one_good_one_corrupt(tmp: Path) -> None:
    hdri_corrupt(tmp)
    shutil.copyfile(HDRI, tmp / "hdri" / HDRI.name)


@functools.lru_cache(maxsize=1)
def _rendered_dataset() -> Path:
    """One scene of $SMALL (seed 0), rendered once per process; cases copy it."""
    from lvs6d.cli import main

    base = Path(tempfile.mkdtemp(prefix="lvs6d-reliability-"))
    atexit.register(shutil.rmtree, base, True)
    root = base / "ds"
    assert main(["render", *SMALL, "--scenes", "1", "--seed", "0", "--out", str(root)]) == 0
    return root


def dataset(tmp: Path) -> Path:
    """A valid one-scene dataset at ``tmp/ds``."""
    return Path(shutil.copytree(_rendered_dataset(), tmp / "ds"))


def dataset_without_done(tmp: Path) -> None:
    (dataset(tmp) / "train" / "000000" / "_DONE").unlink()


def shard_set(tmp: Path) -> Path:
    """``tmp/shards``: the one-scene dataset exported as webdataset shards (its split: train)."""
    from lvs6d.cli import main

    assert main(["export", str(dataset(tmp)), "--format", "webdataset", "--out", str(tmp / "shards"),
                 "--split", "train"]) == 0
    return tmp / "shards"


def shard_truncated(tmp: Path) -> None:
    shard = shard_set(tmp) / "train-000000.tar"
    shard.write_bytes(shard.read_bytes()[:4096])


def shard_changed_byte(tmp: Path) -> None:
    shard = shard_set(tmp) / "train-000000.tar"
    data = bytearray(shard.read_bytes())
    data[600] ^= 0xFF                         # inside the first member's data: same size, another sha256
    shard.write_bytes(bytes(data))


def dataset_with_temp_folder(tmp: Path) -> None:
    (dataset(tmp) / "train" / ".000001.tmp-host-1-0a1b2c3d").mkdir()


def dataset_and_predictions(text: str) -> Callable[[Path], None]:
    def build(tmp: Path) -> None:
        dataset(tmp)
        (tmp / "p.json").write_text(text)
    return build


def billion_scene_run(tmp: Path) -> None:
    """A dataset folder of a 10^9-scene run whose last scene is done (what status reads)."""
    d = tmp / "ds" / "train" / "999999999"
    d.mkdir(parents=True)
    (d / "scene_gt.json").write_text(json.dumps({"0": []}))
    (d / "scene_info.json").write_text(json.dumps({"timings_s": {"total": 1.0}}))
    (d / "_DONE").write_text("")


ESCAPE = "../../../../esc/evil"   # a category name that is a path out of the folder


def dataset_with_path_category(tmp: Path) -> None:
    """The one-scene dataset with its first category renamed to :data:`ESCAPE`."""
    root = dataset(tmp)
    cats = json.loads((root / "categories.json").read_text())
    objects = json.loads((root / "objects.json").read_text())
    old, cats[0]["name"] = cats[0]["name"], ESCAPE
    for o in objects.values():
        o["category"] = ESCAPE if o["category"] == old else o["category"]
    (root / "categories.json").write_text(json.dumps(cats))
    (root / "objects.json").write_text(json.dumps(objects))


class _Payload:
    """Unpickling it runs ``touch MARKER``: what a crafted checkpoint does."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        import os
        return (os.system, (f"touch {self.marker}",))


def crafted_checkpoint(torch_format: bool) -> Callable[[Path], None]:
    """``ck.pt`` whose loading would run ``touch ran`` (torch's zip file or a bare pickle), and
    two input images."""
    def build(tmp: Path) -> None:
        import pickle


        state = {"format": "lvs6d-unipr-checkpoint", "x": _Payload(tmp / "ran")}
        if torch_format:
            import torch
            torch.save(state, tmp / "ck.pt")
        else:
            (tmp / "ck.pt").write_bytes(pickle.dumps(state))
        _save_pair(tmp, _picture(160, 100))
    return build


# -- stereo pairs for predict: a textured picture and its view shifted by 4 px -----------------

CK_PLACEHOLDER = b"not a checkpoint: the pair is refused before it is read\n"


def _picture(width: int, height: int, seed: int = 0):
    """(height, width, 3) uint8 noise: a picture with texture everywhere."""
    import numpy as np

    return (np.random.default_rng(seed).random((height, width, 3)) * 255).astype(np.uint8)


def _save_pair(tmp: Path, left, right=None, names=("l.png", "r.png")) -> None:
    """``left`` and ``right`` (default: ``left`` shifted 4 px, the right view) as image files."""
    import numpy as np
    from PIL import Image

    right = np.roll(left, -4, axis=1) if right is None else right
    for name, a in zip(names, (left, right)):
        Image.fromarray(a).save(tmp / name)


def stereo_pair(size=(160, 100), right_size=None, same=False) -> Callable[[Path], None]:
    """A builder of ``l.png`` and ``r.png`` (``right_size``: another size; ``same``: the left
    picture twice) and a placeholder ``ck.pt``."""
    def build(tmp: Path) -> None:
        left = _picture(*size)
        right = _picture(*right_size, seed=1) if right_size else left.copy() if same else None
        _save_pair(tmp, left, right)
        (tmp / "ck.pt").write_bytes(CK_PLACEHOLDER)
    return build


def pair_with_truncated_left(name: str) -> Callable[[Path], None]:
    """``name`` (l.png or l.jpg) cut to its first half, a whole ``r.png``, a placeholder ``ck.pt``."""
    def build(tmp: Path) -> None:
        _save_pair(tmp, _picture(160, 100), names=(name, "r.png"))
        data = (tmp / name).read_bytes()
        (tmp / name).write_bytes(data[: len(data) // 2])
        (tmp / "ck.pt").write_bytes(CK_PLACEHOLDER)
    return build


def pair_with_huge_left(tmp: Path) -> None:
    """``l.png`` of 12000 x 8000 pixels (one bit each, a small file) beside a 160 x 100 ``r.png``."""
    from PIL import Image

    stereo_pair()(tmp)
    Image.new("1", (12000, 8000)).save(tmp / "l.png")


def pair_and_earlier_predictions(tmp: Path) -> None:
    """A pair and ``pred/`` holding an earlier run's predictions.json and 13 meshes."""
    stereo_pair()(tmp)
    (tmp / "pred" / "meshes").mkdir(parents=True)
    (tmp / "pred" / "predictions.json").write_text("{}\n")
    for k in range(13):
        (tmp / "pred" / "meshes" / f"000000_000000_{k:03d}.obj").write_text("v 0 0 0\n")


def checkpoint_with_config(changes: dict) -> Callable[[Path], None]:
    """``ck.pt``: the bundled detector with ``changes`` (dotted key -> value) in its config, and a pair."""
    def build(tmp: Path) -> None:
        import torch

        from lvs6d.model.io.bundled import FILES, WEIGHTS_DIR

        state = torch.load(WEIGHTS_DIR / FILES["detector"], weights_only=True)
        for key, value in changes.items():
            *sections, last = key.split(".")
            node = state["config"]
            for sec in sections:
                node = node[sec]
            node[last] = value
        torch.save(state, tmp / "ck.pt")
        _save_pair(tmp, _picture(160, 100))
    return build


# -- datasets with one careless edit ----------------------------------------------------------

def edit_json(path: Path, edit: Callable[[object], None]) -> None:
    """``edit`` applied in place to the document of the JSON file ``path``."""
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


def dataset_json_edit(rel: str, edit: Callable[[object], None]) -> Callable[[Path], None]:
    """The one-scene dataset with ``edit`` applied to the JSON file ``ds/REL``."""
    def build(tmp: Path) -> None:
        edit_json(dataset(tmp) / rel, edit)
    return build


def _set_nan(path: tuple) -> Callable[[object], None]:
    def edit(data) -> None:
        for k in path[:-1]:
            data = data[k]
        data[path[-1]] = float("nan")
    return edit


def dataset_with_outward_symlink(tmp: Path) -> None:
    """The left image of the one-scene dataset moved out of it, a symlink in its place."""
    rgb = dataset(tmp) / "train" / "000000" / "rgb" / "000000.png"
    (tmp / "elsewhere").mkdir()
    outside = tmp / "elsewhere" / "000000.png"
    shutil.move(rgb, outside)
    rgb.symlink_to(outside.resolve())


def dataset_with_resized_rgb(tmp: Path) -> None:
    """The left image of the one-scene dataset at twice camera.json's size."""
    from PIL import Image

    rgb = dataset(tmp) / "train" / "000000" / "rgb" / "000000.png"
    with Image.open(rgb) as im:
        big = im.resize((im.width * 2, im.height * 2))
    big.save(rgb)


def dataset_and_earlier_export(tmp: Path) -> None:
    """The one-scene dataset and ``out/``, an earlier unipr export of 11 other pairs of its split."""
    dataset(tmp)
    for view in ("left", "right"):
        d = tmp / "out" / "lvs6d_train" / f"s3d_data_{view}"
        (d / "rgb").mkdir(parents=True)
        (d / "coco_annotations.json").write_text("{}\n")
        for k in range(1, 12):
            (d / "rgb" / f"000000_{k:06d}.png").write_bytes(b"an earlier export's image\n")


def gso_with_path_category_table(tmp: Path) -> None:
    copy_gso(tmp, "Magnifying_Glassassrt")
    (tmp / "table.yaml").write_text(f"models:\n  Magnifying_Glassassrt: \"{ESCAPE}\"\n")


NOT_A_MESH = files({"meshes/mug/a/model.obj": "this is not a mesh\n"})
NOTES = files({"notes/readme.txt": "notes\n"})
MODEL = ("torch", "mcubes")   # the model extra
K_OK = "200,0,80,0,200,50,0,0,1"
PREDICT = ("predict", "--left", "l.png", "--right", "r.png", "--checkpoint", "ck.pt", "--out", "pred")
PREDICT_JPEG = ("predict", "--left", "l.jpg", "--right", "r.png", "--checkpoint", "ck.pt", "--out", "pred")
DISPARITY_HINT = "is the baseline in metres (e.g. 0.13, not 13) and K that of these images?"
SEED_RANGE = "expected an integer from 0 to 4294967295 (numpy seeds are non-negative), got -1"
PREDICTIONS_HEAD = '{"format": "lvs6d-predictions", "version": 1, "method": "m", "dataset": "ds", "split": "train", '

CASES: list[Case] = [
    # -- seeds ----------------------------------------------------------------------------------
    Case("render-seed-negative", "a negative run seed", ("render", "$SMALL", "--seed", "-1", "--out", "out"), 2,
         f"lvs6d render: error: --seed: {SEED_RANGE}", absent=("out",)),
    Case("render-seed-too-large", "a run seed above 32 bits", ("render", "--seed", "4294967296", "--out", "out"), 2,
         "lvs6d render: error: --seed: expected an integer from 0 to 4294967295 …, got 4294967296",
         absent=("out",)),
    Case("sample-seed-negative", "a negative seed for `sample`",
         ("sample", "--seed", "-1", "--scenes", "1", "--out", "out"), 2,
         f"lvs6d sample: error: --seed: {SEED_RANGE}", absent=("out",)),
    Case("shapes-seed-negative", "a negative seed for `shapes`", ("shapes", "ds", "--seed", "-1"), 2,
         f"lvs6d shapes: error: --seed: {SEED_RANGE}", build=folders("ds"), absent=("ds/shapes",)),
    Case("split-seed-negative", "a negative seed for `split`", ("split", "ds", "--seed", "-1"), 2,
         f"lvs6d split: error: --seed: {SEED_RANGE}", build=folders("ds"), absent=("ds/splits",)),
    Case("hdri-check-seed-negative", "a negative seed for `hdri check`", ("hdri", "check", "hdri", "--seed", "-1"),
         2, f"lvs6d hdri: error: --seed: {SEED_RANGE}", build=hdri_one_good_one_corrupt),
    Case("sim-export-seed-negative", "a negative seed for `sim-export`",
         ("sim-export", "ds/train/000000", "--out", "sim", "--seed", "-1"), 2,
         f"lvs6d sim-export: error: --seed: {SEED_RANGE}", absent=("sim",)),
    Case("config-splits-seed-negative", "a negative `splits.seed`",
         ("render", "--set", "splits.seed=-1", "--out", "out"), 2,
         "lvs6d render: error: splits.seed: -1 is below the minimum 0", absent=("out",)),
    Case("train-vae-seed-negative", "a negative `train_vae.seed`",
         ("train-vae", "ds", "--out", "run", "--set", "train_vae.seed=-1"), 2,
         f"lvs6d train-vae: error: model config: train_vae.seed: {SEED_RANGE}", absent=("run",)),
    Case("train-seed-negative", "a negative `train.seed`",
         ("train", "ds", "--vae", "vae.pt", "--out", "run", "--set", "train.seed=-1"), 2,
         f"lvs6d train: error: model config: train.seed: {SEED_RANGE}", absent=("run",)),
    # -- scene counts, shards, render flags -----------------------------------------------------
    Case("render-billion-scenes-last-shard", "a run of 10^9 scenes, the shard holding only its last",
         ("render", "$SMALL", "--scenes", "1000000000", "--shard", "999999999/1000000000", "--out", "out"), 0,
         "done: 1 scenes written, 0 already complete; …",
         present=("out/train/999999999/_DONE",), absent=("out/train/000000",)),
    Case("status-billion-scenes", "`status` of a 10^9-scene run with one scene done",
         ("status", "ds", "--scenes", "1000000000"), 0, "train … 1000000000 … 1 … 0 … 999999999 …",
         build=billion_scene_run),
    Case("render-scenes-zero", "no scenes", ("render", "--scenes", "0", "--out", "out"), 2,
         "lvs6d render: error: --scenes: must be at least 1, got 0", absent=("out",)),
    Case("render-shard-out-of-range", "a shard index past the shard count",
         ("render", "--shard", "3/2", "--out", "out"), 2,
         "lvs6d render: error: --shard: expected 0 <= I < N, got 3/2", absent=("out",)),
    Case("render-shard-malformed", "a shard that is not I/N", ("render", "--shard", "first", "--out", "out"), 2,
         "lvs6d render: error: --shard: expected I/N (e.g. 0/4), got 'first'", absent=("out",)),
    Case("render-resolution-zero", "an image of 0 x 0 pixels", ("render", "--resolution", "0x0", "--out", "out"), 2,
         "lvs6d render: error: camera.width_px: 0 is below the minimum 16", absent=("out",)),
    Case("render-resolution-malformed", "a resolution that is not WxH",
         ("render", "--resolution", "big", "--out", "out"), 2,
         "lvs6d render: error: --resolution: expected WxH (e.g. 960x600), got 'big'", absent=("out",)),
    Case("render-workers-negative", "a negative worker count", ("render", "--workers", "-1", "--out", "out"), 2,
         "lvs6d render: error: --workers: must be 0 (one per core) or more, got -1", absent=("out",)),
    Case("render-other-run", "`--out` holding a dataset of another run (another seed)",
         ("render", "$SMALL", "--scenes", "1", "--seed", "1", "--out", "ds"), 2,
         "lvs6d render: error: ds: holds a dataset of another run: seed 0 (this run: 1). …",
         build=dataset, absent=("ds/train/000001",)),
    Case("status-scenes-negative", "a negative scene count for `status`", ("status", "ds", "--scenes", "-1"), 2,
         "lvs6d status: error: --scenes: must be 0 or more, got -1", build=billion_scene_run),
    Case("status-no-folder", "`status` of a folder that does not exist", ("status", "nowhere"), 2,
         "lvs6d status: error: nowhere: no such dataset folder"),
    # -- configuration --------------------------------------------------------------------------
    Case("config-value-out-of-range", "a config value out of its range",
         ("render", "--set", "camera.baseline_m=5", "--out", "out"), 2,
         "lvs6d render: error: camera.baseline_m: 5.0 is above the maximum 2.0", absent=("out",)),
    Case("config-value-nan", "a NaN config value", ("render", "--set", "camera.baseline_m=.nan", "--out", "out"), 2,
         "lvs6d render: error: camera.baseline_m: NaN is not allowed", absent=("out",)),
    Case("config-value-wrong-type", "a config value of the wrong type",
         ("render", "--set", "scene.objects_max=many", "--out", "out"), 2,
         "lvs6d render: error: scene.objects_max: expected int, got 'many'", absent=("out",)),
    Case("config-unknown-key", "an unknown config key", ("render", "--set", "camera.focal=1", "--out", "out"), 2,
         "lvs6d render: error: camera.focal: unknown key (known: width_px, …)", absent=("out",)),
    Case("config-unknown-section", "an unknown config section", ("render", "--set", "lens.focal=1", "--out", "out"),
         2, "lvs6d render: error: lens: unknown section (known: camera, …)", absent=("out",)),
    Case("config-min-above-max", "fewer objects allowed than required",
         ("render", "--set", "scene.objects_min=9", "--set", "scene.objects_max=3", "--out", "out"), 2,
         "lvs6d render: error: scene.objects_min: 9 exceeds scene.objects_max 3", absent=("out",)),
    Case("config-file-missing", "a `--config` file that does not exist",
         ("render", "--config", "missing.yaml", "--out", "out"), 2,
         "lvs6d render: error: missing.yaml: cannot read config (No such file or directory)", absent=("out",)),
    Case("config-file-not-yaml", "a `--config` file that is not YAML",
         ("render", "--config", "bad.yaml", "--out", "out"), 2,
         "lvs6d render: error: bad.yaml: not valid YAML (line 2, column 1: expected ',' or ']', …)",
         build=files({"bad.yaml": "camera: [1, 2\n"}), absent=("out",)),
    Case("config-set-not-yaml", "a `--set` value that is not YAML",
         ("render", "--set", "camera.baseline_m=[1,", "--out", "out"), 2,
         "lvs6d render: error: --set camera.baseline_m=[1,: the value is not valid YAML (line 1, column 4: …)",
         absent=("out",)),
    Case("config-set-not-key-value", "a `--set` without `=`", ("render", "--set", "camera.baseline_m", "--out", "out"),
         2, "lvs6d render: error: camera.baseline_m: an override must look like section.key=value", absent=("out",)),
    Case("train-set-not-yaml", "a model `--set` value that is not YAML",
         ("train-vae", "ds", "--out", "run", "--set", "train_vae.steps=[1,"), 2,
         "lvs6d train-vae: error: --set train_vae.steps=[1,: the value is not valid YAML (…)", absent=("run",)),
    Case("train-set-unknown-key", "an unknown model config key",
         ("train-vae", "ds", "--out", "run", "--set", "train_vae.speed=1"), 2,
         "lvs6d train-vae: error: model config: train_vae.speed: unknown key (known: …)", absent=("run",)),
    Case("config-bool-not-boolean", "a boolean config value given as a number",
         ("render", "--set", "output.stereo_gt=2", "--out", "out"), 2,
         "lvs6d render: error: output.stereo_gt: expected bool, got 2", absent=("out",)),
    Case("train-steps-and-epochs", "`--steps` beside `train.epochs`, which would replace it",
         ("train", "ds", "--vae", "vae.pt", "--out", "run", "--preset", "paper", "--steps", "2",
          "--set", "train.epochs=24"), 2,
         "lvs6d train: error: --steps 2 and --set train.epochs=24: give one of them (train.epochs > 0 replaces "
         "train.steps)", absent=("run",)),
    Case("config-unknown-category", "an object category the procedural catalogue lacks",
         ("render", "--set", "objects.categories=[unicorn]", "--out", "out"), 2,
         "lvs6d render: error: unknown procedural categories ['unicorn']; known: […]", absent=("out",)),
    # -- objects --------------------------------------------------------------------------------
    Case("gso-folder-missing", "`objects.gso.dir` that does not exist",
         ("render", "--set", "objects.catalogue=gso", "--set", "objects.gso.dir=nowhere", "--out", "out"), 2,
         "lvs6d render: error: objects.gso.dir: nowhere is not a folder", absent=("out",)),
    Case("gso-folder-empty", "an empty GSO folder",
         ("render", "--set", "objects.catalogue=gso", "--set", "objects.gso.dir=gso", "--out", "out"), 2,
         "lvs6d render: error: objects.gso.dir: gso holds no usable asset: no mesh found (expected "
         "<model>/meshes/model.obj); see `lvs6d assets check gso --layout gso`",
         build=folders("gso"), absent=("out",)),
    Case("gso-every-asset-bad", "a GSO folder whose one model's OBJ is cut in half",
         ("render", "--set", "objects.catalogue=gso", "--set", "objects.gso.dir=gso",
          "--set", "objects.cache_dir=cache", "--out", "out"), 2,
         "lvs6d render: error: objects.gso.dir: gso holds no usable asset: all 1 skipped as bad "
         "(gso/Cut_Scissors/meshes/model.obj: …); see `lvs6d assets check gso --layout gso`",
         build=gso_cut_in_half, absent=("out",)),
    Case("gso-no-asset-of-the-categories", "a GSO folder holding none of `objects.categories`",
         ("render", "--set", "objects.catalogue=gso", "--set", "objects.gso.dir=gso",
          "--set", "objects.categories=[mug,bowl]", "--out", "out"), 2,
         "lvs6d render: error: objects.gso.dir: gso holds no usable asset: no mesh of objects.categories mug, bowl "
         "found (expected <model>/meshes/model.obj); see `lvs6d assets check gso --layout gso`",
         build=gso_untextured, absent=("out",)),
    Case("folder-empty", "a plain mesh folder whose one folder holds no mesh",
         ("render", "--set", "objects.catalogue=folder", "--set", "objects.folder.dir=meshes", "--out", "out"), 2,
         "lvs6d render: error: objects.folder.dir: meshes holds no usable asset: no mesh found (expected "
         "*.{obj,ply,glb,gltf,stl}, <model>/*.{…} or <category>/<instance>/*.{…}); not used: meshes/mug: no mesh "
         "file in it (…); see `lvs6d assets check meshes --layout folder`",
         build=folders("meshes/mug"), absent=("out",)),
    Case("folder-not-a-mesh", "a plain mesh folder whose only mesh is a text file",
         ("render", "--set", "objects.catalogue=folder", "--set", "objects.folder.dir=meshes",
          "--set", "objects.cache_dir=cache", "--out", "out"), 2,
         "lvs6d render: error: objects.folder.dir: meshes holds no usable asset: all 1 skipped as bad "
         "(meshes/mug/a/model.obj: no faces); see `lvs6d assets check meshes --layout folder`",
         build=NOT_A_MESH, absent=("out",)),
    Case("assets-check-not-a-mesh", "`assets check` of a mesh that is not a mesh",
         ("assets", "check", "meshes", "--set", "objects.cache_dir=cache"), 1,
         "SKIPPED: meshes/mug/a/model.obj: no faces (skipped)", build=NOT_A_MESH),
    Case("assets-check-missing-texture", "`assets check` of a scan whose texture file is missing",
         ("assets", "check", "gso", "--set", "objects.cache_dir=cache"), 0,
         f"UNTEXTURED: gso/{UNTEXTURED}/meshes/model.obj: missing texture: model.mtl names texture.png, "
         "not found in … (untextured)",
         build=gso_untextured),
    Case("assets-check-missing-texture-skip", "the same with `objects.missing_texture=skip`",
         ("assets", "check", "gso", "--set", "objects.cache_dir=cache", "--set", "objects.missing_texture=skip"), 1,
         f"SKIPPED: gso/{UNTEXTURED}/meshes/model.obj: missing texture: model.mtl names texture.png, "
         "not found in … (skipped)", build=gso_untextured),
    # -- backgrounds ----------------------------------------------------------------------------
    Case("hdri-folder-missing", "`render.hdri_dir` not given with `render.environment=hdri`",
         ("render", "--set", "render.environment=hdri", "--out", "out"), 2,
         "lvs6d render: error: render.hdri_dir: render.environment=hdri needs a folder of .hdr/.exr files",
         absent=("out",)),
    Case("hdri-every-map-corrupt", "an HDRI folder whose only map is corrupt",
         ("render", "$SMALL", "--scenes", "1", "--set", "render.environment=hdri", "--set", "render.hdri_dir=hdri",
          "--out", "out"), 2,
         "lvs6d render: error: scene 000000: ValueError: render.hdri_dir: no train HDRI of hdri decodes (1 corrupt)",
         build=hdri_corrupt, absent=("out",)),
    Case("hdri-check-corrupt", "`hdri check` of a folder with a corrupt map beside a good one",
         ("hdri", "check", "hdri"), 1, "1 usable (… train, … test), 1 corrupt", build=hdri_one_good_one_corrupt),
    # -- validate -------------------------------------------------------------------------------
    Case("validate-scene-without-done", "a scene folder under its final name without `_DONE`",
         ("validate", "ds"), 1,
         "error: ds/train/000000: scene folder without _DONE (incomplete; a resumed render redoes it)",
         build=dataset_without_done),
    Case("validate-temporary-folder", "a scene's temporary folder beside a valid scene",
         ("validate", "ds"), 0,
         "warning: ds/train/.000001.tmp-host-1-0a1b2c3d: temporary folder of an unfinished scene",
         build=dataset_with_temp_folder),
    Case("validate-not-a-dataset", "`validate` of a folder that is not a dataset", ("validate", "notes"), 1,
         "error: notes/dataset_info.json: missing", build=NOTES),
    Case("validate-no-folder", "`validate` of a folder that does not exist", ("validate", "nowhere"), 1,
         "error: nowhere: not a folder"),
    Case("validate-cam-K-nan", "`validate` of a dataset whose `cam_K` holds a NaN", ("validate", "ds"), 1,
         "error: ds/train/000000/scene_camera.json: image 0: cam_K holds NaN or inf",
         build=dataset_json_edit("train/000000/scene_camera.json", _set_nan(("0", "cam_K", 0)))),
    Case("validate-pose-nan", "`validate` of a dataset with a NaN object pose", ("validate", "ds"), 1,
         "error: ds/train/000000/scene_gt.json: image 0: obj …: a NaN pose: cam_t_m2c holds NaN or inf",
         build=dataset_json_edit("train/000000/scene_gt.json", _set_nan(("0", 0, "cam_t_m2c", 0)))),
    Case("validate-image-size", "`validate` of a dataset with an image of another size than `camera.json`",
         ("validate", "ds"), 1,
         "error: ds/train/000000/rgb/000000.png: 320 x 200 pixels, but camera.json says 160 x 100",
         build=dataset_with_resized_rgb),
    Case("validate-symlink-outside", "`validate` of a dataset whose image is a symlink to a file outside it",
         ("validate", "ds"), 1, "error: ds/train/000000/rgb/000000.png: a symlink leading outside the dataset (to …)",
         build=dataset_with_outward_symlink),
    Case("validate-shard-truncated", "`validate` of a shard set whose shard was cut short", ("validate", "shards"), 1,
         "error: shards/train-000000.tar: truncated: ends inside member …", build=shard_truncated),
    Case("validate-shard-changed", "`validate` of a shard set with one byte of a shard changed",
         ("validate", "shards"), 1,
         "error: shards/train-000000.tar: sha256 …, train-index.json says … (changed after the export)",
         build=shard_changed_byte),
    Case("split-not-a-dataset", "`split` of a folder that is not a dataset", ("split", "notes"), 2,
         "lvs6d split: error: notes/objects.json: missing (is notes a dataset folder?)",
         build=NOTES, absent=("notes/splits",)),
    # -- eval -----------------------------------------------------------------------------------
    Case("eval-predictions-not-json", "a predictions file that is not JSON",
         ("eval", "ds", "--predictions", "p.json", "--split", "train"), 2,
         "lvs6d eval: error: p.json: not valid JSON (…)", build=dataset_and_predictions("{not json"),
         absent=("p_eval_lvs6d.json",)),
    Case("eval-predictions-bad-field", "a predictions file with a score above 1",
         ("eval", "ds", "--predictions", "p.json", "--split", "train"), 2,
         "lvs6d eval: error: p.json: frames[0].objects[0].score: 2 outside [0.0, 1.0]",
         build=dataset_and_predictions(PREDICTIONS_HEAD + '"frames": [{"scene_id": 0, "im_id": 0, "objects": '
                                       '[{"score": 2, "category": "box", "center_m": [0, 0, 1], "scale_m": 0.1}]}]}'),
         absent=("p_eval_lvs6d.json",)),
    Case("eval-predictions-nested", "a predictions file nested 100000 lists deep",
         ("eval", "ds", "--predictions", "p.json", "--split", "train"), 2,
         "lvs6d eval: error: p.json: not valid JSON (nested deeper than the JSON reader allows)",
         build=dataset_and_predictions(PREDICTIONS_HEAD + '"frames": ' + "[" * 100000 + "]" * 100000 + "}"),
         absent=("p_eval_lvs6d.json",)),
    Case("eval-predictions-missing", "a predictions file that does not exist",
         ("eval", "ds", "--predictions", "p.json", "--split", "train"), 2, "lvs6d eval: error: p.json: missing",
         build=dataset),
    # -- untrusted names, paths and files ------------------------------------------------------
    Case("checkpoint-crafted", "a crafted checkpoint whose unpickling would run a shell command",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: ck.pt: refused: the file holds Python objects other than tensors and plain data, "
         "which could run code when loaded (…)", absent=("ran", "pred"), build=crafted_checkpoint(True),
         needs=MODEL, slow=True),                                   # slow: it imports torch
    Case("checkpoint-config-mesh-resolution", "a checkpoint whose config asks for a 5000^3 mesh grid",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: ck.pt: model config: mesh_resolution: 5000 is above the maximum 256",
         absent=("pred",), build=checkpoint_with_config({"mesh_resolution": 5000}), needs=MODEL, slow=True),
    Case("checkpoint-config-n-queries", "a checkpoint whose config asks for 10^9 object queries",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: ck.pt: model config: detector.n_queries: 1000000000 is above the maximum 4096",
         absent=("pred",), build=checkpoint_with_config({"detector.n_queries": 1e9}), needs=MODEL, slow=True),
    Case("checkpoint-crafted-pickle", "a bare pickle (not torch's format) that would run a shell command",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: ck.pt: not a readable checkpoint (not a torch pickle)", absent=("ran", "pred"),
         build=crafted_checkpoint(False), needs=MODEL, slow=True),
    Case("export-category-is-a-path", f"a dataset whose category name is `{ESCAPE}`",
         ("export", "ds", "--format", "unipr", "--voxels", "--out", "out"), 2,
         f"lvs6d export: error: ds/categories.json: category name: '{ESCAPE}' is not a safe name (…)",
         absent=("out/voxels", "esc"), build=dataset_with_path_category, needs=("pycocotools",)),
    Case("export-unipr-earlier-export", "`--out` holding an earlier unipr export of the split (11 other pairs)",
         ("export", "ds", "--format", "unipr", "--out", "out"), 2,
         "lvs6d export: error: out/lvs6d_train: holds an earlier export of split 'train' (22 images), which would "
         "stay beside the new one; pass --overwrite to replace it, or give another --out",
         present=("out/lvs6d_train/s3d_data_left/rgb/000000_000011.png",),
         absent=("out/lvs6d_train/s3d_data_left/rgb/000000_000000.png",),
         build=dataset_and_earlier_export, needs=("pycocotools",)),
    Case("export-unipr-overwrite", "the same with `--overwrite`",
         ("export", "ds", "--format", "unipr", "--out", "out", "--overwrite"), 0,
         "OK: unipr export of split 'train': 1 stereo pairs, … -> out",
         present=("out/lvs6d_train/s3d_data_left/rgb/000000_000000.png",),
         absent=("out/lvs6d_train/s3d_data_left/rgb/000000_000011.png",),
         build=dataset_and_earlier_export, needs=("pycocotools",)),
    Case("validate-category-is-a-path", f"`validate` of a dataset whose category name is `{ESCAPE}`",
         ("validate", "ds"), 1, f"error: categories.json: category name '{ESCAPE}' is not a safe name (…)",
         build=dataset_with_path_category),
    Case("category-table-is-a-path", f"a category table mapping a model to `{ESCAPE}`",
         ("render", "$SMALL", "--set", "objects.catalogue=gso", "--set", "objects.gso.dir=gso",
          "--set", "objects.category_table=table.yaml", "--set", "objects.categories=[]", "--out", "out"), 2,
         f"lvs6d render: error: table.yaml: models.Magnifying_Glassassrt: '{ESCAPE}' is not a safe name (…)",
         absent=("out", "esc"), build=gso_with_path_category_table),
    Case("eval-mesh-path-escapes", "a prediction whose `mesh_path` climbs out of its folder",
         ("eval", "ds", "--predictions", "p.json", "--split", "train", "--min-visible-px", "0"), 2,
         "lvs6d eval: error: mesh_path of a prediction: '../../../../etc/passwd' leads outside …",
         build=dataset_and_predictions(PREDICTIONS_HEAD + '"frames": [{"scene_id": 0, "im_id": 0, "objects": '
                                       '[{"score": 1, "category": "box", "center_m": [0, 0, 1], "scale_m": 0.1, '
                                       '"mesh_path": "../../../../etc/passwd"}]}]}'),
         absent=("p_eval_lvs6d.json",)),
    # -- predict --------------------------------------------------------------------------------
    Case("predict-K-nan", "`--K` holding a NaN", PREDICT + ("--K", "nan,0,80,0,200,50,0,0,1", "--baseline", "0.13"),
         2, "lvs6d predict: error: --K 'nan,0,80,0,200,50,0,0,1': every number must be finite (no nan or inf)",
         absent=("pred",)),
    Case("predict-K-inf", "`--K` holding an infinite focal length",
         PREDICT + ("--K", "inf,0,80,0,200,50,0,0,1", "--baseline", "0.13"), 2,
         "lvs6d predict: error: --K 'inf,0,80,0,200,50,0,0,1': every number must be finite (no nan or inf)",
         absent=("pred",)),
    Case("predict-K-focal-zero", "`--K` with a zero focal length",
         PREDICT + ("--K", "200,0,80,0,0,50,0,0,1", "--baseline", "0.13"), 2,
         "lvs6d predict: error: --K '200,0,80,0,0,50,0,0,1': the focal lengths fx, fy must be > 0",
         absent=("pred",)),
    Case("predict-K-last-row", "`--K` whose last row is not 0,0,1",
         PREDICT + ("--K", "200,0,80,0,200,50,0,1,1", "--baseline", "0.13"), 2,
         "lvs6d predict: error: --K '200,0,80,0,200,50,0,1,1': the last row must be 0,0,1",
         absent=("pred",)),
    Case("predict-K-short", "`--K` with three numbers", PREDICT + ("--K", "200,80,50", "--baseline", "0.13"), 2,
         "lvs6d predict: error: --K '200,80,50': expected 9 numbers, got 3", absent=("pred",)),
    Case("predict-baseline-inf", "an infinite `--baseline`", PREDICT + ("--K", K_OK, "--baseline=inf"), 2,
         "lvs6d predict: error: --baseline inf: must be a finite distance > 0 metres", absent=("pred",)),
    Case("predict-baseline-nan", "a NaN `--baseline`", PREDICT + ("--K", K_OK, "--baseline=nan"), 2,
         "lvs6d predict: error: --baseline nan: must be a finite distance > 0 metres", absent=("pred",)),
    Case("predict-baseline-zero", "a zero `--baseline`", PREDICT + ("--K", K_OK, "--baseline", "0"), 2,
         "lvs6d predict: error: --baseline 0.0: must be a finite distance > 0 metres", absent=("pred",)),
    Case("predict-checkpoint-missing", "a `--checkpoint` that does not exist",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2, "lvs6d predict: error: ck.pt: no such checkpoint",
         absent=("pred",), needs=MODEL),                # found before the images are read or torch imported
    # the pair against K, the baseline and itself (each refused before torch or the checkpoint)
    Case("predict-baseline-in-cm", "a `--baseline` of 13 cm given as 100 (the disparities far exceed the width)",
         PREDICT + ("--K", K_OK, "--baseline", "100"), 2,
         "lvs6d predict: error: --baseline 100 m with --K fx 200 px: disparities fx * baseline / z = 6667 .. 80000 px "
         f"(depths 3 .. 0.25 m) do not fit the 160-px-wide image l.png; {DISPARITY_HINT}",
         absent=("pred",), build=stereo_pair()),
    Case("predict-focal-too-long", "a focal length of 50000 px for a 160-px-wide pair",
         PREDICT + ("--K", "50000,0,80,0,50000,50,0,0,1", "--baseline", "0.13"), 2,
         "lvs6d predict: error: --baseline 0.13 m with --K fx 50000 px: disparities fx * baseline / z = 2167 .. 26000 "
         f"px (depths 3 .. 0.25 m) do not fit the 160-px-wide image l.png; {DISPARITY_HINT}",
         absent=("pred",), build=stereo_pair()),
    Case("predict-K-principal-point-outside", "`--K` whose cx lies outside the image",
         PREDICT + ("--K", "200,0,5000,0,200,50,0,0,1", "--baseline", "0.13"), 2,
         "lvs6d predict: error: --K '200,0,5000,0,200,50,0,0,1': cx 5000 lies outside the 160-px width of l.png "
         "(-0.5 .. 159.5); is K that of another image size?", absent=("pred",), build=stereo_pair()),
    Case("predict-left-is-right", "the same picture as the left and the right image",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: r.png: the same picture as the left image l.png (zero disparity everywhere, no depth "
         "to see); give the right view of the pair", absent=("pred",), build=stereo_pair(same=True)),
    Case("predict-sizes-differ", "a right image of another size than the left",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: r.png: 320 x 200 pixels, but the left image l.png is 160 x 100 (a rectified pair has "
         "one size)", absent=("pred",), build=stereo_pair(right_size=(320, 200))),
    Case("predict-image-1x1", "a pair of 1 x 1 images",
         PREDICT + ("--K", "200,0,0,0,200,0,0,0,1", "--baseline", "0.13"), 2,
         "lvs6d predict: error: l.png: 1 x 1 pixels is below the minimum 32 x 32", absent=("pred",),
         build=stereo_pair(size=(1, 1))),
    Case("predict-image-too-large", "a 12000 x 8000 left image",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: l.png: 12000 x 8000 pixels is above --max-image-px 4096 (the longer side); pass "
         "--max-image-px 12000 to predict on it anyway (time and memory grow with the pixel count)",
         absent=("pred",), build=pair_with_huge_left),
    Case("predict-jpeg-truncated", "a JPEG cut to its first half",
         PREDICT_JPEG + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: l.jpg: JPEG file truncated: the image data ends without an end-of-image marker (… "
         "bytes); refusing to predict on a partial image", absent=("pred",), build=pair_with_truncated_left("l.jpg")),
    Case("predict-png-truncated", "a PNG cut to its first half",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: l.png: PNG file truncated: the file ends inside its IDAT chunk (… bytes); refusing to "
         "predict on a partial image", absent=("pred",), build=pair_with_truncated_left("l.png")),
    Case("predict-out-earlier-run", "`--out` holding an earlier run's predictions and 13 meshes",
         PREDICT + ("--K", K_OK, "--baseline", "0.13"), 2,
         "lvs6d predict: error: --out pred: holds the outputs of an earlier run (predictions.json, meshes/), which "
         "would stay beside the new ones; pass --overwrite to replace them, or give another folder",
         present=("pred/meshes/000000_000000_012.obj",), absent=("pred/overlay.png",),
         build=pair_and_earlier_predictions),
    Case("predict-mesh-resolution-too-large", "a `--mesh-resolution` of 5000 (a 466 GiB grid)",
         PREDICT + ("--K", K_OK, "--baseline", "0.13", "--mesh-resolution", "5000"), 2,
         "lvs6d predict: error: --mesh-resolution 5000: must be 2 to 256 (marching-cubes cells per axis)",
         absent=("pred",), build=stereo_pair()),
]


# -- the doc -----------------------------------------------------------------------------------

def _code(text: str) -> str:
    """``text`` as a Markdown code span inside a table cell."""
    text = text.replace("|", "\\|")
    return f"`` {text} ``" if "`" in text else f"`{text}`"


def _leaves(case: Case) -> str:
    parts = [f"leaves no {_code(p)}" for p in case.absent] + [f"writes {_code(p)}" for p in case.present]
    return ("; " + ", ".join(parts)) if parts else ""


def render_doc(cases: list[Case] = CASES) -> str:
    """The text of ``docs/reliability.md``."""
    small = " ".join(SMALL)
    lines = [
        "# Reliability: bad input and what lvs6d does with it",
        "",
        "<!-- Generated by `python tests/reliability_cases.py --write` from the cases in",
        "     tests/reliability_cases.py; do not edit by hand. -->",
        "",
        "Each row is a test. `tests/test_reliability.py` runs every case of `tests/reliability_cases.py`",
        "through `lvs6d.cli.main` in an empty scratch folder (after the case's builder made its input",
        "files there) and checks the exit status, the message and what must not be left behind. This",
        "page is generated from the same cases: after adding or changing one, run",
        "`.venv/bin/python tests/reliability_cases.py --write`; a test fails while the page is out of",
        "date.",
        "",
        "Exit status: 0 done (warnings, if any, on the way), 1 checked and found a problem (`validate`,",
        "`assets check`, `hdri check`), 2 refused: the last line on stderr is the one-line message",
        "`lvs6d COMMAND: error: ...`, with no traceback (`LVS6D_DEBUG=1` shows one). In a message, `…`",
        "stands for text left out here. Paths are relative to the scratch folder; `ds` is a valid",
        "one-scene dataset, `gso` and `meshes` folders are built from the scans in `tests/assets/gso`.",
        f"`$SMALL` stands for `{small}`.",
        "",
        "| input | command | what happens |",
        "| --- | --- | --- |",
    ]
    for c in cases:
        cmd = _code("lvs6d " + " ".join(c.argv))
        lines.append(f"| {c.input} | {cmd} | exit {c.exit}: {_code(c.says)}{_leaves(c)} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    if argv == ["--write"]:
        DOC.write_text(render_doc())
        print(f"wrote {DOC}")
        return 0
    if argv == ["--check"]:
        ok = DOC.is_file() and DOC.read_text() == render_doc()
        print(f"{DOC}: {'up to date' if ok else 'out of date: run with --write'}")
        return 0 if ok else 1
    print("usage: python tests/reliability_cases.py --write | --check", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
