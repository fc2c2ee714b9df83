"""Scanned sources on the real GSO test models and on fixture trees built from them:
textures, metric sizes, centring, cache, bad assets, OmniObject3D / folder layouts, combining."""

from __future__ import annotations

import dataclasses
import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from testdata import GSO, UNTEXTURED

from lvs6d.catalogue import build_catalogue, catalogue_problems
from lvs6d.catalogue.categories import build_category_table, name_words
from lvs6d.catalogue.prepare import BadAssetError, PrepareOptions, decimate_textured, prepare_mesh, read_source_mesh
from lvs6d.config import ObjectsConfig

MODELS = sorted(p.parent.parent.name for p in GSO.glob("*/meshes/model.obj"))
assert len(MODELS) == 6, f"the six GSO test models are not all in {GSO}"


def _cfg(tmp_path, **kw) -> ObjectsConfig:
    base = dict(catalogue="gso", gso={"dir": str(GSO)}, cache_dir=str(tmp_path / "cache"))
    base.update(kw)
    return ObjectsConfig.of(**base)


@pytest.fixture(scope="module")
def gso_catalogue(tmp_path_factory):
    return build_catalogue(_cfg(tmp_path_factory.mktemp("gso")))


def test_every_gso_model_loads_textured_except_the_one_without_texture(gso_catalogue, caplog):
    keys = gso_catalogue.keys()
    assert sorted(k.instance for k in keys) == MODELS
    for k in keys:
        a = gso_catalogue.load(k)
        tex = a.mesh.visual.kind == "texture"
        assert tex == (k.instance != UNTEXTURED), k
        if tex:
            uv = np.asarray(a.mesh.visual.uv)
            assert uv.shape == (len(a.mesh.vertices), 2)
            assert np.isfinite(uv).all() and uv.min() >= -0.01 and uv.max() <= 1.01
            img = np.asarray(a.mesh.visual.material.image)
            assert img.ndim == 3 and img.shape[2] == 3 and img.std() > 1.0      # a real picture
    probs = catalogue_problems(gso_catalogue)
    assert [(p.key.instance, p.action) for p in probs] == [(UNTEXTURED, "untextured")]
    assert "texture.png" in probs[0].reason and UNTEXTURED in probs[0].path


def test_sizes_are_metric_plausible_and_centred(gso_catalogue):
    table = build_category_table()
    for k in gso_catalogue.keys():
        a = gso_catalogue.load(k)
        lo, hi = table.size_range_m(k.category)
        assert lo <= a.size_m.max() <= hi, (k, a.size_m)
        assert 0.01 < a.size_m.max() < 0.5                       # household objects, metres
        b = a.mesh.bounds
        assert np.allclose((b[0] + b[1]) / 2, 0.0, atol=1e-9)    # origin at the AABB centre
        assert a.source_path.endswith("model.obj") and Path(a.source_path).is_file()
    # The raw files are in metres: the prepared size equals the file's.
    k = next(k for k in gso_catalogue.keys() if k.category == "scissors")
    raw = trimesh.load(GSO / k.instance / "meshes" / "model.obj", force="mesh", process=False)
    assert np.allclose(gso_catalogue.load(k).size_m, raw.extents, rtol=1e-9)


def test_gso_categories_from_the_table_keywords_and_metadata():
    t = build_category_table()
    assert t.category_of("Diamond_Visions_Scissors_Red") == "scissors"
    assert t.category_of("Threshold_Porcelain_Coffee_Mug_All_Over_Bead_White") == "mug"
    assert t.category_of("Some_Unknown_Thing", "Shoe") == "shoe"
    assert t.category_of("Some_Unknown_Thing") == "object"
    assert name_words("KitchenAidMixer_Red") == ("kitchen", "aid", "mixer", "red")


def test_user_category_table_is_merged_over_the_bundled_one(tmp_path):
    user = tmp_path / "table.yaml"
    user.write_text("models:\n  Diamond_Visions_Scissors_Red: shears\nsizes_m:\n  shears: [0.1, 0.3]\n")
    t = build_category_table(user)
    assert t.category_of("Diamond_Visions_Scissors_Red") == "shears"
    assert t.size_range_m("shears") == (0.1, 0.3)
    assert t.category_of("Craftsman_Grip_Screwdriver_Phillips_Cushion") == "screwdriver"
    user.write_text("sizes_m:\n  shears: [0.3, 0.1]\n")
    with pytest.raises(ValueError, match=r"table.yaml: sizes_m.shears"):
        build_category_table(user)


