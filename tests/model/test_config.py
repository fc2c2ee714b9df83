"""The model config validates every field like the run config: ConfigError naming the dotted key."""

from __future__ import annotations

import dataclasses

import pytest

from lvs6d.config import ConfigError
from lvs6d.model.config import ModelConfig, config_from_dict, config_to_dict, with_overrides
from lvs6d.model.presets import PRESETS, build_preset


@pytest.mark.parametrize("key,value,message", [
    ("detector.dim", 0, "detector.dim: 0 is below the minimum 1"),                        # range, int
    ("loss.focal_alpha", 1.5, "loss.focal_alpha: 1.5 is above the maximum 1.0"),          # range, float
    ("train.lr", -1e-4, "train.lr: -0.0001 is below the minimum 0"),
    ("score_threshold", 2, "score_threshold: 2.0 is above the maximum 1.0"),              # top level
    ("detector.input_hw", [0, 168], r"detector.input_hw: 0 is below the minimum 14"),    # each item
    ("detector.dim", "wide", "detector.dim: expected int, got 'wide'"),                  # type
    ("train.steps", 2.5, "train.steps: expected int, got 2.5"),
    ("vae.pose_aware", "maybe", "vae.pose_aware: expected bool, got 'maybe'"),
    ("detector.input_hw", [112], "detector.input_hw: expected 2 values, got 1"),
    ("detector.dropout", float("nan"), "detector.dropout: NaN is not allowed"),
    ("vae.subsample", "grid", "vae.subsample: 'grid' is not one of fps, random"),         # choices
    ("detector.backbone", "resnet", "detector.backbone: 'resnet' is not one of vit, dinov2"),
    ("detector.query_init", "random", "detector.query_init: 'random' is not one of learned, proposals"),
    ("detector.heads", 3, "detector.dim: 64 does not divide by detector.heads = 3"),       # across fields
    ("detector.input_hw", [112, 170], r"detector.input_hw: \[112, 170\] must be multiples of 14"),
    ("detector.z_min_m", 4.0, "detector.z_min_m: 4.0 must be below detector.z_max_m 3.0"),
    ("detector.nope", 1, "detector.nope: unknown key"),                                     # unknown
    ("vae", 3, "vae: expected a mapping, got 3"),
    # upper bounds of the size-like fields: a checkpoint's config sizes what is allocated
    ("mesh_resolution", 5000, "mesh_resolution: 5000 is above the maximum 256"),
    ("detector.n_queries", 1e9, "detector.n_queries: 1000000000 is above the maximum 4096"),
    ("detector.input_hw", [210, 100002], "detector.input_hw: 100002 is above the maximum 2016"),
    ("detector.dim", 1 << 20, "detector.dim: 1048576 is above the maximum 4096"),
    ("detector.decoder_layers", 1000, "detector.decoder_layers: 1000 is above the maximum 64"),
    ("vae.n_latent_tokens", 10 ** 6, "vae.n_latent_tokens: 1000000 is above the maximum 8192"),
])
def test_a_bad_override_names_its_key(key, value, message):
    with pytest.raises(ConfigError, match=f"^model config: {message}"):
        build_preset("tiny", overrides={key: value})


def test_valid_values_are_converted_and_presets_round_trip():
    cfg = build_preset("tiny", overrides={"detector.input_hw": "112,168", "train.lr": 1, "vae.pose_aware": "false",
                                          "mesh_resolution": 24.0})
    assert cfg.detector.input_hw == (112, 168) and type(cfg.detector.input_hw[0]) is int
    assert type(cfg.train.lr) is float and cfg.train.lr == 1.0
    assert cfg.vae.pose_aware is False and type(cfg.mesh_resolution) is int
    for preset in PRESETS.values():
        assert config_from_dict(config_to_dict(preset)) == preset


def test_every_field_has_a_rule_and_its_default_passes():
    """Numbers carry a range, strings with a fixed vocabulary their choices; the defaults are valid."""
    cfg = ModelConfig()
    assert config_from_dict(config_to_dict(cfg)) == cfg
    free_text = {"name", "backbone_checkpoint", "backbone_hub_dir"}
    for section in (cfg, cfg.vae, cfg.detector, cfg.loss, cfg.train):
        for f in dataclasses.fields(section):
            if dataclasses.is_dataclass(getattr(section, f.name)) or f.name == "seed":
                continue   # sections; seeds are checked by lvs6d.config.check_seed
            default = getattr(section, f.name)
            if isinstance(default, bool) or f.name in free_text:
                continue
            meta = f.metadata
            assert meta.get("min") is not None or meta.get("choices"), f"{type(section).__name__}.{f.name}"


def test_a_checkpoint_dict_is_validated_too():
    d = config_to_dict(PRESETS["tiny"])
    d["train_vae"]["batch_size"] = 0
    with pytest.raises(ConfigError, match="^model config: train_vae.batch_size: 0 is below the minimum 1"):
        config_from_dict(d)
    with pytest.raises(ConfigError, match="^model config: extra_section: unknown key"):
        config_from_dict({**config_to_dict(PRESETS["tiny"]), "extra_section": {}})
    with pytest.raises(ConfigError, match="^model config: loss.w_nope: unknown key"):
        with_overrides(PRESETS["tiny"], {"loss.w_nope": 1.0})


def test_the_cli_exits_2_naming_the_key(tmp_path, capsys):
    from lvs6d.cli import main

    assert main(["train-vae", str(tmp_path / "ds"), "--out", str(tmp_path / "run"), "--set", "vae.width=0"]) == 2
    err = capsys.readouterr().err
    assert "error: model config: vae.width: 0 is below the minimum 1" in err
    assert not (tmp_path / "run").exists()


def test_every_size_like_field_has_an_upper_bound():
    """Every int field but seeds (widths, depths, counts, resolutions, sizes) is bounded above, and
    the presets lie within the bounds."""
    cfg = ModelConfig()
    for section in (cfg, cfg.vae, cfg.detector, cfg.loss, cfg.train):
        for f in dataclasses.fields(section):
            default = getattr(section, f.name)
            if f.name == "seed" or isinstance(default, bool) or dataclasses.is_dataclass(default):
                continue
            if isinstance(default, int) or (isinstance(default, tuple) and f.type.startswith("tuple[int")):
                assert f.metadata.get("max") is not None, f"{type(section).__name__}.{f.name}"
    for preset in PRESETS.values():
        assert config_from_dict(config_to_dict(preset)) == preset


def test_the_triplane_is_bounded_as_a_whole():
    with pytest.raises(ConfigError, match="^model config: detector.tpv_u: the triplane 256 x 256 x 256 has 196608 "
                                          "plane cells, above the maximum 65536"):
        build_preset("tiny", overrides={"detector.tpv_u": 256, "detector.tpv_v": 256, "detector.tpv_d": 256})
