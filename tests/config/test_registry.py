"""The extension seams (issue 34): a renderer, an object source, an export format and an
evaluation protocol registered from this file alone appear in the config, its docs and the
CLI, and run end to end; nothing else is edited."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

import numpy as np
import pytest
import trimesh
from PIL import Image

from lvs6d.catalogue.base import Catalogue, Material, ObjectAsset, ObjectKey
from lvs6d.cli import build_parser, main
from lvs6d.config import ConfigError, field_docs, load_config
from lvs6d.config.evaluators import EVALUATORS
from lvs6d.config.exporters import EXPORTERS
from lvs6d.config.fields import option
from lvs6d.config.registry import Registry
from lvs6d.config.renderers import RENDERERS
from lvs6d.config.sources import SOURCES
from lvs6d.eval.evaluator import Evaluator
from lvs6d.export.report import ExportReport
from lvs6d.render.base import Renderer

SMALL = ["--config", "scenes/small.yaml"]


# -- a renderer ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class FlatOptions:
    """``render.flat``."""

    grey: int = option(90, "the grey level of every pixel", 0, 255)


class FlatRenderer(Renderer):
    name = "flat"

    def __init__(self, grey: int):
        self.grey = grey

    def render_view(self, scene, assets, T_world_from_cam, intrinsics):
        return np.full((intrinsics.height_px, intrinsics.width_px, 3), self.grey, np.uint8)


def build_flat(render_cfg, camera_cfg) -> FlatRenderer:
    return FlatRenderer(render_cfg.flat.grey)


# -- a source -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class BlocksOptions:
    """``objects.blocks``."""

    size_m: float = option(0.08, "edge length of every block", 0.01, 0.5)


class BlocksCatalogue(Catalogue):
    def __init__(self, size_m: float):
        self.size_m = size_m

    def categories(self):
        return ["block"]

    def keys(self):
        return [ObjectKey("blocks", "block", f"b{i}") for i in range(4)]

    def load(self, key):
        i = int(key.instance[1:])
        mesh = trimesh.creation.box(extents=(self.size_m, self.size_m * (1 + 0.2 * i), self.size_m))
        return ObjectAsset(key=key, mesh=mesh, material=Material(base_color=(0.8, 0.2, 0.2)))


def build_blocks(objects_cfg) -> BlocksCatalogue:
    return BlocksCatalogue(objects_cfg.blocks.size_m)


# -- an export format ---------------------------------------------------------------------------

@dataclass(frozen=True)
class ListingOptions:
    indent: int = option(0, "JSON indentation", 0, 8)


def export_listing(root, out, *, split, options) -> ExportReport:
    from pathlib import Path

    from lvs6d.dataset.reader import iter_frames

    frames = [[ref.scene_id, ref.im_id] for ref, _ in iter_frames(root, split)]
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{split}.json"
    path.write_text(json.dumps(frames, indent=options.indent or None))
    return ExportReport(format="listing", out_dir=out_dir, files=(path,), n_images=len(frames),
                        n_annotations={"left": len(frames)})


# -- a protocol ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class CountOptions:
    min_score: float = option(0.0, "predictions below this score are not counted", 0.0, 2.0)


@dataclass
class CountResult:
    metrics: dict
    n_gt: int
    n_pred: int
    n_matched: int


class CountEvaluator(Evaluator):
    metrics = ("pred_per_gt",)
    has_overall = True

    def __init__(self, min_score: float):
        self.min_score = min_score

    def exclusion_texts(self):
        return {}

    def gt_exclusion(self, g):
        return None

    def evaluate(self, gt, preds):
        n_gt: dict[str, int] = {}
        for objs in gt.frames.values():
            for g in objs:
                n_gt[g.category] = n_gt.get(g.category, 0) + 1
        n_pred = {c: 0 for c in n_gt}
        for f in preds.frames:
            for o in f.objects:
                if o.score >= self.min_score and o.category in n_pred:
                    n_pred[o.category] += 1
        return {c: CountResult({"pred_per_gt": n_pred[c] / n_gt[c]}, n_gt[c], n_pred[c], 0) for c in n_gt}

    def combine(self, results):
        vals = [r.metrics["pred_per_gt"] for r in results]
        return {"pred_per_gt": float(np.mean(vals)) if vals else float("nan"), "n_categories": len(results)}


def build_count(*, n_points, seed, min_visible_px, options) -> CountEvaluator:
    return CountEvaluator(options.min_score)


# -----------------------------------------------------------------------------------------------

def _choices(parser: argparse.ArgumentParser, command: str, option_name: str) -> list[str]:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    return list(next(a for a in sub._actions if option_name in a.option_strings).choices)


def test_a_registered_renderer_is_a_config_choice_a_section_a_cli_choice_and_renders(tmp_path, monkeypatch):
    monkeypatch.chdir(__import__("pathlib").Path(__file__).resolve().parents[2])
    assert "flat" not in _choices(build_parser(), "render", "--renderer")
    with RENDERERS.registered("flat", build_flat, options=FlatOptions, doc="one grey level"):
        assert "flat" in _choices(build_parser(), "render", "--renderer")
        assert ("render.flat.grey", "90", "[0, 255]", "the grey level of every pixel") in field_docs()
        cfg = load_config(None, {"render": {"renderer": "flat", "flat": {"grey": 40}}})
        assert cfg.render.flat.grey == 40 and cfg.to_dict()["render"]["flat"] == {"grey": 40}
        with pytest.raises(ConfigError, match=r"render\.flat\.grey: 300 is above the maximum 255"):
            load_config(None, {"render": {"flat": {"grey": 300}}})
        out = tmp_path / "ds"
        assert main(["render", *SMALL, "--out", str(out), "--scenes", "1", "--renderer", "flat", "--quiet",
                     "--set", "render.flat.grey=40", "--set", "objects.instances_per_category=1"]) == 0
        info = json.loads((out / "dataset_info.json").read_text())
        assert info["renderer"] == "flat" and info["config"]["render"]["flat"] == {"grey": 40}
        rgb = sorted((out / "train").glob("*/rgb/*.png"))
        assert rgb and all(np.all(np.asarray(Image.open(p)) == 40) for p in rgb)
    # gone again: neither a choice nor a key
    assert "flat" not in _choices(build_parser(), "render", "--renderer")
    with pytest.raises(ConfigError, match=r"render\.flat: unknown key"):
        load_config(None, {"render": {"flat": {"grey": 40}}})


def test_a_registered_source_is_a_catalogue_choice_with_its_section_and_renders(tmp_path, monkeypatch):
    monkeypatch.chdir(__import__("pathlib").Path(__file__).resolve().parents[2])
    with SOURCES.registered("blocks", build_blocks, options=BlocksOptions, doc="boxes", scanned=False):
        cfg = load_config(None, {"objects": {"catalogue": "blocks", "blocks": {"size_m": 0.1}}})
        assert cfg.objects.blocks.size_m == 0.1
        assert "objects.blocks.size_m" in [k for k, *_ in field_docs()]
        with pytest.raises(ConfigError, match=r"objects\.sources: 'nope' is not one of procedural, .*blocks"):
            load_config(None, {"objects": {"catalogue": "combined", "sources": ["blocks", "nope"]}})
        out = tmp_path / "ds"
        assert main(["render", *SMALL, "--out", str(out), "--scenes", "1", "--quiet",
                     "--set", "objects.catalogue=blocks", "--set", "objects.blocks.size_m=0.1"]) == 0
        models = json.loads((out / "models" / "models_info.json").read_text())
        assert len(models) == 4
        sizes = sorted(round(m["size_x"] * m["size_y"] * m["size_z"] / 1e6, 3) for m in models.values())
        assert sizes[0] == pytest.approx(1.0, abs=1e-3)         # 100 mm cube, in mm^3 / 1e6
        # combined with the procedural source, in the given order
        both = load_config(None, {"objects": {"catalogue": "combined", "sources": ["blocks", "procedural"]}})
        from lvs6d.catalogue import build_catalogue
        keys = build_catalogue(both.objects).keys()
        assert [k.source for k in keys[:4]] == ["blocks"] * 4 and keys[4].source == "procedural"


def test_a_registered_export_format_gets_its_flags_and_runs(tiny_dataset, tmp_path, capsys):
    with EXPORTERS.registered("listing", export_listing, options=ListingOptions, doc="frame list"):
        assert "listing" in _choices(build_parser(), "export", "--format")
        assert main(["export", str(tiny_dataset), "--format", "listing", "--out", str(tmp_path / "a"),
                     "--indent", "2"]) == 0
        text = (tmp_path / "a" / "train.json").read_text()
        assert "\n  " in text and len(json.loads(text)) == 2
        assert main(["export", str(tiny_dataset), "--format", "listing", "--out", str(tmp_path / "b"),
                     "--set", "indent=9"]) == 2
        assert "--format listing: indent: 9 is above the maximum 8" in capsys.readouterr().err
    assert "listing" not in _choices(build_parser(), "export", "--format")


def test_a_registered_protocol_scores_through_eval(tiny_dataset, tmp_path, capsys):
    pred = tmp_path / "oracle.json"
    assert main(["baseline", str(tiny_dataset), "--method", "oracle", "--split", "train", "--out", str(pred),
                 "--quiet"]) == 0
    with EVALUATORS.registered("count", build_count, options=CountOptions, doc="predictions per object"):
        assert "count" in _choices(build_parser(), "eval", "--protocol")
        capsys.readouterr()
        assert main(["eval", str(tiny_dataset), "--predictions", str(pred), "--split", "train",
                     "--protocol", "count", "--out", str(tmp_path / "rep")]) == 0
        rep = json.loads((tmp_path / "rep.json").read_text())
        method = rep["methods"][0]
        assert rep["protocol"] == "count" and 0 < method["overall"]["pred_per_gt"] <= 1
        for row in method["per_category"].values():
            assert row["pred_per_gt"] == pytest.approx(row["n_pred"] / row["n_gt"])
        # the option reaches the evaluator: no prediction scores 1.5
        assert main(["eval", str(tiny_dataset), "--predictions", str(pred), "--split", "train",
                     "--protocol", "count", "--set", "min_score=1.5", "--out", str(tmp_path / "rep2")]) == 0
        assert json.loads((tmp_path / "rep2.json").read_text())["methods"][0]["overall"]["pred_per_gt"] == 0
        assert main(["eval", str(tiny_dataset), "--predictions", str(pred), "--split", "train",
                     "--protocol", "count", "--set", "min_score=2.5"]) == 2
        assert "--protocol count: min_score: 2.5 is above the maximum 2.0" in capsys.readouterr().err


def test_registry_names_are_checked_and_unique():
    reg = Registry("thing", "x.thing")
    reg.add("a", "json:dumps")
    assert reg.get("a").load() is json.dumps
    with pytest.raises(ValueError, match="already registered"):
        reg.add("a", "json:loads")
    for bad in ("A", "../x", "a b", ""):
        with pytest.raises(ValueError, match="use lower-case"):
            reg.add(bad, "json:dumps")
    with pytest.raises(ValueError, match=r"x\.thing: unknown thing 'b' \(known: a\)"):
        reg.get("b")


def test_moved_keys_name_their_new_place():
    with pytest.raises(ConfigError, match=r"render\.samples: moved to render\.blender\.samples"):
        load_config(None, {"render": {"samples": 16}})
    with pytest.raises(ConfigError, match=r"objects\.gso_dir: moved to objects\.gso\.dir"):
        load_config(None, {"objects": {"gso_dir": "/x"}})
