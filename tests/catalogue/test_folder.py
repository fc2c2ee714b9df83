"""The plain-folder source on trees built from the real GSO test meshes: flat files, model folders
as YCB and robotics repositories ship them, category folders as before, and a reason for every
mesh file or folder it does not use."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from testdata import GSO

from lvs6d.catalogue import build_catalogue, require_usable
from lvs6d.catalogue.prepare import MESH_SUFFIXES, read_source_mesh
from lvs6d.cli import main
from lvs6d.config import ObjectsConfig

MODELS = sorted(p.parent.parent.name for p in GSO.glob("*/meshes/model.obj"))
SCISSORS, SCREWDRIVER, MAGNIFIER = ("Diamond_Visions_Scissors_Red", "Craftsman_Grip_Screwdriver_Phillips_Cushion",
                                    "Magnifying_Glassassrt")


def _folder_cfg(root: Path, tmp_path: Path, **kw) -> ObjectsConfig:
    return ObjectsConfig.of(catalogue="folder", folder={"dir": str(root)}, cache_dir=str(tmp_path / "cache"), **kw)


def _copy(src: Path, dst: Path) -> Path:
    """A writable copy of a file of the (read-only) test assets."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    dst.chmod(0o644)
    return dst


def _copy_tree(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, copy_function=shutil.copyfile)
    for p in [dst, *dst.rglob("*")]:            # the shared test data is read-only
        p.chmod(0o755 if p.is_dir() else 0o644)
    return dst


def _textured_obj(model: str, dst: Path, texture_name: str = "texture.png") -> Path:
    """``dst`` (an OBJ) with its own MTL beside it naming ``texture_name``, also beside it."""
    src = GSO / model / "meshes" / "model.obj"
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(src.read_text().replace("mtllib model.mtl", f"mtllib {dst.stem}.mtl"))
    dst.with_suffix(".mtl").write_text(f"newmtl material_0\nmap_Kd {texture_name}\n")
    _copy(GSO / model / "materials" / "textures" / "texture.png", dst.parent / texture_name)
    return dst


def _mesh_files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in MESH_SUFFIXES}


def test_assets_check_on_a_flat_folder_of_the_test_meshes_lists_every_model(tmp_path, capsys):
    root = tmp_path / "flat"
    for name in MODELS:
        _copy(GSO / name / "meshes" / "model.obj", root / f"{name}.obj")
    (root / "README.txt").write_text("six GSO meshes\n")               # not a mesh: no line for it
    assert main(["assets", "check", str(root), "--set", f"objects.cache_dir={tmp_path / 'cache'}"]) == 0
    out = capsys.readouterr().out
    assert f"{root}: folder layout (6 flat files), 6 assets" in out
    assert all(name[:44] in out for name in MODELS)
    assert "6 usable, 0 skipped, 0 untextured, 0 files or folders not used, 0 of category 'object'" in out
    assert "README" not in out and "UNUSED" not in out and "OBJECT" not in out
    # The same files give the same categories and sizes as the GSO source.
    flat = build_catalogue(_folder_cfg(root, tmp_path))
    gso = build_catalogue(ObjectsConfig.of(catalogue="gso", gso={"dir": str(GSO)}, cache_dir=str(tmp_path / "cache")))
    assert {k.instance: k.category for k in flat.keys()} == {k.instance: k.category for k in gso.keys()}
    for k in flat.keys():
        g = next(x for x in gso.keys() if x.instance == k.instance)
        assert flat.load(k).size_m.tolist() == pytest.approx(gso.load(g).size_m.tolist(), rel=1e-9)


