"""The layering of docs/architecture.md holds for the real imports of every lvs6d module.

A static check: every module under lvs6d/ is parsed with :mod:`ast` and each of its imports
(top level, inside functions, relative, ``importlib.import_module("lvs6d...")``) is checked
against the layer table read from docs/architecture.md, so the doc and the code cannot drift
apart. A module belongs to the most specific unit of the table (``dataset.writer`` before
``dataset``) and may import its own unit and the units of lower layers only.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "lvs6d"
DOC = ROOT / "docs" / "architecture.md"
BEGIN, END = "<!-- layers:begin -->", "<!-- layers:end -->"


def read_layers(text: str, source: str = "docs/architecture.md") -> dict[str, int]:
    """Unit (dotted path under lvs6d, "lvs6d" for the package's own __init__) -> layer number,
    from the Markdown table between the layer markers: rows ``| N | `unit`, `unit` | ... |``."""
    if BEGIN not in text or END not in text:
        raise ValueError(f"{source}: no layer table (between {BEGIN} and {END})")
    block = text.split(BEGIN, 1)[1].split(END, 1)[0]
    layers: dict[str, int] = {}
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 2 or not cells[0].isdigit():
            continue
        units = re.findall(r"`([^`]+)`", cells[1])
        if not units:
            raise ValueError(f"{source}: layer {cells[0]} lists no `unit`")
        for unit in units:
            if unit in layers:
                raise ValueError(f"{source}: unit {unit!r} is in two layers")
            layers[unit] = int(cells[0])
    if not layers:
        raise ValueError(f"{source}: the layer table has no rows")
    return layers


def module_name(path: Path, package: Path) -> str:
    rel = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(rel[:-1] if rel[-1] == "__init__" else rel)


def _is_module(name: str, package: Path) -> bool:
    base = package.parent.joinpath(*name.split("."))
    # A folder of modules without __init__.py is a (namespace) package too.
    return base.with_suffix(".py").is_file() or (base.is_dir() and any(base.glob("*.py")))


def imports_of(path: Path, package: Path) -> list[tuple[int, str]]:
    """(line, imported module) for every lvs6d import of the file, wherever it is."""
    mod = module_name(path, package)
    here = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    top = package.name
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = here.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for a in node.names:   # from lvs6d.x import y: y may be a module of its own
                sub = f"{base}.{a.name}"
                found.append((node.lineno, sub if _is_module(sub, package) else base))
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None))
              == "import_module" and node.args):
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                found.append((node.lineno, arg.value))
            elif isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.Constant):
                prefix = str(arg.values[0].value)     # f"lvs6d.commands.{name}" -> lvs6d.commands
                found.append((node.lineno, prefix.rpartition(".")[0] if "." in prefix else prefix))
    return sorted({(line, name) for line, name in found if name == top or name.startswith(top + ".")})


def unit_of(module: str, layers: dict[str, int], top: str = "lvs6d") -> str | None:
    """The most specific unit of ``module`` (a dotted name under ``top``), None if none."""
    if module == top:
        return top if top in layers else None
    parts = module.split(".")[1:]
    for n in range(len(parts), 0, -1):
        unit = ".".join(parts[:n])
        if unit in layers:
            return unit
    return None


def check(package: Path, layers: dict[str, int]) -> tuple[list[str], list[str]]:
    """(modules in no layer, imports against the layers), as messages naming file and line."""
    unplaced, against = [], []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package.parent)
        mod = module_name(path, package)
        unit = unit_of(mod, layers, package.name)
        if unit is None:
            unplaced.append(f"{rel}: module {mod} is in no layer of docs/architecture.md")
            continue
        for line, target in imports_of(path, package):
            dest = unit_of(target, layers, package.name)
            if dest is None or dest == unit:
                continue       # unplaced targets are reported as modules of their own
            if layers[dest] >= layers[unit]:
                against.append(f"{rel}:{line}: {unit} (layer {layers[unit]}) imports {target} "
                               f"({dest}, layer {layers[dest]})")
    return unplaced, against


@pytest.fixture(scope="module")
def layers() -> dict[str, int]:
    return read_layers(DOC.read_text())


def test_every_module_is_in_a_layer(layers):
    unplaced, _ = check(PACKAGE, layers)
    assert not unplaced, "\n".join(unplaced)


def test_imports_follow_the_layers(layers):
    _, against = check(PACKAGE, layers)
    assert not against, "imports against docs/architecture.md's layers:\n" + "\n".join(against)


def test_every_unit_of_the_doc_exists(layers):
    missing = [u for u in layers if u != "lvs6d" and not _is_module(f"lvs6d.{u}", PACKAGE)]
    assert not missing, f"docs/architecture.md lists units that are no module of lvs6d: {missing}"


def test_the_checker_finds_upward_and_hidden_imports(tmp_path):
    """The checker itself: imports inside functions, relative ones and import_module strings
    are seen, the most specific unit wins, and an upward or same-layer import is reported."""
    pkg = tmp_path / "lvs6d"
    for rel, text in {"__init__.py": "", "low.py": "def f():\n    from lvs6d import high\n",
                      "high/__init__.py": "from .core import x\n", "high/core.py": "from .. import low\nx = 1\n",
                      "high/top.py": "import importlib\nimportlib.import_module(f'lvs6d.low.{1}')\n"
                                     "from lvs6d.high import core\n",
                      "side.py": "import lvs6d.mid\n", "mid.py": ""}.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(text)
    assert imports_of(pkg / "low.py", pkg) == [(2, "lvs6d.high")]
    assert imports_of(pkg / "high" / "core.py", pkg) == [(1, "lvs6d.low")]
    assert imports_of(pkg / "high" / "top.py", pkg) == [(2, "lvs6d.low"), (3, "lvs6d.high.core")]
    table = ("<!-- layers:begin -->\n| layer | units |\n|---|---|\n| 0 | `lvs6d`, `low` |\n"
             "| 1 | `high`, `mid`, `side` |\n| 2 | `high.top` |\n<!-- layers:end -->\n")
    layers = read_layers(table)
    assert unit_of("lvs6d.high.top", layers) == "high.top" and unit_of("lvs6d.high.core", layers) == "high"
    unplaced, against = check(pkg, layers)
    assert unplaced == []
    assert [a.split(":")[0] for a in against] == ["lvs6d/low.py", "lvs6d/side.py"]
    with pytest.raises(ValueError, match="in two layers"):
        read_layers(table.replace("`mid`", "`low`"))
    with pytest.raises(ValueError, match="no layer table"):
        read_layers("# no table")


# The predictions file (docs/evaluation.md) has one home: its records, reader and writer.
PREDICTIONS_HOME = "dataset/predictions.py"
PREDICTIONS_NAMES = {"PredObject", "PredFrame", "Predictions", "load_predictions", "save_predictions",
                     "predictions_to_json"}


def predictions_definitions(path: Path) -> list[str]:
    """What in one module defines the predictions file a second time: a top-level class,
    function or name of :data:`PREDICTIONS_NAMES`, or a dict display holding the file's header
    keys ``"format"`` and ``"frames"`` (a hand-built predictions document)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in tree.body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            names = [node.name]
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names = [t.id for t in targets if isinstance(t, ast.Name)]
        else:
            names = []
        found += [f"{path.name}:{node.lineno}: defines {n}" for n in names if n in PREDICTIONS_NAMES]
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            keys = {k.value for k in node.keys if isinstance(k, ast.Constant)}
            if {"format", "frames"} <= keys:
                found.append(f"{path.name}:{node.lineno}: builds a predictions document by hand")
    return found


def test_the_predictions_file_is_defined_by_one_module():
    """Only lvs6d/dataset/predictions.py defines the predictions file's records and reads or
    writes it: the baselines, the model, eval and sim import it (no second record type, no
    hand-built document), so the writers cannot drift apart again."""
    assert (PACKAGE / PREDICTIONS_HOME).is_file()
    home = predictions_definitions(PACKAGE / PREDICTIONS_HOME)
    assert len(home) == len(PREDICTIONS_NAMES) + 1, home      # the checker sees the home's own definitions
    bad = [f"lvs6d/{p.relative_to(PACKAGE).parent.as_posix()}/{hit}" for p in sorted(PACKAGE.rglob("*.py"))
           if p.relative_to(PACKAGE).as_posix() != PREDICTIONS_HOME for hit in predictions_definitions(p)]
    assert not bad, (f"the predictions file is lvs6d/{PREDICTIONS_HOME}'s: import its records, "
                     "load_predictions and save_predictions instead of defining them again:\n" + "\n".join(bad))


def test_the_predictions_check_finds_a_second_definition(tmp_path):
    p = tmp_path / "m.py"
    p.write_text("class PredObject:\n    pass\n\ndef f(frames):\n"
                 "    return {'format': 'lvs6d-predictions', 'version': 1, 'frames': frames}\n"
                 "load_predictions = None\n")
    assert [h.split(": ", 1)[1] for h in predictions_definitions(p)] == [
        "defines PredObject", "defines load_predictions", "builds a predictions document by hand"]
    p.write_text("from lvs6d.dataset.predictions import PredObject, save_predictions\n"
                 "scene = {'frames': [], 'objects': []}\n")
    assert predictions_definitions(p) == []
# -- the model package: by role, no import circles ------------------------------------------------

MODEL = PACKAGE / "model"
# The roles of lvs6d.model in the order they may import each other (docs/architecture.md, "The
# model package"): a module imports its own role and the roles before it only. The top level
# (the package itself, ``config``, ``presets``) is the lowest.
MODEL_ROLES = ("", "nets", "io", "infer", "train", "report")


def module_graph(package: Path, under: Path | None = None) -> dict[str, set[str]]:
    """Module -> the modules it imports (:func:`imports_of`: anywhere in the file), for every
    module of ``package`` (the ``lvs6d`` folder) under ``under`` (default: all), edges to those
    modules only; an import of a package counts as one of its ``__init__``."""
    mods = {module_name(p, package): p for p in sorted((under or package).rglob("*.py"))}
    return {m: {t for _, t in imports_of(p, package) if t in mods and t != m} for m, p in mods.items()}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of ``graph``: each strongly connected set of two or more modules
    (Tarjan), sorted, as a sorted list of names."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                found.append(sorted(scc))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def role_of(module: str, prefix: str = "lvs6d.model") -> str:
    """The role of a module of the model package: its first subpackage, "" at the top level."""
    rest = module[len(prefix):].lstrip(".").split(".")
    return rest[0] if len(rest) > 1 and rest[0] in MODEL_ROLES else ""


def test_the_model_package_has_no_import_circle():
    cycles = import_cycles(module_graph(PACKAGE, MODEL))
    assert not cycles, "modules of lvs6d.model that import each other (directly or round a circle):\n" + \
        "\n".join(" <-> ".join(c) for c in cycles)


def test_the_model_roles_import_only_earlier_roles():
    graph = module_graph(PACKAGE, MODEL)
    assert {role_of(m) for m in graph} == set(MODEL_ROLES), "a role of MODEL_ROLES has no module, or a module no role"
    rank = {r: i for i, r in enumerate(MODEL_ROLES)}
    against = [f"{m} ({role_of(m) or 'top'}) imports {t} ({role_of(t) or 'top'})"
               for m, targets in sorted(graph.items()) for t in sorted(targets) if rank[role_of(t)] > rank[role_of(m)]]
    assert not against, f"lvs6d.model's roles import in the order {MODEL_ROLES[1:]} only:\n" + "\n".join(against)


def test_the_cycle_finder_sees_circles_through_functions_and_packages(tmp_path):
    pkg = tmp_path / "lvs6d"
    for rel, text in {"__init__.py": "", "a.py": "from lvs6d import b\n", "b.py": "def f():\n    import lvs6d.c\n",
                      "c.py": "from lvs6d.d import x\n", "d/__init__.py": "from .core import x\n",
                      "d/core.py": "from lvs6d import a\nx = 1\n", "e.py": "from lvs6d import a\n",
                      "f.py": "import lvs6d.g\n", "g.py": "from lvs6d import f\n"}.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(text)
    graph = module_graph(pkg)
    assert graph["lvs6d.b"] == {"lvs6d.c"} and graph["lvs6d.c"] == {"lvs6d.d"}
    assert import_cycles(graph) == [["lvs6d.a", "lvs6d.b", "lvs6d.c", "lvs6d.d", "lvs6d.d.core"],
                                    ["lvs6d.f", "lvs6d.g"]]
    assert import_cycles({"x": {"y"}, "y": set()}) == []


# Imports at module top (issue 34): an lvs6d module imported inside a function must be one whose
# import pulls in an optional or heavy library (torch, Blender, OpenGL, the mesh and image
# stacks, ...), directly or through the lvs6d modules it imports at its top; everything else is
# imported at the top of the module, where a reader sees a module's dependencies at once.
HEAVY_LIBRARIES = {
    "torch", "torchvision", "bpy", "pyrender", "OpenGL", "ray", "coacd", "vhacdx", "pycocotools", "mcubes",
    "open_clip", "matplotlib", "rerun", "mujoco", "trimesh", "scipy", "cv2", "manifold3d", "PIL", "rich",
    "imageio", "OpenEXR", "open3d", "igl", "webdataset", "datasets"}


def _top_level_imports(path: Path) -> tuple[set[str], set[str]]:
    """(lvs6d modules, other top-level packages) a module imports at its top level."""
    ours, others = set(), set()
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in tree.body:
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        for n in names:
            if n == "lvs6d" or n.startswith("lvs6d."):
                ours.add(n if _is_module(n, PACKAGE) else n.rpartition(".")[0])
            else:
                others.add(n.split(".")[0])
    return ours, others


def heavy_libraries_of() -> dict[str, set[str]]:
    """lvs6d module -> the heavy libraries importing it loads (through its top-level imports,
    its packages' ``__init__`` and theirs)."""
    paths = {module_name(p, PACKAGE): p for p in PACKAGE.rglob("*.py")}
    direct = {m: _top_level_imports(p) for m, p in paths.items()}
    out: dict[str, set[str]] = {}
    for start in paths:
        seen, todo, libs = set(), [start], set()
        while todo:
            m = todo.pop()
            if m in seen or m not in direct:
                continue
            seen.add(m)
            ours, others = direct[m]
            libs |= others & HEAVY_LIBRARIES
            parts = m.split(".")
            todo += [*ours, *(".".join(parts[:i]) for i in range(1, len(parts)))]
        out[start] = libs
    return out


def test_imports_are_at_module_top_unless_they_load_a_heavy_library():
    heavy = heavy_libraries_of()
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        here = module_name(path, PACKAGE)
        tree = ast.parse(path.read_text(), filename=str(path))
        top_nodes = set(map(id, tree.body))
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)) or id(node) in top_nodes:
                continue
            if isinstance(node, ast.ImportFrom) and (node.level or not (node.module or "").startswith("lvs6d")):
                continue
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module] + [f"{node.module}.{a.name}" for a in node.names])
            mods = {n if _is_module(n, PACKAGE) else n.rpartition(".")[0] for n in names
                    if n == "lvs6d" or n.startswith("lvs6d.")}
            mods.discard(here)
            if mods and not any(heavy.get(m) for m in mods):
                bad.append(f"lvs6d/{path.relative_to(PACKAGE)}:{node.lineno}: {', '.join(sorted(mods))}")
    assert not bad, ("imports inside functions of modules that load no heavy or optional library; import them "
                     "at the module's top:\n  " + "\n  ".join(bad))


