"""Configuration: presets load, unknown keys and out-of-range values name the key."""

import dataclasses
import re
from pathlib import Path

import pytest

from lvs6d.config import Config, ConfigError, build_config, field_docs, parse_overrides

ROOT = Path(__file__).resolve().parents[1]


def test_default_preset_carries_lvs6d_camera():
    cfg = build_config(ROOT / "scenes" / "default.yaml")
    c = cfg.camera
    assert (c.width_px, c.height_px) == (1920, 1200)
    assert (c.fx_px, c.fy_px, c.cx_px, c.cy_px) == (1437.195, 1437.195, 955.626, 592.371)
    assert c.baseline_m == 0.13


def test_preset_equals_embedded_defaults():
    # The preset restates the defaults: a run without --config is the same run.
    assert build_config(ROOT / "scenes" / "default.yaml").sha256() == Config().sha256()


def test_all_presets_load():
    """Every scene file loads as it is, but the LVS6D recipe, which names three local folders (the
    scans and HDRIs) and is loaded with them by tests/test_lvs6d_recipe.py."""
    presets = sorted((ROOT / "scenes").glob("*.yaml"))
    assert ROOT / "scenes" / "lvs6d.yaml" in presets
    for p in presets:
        if p.name != "lvs6d.yaml":
            build_config(p)


def test_frozen():
    cfg = Config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.camera.baseline_m = 1.0


@pytest.mark.parametrize("over, key", [
    ({"camera": {"baseline_mm": 130}}, "camera.baseline_mm"),
    ({"cameras": {}}, "cameras"),
    ({"camera": {"baseline_m": -0.1}}, "camera.baseline_m"),
    ({"camera": {"width_px": "wide"}}, "camera.width_px"),
    ({"camera": {"width_px": 640.5}}, "camera.width_px"),
    ({"camera": {"distance_m": [1.2, 0.5]}}, "camera.distance_m"),
    ({"camera": {"elevation_deg": [10.0, 95.0]}}, "camera.elevation_deg"),
    ({"scene": {"objects_min": 9, "objects_max": 4}}, "scene.objects_min"),
    ({"render": {"renderer": "povray"}}, "render.renderer"),
    ({"output": {"depth_scale": 0}}, "output.depth_scale"),
])
def test_bad_values_name_the_key(over, key):
    with pytest.raises(ConfigError) as e:
        build_config(None, over)
    assert str(e.value).startswith(key + ":"), str(e.value)


def test_error_from_file_names_file_and_key(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("scene:\n  objects_max: 1000\n")
    with pytest.raises(ConfigError) as e:
        build_config(p)
    assert str(p) in str(e.value) and "scene.objects_max" in str(e.value)


def test_missing_and_invalid_yaml(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        build_config(tmp_path / "nope.yaml")
    p = tmp_path / "broken.yaml"
    p.write_text("camera: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        build_config(p)


def test_overrides_apply_and_change_hash():
    over = parse_overrides(["camera.baseline_m=0.12", "objects.categories=[mug, bowl]"])
    cfg = build_config(ROOT / "scenes" / "default.yaml", over)
    assert cfg.camera.baseline_m == 0.12
    assert cfg.objects.categories == ("mug", "bowl")
    assert cfg.sha256() != Config().sha256()
    with pytest.raises(ConfigError, match="section.key=value"):
        parse_overrides(["camera.baseline_m"])


def test_every_field_documented():
    rows = field_docs()
    assert len(rows) > 20
    assert all(doc for _, _, _, doc in rows)


@pytest.mark.parametrize("value", [2, 0, 1, 0.5, [], "2", "maybe"])
def test_a_bool_field_takes_only_a_boolean(value):
    # `--set output.stereo_gt=2` was stored as true
    with pytest.raises(ConfigError, match=re.escape(f"output.stereo_gt: expected bool, got {value!r}")):
        build_config(None, {"output": {"stereo_gt": value}})


@pytest.mark.parametrize("value, stored", [(True, True), (False, False), ("true", True), ("no", False)])
def test_a_bool_field_takes_a_boolean_or_its_spelling(value, stored):
    assert build_config(None, {"output": {"stereo_gt": value}}).output.stereo_gt is stored


def test_a_choice_keeps_the_spelling_typed_when_yaml_reads_it_as_a_bool():
    # `--set postprocess.box_fit_completed=true` was refused as 'True' (YAML's bool, printed by Python)
    from lvs6d.model.infer.postprocess_config import build_postprocess_config

    with pytest.raises(ConfigError, match=r"box_fit_completed: 'true' is not one of points, mesh, fit"):
        build_postprocess_config(["postprocess.box_fit_completed=true"])
    assert build_postprocess_config(["postprocess.box_fit_completed=mesh"]).box_fit_completed == "mesh"