def test_cache_is_hit_on_a_second_run(tmp_path):
    cfg = _cfg(tmp_path)
    first = build_catalogue(cfg)
    first.keys()
    assert first.report.prepared == len(MODELS) and first.report.cached == 0
    second = build_catalogue(cfg)
    second.keys()
    assert second.report.cached == len(MODELS) and second.report.prepared == 0
    for k in first.keys():
        a, b = first.load(k), second.load(k)
        assert np.array_equal(a.mesh.vertices, b.mesh.vertices) and np.array_equal(a.mesh.faces, b.mesh.faces)
    # Changing an option (the face budget) is a new cache key.
    third = build_catalogue(dataclasses.replace(cfg, max_faces=3000))
    third.keys()
    assert third.report.prepared == len(MODELS)
    for k in third.keys():
        a = third.load(k)
        assert len(a.mesh.faces) <= 3000 * 1.05
        assert (a.mesh.visual.kind == "texture") == (k.instance != UNTEXTURED)
        assert np.allclose(a.size_m, first.load(k).size_m, rtol=0.05)


def _copy_model(src_name: str, dst: Path) -> Path:
    shutil.copytree(GSO / src_name, dst, copy_function=shutil.copyfile)
    for p in [dst, *dst.rglob("*")]:            # the shared test data is read-only
        p.chmod(0o755 if p.is_dir() else 0o644)
    return dst / "meshes" / "model.obj"


