"""Prediction's post-processing pipeline: its stages in order, each switched by the config (not by
what a checkpoint carries), ``auto`` / ``on`` / ``off``, through the stages themselves, through
``predict_pair`` on a test-sized checkpoint, and through ``lvs6d predict`` / ``lvs6d describe``."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from lvs6d.cli import main
from lvs6d.config import ConfigError
from lvs6d.model.infer.detections import UNNAMED, Detections, PredictedObject, StereoPair
from lvs6d.model.infer.naming import CategoryNamer, Namer
from lvs6d.model.infer.postprocess import PostprocessContext, build_postprocess
from lvs6d.model.infer.postprocess_config import STAGES, PostprocessConfig, build_postprocess_config
from lvs6d.model.infer.predict import PredictOptions, predict_pair
from lvs6d.model.io.checkpoint import load_unipr, save_checkpoint
from lvs6d.model.nets.unipr import build_unipr

pytest.importorskip("mcubes")   # the model extra's marching cubes

K = np.array([[200.0, 0, 79.5], [0, 200.0, 59.5], [0, 0, 1]])
ALL_OFF = PostprocessConfig(**{s: "off" for s in STAGES})


class BoxNamer(Namer):
    """A namer with every capability: box deltas (+1 cm along x, radius x 1.1), an extent prior,
    "mug" with probability 0.5 for everything."""

    extent_prior = {"mug": np.array([1.2, 1.0, 0.6])}

    @property
    def has_box_deltas(self) -> bool:
        return True

    def refined_spheres(self, rgb, K, center_m, scale_m):
        return np.asarray(center_m) + [0.01, 0.0, 0.0], np.asarray(scale_m) * 1.1

    def name(self, objects, rgb, K):
        return [("mug", 0.5) for _ in objects]


def _ball(centre, radius, n=4000, seed=0):
    """A point cloud on a sphere (the mesh's vertices; the stages that read meshes read vertices)."""
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return np.asarray(centre) + radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def _object(centre, radius=0.1, score=0.9, mesh=True, latent_dim=4):
    c = np.asarray(centre, float)
    verts = _ball(c, radius) if mesh else np.zeros((0, 3))
    faces = np.zeros((len(verts) // 3, 3), np.int64) if mesh else np.zeros((0, 3), np.int64)
    return PredictedObject(score=score, category=UNNAMED, center_m=c, scale_m=radius, R_cam_from_obj=None,
                           latent=np.zeros(latent_dim, np.float32), vertices_m=verts, faces=faces)


def _context(namer=None, depth=None, cfg=None, vae=None, **kw):
    rgb = np.zeros((120, 160, 3), np.uint8)
    ctx = PostprocessContext(pair=StereoPair(rgb, rgb, K, 0.13), vae=vae, model_cfg=cfg, namer=namer or BoxNamer(),
                             **kw)
    ctx.depth_m = depth
    return ctx


def _run(cfg: PostprocessConfig, detections, ctx):
    return list(build_postprocess(cfg)(Detections(tuple(detections)), ctx))


def _only(stage: str, mode: str = "on", **params) -> PostprocessConfig:
    return replace(ALL_OFF, **{stage: mode}, **params)


def test_the_stages_run_in_order_and_every_default_is_auto():
    pipeline = build_postprocess()
    assert [s.name for s in pipeline.stages] == list(STAGES) == \
        ["duplicates", "meshes", "box_refine", "refine", "free_space", "segments", "complete", "naming", "box_fit"]
    assert {s.mode for s in pipeline.stages} == {"auto"}
    # auto with the latent-bank namer and no completion model: the two stages that need a
    # classifier and the completion are skipped, and say why
    plan = {s.name: s for s in pipeline.plan(CategoryNamer({}))}
    assert [n for n, s in plan.items() if not s.runs] == ["box_refine", "complete", "box_fit"]
    assert plan["box_fit"].reason == "auto: the namer carries no extent prior"
    assert plan["complete"].reason == "auto: no shape-completion model was given"
    assert [s.name for s in pipeline.plan(BoxNamer()) if not s.runs] == ["complete"]


@pytest.mark.parametrize("stage", ["box_refine", "box_fit"])
def test_a_stage_switched_on_without_its_requirement_names_the_option(stage):
    with pytest.raises(ConfigError, match=rf"^postprocess\.{stage}=on: the namer .* \(the stage needs a classifier"):
        build_postprocess(replace(PostprocessConfig(), **{stage: "on"})).plan(CategoryNamer({}))
    assert not {s.name: s for s in build_postprocess(_only(stage, "off")).plan(BoxNamer())}[stage].runs


def test_duplicates_switch():
    objs = [_object([0.0, 0.0, 1.0], score=0.9), _object([0.01, 0.0, 1.0], score=0.8), _object([0.3, 0, 1.0], score=0.7)]
    on = _run(_only("duplicates"), objs, _context())
    assert [o.score for o in on] == [0.9, 0.7]
    assert [o.score for o in _run(ALL_OFF, objs, _context())] == [0.9, 0.8, 0.7]
    # off, max_objects still caps what goes on, the highest scores first
    assert [o.score for o in _run(ALL_OFF, objs, _context(max_objects=2))] == [0.9, 0.8]
    assert [o.score for o in _run(_only("duplicates", duplicate_fraction=0.01), objs, _context())] == [0.9, 0.8, 0.7]


def test_meshes_switch(test_cfg):
    from lvs6d.model.nets.vae import build_shape_vae

    torch.manual_seed(0)
    vae = build_shape_vae(test_cfg.vae).eval()
    objs = [_object([0.0, 0.0, 1.0], mesh=False, latent_dim=test_cfg.vae.latent_dim)]
    ctx = _context(cfg=test_cfg, vae=vae)
    on = _run(_only("meshes", mesh_resolution=12), objs, ctx)
    assert len(on[0].faces) > 0 and np.linalg.norm(on[0].vertices_m - [0, 0, 1.0], axis=1).max() <= 0.1 + 1e-6
    off = _run(ALL_OFF, objs, ctx)
    assert len(off[0].faces) == 0 and len(off[0].vertices_m) == 0


def test_box_refine_switch():
    objs = [_object([0.0, 0.0, 1.0])]
    on = _run(_only("box_refine"), objs, _context())
    assert np.allclose(on[0].center_m, [0.01, 0, 1.0]) and on[0].scale_m == pytest.approx(0.11)
    off = _run(ALL_OFF, objs, _context())
    assert np.array_equal(off[0].center_m, [0, 0, 1.0]) and off[0].scale_m == 0.1
    # auto: runs with a namer that regresses box deltas, is skipped without one
    assert np.allclose(_run(_only("box_refine", "auto"), objs, _context())[0].center_m, [0.01, 0, 1.0])
    assert np.array_equal(_run(_only("box_refine", "auto"), objs, _context(CategoryNamer({})))[0].center_m,
                          [0, 0, 1.0])


def test_refine_switch():
    """The measured surface 4 cm behind the mesh's: refinement slides the object back along its ray."""
    from lvs6d.model.infer.refine import mesh_depth

    objs = [_object([0.0, 0.0, 1.0])]
    px, z = mesh_depth(objs[0].vertices_m, K, (120, 160))
    depth = np.full(120 * 160, np.nan)
    depth[px] = z + 0.04
    depth = depth.reshape(120, 160)
    on = _run(_only("refine"), objs, _context(depth=depth))
    assert on[0].center_m[2] == pytest.approx(1.04, abs=5e-3) and on[0].center_m[:2] == pytest.approx([0, 0])
    off = _run(ALL_OFF, objs, _context(depth=depth))
    assert np.array_equal(off[0].center_m, [0, 0, 1.0])


def test_naming_switch_and_class_scores():
    objs = [_object([0.0, 0.0, 1.0], score=0.9), _object([0.3, 0.0, 1.0], score=0.6)]
    on = _run(_only("naming"), objs, _context(score_threshold=0.4))
    assert [(o.category, o.score) for o in on] == [("mug", 0.45)]          # 0.6 x 0.5 fell below the threshold
    plain = _run(_only("naming", class_scores=False), objs, _context(score_threshold=0.4))
    assert [(o.category, o.score) for o in plain] == [("mug", 0.9), ("mug", 0.6)]
    off = _run(ALL_OFF, objs, _context(score_threshold=0.4))
    assert [(o.category, o.score) for o in off] == [(UNNAMED, 0.9), (UNNAMED, 0.6)]


class ScaleNamer(BoxNamer):
    """Records the box scales the naming stage reads with; "cup" when it got more than one."""

    def __init__(self) -> None:
        self.seen: list[tuple[float, ...]] = []

    def name_over_scales(self, objects, rgb, K, box_scales=(1.0,)):
        self.seen.append(tuple(box_scales))
        return [("cup" if len(box_scales) > 1 else "mug", 0.5) for _ in objects]


def test_naming_reads_each_box_at_the_configured_scales():
    objs = [_object([0.0, 0.0, 1.0], score=0.9)]
    namer = ScaleNamer()
    assert build_postprocess_config(["postprocess.naming_box_scales=[0.9, 1.1]"]).naming_box_scales == (0.9, 1.1)
    cfg = _only("naming", naming_box_scales=(0.9, 1.1))
    assert [o.category for o in _run(cfg, objs, _context(namer))] == ["cup"]
    assert namer.seen == [(0.9, 1.1)]
    assert PostprocessConfig().naming_box_scales == (0.8, 1.0, 1.25)       # the default: three readings
    # a namer that reads no boxes of its own keeps its one reading (BoxNamer defines only name())
    assert [o.category for o in _run(cfg, objs, _context(BoxNamer()))] == ["mug"]
    with pytest.raises(ConfigError, match="naming_box_scales: give at least one factor"):
        build_postprocess_config(["postprocess.naming_box_scales=[]"])


def _table_scene():
    """(depth (120, 160) m, an object standing on a table 1 m ahead): the camera looks down 40
    degrees at the table; a 16 x 12 x 8 cm box on it, z-buffered from dense surface points."""
    rng = np.random.default_rng(0)
    a = np.radians(130)
    R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])    # table frame -> camera
    origin = np.array([0.0, 0.1, 1.0])
    table = origin + np.c_[rng.uniform(-0.6, 0.6, (300_000, 2)), np.zeros(300_000)] @ R.T
    size = np.array([0.16, 0.12, 0.08])
    u = rng.uniform(-0.5, 0.5, (200_000, 3)) * size
    face = rng.integers(0, 5, len(u))
    for k in range(4):
        u[face == k, k // 2] = (1 if k % 2 else -1) * size[k // 2] / 2
    u[face == 4, 2] = size[2] / 2
    centre = origin + R @ [0, 0, size[2] / 2]
    pts = np.concatenate([table, centre + u @ R.T])
    uv = np.rint(pts[:, :2] / pts[:, 2:3] @ K[:2, :2].T + K[:2, 2]).astype(int)
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < 160) & (uv[:, 1] >= 0) & (uv[:, 1] < 120)
    depth = np.full(120 * 160, np.inf)
    np.minimum.at(depth, uv[ok, 1] * 160 + uv[ok, 0], pts[ok, 2])
    depth[np.isinf(depth)] = np.nan
    return depth.reshape(120, 160), centre, float(np.linalg.norm(size) / 2)


def test_box_fit_switch():
    depth, centre, radius = _table_scene()
    obj = replace(_object(centre, radius=radius), category="mug")
    on = _run(_only("box_fit"), [obj], _context(depth=depth))
    assert on[0].R_cam_from_box is not None and on[0].size_m is not None
    off = _run(ALL_OFF, [obj], _context(depth=depth))
    assert off[0].R_cam_from_box is None and off[0].size_m is None
    # auto: no extent prior, no fit
    assert _run(_only("box_fit", "auto"), [obj], _context(CategoryNamer({}), depth=depth))[0].R_cam_from_box is None


def test_the_pair_is_block_matched_once_and_only_for_a_stage_that_reads_it(monkeypatch):
    import lvs6d.model.infer.postprocess as pp

    calls = []
    monkeypatch.setattr(pp, "measured_depth_m", lambda *a, **k: calls.append(a[4]) or np.full((120, 160), 1.0))
    objs = [_object([0.0, 0.0, 1.0])]
    timings: dict[str, float] = {}
    _run(replace(ALL_OFF, refine="on", box_fit="on", stereo_max_width_px=80), objs, _context(timings=timings))
    assert len(calls) == 1 and calls[0].max_width_px == 80
    assert set(timings) == {"depth", "refine", "box_fit"}
    _run(_only("naming"), objs, _context())
    _run(_only("refine"), [], _context())
    assert len(calls) == 1


# -- through predict_pair and the command line, on a test-sized checkpoint -------------------------

@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """An untrained detector of the test widths (tests/model/conftest.py), saved and loaded as a
    checkpoint, with a latent bank that names everything "mug" or "bowl"."""
    from lvs6d.model.presets import build_preset

    from .conftest import TEST_OVERRIDES

    cfg = build_preset("tiny", overrides=TEST_OVERRIDES)
    torch.manual_seed(0)
    bank = {"latent": torch.randn(4, cfg.vae.latent_dim), "category_id": torch.tensor([0, 1, 0, 1])}
    path = save_checkpoint(tmp_path_factory.mktemp("ck") / "ck.pt", kind="unipr", cfg=cfg, model=build_unipr(cfg),
                           step=0, extra={"latent_bank": bank, "category_names": {0: "mug", 1: "bowl"}})
    return path


@pytest.fixture(scope="module")
def pair_files(tmp_path_factory):
    from PIL import Image

    d = tmp_path_factory.mktemp("pair")
    rng = np.random.default_rng(0)
    a = (rng.random((120, 160, 3)) * 255).astype(np.uint8)
    Image.fromarray(a).save(d / "l.png")
    Image.fromarray(np.roll(a, -8, axis=1)).save(d / "r.png")
    return d / "l.png", d / "r.png", a, np.roll(a, -8, axis=1)


def test_predict_pair_with_every_stage_off_returns_the_networks_detections(checkpoint, pair_files):
    model, cfg, state = load_unipr(checkpoint)
    pair = StereoPair(pair_files[2], pair_files[3], K, 0.13)
    opts = PredictOptions(score_threshold=0.0, max_objects=4, postprocess=ALL_OFF)
    raw = predict_pair(model, cfg, pair, opts, extra=state["extra"])
    assert len(raw) == 4 and {o.category for o in raw} == {UNNAMED} and all(len(o.faces) == 0 for o in raw)
    assert [o.score for o in raw] == sorted((o.score for o in raw), reverse=True)
    named = predict_pair(model, cfg, pair, replace(opts, postprocess=_only("naming")), extra=state["extra"])
    assert {o.category for o in named} <= {"mug", "bowl"} and [o.score for o in named] == [o.score for o in raw]
    meshed = predict_pair(model, cfg, pair, replace(opts, postprocess=_only("meshes", mesh_resolution=12)),
                          extra=state["extra"])
    assert any(len(o.faces) for o in meshed) and [o.center_m.tolist() for o in meshed] == \
        [o.center_m.tolist() for o in raw]
    with pytest.raises(ConfigError, match=r"postprocess\.box_fit=on"):
        predict_pair(model, cfg, pair, replace(opts, postprocess=_only("box_fit")), extra=state["extra"])


def test_predict_cli_switches_stages_by_set(checkpoint, pair_files, tmp_path, capsys):
    left, right = str(pair_files[0]), str(pair_files[1])
    args = ["predict", "--left", left, "--right", right, "--K", ",".join(f"{v:g}" for v in K.ravel()),
            "--baseline", "0.13", "--checkpoint", str(checkpoint), "--score-threshold", "0", "--max-objects", "3",
            "--mesh-resolution", "12"]
    assert main(args + ["--out", str(tmp_path / "default")]) == 0
    out = capsys.readouterr().out
    assert ("post-processing: duplicates (auto), meshes (auto), box_refine skipped (auto: the namer regresses no "
            "box deltas), refine (auto), free_space (auto), segments (auto), complete skipped (auto: no "
            "shape-completion model was given), naming (auto), box_fit skipped (auto: the namer carries "
            "no extent prior)") in out
    assert main(args + ["--out", str(tmp_path / "off"), "--set", "postprocess.meshes=off", "--set",
                        "postprocess.naming=off", "--refine", "none"]) == 0
    assert "meshes skipped (off)" in capsys.readouterr().out
    default = json.loads((tmp_path / "default" / "predictions.json").read_text())["frames"][0]["objects"]
    off = json.loads((tmp_path / "off" / "predictions.json").read_text())["frames"][0]["objects"]
    assert any(o["mesh_path"] for o in default) and {o["category"] for o in default} <= {"mug", "bowl"}
    assert len(off) == 3 and all(o["mesh_path"] is None for o in off) and {o["category"] for o in off} == {UNNAMED}
    assert not (tmp_path / "off" / "meshes").exists()
    # on without what it needs: refused before anything is written, naming the option
    assert main(args + ["--out", str(tmp_path / "on"), "--set", "postprocess.box_fit=on"]) == 2
    assert "postprocess.box_fit=on: the namer carries no extent prior" in capsys.readouterr().err
    assert not (tmp_path / "on").exists()


@pytest.mark.parametrize("item, message", [
    ("postprocess.box_fit=maybe", "postprocess.box_fit: 'maybe' is not one of auto, on, off"),
    ("postprocess.duplicate_fraction=-1", "postprocess.duplicate_fraction: -1.0 is below the minimum 0.0"),
    ("postprocess.refine_min_pixels=3.5", "postprocess.refine_min_pixels: expected int, got 3.5"),
    ("postprocess.box_fit_prior_weight=2", "postprocess.box_fit_prior_weight: 2.0 is above the maximum 1.0"),
    ("postprocess.nope=1", "postprocess.nope: unknown key"),
    ("postprocess.stereo_z_min_m=5", "postprocess.stereo_z_min_m: 5.0 must be below postprocess.stereo_z_max_m"),
    ("postprocess.segments_min_height_m=0.6",
     "postprocess.segments_min_height_m: 0.6 must be below postprocess.segments_max_height_m 0.5"),
    ("postprocess.segments_dominant_share=1.5", "postprocess.segments_dominant_share: 1.5 is above the maximum 1.0"),
    ("refine=off", "--set 'refine=off': expected postprocess.KEY=VALUE"),
])
def test_a_bad_postprocess_value_exits_2_naming_the_key(item, message, tmp_path, capsys):
    args = ["--set", item]
    assert main(["predict", "--dataset", str(tmp_path), "--out", str(tmp_path / "p"), *args]) == 2
    assert message in capsys.readouterr().err
    if item.startswith("postprocess."):          # describe's other --set items are model config fields
        assert main(["describe", "--preset", "tiny", "--json", *args]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "p").exists()


def test_a_flag_and_a_set_of_one_option_are_refused_together(tmp_path, capsys):
    assert main(["predict", "--dataset", str(tmp_path), "--out", str(tmp_path / "p"), "--box-fit", "none",
                 "--set", "postprocess.box_fit=auto"]) == 2
    assert "--box-fit none and --set postprocess.box_fit=auto: give one of them" in capsys.readouterr().err


def test_describe_lists_the_stages_in_order_with_their_modes_and_parameters(capsys):
    assert main(["describe", "--preset", "tiny", "--json", "--set", "postprocess.refine=off",
                 "--set", "postprocess.box_fit_prior_weight=0.25", "--set", "detector.n_queries=20"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["num_queries"] == 20
    stages = rep["postprocess"]
    assert [s["stage"] for s in stages] == list(STAGES)
    assert {s["stage"]: s["mode"] for s in stages} == {**{s: "auto" for s in STAGES}, "refine": "off"}
    fit = stages[-1]
    assert fit["needs"].startswith("a classifier") and fit["params"]["box_fit_prior_weight"] == 0.25
    assert stages[0]["params"] == {"duplicate_fraction": 0.5} and stages[0]["needs"] is None
    assert main(["describe", "--preset", "tiny"]) == 0
    table = capsys.readouterr().out.split("post-processing of lvs6d predict", 1)[1].splitlines()
    rows = [line.split() for line in table if line.split() and line.split()[0].isdigit()]
    assert [(r[0], r[1], r[2]) for r in rows] == [(str(i), s, "auto") for i, s in enumerate(STAGES, 1)]


def test_the_config_takes_strings_and_values_and_keeps_the_params_defaults():
    from lvs6d.model.infer.boxfit import BoxFitParams
    from lvs6d.model.infer.refine import RefineParams

    cfg = build_postprocess_config(["postprocess.meshes=off", "postprocess.refine_scale_with_depth=false"],
                                   values={"box_fit_seed": 3})
    assert (cfg.meshes, cfg.refine_scale_with_depth, cfg.box_fit_seed) == ("off", False, 3)
    assert PostprocessConfig().box_fit_params() == BoxFitParams() and PostprocessConfig().refine_params() == RefineParams()
