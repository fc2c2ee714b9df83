"""The command line: sample, catalogue, and errors that name the key or file."""

import json
from pathlib import Path

from lvs6d.cli import main
from lvs6d.config import field_docs

ROOT = Path(__file__).resolve().parents[1]


def test_sample_writes_scene_json(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sample", "--config", str(ROOT / "scenes" / "default.yaml"), "--scenes", "2",
                 "--seed", "5", "--out", str(out), "--set", "objects.instances_per_category=1"]) == 0
    files = sorted(out.glob("scene_*.json"))
    assert [f.name for f in files] == ["scene_000000.json", "scene_000001.json"]
    d = json.loads(files[0].read_text())
    assert d["seed"] == 5 and d["scene_index"] == 0
    assert 3 <= len(d["objects"]) <= 12 and len(d["frames"]) == 4
    assert d["rig"]["baseline_m"] == 0.13 and d["rig"]["intrinsics"]["fx"] == 1437.195
    for o in d["objects"]:
        assert {"obj_id", "category", "instance", "T_world_from_obj"} <= set(o)
    assert "per scene" in capsys.readouterr().out
    again = tmp_path / "t"
    main(["sample", "--scenes", "2", "--seed", "5", "--out", str(again), "--set", "objects.instances_per_category=1"])
    assert (again / "scene_000001.json").read_bytes() == files[1].read_bytes()


def test_catalogue_lists_and_exports(tmp_path, capsys):
    assert main(["catalogue", "--set", "objects.instances_per_category=2"]) == 0
    out = capsys.readouterr().out
    assert "mug" in out and "teddy_bear" in out and "26 categories, 52 objects" in out
    assert main(["catalogue", "--set", "objects.instances_per_category=2", "--export", "mug",
                 "--out", str(tmp_path)]) == 0
    assert len(list(tmp_path.rglob("*.ply"))) == 2


def test_bad_config_value_exits_2_naming_key(capsys):
    assert main(["sample", "--scenes", "1", "--out", "/tmp/never", "--set", "camera.baseline_m=-1"]) == 2
    assert "camera.baseline_m" in capsys.readouterr().err
    assert main(["render", "--out", "/tmp/never", "--set", "scene.objects_count=3"]) == 2
    assert "scene.objects_count: unknown key" in capsys.readouterr().err
    assert main(["render", "--out", "/tmp/never", "--shard", "3/2"]) == 2
    assert "--shard" in capsys.readouterr().err


def test_configuration_doc_lists_every_key():
    doc = (ROOT / "docs" / "configuration.md").read_text()
    missing = [k for k, *_ in field_docs() if f"`{k}`" not in doc]
    assert not missing, f"docs/configuration.md lacks {missing}"
    from lvs6d.config.evaluators import EVALUATORS
    from lvs6d.config.exporters import EXPORTERS
    from lvs6d.config.renderers import RENDERERS
    from lvs6d.config.sources import SOURCES
    unlisted = [n for reg in (RENDERERS, SOURCES, EXPORTERS, EVALUATORS) for n in reg.names() if f"| `{n}` |" not in doc]
    assert not unlisted, f"docs/configuration.md lacks the registered {unlisted} (scripts/config_doc.py)"
