"""OBJ files cut short (an interrupted download) or whose faces point at missing vertices are
skipped, naming the file and the line, in the GSO and the plain-folder layouts; the real scans,
and legal OBJ variants of them, still pass.

The cut files are the real scissors scan (tests/assets/gso) cut where a download stops: in the
middle of a face line (``f 1``, ``f 12/1``, ``f 12/``), of a vertex line, or with one face
pointing past the vertex, texture-coordinate or normal list.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from testdata import GSO

from lvs6d.cli import main

SCISSORS = "Diamond_Visions_Scissors_Red"
SRC = GSO / SCISSORS / "meshes" / "model.obj"
LINES = SRC.read_bytes().split(b"\n")          # LINES[i] is line i + 1 of the file
FIRST_FACE = next(i for i, line in enumerate(LINES) if line.startswith(b"f "))
N_V = sum(line.startswith(b"v ") for line in LINES)
N_VT = sum(line.startswith(b"vt ") for line in LINES)
N_VN = sum(line.startswith(b"vn ") for line in LINES)
CUT_AT = 15000                                  # lines kept before a cut face line (faces: 10633-17448)
MID = 12000                                     # a face line (1-based) replaced by a broken one


def _cut(keep: int, tail: bytes) -> bytes:
    """The first ``keep`` lines of the scan, then ``tail`` (no newline): a download cut there."""
    return b"\n".join(LINES[:keep]) + b"\n" + tail


def _replace_line(number: int, new: bytes) -> bytes:
    lines = list(LINES)
    assert lines[number - 1].startswith(b"f "), "the replaced line must be a face"
    lines[number - 1] = new
    return b"\n".join(lines)


# id -> (the OBJ's bytes, its broken line, words of the reason)
BROKEN = {
    "cut-at-f-1": (_cut(CUT_AT, b"f 1"), CUT_AT + 1, "face has 1 vertex (file cut short?)"),
    "cut-at-f-12/1": (_cut(CUT_AT, b"f 12/1"), CUT_AT + 1, "face has 1 vertex (file cut short?)"),
    "cut-at-f-12/": (_cut(CUT_AT, b"f 1/1/1 2/2/2 12/"), CUT_AT + 1, "'12/' is cut"),
    "cut-at-f-two-refs": (_cut(CUT_AT, b"f 1/1/1 2/2/2"), CUT_AT + 1, "face has 2 vertices (file cut short?)"),
    "cut-mid-face-ref": (_cut(CUT_AT, b"f 1/1/1 2/2/2 3/3"), CUT_AT + 1, "mixes"),
    "cut-mid-vertex-line": (_cut(2000, b"v -0.012781 0.08"), 2001, "vertex has 2 coordinates (file cut short?)"),
    "cut-mid-vertex-number": (_cut(2000, b"v -0.012781 0.086410 -"), 2001, "not a number"),
    "face-at-vertex-999999": (_replace_line(MID, b"f 999999/1/1 2/2/2 3/3/3"), MID,
                              f"face points at vertex 999999; the file has {N_V}"),
    "face-at-relative-vertex": (_replace_line(MID, b"f -999999/1/1 2/2/2 3/3/3"), MID,
                                f"face points at vertex -999999 (relative); only {N_V} before it"),
    "face-at-texcoord-99999": (_replace_line(MID, b"f 1/1/1 2/99999/2 3/3/3"), MID,
                               f"face points at texture coordinate 99999; the file has {N_VT}"),
    "face-at-normal-99999": (_replace_line(MID, b"f 1/1/1 2/2/2 3/3/99999"), MID,
                             f"face points at normal 99999; the file has {N_VN}"),
}

# Legal variants of the scan: id -> its bytes.
LEGAL = {
    "intact": SRC.read_bytes(),
    "last-face-without-newline": SRC.read_bytes().rstrip(b"\n"),
    "crlf": SRC.read_bytes().replace(b"\n", b"\r\n"),
    "relative-indices": _replace_line(MID, b"f -1/-1/-1 -2/-2/-2 -3/-3/-3"),
    "quad-and-tabs": _replace_line(MID, b"f\t1/1/1  2/2/2\t3/3/3 4/4/4 "),
}


def _gso(tmp_path: Path, data: bytes) -> tuple[Path, Path]:
    """(the source folder, its OBJ): the scan's GSO tree with ``data`` as its model.obj."""
    root = tmp_path / "gso"
    shutil.copytree(GSO / SCISSORS, root / SCISSORS, copy_function=shutil.copyfile)
    for p in [root, *root.rglob("*")]:           # the shared test data is read-only
        p.chmod(0o755 if p.is_dir() else 0o644)
    obj = root / SCISSORS / "meshes" / "model.obj"
    obj.write_bytes(data)
    return root, obj


def _folder(tmp_path: Path, data: bytes) -> tuple[Path, Path]:
    """(the source folder, its OBJ): a flat folder of ``scissors.obj`` (``data``), its MTL and texture."""
    root = tmp_path / "flat"
    root.mkdir()
    shutil.copyfile(GSO / SCISSORS / "meshes" / "model.mtl", root / "model.mtl")
    shutil.copyfile(GSO / SCISSORS / "materials" / "textures" / "texture.png", root / "texture.png")
    obj = root / "scissors.obj"
    obj.write_bytes(data)
    return root, obj


LAYOUTS = {"gso": _gso, "folder": _folder}


