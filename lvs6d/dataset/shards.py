"""The shard layout of a split (``docs/format.md``, "Shards (webdataset layout)"): names, members,
the per-pair and dataset-wide records, reading a pair back, and checking a shard set.

A split exported by ``lvs6d export DIR --format webdataset`` (:mod:`lvs6d.export.webdataset`,
the writer) is a folder of POSIX tar files ``SPLIT-000000.tar``, ... in the ``webdataset``
library's conventions: one key per stereo pair (``SCENE_IMID``), one member per image, mask and
annotation (``KEY.left.png``, ``KEY.mask_visib_right.000003.png``, ``KEY.json``), the image and
mask members the dataset's own PNG files byte for byte. Beside them ``SPLIT-meta.json`` (the
dataset-level records, once), ``SPLIT-shapes.npy`` (the split's surface points, when the
dataset has ``shapes/``) and, written last, ``SPLIT-index.json`` (per shard: pairs, first and
last key, members, bytes, sha256; the totals).

This module is the format: :func:`pair_members` lists what a pair's members are in a dataset
folder and :func:`pair_record` builds its ``KEY.json``; :func:`meta_record` builds the meta file;
:class:`ShardPair` reads a pair back from a shard's members (the same records and arrays as a
folder's :class:`lvs6d.dataset.reader.FolderPair`); :func:`load_shard_meta` reads the meta file;
:func:`validate_shard_set` checks a shard set (``lvs6d validate OUT``). It imports no
``webdataset``: the writer and the checker use Python's ``tarfile``, the torch loader
(:mod:`lvs6d.loaders.shards`) the ``webdataset`` library.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import struct
import tarfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lvs6d.dataset import files as F
from lvs6d.dataset.bop_io import decode_png, png_values_to_depth
from lvs6d.dataset.disparity_io import png_values_to_disparity, png_values_to_occlusion
from lvs6d.dataset.layout import VIEWS
from lvs6d.dataset.reader import DatasetMeta, FrameObjects, SceneRecords, dataset_meta_from_records, frame_objects
from lvs6d.dataset.records import (
    CameraEntry,
    CameraInfo,
    Category,
    DatasetInfo,
    GtEntry,
    GtInfoEntry,
    Lvs6dEntry,
    ObjectInfo,
    StereoInfo,
)
from lvs6d.untrusted import is_safe_name

FORMAT = "lvs6d-shards"
FORMAT_VERSION = 1

SHARD_TPL = "{split}-{index:06d}.tar"
# The shards of writer I of N (``lvs6d render --shard I/N`` with output.layout webdataset):
# ``SPLIT-wIofN-NNNNNN.tar``, so that N writers never write one file.
WRITER_SHARD_TPL = "{split}-w{writer}of{writers}-{index:06d}.tar"
INDEX_TPL = "{split}-index.json"
META_TPL = "{split}-meta.json"
SHAPES_TPL = "{split}-shapes.npy"
SHARD_RE = re.compile(r"^(?P<split>.+?)(?:-w(?P<writer>\d+)of(?P<writers>\d+))?-(?P<index>\d{6})\.tar$")
INDEX_RE = re.compile(r"^(?P<split>.+)-index\.json$")
# A shard being written (a temporary name in OUT, renamed into place when complete).
TEMP_SHARD_RE = re.compile(r"^\.(?P<name>.+-\d{6}\.tar)\.tmp-.+$")

KEY_TPL = "{scene_id:06d}_{im_id:06d}"
KEY_RE = re.compile(r"^(\d{6,})_(\d{6,})$")

# Member suffixes (the part of a member's name after the key and its dot).
RGB_MEMBER = "{view}.png"
DEPTH_MEMBER = "depth_{view}.png"
MASK_MEMBER = "mask_{view}.{gt_id:06d}.png"
MASK_VISIB_MEMBER = "mask_visib_{view}.{gt_id:06d}.png"
DISPARITY_MEMBER = "disparity_{view}.png"
OCCLUSION_MEMBER = "occlusion_{view}.png"
JSON_MEMBER = "json"
_V = "(?:left|right)"
MEMBER_RE = re.compile(rf"^(?:{_V}|(?:depth|disparity|occlusion)_{_V})\.png$|^(?:mask|mask_visib)_{_V}\.\d{{6}}\.png$"
                       r"|^json$")

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Tar members as the writer writes them: regular files, mode 0644, owner 0:0, mtime 0, USTAR.
MEMBER_MODE = 0o644


def shard_name(split: str, index: int, writer: tuple[int, int] = (0, 1)) -> str:
    """Shard ``index`` of ``split``; of writer ``(I, N)`` when N > 1 (:data:`WRITER_SHARD_TPL`)."""
    i, n = int(writer[0]), int(writer[1])
    if n == 1:
        return SHARD_TPL.format(split=split, index=int(index))
    return WRITER_SHARD_TPL.format(split=split, writer=i, writers=n, index=int(index))


def parse_shard_name(name: str) -> tuple[str, tuple[int, int], int] | None:
    """(split, writer (I, N), index) of a shard's file name (writer (0, 1) for an unnumbered one),
    None when ``name`` is not a shard's; the inverse of :func:`shard_name`."""
    m = SHARD_RE.match(name)
    if m is None:
        return None
    writer = (0, 1) if m.group("writer") is None else (int(m.group("writer")), int(m.group("writers")))
    if shard_name(m.group("split"), int(m.group("index")), writer) != name:
        return None     # not the canonical spelling ("w01of2", "w2of2", "w0of1")
    return m.group("split"), writer, int(m.group("index"))