def test_bad_assets_are_reported_and_skipped_and_the_rest_go_on(tmp_path, caplog):
    root = tmp_path / "gso"
    root.mkdir()
    for name in ("Diamond_Visions_Scissors_Red", "Magnifying_Glassassrt"):
        _copy_model(name, root / name)
    obj = _copy_model("Craftsman_Grip_Screwdriver_Phillips_Cushion", root / "Truncated_Screwdriver")
    data = obj.read_bytes()
    obj.write_bytes(data[: len(data) // 2])                           # cut before the faces
    nan = _copy_model("Kingston_DT4000MR_G2_Management_Ready_USB_64GB", root / "Nan_USB")
    text = nan.read_text().replace("\nv ", "\nv nan ", 1)
    nan.write_text(text)
    flat = root / "Flat_Box" / "meshes"
    flat.mkdir(parents=True)
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    box.vertices[:, 2] = 0.0
    box.export(flat / "model.obj")
    huge = root / "Huge_Box" / "meshes"
    huge.mkdir(parents=True)
    trimesh.creation.box((80.0, 50.0, 40.0)).export(huge / "model.obj")   # 80 m in metres
    with caplog.at_level(logging.WARNING, logger="lvs6d.catalogue"):
        cat = build_catalogue(_cfg(tmp_path, gso={"dir": str(root)}))
        keys = cat.keys()
    assert sorted(k.instance for k in keys) == ["Diamond_Visions_Scissors_Red", "Magnifying_Glassassrt"]
    reasons = {p.key.instance: p.reason for p in cat.problems() if p.action == "skipped"}
    assert set(reasons) == {"Truncated_Screwdriver", "Nan_USB", "Flat_Box", "Huge_Box"}
    assert "no faces" in reasons["Truncated_Screwdriver"] or "unreadable" in reasons["Truncated_Screwdriver"]
    assert "NaN" in reasons["Nan_USB"] or "unreadable" in reasons["Nan_USB"]
    assert "zero volume" in reasons["Flat_Box"]
    assert "absurd size" in reasons["Huge_Box"]
    logged = caplog.text
    for name in reasons:
        assert name in logged                                 # the warning names the file
    assert "4 of 6 assets skipped" in logged                  # and the summary lists them


def test_map_kd_options_are_skipped_when_finding_the_texture(tmp_path):
    obj = _copy_model("Diamond_Visions_Scissors_Red", tmp_path / "m")
    mtl = obj.with_suffix(".mtl")
    mtl.write_text("newmtl material_0\nmap_Kd -s 1 1 1 -bm 0.5 texture.png\n")
    src = read_source_mesh(obj, [tmp_path / "m" / "materials" / "textures"])
    assert src.texture_problem is None and src.texture_path.endswith("texture.png")
    assert src.mesh.visual.kind == "texture"


def test_missing_texture_can_skip_instead(tmp_path):
    cat = build_catalogue(_cfg(tmp_path, missing_texture="skip"))
    assert UNTEXTURED not in {k.instance for k in cat.keys()}
    assert [p.action for p in cat.problems()] == ["skipped"]


def test_unit_auto_detects_mm_and_cm_files(tmp_path):
    src = read_source_mesh(GSO / "Diamond_Visions_Scissors_Red" / "meshes" / "model.obj",
                           [GSO / "Diamond_Visions_Scissors_Red" / "materials" / "textures"])
    for factor, unit in ((1000.0, "mm"), (100.0, "cm"), (1.0, "m")):
        m = src.mesh.copy()
        m.vertices = m.vertices * factor
        from lvs6d.catalogue.prepare import SourceMesh
        p = prepare_mesh(SourceMesh(m, src.texture_path, None), "scissors.obj",
                         PrepareOptions(unit="auto", size_range_m=(0.08, 0.30)))
        assert p.unit == unit
        assert np.isclose(p.mesh.extents.max(), 0.209569, rtol=1e-6)
    with pytest.raises(BadAssetError, match="absurd size"):
        prepare_mesh(SourceMesh(src.mesh.copy(), None, None), "scissors.obj",
                     PrepareOptions(unit="mm", size_range_m=(0.08, 0.30)))


def test_decimation_keeps_the_face_budget_and_the_texture():
    d = GSO / "BIA_Cordon_Bleu_White_Porcelain_Utensil_Holder_900028"
    src = read_source_mesh(d / "meshes" / "model.obj", [d / "materials" / "textures"])
    mesh = src.mesh
    out = decimate_textured(mesh, 3000)
    assert len(out.faces) <= 3000 * 1.05 and len(out.faces) > 1000
    assert out.visual.kind == "texture" and len(out.visual.uv) == len(out.vertices)
    assert np.allclose(out.extents, mesh.extents, rtol=0.05)
    # Texture colours at the decimated surface match the original's: sample both at points.
    def mean_colour(m):
        pts, fid = trimesh.sample.sample_surface(m, 4000, seed=0)
        return np.asarray(m.visual.to_color().vertex_colors)[m.faces[fid, 0], :3].mean(axis=0)
    assert np.abs(mean_colour(out) - mean_colour(mesh)).max() < 12.0      # 8-bit codes


def _omni_tree(root: Path) -> Path:
    """raw_scans/<category>/<category>_<id>/Scan/Scan.obj built from the GSO scans (in cm)."""
    for cat, inst, name in (("scissors", "scissors_001", "Diamond_Visions_Scissors_Red"),
                            ("scissors", "scissors_002", "Diamond_Visions_Scissors_Red"),
                            ("screwdriver", "screwdriver_001", "Craftsman_Grip_Screwdriver_Phillips_Cushion")):
        scan = root / "raw_scans" / cat / inst / "Scan"
        scan.mkdir(parents=True)
        m = trimesh.load(GSO / name / "meshes" / "model.obj", force="mesh", process=False)
        lines = (GSO / name / "meshes" / "model.obj").read_text().splitlines()
        out = []
        for ln in lines:
            if ln.startswith("v "):
                x, y, z = (float(t) * 100.0 for t in ln.split()[1:4])
                ln = f"v {x:.6f} {y:.6f} {z:.6f}"
            elif ln.startswith("mtllib"):
                ln = "mtllib Scan.mtl"
            out.append(ln)
        (scan / "Scan.obj").write_text("\n".join(out) + "\n")
        (scan / "Scan.mtl").write_text("newmtl material_0\nmap_Kd Scan.jpg\n")
        from PIL import Image
        Image.open(GSO / name / "materials" / "textures" / "texture.png").convert("RGB").save(scan / "Scan.jpg")
        del m
    return root


def test_omniobject3d_layout_takes_categories_from_folders_and_detects_cm(tmp_path):
    root = _omni_tree(tmp_path / "omni")
    cat = build_catalogue(ObjectsConfig.of(catalogue="omni", omni={"dir": str(root)}, cache_dir=str(tmp_path / "c")))
    keys = cat.keys()
    assert [(k.source, k.category, k.instance) for k in keys] == [
        ("omni", "scissors", "scissors_001"), ("omni", "scissors", "scissors_002"),
        ("omni", "screwdriver", "screwdriver_001")]
    for k in keys:
        a = cat.load(k)
        assert a.mesh.visual.kind == "texture"
        assert cat.asset_meta(k)["unit"] == "cm"
        assert 0.15 < a.size_m.max() < 0.3


def test_plain_folder_layout_with_several_formats(tmp_path):
    root = tmp_path / "folder"
    (root / "box" / "small").mkdir(parents=True)
    trimesh.creation.box((0.1, 0.06, 0.04)).export(root / "box" / "small" / "mesh.stl")
    (root / "box" / "big").mkdir(parents=True)
    trimesh.creation.box((200.0, 100.0, 50.0)).export(root / "box" / "big" / "mesh.ply")   # mm
    (root / "ball" / "a").mkdir(parents=True)
    trimesh.creation.icosphere(subdivisions=3, radius=0.05).export(root / "ball" / "a" / "ball.glb")
    (root / "ball" / "empty").mkdir(parents=True)                              # no mesh: ignored
    d = GSO / "Diamond_Visions_Scissors_Red"
    scissors = read_source_mesh(d / "meshes" / "model.obj", [d / "materials" / "textures"]).mesh
    (root / "scissors" / "red").mkdir(parents=True)
    scissors.export(root / "scissors" / "red" / "scissors.glb")               # texture embedded
    cfg = ObjectsConfig.of(catalogue="folder", folder={"dir": str(root)}, cache_dir=str(tmp_path / "c"))
    cat = build_catalogue(cfg)
    keys = cat.keys()
    assert [(k.category, k.instance) for k in keys] == [("ball", "a"), ("box", "big"), ("box", "small"),
                                                        ("scissors", "red")]
    red = cat.load(keys[-1])
    assert red.mesh.visual.kind == "texture" and np.allclose(red.size_m, scissors.extents, rtol=1e-6)
    img = np.asarray(red.mesh.visual.material.image)
    assert img.shape[2] == 3 and img.std() > 1.0
    sizes = {k.instance: cat.load(k).size_m for k in keys}
    assert np.allclose(sizes["big"], [0.2, 0.1, 0.05])
    assert np.allclose(sizes["small"], [0.1, 0.06, 0.04])
    assert np.isclose(sizes["a"].max(), 0.1, rtol=0.02)
    assert all(cat.load(k).watertight for k in keys)


def test_combined_sources_have_stable_deterministic_ids(tmp_path):
    cfg = ObjectsConfig.of(catalogue="combined", sources=("gso", "procedural"), gso={"dir": str(GSO)},
                        cache_dir=str(tmp_path / "c"), instances_per_category=1,
                        categories=("scissors", "shoe", "mug"))
    cat = build_catalogue(cfg)
    keys = cat.keys()
    assert [(k.source, k.category) for k in keys] == [("gso", "scissors"), ("gso", "shoe"),
                                                      ("procedural", "mug"), ("procedural", "scissors")]
    assert [cat.obj_id(k) for k in keys] == [1, 2, 3, 4]
    again = build_catalogue(cfg)
    assert again.keys() == keys
    assert again.load(keys[2]).mesh.vertices.tobytes() == cat.load(keys[2]).mesh.vertices.tobytes()
    with pytest.raises(ValueError, match="objects.sources"):
        build_catalogue(ObjectsConfig(catalogue="combined"))


def test_assets_check_command_reports_and_exits_non_zero_on_skips(tmp_path, capsys):
    from lvs6d.cli import main
    cache = f"objects.cache_dir={tmp_path / 'c'}"
    assert main(["assets", "check", str(GSO), "--set", cache]) == 0
    out = capsys.readouterr().out
    assert "gso layout" in out and all(m[:40] in out for m in MODELS)
    assert "UNTEXTURED" in out and "6 usable, 0 skipped, 1 untextured" in out
    root = tmp_path / "folder"
    (root / "box" / "ok").mkdir(parents=True)
    trimesh.creation.box((0.1, 0.1, 0.1)).export(root / "box" / "ok" / "m.ply")
    (root / "box" / "broken").mkdir(parents=True)
    (root / "box" / "broken" / "m.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n")
    assert main(["assets", "check", str(root), "--set", cache]) == 1
    out = capsys.readouterr().out
    assert "folder layout" in out and "SKIPPED" in out and "broken" in out and "1 usable, 1 skipped" in out


def test_a_folder_of_only_bad_assets_is_refused_naming_it_and_the_first_reasons(tmp_path):
    from lvs6d.catalogue import require_usable
    from lvs6d.catalogue.scanned import REASONS_SHOWN

    root = tmp_path / "gso"
    root.mkdir()
    with pytest.raises(ValueError, match=rf"objects.gso.dir: {root} holds no usable asset: no mesh found "
                                         r"\(expected <model>/meshes/model.obj\); see `lvs6d assets check"):
        require_usable(build_catalogue(_cfg(tmp_path, gso={"dir": str(root)})))
    for i in range(REASONS_SHOWN + 1):
        (root / f"Not_A_Mesh_{i}" / "meshes").mkdir(parents=True)
        (root / f"Not_A_Mesh_{i}" / "meshes" / "model.obj").write_text("this is not a mesh\n")
    with pytest.raises(ValueError) as err:
        require_usable(build_catalogue(_cfg(tmp_path, gso={"dir": str(root)})))
    msg = str(err.value)
    assert "\n" not in msg and f"all {REASONS_SHOWN + 1} skipped as bad" in msg and "; 1 more)" in msg
    assert msg.count("no faces") == REASONS_SHOWN and f"lvs6d assets check {root} --layout gso" in msg
    require_usable(build_catalogue(_cfg(tmp_path)))      # the real models: nothing raised