def _check(tmp_path: Path, layout: str, data: bytes, capsys) -> tuple[int, str, Path]:
    root, obj = LAYOUTS[layout](tmp_path, data)
    rc = main(["assets", "check", str(root), "--layout", layout, "--set", f"objects.cache_dir={tmp_path / 'cache'}"])
    return rc, capsys.readouterr().out, obj


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("case", BROKEN)
def test_a_cut_or_dangling_obj_is_skipped_naming_the_file_and_the_line(tmp_path, capsys, case, layout):
    data, line, words = BROKEN[case]
    rc, out, obj = _check(tmp_path, layout, data, capsys)
    assert rc == 1, out
    skipped = [s for s in out.splitlines() if s.startswith("SKIPPED: ")]
    assert len(skipped) == 1, out
    assert skipped[0].startswith(f"SKIPPED: {obj}: line {line}: "), skipped[0]
    assert words in skipped[0] and skipped[0].endswith("(skipped)"), skipped[0]
    assert "0 usable, 1 skipped" in out


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("case", LEGAL)
def test_the_real_scan_and_its_legal_variants_pass(tmp_path, capsys, case, layout):
    rc, out, _ = _check(tmp_path, layout, LEGAL[case], capsys)
    assert rc == 0, out
    assert "SKIPPED" not in out and "1 usable, 0 skipped, 0 untextured" in out, out
    row = next(s for s in out.splitlines() if s.startswith("scissors "))
    faces = 6816 + (case == "quad-and-tabs")     # the quad is two triangles
    assert f" {faces} yes " in row, row          # every face kept, textured


def test_a_cut_obj_is_never_rendered(tmp_path):
    """A render of the cut scan's source is refused (no usable asset), naming the file and line."""
    root, obj = _gso(tmp_path, BROKEN["cut-at-f-12/1"][0])
    from lvs6d.catalogue import build_catalogue, require_usable
    from lvs6d.config import ObjectsConfig

    cat = build_catalogue(ObjectsConfig.of(catalogue="gso", gso={"dir": str(root)}, cache_dir=str(tmp_path / "cache")))
    assert cat.keys() == []
    with pytest.raises(ValueError, match=rf"all 1 skipped as bad \({obj}: line {CUT_AT + 1}: face has 1 vertex"):
        require_usable(cat)


# -- the line checks, on small OBJ texts ------------------------------------------------------

HEAD = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\n"


@pytest.mark.parametrize("text", [
    b"f 1 2 3\n", b"f 1 2 3", b"f 1/1 2/2 3/3\n", b"f 1//1 2//1 3//1\n", b"f 1/1/1 2/2/1 3/3/1 4/1/1\n",
    b"f -4 -3 -2\n", b"f -1/-1/-1 -2/-2/-1 -3/-3/-1", b"# comment\nf 1 2 3\n\n\n", b"f 1 2 3\r\n",
    b"g part\ns off\nusemtl m\nf 1 2 3\nl 1 2\np 1\n", b"f 1 2 3\nv 1 1 1", b"f 1 2 3\nvt 0.5",
    b"f 1 2 3 \n", b"f 1 2 3\n# cut comm", b"f 1 2 3\nusem",
], ids=lambda t: t.decode().replace("\n", "|"))
def test_legal_obj_lines_pass(text):
    from lvs6d.catalogue.obj_integrity import obj_problem

    assert obj_problem(HEAD + text) is None


@pytest.mark.parametrize("text, problem", [
    (b"f 1", "line 9: face has 1 vertex (file cut short?)"),
    (b"f", "line 9: face has 0 vertices (file cut short?)"),
    (b"f 1 2\nf 1 2 3\n", "line 9: face has 2 vertices"),
    (b"f 1 2 5\n", "line 9: face points at vertex 5; the file has 4"),
    (b"f 1 2 0\n", "line 9: face vertex '0': OBJ indices start at 1"),
    (b"f 1 2 -5\n", "line 9: face points at vertex -5 (relative); only 4 before it"),
    (b"f 1/1 2/2 3/4\n", "line 9: face points at texture coordinate 4; the file has 3"),
    (b"f 1//1 2//1 3//2\n", "line 9: face points at normal 2; the file has 1"),
    (b"f 1/1/1 2/2/1 3/", "line 9: face vertex '3/' is cut (file cut short?)"),
    (b"f 1/1/1 2/2/1 3//", "line 9: face vertex '3//' is cut (file cut short?)"),
    (b"f 1/1/1 2/2/1 3/3\n", "line 9: face mixes vertex forms '1/1/1' and '3/3'"),
    (b"f 1 2 x\n", "line 9: face vertex 'x' is not an OBJ vertex reference"),
    (b"f 1 2 3-\n", "line 9: face vertex '3-' is not an OBJ vertex reference"),
    (b"f 1 2 /3\n", "line 9: face vertex '/3' is not an OBJ vertex reference"),
    (b"f 1/1/1/1 2/2/1 3/3/1\n", "line 9: face vertex '1/1/1/1' is not an OBJ vertex reference"),
    (b"v 1 2", "line 9: vertex has 2 coordinates (file cut short?)"),
    (b"v 1 2 3e", "line 9: vertex coordinate '3e' is not a number (file cut short?)"),
    (b"vn 1 2", "line 9: normal has 2 coordinates (file cut short?)"),
    (b"vt", "line 9: texture coordinate has 0 coordinates (file cut short?)"),
    (b"v 1 2\nf 1 2 3\n", "line 9: vertex has 2 coordinates"),
], ids=lambda t: t.decode().replace("\n", "|") if isinstance(t, bytes) else "")
def test_broken_obj_lines_are_named(text, problem):
    from lvs6d.catalogue.obj_integrity import obj_problem

    assert obj_problem(HEAD + text) == problem