def index_name(split: str) -> str:
    return INDEX_TPL.format(split=split)


def meta_name(split: str) -> str:
    return META_TPL.format(split=split)


def shapes_name(split: str) -> str:
    return SHAPES_TPL.format(split=split)


def pair_key(scene_id: int, im_id: int) -> str:
    """The key of a stereo pair: ``SCENE_IMID``, six digits each (``000012_000003``)."""
    return KEY_TPL.format(scene_id=int(scene_id), im_id=int(im_id))


def split_member(name: str) -> tuple[str, str]:
    """(key, suffix) of a member name, split at its first dot as the ``webdataset`` library does."""
    key, dot, suffix = name.partition(".")
    return key, suffix if dot else ""


def encode_json(content: Any) -> bytes:
    """The member / sidecar JSON bytes: sorted keys, no spaces, a trailing newline (deterministic)."""
    return (json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=False) + "\n").encode()


def sha256_of(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# -- from a dataset folder ------------------------------------------------------------------------

@dataclass(frozen=True)
class SourceMember:
    """One member of a pair: its suffix and either the dataset file it copies or its bytes.

    ``size`` and ``mtime_ns`` are the file's (``mtime_ns`` 0 for bytes built here); the writer
    reads the file when it writes the shard and refuses one whose size changed in between.
    """

    suffix: str
    path: Path | None
    data: bytes | None
    size: int
    mtime_ns: int = 0


def _file_member(suffix: str, path: Path) -> SourceMember:
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: missing (member {suffix} of the pair)") from None
    return SourceMember(suffix, path, None, int(st.st_size), int(st.st_mtime_ns))


def pair_record(rec: SceneRecords, im_id: int, category_ids: Mapping[str, int]) -> dict:
    """The ``KEY.json`` record of one pair: the pair's entries of the scene's BOP and lvs6d JSON
    files for both views, as the files hold them (records' ``to_json``), its objects' ids and
    category ids, and the scene's camera-effect record of the pair when the scene has one."""
    im_id = int(im_id)
    lv = rec.scene_gt_lvs6d[im_id]
    out: dict[str, Any] = {
        "key": pair_key(rec.scene_id, im_id), "split": rec.split, "scene_id": rec.scene_id, "im_id": im_id,
        "scene_camera": {v: rec.scene_camera[v][im_id].to_json() for v in VIEWS},
        "scene_gt": {v: [e.to_json() for e in rec.scene_gt[v][im_id]] for v in VIEWS},
        "scene_gt_info": {v: [e.to_json() for e in rec.scene_gt_info[v][im_id]] for v in VIEWS},
        "scene_gt_lvs6d": [e.to_json() for e in lv],
        "objects": [{"gt_id": n, "obj_id": e.obj_id, "category": e.category,
                     "category_id": category_ids.get(e.category)} for n, e in enumerate(lv)],
    }
    effects = rec.camera_effects(im_id)
    if effects is not None:
        out["camera_effects"] = effects
    return out


def pair_members(rec: SceneRecords, im_id: int, category_ids: Mapping[str, int], *,
                 stereo_gt: bool) -> list[SourceMember]:
    """Every member of one pair, sorted by suffix: both views' RGB and depth, the amodal and
    visible mask of every object in both views, with ``stereo_gt`` the disparity and occlusion
    maps, and ``KEY.json`` (:func:`pair_record`)."""
    im_id = int(im_id)
    sdir = rec.scene_dir
    record = encode_json(pair_record(rec, im_id, category_ids))
    members = [SourceMember(JSON_MEMBER, None, record, len(record))]
    n = len(rec.scene_gt_lvs6d[im_id])
    for view in VIEWS:
        members.append(_file_member(RGB_MEMBER.format(view=view), F.rgb_path(sdir, im_id, view)))
        members.append(_file_member(DEPTH_MEMBER.format(view=view), F.depth_path(sdir, im_id, view)))
        for g in range(n):
            members.append(_file_member(MASK_MEMBER.format(view=view, gt_id=g),
                                        F.mask_path(sdir, im_id, g, view, visible=False)))
            members.append(_file_member(MASK_VISIB_MEMBER.format(view=view, gt_id=g),
                                        F.mask_path(sdir, im_id, g, view, visible=True)))
        if stereo_gt:
            members.append(_file_member(DISPARITY_MEMBER.format(view=view), F.disparity_path(sdir, im_id, view)))
            members.append(_file_member(OCCLUSION_MEMBER.format(view=view), F.occlusion_path(sdir, im_id, view)))
    return sorted(members, key=lambda m: m.suffix)


def required_suffixes(n_objects: int, *, stereo_gt: bool) -> list[str]:
    """The suffixes of a pair with ``n_objects`` objects, sorted (what :func:`pair_members` writes)."""
    out = [JSON_MEMBER]
    for view in VIEWS:
        out += [RGB_MEMBER.format(view=view), DEPTH_MEMBER.format(view=view)]
        out += [MASK_MEMBER.format(view=view, gt_id=g) for g in range(n_objects)]
        out += [MASK_VISIB_MEMBER.format(view=view, gt_id=g) for g in range(n_objects)]
        if stereo_gt:
            out += [DISPARITY_MEMBER.format(view=view), OCCLUSION_MEMBER.format(view=view)]
    return sorted(out)


def meta_record(root: str | Path, split: str, *, camera_effects: bool, shapes: dict | None) -> dict:
    """``SPLIT-meta.json``: the dataset-level records of ``root`` (``dataset_info.json``,
    ``camera.json``, ``camera_stereo.json``, ``categories.json``, ``objects.json``) as the files
    hold them, what the pairs carry (stereo ground truth, camera effects) and the shape points'
    sidecar (``shapes``: its name, the obj_ids of its rows and the points per row; None: none)."""
    root = Path(root)
    info = F.load_dataset_info(root) if F.dataset_file(root, "dataset_info").is_file() else None
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "split": split,
            "dataset_info": None if info is None else info.to_json(),
            "camera": F.load_camera(root).to_json(), "camera_stereo": F.load_camera_stereo(root).to_json(),
            "categories": [c.to_json() for c in F.load_categories(root)],
            "objects": {str(k): o.to_json() for k, o in sorted(F.load_objects(root).items())},
            "contents": {"stereo_gt": bool(info is not None and info.disparity_scale is not None),
                         "camera_effects": bool(camera_effects), "shape_points": shapes is not None},
            "shapes": shapes}