def test_the_heavy_import_rule_sees_through_lvs6d_modules():
    heavy = heavy_libraries_of()
    assert "torch" in heavy["lvs6d.model.nets.unipr"]            # imports torch itself
    assert "trimesh" in heavy["lvs6d.catalogue.scanned"]          # through lvs6d.catalogue.prepare
    assert not heavy["lvs6d.dataset.layout"] and not heavy["lvs6d.config.fields"]


def test_every_registered_implementation_resolves():
    from lvs6d.config.evaluators import EVALUATORS
    from lvs6d.config.exporters import EXPORTERS
    from lvs6d.config.renderers import RENDERERS
    from lvs6d.config.sources import SOURCES

    for reg in (RENDERERS, SOURCES, EXPORTERS, EVALUATORS):
        for entry in reg.entries():
            assert callable(entry.load()), f"{reg.kind} {entry.name}: {entry.target} is not callable"


def test_every_factory_is_used():
    """A ``build_*`` factory nothing calls is dead weight (issue 34 found 24): each one is named
    somewhere outside its own definition, in lvs6d, the tests, benchmarks, scripts or docs."""
    corpus = [p.read_text() for d in ("lvs6d", "tests", "benchmarks", "scripts", "docs")
              for p in (ROOT / d).rglob("*") if p.suffix in (".py", ".md", ".sh") and p.is_file()]
    corpus.append((ROOT / "README.md").read_text())
    text = "\n".join(corpus)
    unused = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and node.name.startswith("build_"):
                uses = len(re.findall(rf"\b{node.name}\b", text))
                if uses <= 1:                                   # its own definition only
                    unused.append(f"lvs6d/{path.relative_to(PACKAGE)}: {node.name}")
    assert not unused, "factories nothing uses:\n  " + "\n  ".join(unused)