def test_model_folders_as_ycb_and_robotics_repositories_ship_them(tmp_path):
    root = tmp_path / "ycb"
    # YCB: <model>/google_16k/textured.obj (+ texture_map.png), other resolutions beside it.
    _textured_obj(SCISSORS, root / "037_scissors" / "google_16k" / "textured.obj", "texture_map.png")
    src = GSO / SCISSORS / "meshes" / "model.obj"
    read_source_mesh(src).mesh.export(root / "037_scissors" / "google_16k" / "nontextured.ply")
    _copy(src, root / "037_scissors" / "poisson" / "textured.obj")
    # GSO-like: <model>/meshes/model.obj with materials/textures/texture.png.
    _copy_tree(GSO / SCREWDRIVER, root / "043_phillips_screwdriver")
    # Meshes directly in the model folder; the collision mesh sorts first by name but is not used.
    _textured_obj(MAGNIFIER, root / "magnifying_glass_01" / "textured.obj")
    _copy(GSO / MAGNIFIER / "meshes" / "model.obj", root / "magnifying_glass_01" / "textured_simple.obj")
    _copy(GSO / MAGNIFIER / "meshes" / "model.obj", root / "magnifying_glass_01" / "collision.obj")
    (root / "no_mesh_here").mkdir()
    (root / "no_mesh_here" / "kinbody.xml").write_text("<KinBody/>\n")

    cat = build_catalogue(_folder_cfg(root, tmp_path))
    keys = cat.keys()
    assert [(k.category, k.instance) for k in keys] == [("magnifying_glass", "magnifying_glass_01"),
                                                        ("scissors", "037_scissors"),
                                                        ("screwdriver", "043_phillips_screwdriver")]
    used = {k.instance: Path(cat.load(k).source_path).relative_to(root).as_posix() for k in keys}
    assert used == {"037_scissors": "037_scissors/google_16k/textured.obj",
                    "043_phillips_screwdriver": "043_phillips_screwdriver/meshes/model.obj",
                    "magnifying_glass_01": "magnifying_glass_01/textured.obj"}
    assert all(cat.load(k).mesh.visual.kind == "texture" for k in keys)   # each found its texture
    assert cat.layout == "folder layout (3 model folders)"
    reasons = {u.path.relative_to(root).as_posix(): u.reason for u in cat.unused}
    ycb = "a second mesh of model 037_scissors: google_16k/textured.obj was used"
    glass = "a second mesh of model magnifying_glass_01: textured.obj was used"
    assert reasons == {"037_scissors/google_16k/nontextured.ply": ycb, "037_scissors/poisson/textured.obj": ycb,
                       "magnifying_glass_01/collision.obj": glass, "magnifying_glass_01/textured_simple.obj": glass,
                       "no_mesh_here": reasons["no_mesh_here"]}
    assert reasons["no_mesh_here"].startswith("no mesh file in it")
    # Every mesh file under the root is used or has its reason.
    assert _mesh_files(root) == {Path(cat.load(k).source_path) for k in keys} | {u.path for u in cat.unused
                                                                                 if u.path.is_file()}


def _category_tree(root: Path) -> None:
    for category, instance, model in (("scissors", "red", SCISSORS), ("scissors", "red_2", SCISSORS),
                                      ("screwdriver", "craftsman", SCREWDRIVER)):
        _copy(GSO / model / "meshes" / "model.obj", root / category / instance / "model.obj")