def encode_npy(array: np.ndarray) -> bytes:
    """``array`` as ``.npy`` bytes (deterministic: a header and the raw data)."""
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(array), allow_pickle=False)
    return buf.getvalue()


def decode_npy(data: bytes, where: str) -> np.ndarray:
    try:
        return np.load(io.BytesIO(data), allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise ValueError(f"{where}: not a valid .npy array ({e})") from None


# -- reading a shard set back ---------------------------------------------------------------------

def parse_json(data: bytes | str, where: str) -> Any:
    try:
        return json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{where}: not valid JSON ({e})") from None
    except RecursionError:
        raise ValueError(f"{where}: not valid JSON (nested deeper than the JSON reader allows)") from None


@dataclass(frozen=True, eq=False)
class ShardMeta:
    """``SPLIT-meta.json`` read: the dataset's :class:`DatasetMeta` (camera, rig, categories,
    objects, disparity scale), what the pairs carry, and the shape points' sidecar entry."""

    meta: DatasetMeta
    split: str
    stereo_gt: bool
    camera_effects: bool
    shapes: dict | None
    camera: CameraInfo
    record: dict = field(repr=False)


def load_shard_meta(data: bytes, where: str) -> ShardMeta:
    """Parse ``SPLIT-meta.json``'s bytes (read from ``where``: a path or URL, for messages);
    ValueError naming ``where`` and the field when it is not a meta file of this format."""
    d = parse_json(data, where)
    if not isinstance(d, dict) or d.get("format") != FORMAT or d.get("format_version") != FORMAT_VERSION:
        got = f"{d.get('format')} v{d.get('format_version')}" if isinstance(d, dict) else type(d).__name__
        raise ValueError(f"{where}: format {got}, expected {FORMAT} v{FORMAT_VERSION}")
    for key in ("split", "camera", "camera_stereo", "categories", "objects", "contents"):
        if key not in d:
            raise ValueError(f"{where}: missing field {key}")
    if not isinstance(d["categories"], list) or not isinstance(d["objects"], dict):
        raise ValueError(f"{where}: categories must be a list and objects an object keyed by obj_id")
    cam = CameraInfo.from_json(d["camera"], f"{where}: camera")
    stereo = StereoInfo.from_json(d["camera_stereo"], f"{where}: camera_stereo")
    cats = tuple(Category.from_json(c, f"{where}: categories entry {n}") for n, c in enumerate(d["categories"]))
    objects = {}
    for k, v in d["objects"].items():
        if not str(k).isdigit():
            raise ValueError(f"{where}: objects: key {k!r} is not an obj_id")
        objects[int(k)] = ObjectInfo.from_json(v, f"{where}: objects {k}")
    info = None if d.get("dataset_info") is None else DatasetInfo.from_json(d["dataset_info"], f"{where}: dataset_info")
    names = {"categories": f"{where}: categories", "objects": f"{where}: objects",
             "dataset_info": f"{where}: dataset_info"}
    meta = dataset_meta_from_records(Path(where), cam, stereo, cats, objects, info, names)
    contents = d["contents"] if isinstance(d["contents"], dict) else {}
    shapes = d.get("shapes")
    if shapes is not None and not (isinstance(shapes, dict) and is_safe_name(shapes.get("name"))
                                   and isinstance(shapes.get("obj_ids"), list)):
        raise ValueError(f"{where}: shapes must be null or {{name, obj_ids, n_points}}, got {shapes!r}")
    return ShardMeta(meta=meta, split=str(d["split"]), stereo_gt=bool(contents.get("stereo_gt")),
                     camera_effects=bool(contents.get("camera_effects")), shapes=shapes, camera=cam, record=d)


class ShardPair:
    """One stereo pair read from its shard members (a :class:`lvs6d.dataset.reader.PairSource`).

    ``sample`` is what the ``webdataset`` library yields for a key: ``__key__``, ``__url__`` and
    one entry per member suffix holding its bytes (``KEY.json`` may also be given decoded).
    The records are parsed with the folder's record classes, the PNGs decoded by the folder's
    decoder, so the arrays equal those of the dataset folder the shard was exported from.
    Messages name the shard and the member (``SHARD: KEY.SUFFIX``).
    """

    def __init__(self, sample: Mapping[str, Any], where: str | None = None) -> None:
        self.key = str(sample.get("__key__", ""))
        self.url = str(sample.get("__url__", where or "<shard>"))
        self.members = {k: v for k, v in sample.items() if not k.startswith("__")}
        jwhere = self.member_where(JSON_MEMBER)
        raw = self.members.get(JSON_MEMBER)
        if raw is None:
            raise ValueError(f"{jwhere}: missing (every pair has a {JSON_MEMBER} member)")
        d = raw if isinstance(raw, dict) else parse_json(raw, jwhere)
        if not isinstance(d, dict):
            raise ValueError(f"{jwhere}: expected a JSON object, got {type(d).__name__}")
        for k in ("scene_id", "im_id", "scene_camera", "scene_gt", "scene_gt_info", "scene_gt_lvs6d"):
            if k not in d:
                raise ValueError(f"{jwhere}: missing field {k}")
        try:
            self.scene_id, self.im_id = int(d["scene_id"]), int(d["im_id"])
        except (TypeError, ValueError):
            raise ValueError(f"{jwhere}: scene_id / im_id must be integers") from None
        if self.key and self.key != pair_key(self.scene_id, self.im_id):
            raise ValueError(f"{jwhere}: scene_id {self.scene_id} / im_id {self.im_id} do not match the key")
        self.split = str(d.get("split", ""))
        self.record = d

        def per_view(name: str) -> dict:
            v = d[name]
            if not isinstance(v, dict) or set(VIEWS) - set(v):
                raise ValueError(f"{jwhere}: {name} must hold a left and a right entry")
            return v

        def entries(lst: Any, cls, w: str) -> tuple:
            if not isinstance(lst, list):
                raise ValueError(f"{w}: expected a list of entries")
            return tuple(cls.from_json(e, f"{w} gt_id {n}") for n, e in enumerate(lst))

        cams, gts, infos = per_view("scene_camera"), per_view("scene_gt"), per_view("scene_gt_info")
        self._camera = {v: CameraEntry.from_json(cams[v], f"{jwhere} scene_camera.{v}") for v in VIEWS}
        self._gt: dict[str, Sequence[GtEntry]] = {v: entries(gts[v], GtEntry, f"{jwhere} scene_gt.{v}") for v in VIEWS}
        self._info: dict[str, Sequence[GtInfoEntry]] = {
            v: entries(infos[v], GtInfoEntry, f"{jwhere} scene_gt_info.{v}") for v in VIEWS}
        self._lvs6d: Sequence[Lvs6dEntry] = entries(d["scene_gt_lvs6d"], Lvs6dEntry, f"{jwhere} scene_gt_lvs6d")

    @property
    def n_objects(self) -> int:
        return len(self._lvs6d)

    def member_where(self, suffix: str) -> str:
        return f"{self.url}: {self.key}.{suffix}"

    def member(self, suffix: str) -> bytes:
        """The bytes of member ``KEY.SUFFIX``; ValueError naming the shard and member when absent."""
        data = self.members.get(suffix)
        if data is None:
            raise ValueError(f"{self.member_where(suffix)}: missing from the shard")
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise ValueError(f"{self.member_where(suffix)}: expected the member's bytes, got {type(data).__name__} "
                             "(read the shards without a decoder)")
        return bytes(data)

    def _png(self, suffix: str) -> np.ndarray:
        return decode_png(self.member(suffix), self.member_where(suffix))

    # -- PairSource --------------------------------------------------------------------------

    def camera(self, view: str = "left") -> CameraEntry:
        return self._camera[view]

    def objects(self) -> FrameObjects:
        return frame_objects(self._lvs6d, self._gt, self._info, self.member_where(JSON_MEMBER))

    def rgb(self, view: str = "left") -> np.ndarray:
        return self._png(RGB_MEMBER.format(view=view))

    def depth_m(self, view: str = "left") -> np.ndarray:
        suffix = DEPTH_MEMBER.format(view=view)
        return png_values_to_depth(self._png(suffix), self._camera[view].depth_scale, self.member_where(suffix))

    def mask_visib(self, gt_id: int, view: str = "left") -> np.ndarray:
        suffix = MASK_VISIB_MEMBER.format(view=view, gt_id=int(gt_id))
        return F.png_values_to_mask(self._png(suffix), self.member_where(suffix))

    def mask_amodal(self, gt_id: int, view: str = "left") -> np.ndarray:
        suffix = MASK_MEMBER.format(view=view, gt_id=int(gt_id))
        return F.png_values_to_mask(self._png(suffix), self.member_where(suffix))

    def disparity_px(self, disparity_scale: float, view: str = "left") -> np.ndarray:
        suffix = DISPARITY_MEMBER.format(view=view)
        return png_values_to_disparity(self._png(suffix), disparity_scale, self.member_where(suffix))

    def occluded(self, view: str = "left") -> np.ndarray:
        suffix = OCCLUSION_MEMBER.format(view=view)
        return png_values_to_occlusion(self._png(suffix), self.member_where(suffix))

    def camera_effects(self) -> dict | None:
        effects = self.record.get("camera_effects")
        if effects is not None and not (isinstance(effects, dict) and {"left", "right", "rectification"} <= set(effects)):
            raise ValueError(f"{self.member_where(JSON_MEMBER)}: camera_effects: expected left, right and "
                             "rectification records")
        return effects

    def where(self, kind: str, view: str = "left", gt_id: int = 0) -> str:
        j = self.member_where(JSON_MEMBER)
        if kind == "scene_camera":
            return f"{j} scene_camera.{view}"
        if kind in ("scene_gt_lvs6d", "camera_effects"):
            return f"{j} {kind}"
        suffix = {"rgb": RGB_MEMBER, "depth": DEPTH_MEMBER, "mask_visib": MASK_VISIB_MEMBER,
                  "disparity": DISPARITY_MEMBER, "occlusion": OCCLUSION_MEMBER}[kind]
        return self.member_where(suffix.format(view=view, gt_id=int(gt_id)))


def shard_samples(path: str | Path) -> Iterator[dict]:
    """The samples of one local shard as the ``webdataset`` library groups them (consecutive
    members of one key; ``__key__``, ``__url__``, suffix -> bytes), read with ``tarfile``
    (for the checker and for readers without ``webdataset``)."""
    path = Path(path)
    current: dict | None = None
    with tarfile.open(path, "r:") as tar:
        for m in tar:
            if not m.isfile():
                continue
            key, suffix = split_member(m.name)
            if current is not None and current["__key__"] != key:
                yield current
                current = None
            if current is None:
                current = {"__key__": key, "__url__": str(path)}
            f = tar.extractfile(m)
            current[suffix] = f.read() if f is not None else b""
    if current is not None:
        yield current


# -- checking a shard set (lvs6d validate OUT) ----------------------------------------------------

@dataclass
class ShardReport:
    """What :func:`validate_shard_set` found: one-line errors and warnings, naming the file (and
    the member), and what it checked."""

    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    indexes: int = 0
    shards: int = 0
    pairs: int = 0
    members: int = 0
    bytes: int = 0

    @property
    def ok(self) -> bool:
        return not self.errors


def is_shard_set(path: str | Path) -> bool:
    """Whether ``path`` is a shard set's index file or a folder holding one (and no dataset)."""
    path = Path(path)
    if path.is_file():
        return INDEX_RE.match(path.name) is not None
    return (path.is_dir() and any(INDEX_RE.match(p.name) for p in path.iterdir() if p.is_file())
            and not F.dataset_file(path, "camera").is_file())


def file_digest(path: Path, chunk: int = 1 << 20) -> tuple[int, str]:
    """(size in bytes, sha256 hex) of a file, read in chunks."""
    h, n = hashlib.sha256(), 0
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
            n += len(block)
    return n, h.hexdigest()


def _png_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's IHDR, None if it does not start like a PNG."""
    if len(data) < 24 or not data.startswith(PNG_SIGNATURE) or data[12:16] != b"IHDR":
        return None
    w, h = struct.unpack(">II", data[16:24])
    return int(w), int(h)


def _check_listed_file(folder: Path, entry: Any, what: str, index: Path, rep: ShardReport) -> Path | None:
    """A sidecar or shard the index lists: a safe name, present, of its size and sha256. Returns
    the path when present (whatever its digest)."""
    if not isinstance(entry, dict) or not is_safe_name(entry.get("name")):
        rep.errors.append(f"{index}: {what}: expected {{name, bytes, sha256}} with a plain file name, got {entry!r}")
        return None
    path = folder / entry["name"]
    if not path.is_file():
        rep.errors.append(f"{path}: missing ({what} listed in {index.name})")
        return None
    size, sha = file_digest(path)
    if size != entry.get("bytes"):
        rep.errors.append(f"{path}: {size} bytes, {index.name} says {entry.get('bytes')} (truncated or changed "
                          "after the export)")
    elif sha != entry.get("sha256"):
        rep.errors.append(f"{path}: sha256 {sha[:16]}..., {index.name} says {str(entry.get('sha256'))[:16]}... "
                          "(changed after the export)")
    return path


def _check_pair(shard: Path, sample: dict, smeta: ShardMeta | None, rep: ShardReport) -> None:
    """One pair's members: names, the JSON parses as the records, masks for every object, PNGs of
    the dataset's size."""
    key = sample["__key__"]
    try:
        pair = ShardPair(sample)
    except ValueError as e:
        rep.errors.append(str(e))
        return
    stereo = smeta.stereo_gt if smeta is not None else any(s.startswith("disparity_") for s in pair.members)
    want = required_suffixes(pair.n_objects, stereo_gt=stereo)
    have = sorted(pair.members)
    missing, extra = sorted(set(want) - set(have)), sorted(set(have) - set(want))
    for s in missing:
        rep.errors.append(f"{shard}: {key}.{s}: missing (the pair has {pair.n_objects} objects)")
    for s in extra:
        rep.errors.append(f"{shard}: {key}.{s}: not a member of a pair with {pair.n_objects} objects")
    if smeta is not None:
        wh = (smeta.meta.width_px, smeta.meta.height_px)
        for s in have:
            if s.endswith(".png") and s not in extra:
                size = _png_size(pair.members[s])
                if size is None:
                    rep.errors.append(f"{shard}: {key}.{s}: not a PNG")
                elif size != wh:
                    rep.errors.append(f"{shard}: {key}.{s}: {size[0]} x {size[1]} pixels, the meta file says "
                                      f"{wh[0]} x {wh[1]}")
    try:
        pair.objects()
    except ValueError as e:
        rep.errors.append(str(e))


def _check_shard_members(shard: Path, entry: dict, smeta: ShardMeta | None, rep: ShardReport) -> None:
    keys: list[str] = []
    n_members = 0
    current: dict | None = None
    last = ""
    try:
        with tarfile.open(shard, "r:") as tar:
            for m in tar:
                last = m.name
                n_members += 1
                if not m.isfile():
                    rep.errors.append(f"{shard}: {m.name}: not a regular file")
                    continue
                key, suffix = split_member(m.name)
                if not KEY_RE.match(key) or not MEMBER_RE.match(suffix):
                    rep.errors.append(f"{shard}: {m.name}: not a member name of the layout (KEY.SUFFIX, "
                                      "docs/format.md)")
                    continue
                if current is not None and current["__key__"] != key:
                    _check_pair(shard, current, smeta, rep)
                    current = None
                if current is None:
                    if keys and key <= keys[-1]:
                        rep.errors.append(f"{shard}: {m.name}: key {key} out of order (after {keys[-1]}); "
                                          "members of a pair are consecutive, pairs sorted")
                    keys.append(key)
                    current = {"__key__": key, "__url__": str(shard)}
                f = tar.extractfile(m)
                current[suffix] = f.read() if f is not None else b""
            end = tar.offset
    except (tarfile.TarError, EOFError, OSError) as e:
        if "unexpected end of data" in str(e):
            rep.errors.append(f"{shard}: truncated: ends inside member {n_members} ({last or 'none'})")
        else:
            rep.errors.append(f"{shard}: unreadable as a tar archive after {n_members} members ({e})")
        return
    # tarfile stops quietly at a header cut short; a whole archive ends in two zero blocks.
    if shard.stat().st_size < end + 2 * tarfile.BLOCKSIZE:
        rep.errors.append(f"{shard}: truncated: ends after member {n_members} ({last or 'none'}) without the "
                          "end-of-archive blocks")
        return
    if current is not None:
        _check_pair(shard, current, smeta, rep)
    rep.pairs += len(keys)
    rep.members += n_members
    if len(keys) != entry.get("pairs"):
        rep.errors.append(f"{shard}: {len(keys)} pairs, the index says {entry.get('pairs')}")
    if n_members != entry.get("members"):
        rep.errors.append(f"{shard}: {n_members} members, the index says {entry.get('members')}")
    if keys and (keys[0] != entry.get("first_key") or keys[-1] != entry.get("last_key")):
        rep.errors.append(f"{shard}: keys {keys[0]} .. {keys[-1]}, the index says {entry.get('first_key')} .. "
                          f"{entry.get('last_key')}")


def _check_index(index: Path, rep: ShardReport) -> None:
    rep.indexes += 1
    folder = index.parent
    try:
        d = parse_json(index.read_bytes(), str(index))
    except (OSError, ValueError) as e:
        rep.errors.append(str(e) if isinstance(e, ValueError) else f"{index}: unreadable ({e})")
        return
    if not isinstance(d, dict) or d.get("format") != FORMAT or d.get("format_version") != FORMAT_VERSION:
        got = f"{d.get('format')} v{d.get('format_version')}" if isinstance(d, dict) else type(d).__name__
        rep.errors.append(f"{index}: format {got}, expected {FORMAT} v{FORMAT_VERSION}")
        return
    for key in ("split", "meta", "shards", "totals"):
        if key not in d:
            rep.errors.append(f"{index}: missing field {key}")
            return
    split = d["split"]
    if not isinstance(d["shards"], list) or not isinstance(d["totals"], dict):
        rep.errors.append(f"{index}: shards must be a list and totals an object")
        return
    smeta = None
    meta_path = _check_listed_file(folder, d["meta"], "meta file", index, rep)
    if meta_path is not None:
        try:
            smeta = load_shard_meta(meta_path.read_bytes(), str(meta_path))
        except ValueError as e:
            rep.errors.append(str(e))
    if d.get("shapes") is not None:
        shapes_path = _check_listed_file(folder, d["shapes"], "shape points", index, rep)
        if shapes_path is not None and smeta is not None and smeta.shapes is not None:
            try:
                pts = decode_npy(shapes_path.read_bytes(), str(shapes_path))
                n = len(smeta.shapes["obj_ids"])
                if pts.dtype != np.float32 or pts.ndim != 3 or pts.shape[0] != n or pts.shape[2] != 3:
                    rep.errors.append(f"{shapes_path}: shape {pts.shape} {pts.dtype}, expected ({n}, P, 3) float32")
            except ValueError as e:
                rep.errors.append(str(e))
    listed = set()
    # Shards are numbered from 0 per writer (one run: SPLIT-NNNNNN.tar; N render writers:
    # SPLIT-wIofN-NNNNNN.tar, one writer after the other), in index order.
    next_of: dict[tuple[int, int], int] = {}
    for n, entry in enumerate(d["shards"]):
        name = entry.get("name") if isinstance(entry, dict) else None
        parsed = parse_shard_name(name) if isinstance(name, str) else None
        writer = parsed[1] if parsed is not None else (0, 1)
        want = shard_name(split, next_of.get(writer, 0), writer)
        if parsed is None or name != want:
            rep.errors.append(f"{index}: shard {n}: expected name {want}, got {name if name else entry!r}")
            continue
        next_of[writer] = parsed[2] + 1
        listed.add(entry["name"])
        shard = _check_listed_file(folder, entry, f"shard {n}", index, rep)
        rep.shards += 1
        if shard is None:
            continue
        rep.bytes += shard.stat().st_size
        _check_shard_members(shard, entry, smeta, rep)
    totals = d["totals"]
    sums = {"shards": len(d["shards"]),
            "pairs": sum(int(e.get("pairs", 0)) for e in d["shards"] if isinstance(e, dict)),
            "members": sum(int(e.get("members", 0)) for e in d["shards"] if isinstance(e, dict)),
            "bytes": sum(int(e.get("bytes", 0)) for e in d["shards"] if isinstance(e, dict))}
    for k, v in sums.items():
        if totals.get(k) != v:
            rep.errors.append(f"{index}: totals.{k} {totals.get(k)}, the shards listed add up to {v}")
    if len({w[1] for w in next_of}) > 1:
        rep.errors.append(f"{index}: lists the shards of runs split in different numbers of writers "
                          f"({', '.join(sorted({f'I/{w[1]}' for w in next_of}))})")
    for p in sorted(folder.iterdir()):
        m = SHARD_RE.match(p.name)
        if m and m.group("split") == split and p.name not in listed:
            rep.warnings.append(f"{p}: a shard of split {split!r} that {index.name} does not list (ignored)")
        t = TEMP_SHARD_RE.match(p.name)
        tm = SHARD_RE.match(t.group("name")) if t else None
        if tm and tm.group("split") == split:
            rep.warnings.append(f"{p}: temporary file of an unfinished export (the next export removes it)")


def validate_shard_set(path: str | Path) -> ShardReport:
    """Check a shard set: ``path`` is a ``SPLIT-index.json`` or a folder of them (every split's).

    Per index: its format; the meta file and the shape points present with the size and sha256
    the index records; every shard present, of its size and sha256; its members regular files
    named ``KEY.SUFFIX`` of the layout, pairs sorted and consecutive, each pair with exactly its
    members (masks for each of its objects), its JSON parsing as the dataset's records, its PNGs
    of the meta file's size; the pair and member counts and first / last keys the index
    records; the totals. A shard under a final name that the index does not list, and temporary
    files, are warnings.
    """
    path = Path(path)
    rep = ShardReport()
    if path.is_file():
        indexes = [path]
    elif path.is_dir():
        indexes = sorted(p for p in path.iterdir() if p.is_file() and INDEX_RE.match(p.name))
    else:
        rep.errors.append(f"{path}: no such file or folder")
        return rep
    if not indexes:
        rep.errors.append(f"{path}: no SPLIT-index.json (not a shard set)")
    for index in indexes:
        _check_index(index, rep)
    return rep
