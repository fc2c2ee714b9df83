"""Path templates of the dataset folder (``docs/format.md``), with named fields like bop_toolkit's.

``view`` is "left" or "right"; the right view's files carry BOP's per-sensor suffix
``_right`` (as in BOP's multi-camera datasets), the left view's carry none, so the left view
alone is a plain BOP dataset.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

FORMAT = "lvs6d"
FORMAT_VERSION = 1
VIEWS = ("left", "right")

DATASET_FILES = {
    "dataset_info": "dataset_info.json",
    "camera": "camera.json",
    "camera_stereo": "camera_stereo.json",
    "categories": "categories.json",
    "objects": "objects.json",
    "models_info": "models/models_info.json",
}
MODEL_TPL = "models/obj_{obj_id:06d}.ply"
SHAPE_TPL = "shapes/obj_{obj_id:06d}.npz"
SCENE_TPL = "{split}/{scene_id:06d}"
DONE_FILE = "_DONE"
# The run lock's claims (lvs6d/dataset/runlock.py): run bookkeeping, not part of the dataset.
LOCK_DIR = ".lvs6d-lock"
# output.layout webdataset: the shard set a render run writes (docs/format.md, "Shards").
SHARDS_DIR = "shards"

# Per-scene files, by view; "{sfx}" is "" for the left view and "_right" for the right.
SCENE_JSON = {
    "scene_camera": "scene_camera{sfx}.json",
    "scene_gt": "scene_gt{sfx}.json",
    "scene_gt_info": "scene_gt_info{sfx}.json",
}
SCENE_LVS6D = "scene_gt_lvs6d.json"
SCENE_INFO = "scene_info.json"
RGB_TPL = "rgb{sfx}/{im_id:06d}.png"
DEPTH_TPL = "depth{sfx}/{im_id:06d}.png"
MASK_TPL = "mask{sfx}/{im_id:06d}_{gt_id:06d}.png"
MASK_VISIB_TPL = "mask_visib{sfx}/{im_id:06d}_{gt_id:06d}.png"
# With output.stereo_gt: disparity (16-bit PNG, value / disparity_scale = pixels) and
# occlusion masks (8-bit, 255 = not seen in the other view) per view.
DISPARITY_TPL = "disparity{sfx}/{im_id:06d}.png"
OCCLUSION_TPL = "occlusion{sfx}/{im_id:06d}.png"
# With effects.enabled: the camera effects applied to each image (both views of a pair).
SCENE_EFFECTS = "scene_camera_effects.json"


def suffix(view: str) -> str:
    """File-name suffix of a view: "" (left) or "_right"."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {VIEWS}, got {view!r}")
    return "" if view == "left" else "_right"


def scene_dir(root: Path, split: str, scene_id: int) -> Path:
    return Path(root) / SCENE_TPL.format(split=split, scene_id=scene_id)


def temp_scene_dir(root: Path, split: str, scene_id: int, tag: str) -> Path:
    """The folder a scene is written into before it is renamed into place."""
    return Path(root) / split / f".{scene_id:06d}.tmp-{tag}"


def is_done(root: Path, split: str, scene_id: int) -> bool:
    return (scene_dir(root, split, scene_id) / DONE_FILE).is_file()


# Names in a split folder: a scene under its final name (SCENE_TPL pads to at least six digits)
# and the temporary folder it is written into (temp_scene_dir).
SCENE_NAME_RE = re.compile(r"^(\d{6,})$")
TEMP_SCENE_RE = re.compile(r"^\.(\d{6,})\.tmp-")


@dataclass(frozen=True)
class SplitListing:
    """The scenes found in one split folder, by state (scene indices)."""

    done: frozenset[int]          # final name, with _DONE
    unfinished: frozenset[int]    # final name, no _DONE (a copy or a crash outside lvs6d)
    temporary: frozenset[int]     # a temporary folder exists


def list_split(root: Path, split: str) -> SplitListing:
    """One listing of ``root/split``: its size is what is on disk, whatever the run's scene
    count (a run of 10^9 scenes is never enumerated index by index)."""
    done: set[int] = set()
    unfinished: set[int] = set()
    temporary: set[int] = set()
    d = Path(root) / split
    if d.is_dir():
        with os.scandir(d) as it:
            for e in it:
                m = SCENE_NAME_RE.match(e.name)
                # Only the canonical spelling is a scene: "0000005" is not scene 5's folder.
                if m and e.is_dir() and e.name == f"{int(m.group(1)):06d}":
                    is_done = os.path.isfile(os.path.join(e.path, DONE_FILE))
                    (done if is_done else unfinished).add(int(m.group(1)))
                    continue
                m = TEMP_SCENE_RE.match(e.name)
                if m and e.is_dir():
                    temporary.add(int(m.group(1)))
    return SplitListing(frozenset(done), frozenset(unfinished), frozenset(temporary))
