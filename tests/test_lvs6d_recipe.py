"""scenes/lvs6d.yaml, the LVS6D recipe (docs/lvs6d.md): it loads through the config builder once
its three folders exist, asks for what the recipe says (Cycles at 1920 x 1200, GSO + OmniObject3D,
HDRIs, unseen test instances, shard output), refuses to load while a folder is missing, and a
tiny render of it (the rasteriser, 64 x 40, real GSO scans) writes a shard set that validates."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import pytest
from testdata import GSO, HDRI

from lvs6d.cli import main
from lvs6d.config import ConfigError, build_config
from lvs6d.config.fields import set_dotted
from lvs6d.dataset import layout as L

RECIPE = Path(__file__).resolve().parents[1] / "scenes" / "lvs6d.yaml"


def _omni_copy(root: Path) -> Path:
    """An OmniObject3D-shaped tree (raw_scans/<category>/<category>_<id>/Scan/Scan.obj) of two
    GSO scans, metres, untextured."""
    for cat, name in (("scissors", "Diamond_Visions_Scissors_Red"),
                      ("screwdriver", "Craftsman_Grip_Screwdriver_Phillips_Cushion")):
        scan = root / "raw_scans" / cat / f"{cat}_001" / "Scan"
        scan.mkdir(parents=True)
        lines = (GSO / name / "meshes" / "model.obj").read_text().splitlines()
        (scan / "Scan.obj").write_text("\n".join(ln for ln in lines if not ln.startswith(("mtllib", "usemtl"))) + "\n")
    return root


@pytest.fixture
def folders(tmp_path) -> dict[str, str]:
    hdris = tmp_path / "hdris"
    hdris.mkdir()
    shutil.copy(HDRI, hdris / HDRI.name)
    return {"objects.gso.dir": str(GSO), "objects.omni.dir": str(_omni_copy(tmp_path / "omni")),
            "render.hdri_dir": str(hdris), "objects.cache_dir": str(tmp_path / "cache")}


def test_the_recipe_loads_and_says_what_lvs6d_is(folders):
    overrides: dict = {}
    for key, value in folders.items():
        set_dotted(overrides, key.split("."), value, key)
    cfg = build_config(RECIPE, overrides)
    assert (cfg.camera.width_px, cfg.camera.height_px) == (1920, 1200)
    assert cfg.render.renderer == "blender" and cfg.render.environment == "hdri"
    assert cfg.objects.catalogue == "combined" and tuple(cfg.objects.sources) == ("gso", "omni")
    assert cfg.output.layout == "webdataset" and cfg.splits.unseen_fraction > 0
    assert cfg.scene.frames_per_scene == 4          # docs/lvs6d.md: 100,000 scenes for 0.4M pairs


def test_the_recipe_refuses_to_load_without_its_folders():
    if Path("/data/gso").is_dir():
        pytest.skip("this machine has /data/gso")
    with pytest.raises(ConfigError, match="objects.gso.dir"):
        build_config(RECIPE)


@pytest.mark.skipif(importlib.util.find_spec("pyrender") is None, reason="pyrender is not installed")
def test_a_tiny_render_of_the_recipe_writes_valid_shards(folders, tmp_path):
    out = tmp_path / "lvs6d"
    sets = [a for k, v in folders.items() for a in ("--set", f"{k}={v}")]
    assert main(["render", "--config", str(RECIPE), "--out", str(out), "--scenes", "1", "--frames-per-scene", "1",
                 "--renderer", "pyrender", "--resolution", "64x40", "--quiet", "--set", "scene.objects_min=2",
                 "--set", "scene.objects_max=3", "--set", "splits.unseen_fraction=0", *sets]) == 0
    assert (out / L.SHARDS_DIR / "train-index.json").is_file() and not (out / "train").exists()
    assert main(["validate", str(out)]) == 0