def test_category_folders_keep_their_assets_and_ids_when_stray_files_are_added(tmp_path):
    root = tmp_path / "meshes"
    _category_tree(root)
    before = build_catalogue(_folder_cfg(root, tmp_path))
    keys = before.keys()
    assert [(k.category, k.instance) for k in keys] == [("scissors", "red"), ("scissors", "red_2"),
                                                        ("screwdriver", "craftsman")]
    assert before.layout == "folder layout (2 category folders)" and not before.unused
    # A mesh directly in a category folder, a second mesh in an instance, an empty instance,
    # a mesh too deep: reported, and the assets, their meshes and obj_ids stay as they were.
    _copy(GSO / MAGNIFIER / "meshes" / "model.obj", root / "scissors" / "stray.obj")
    _copy(GSO / MAGNIFIER / "meshes" / "model.obj", root / "scissors" / "red" / "spare.stl")
    (root / "screwdriver" / "empty").mkdir()
    _copy(GSO / MAGNIFIER / "meshes" / "model.obj", root / "screwdriver" / "craftsman" / "parts" / "tip.obj")
    after = build_catalogue(_folder_cfg(root, tmp_path))
    assert after.keys() == keys
    assert [after.obj_id(k) for k in keys] == [before.obj_id(k) for k in keys] == [1, 2, 3]
    assert [after.load(k).source_path for k in keys] == [before.load(k).source_path for k in keys]
    reasons = {u.path.relative_to(root).as_posix(): u.reason for u in after.unused}
    assert set(reasons) == {"scissors/stray.obj", "scissors/red/spare.stl", "screwdriver/empty",
                            "screwdriver/craftsman/parts/tip.obj"}
    assert "category folder scissors/" in reasons["scissors/stray.obj"]
    assert reasons["scissors/red/spare.stl"] == "a second mesh of scissors/red: model.obj was used"
    assert reasons["screwdriver/empty"].startswith("no mesh file in it")
    assert reasons["screwdriver/craftsman/parts/tip.obj"].startswith("deeper than the layouts look")


def test_one_name_twice_keeps_one_asset_and_says_which(tmp_path):
    root = tmp_path / "mixed"
    _copy(GSO / SCISSORS / "meshes" / "model.obj", root / f"{SCISSORS}.obj")         # flat file ...
    _copy_tree(GSO / SCISSORS, root / SCISSORS)                                      # ... and model folder
    _copy(GSO / MAGNIFIER / "meshes" / "model.obj", root / f"{MAGNIFIER}.obj")
    read_source_mesh(GSO / MAGNIFIER / "meshes" / "model.obj").mesh.export(root / f"{MAGNIFIER}.stl")
    cat = build_catalogue(_folder_cfg(root, tmp_path))
    assert [(k.category, k.instance) for k in cat.keys()] == [("magnifying_glass", MAGNIFIER), ("scissors", SCISSORS)]
    assert cat.load(cat.keys()[1]).source_path == str(root / SCISSORS / "meshes" / "model.obj")
    reasons = {u.path.name: u.reason for u in cat.unused}
    folder_mesh = root / SCISSORS / "meshes" / "model.obj"
    assert reasons == {f"{SCISSORS}.obj": f"a second asset scissors/{SCISSORS}: {folder_mesh} was used",
                       f"{MAGNIFIER}.stl": f"a second mesh of model {MAGNIFIER}: {MAGNIFIER}.obj was used"}


def test_a_folder_without_a_usable_mesh_says_why_for_each_file(tmp_path):
    root = tmp_path / "meshes"
    (root / "mug").mkdir(parents=True)                                      # an empty folder
    _copy(GSO / SCISSORS / "meshes" / "model.obj", root / "deep" / "a" / "b" / "scan.obj")
    with pytest.raises(ValueError) as err:
        require_usable(build_catalogue(_folder_cfg(root, tmp_path)))
    msg = str(err.value)
    assert "\n" not in msg and f"objects.folder.dir: {root} holds no usable asset: no mesh found" in msg
    assert f"not used: {root / 'deep' / 'a' / 'b' / 'scan.obj'}: deeper than the layouts look" in msg
    assert f"{root / 'mug'}: no mesh file in it" in msg and f"lvs6d assets check {root} --layout folder" in msg


def test_gso_layout_reports_folders_without_their_model_obj(tmp_path):
    root = tmp_path / "gso"
    _copy_tree(GSO / SCISSORS, root / SCISSORS)
    _copy(GSO / MAGNIFIER / "meshes" / "model.obj", root / "Loose_Model" / "model.obj")
    cat = build_catalogue(ObjectsConfig.of(catalogue="gso", gso={"dir": str(root)}, cache_dir=str(tmp_path / "cache")))
    assert [k.instance for k in cat.keys()] == [SCISSORS]
    assert [(u.path.name, u.reason.split(" (")[0]) for u in cat.unused] == [("Loose_Model", "no meshes/model.obj")]
