"""Repository check: no function of lvs6d takes more than MAX_PARAMS parameters.

Counted with ``ast``: positional-only, positional and keyword-only parameters, ``self`` / ``cls``
excluded, ``*args`` / ``**kwargs`` excluded. A longer list is a config object waiting to be
written (a frozen dataclass of the options of one kind). ALLOWED names the exceptions, each
with why; an entry no longer needed fails the check, so the list cannot go stale.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "lvs6d"
MAX_PARAMS = 8

# "module.py:qualified.name" (relative to lvs6d/) -> why it keeps its list.
ALLOWED: dict[str, str] = {}


def _param_count(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = fn.args
    return sum(p.arg not in ("self", "cls") for p in a.posonlyargs + a.args + a.kwonlyargs)


def long_signatures(path: Path, rel: str) -> dict[str, int]:
    """``{"rel:qualified.name": n}`` of the functions of one file with more than MAX_PARAMS."""
    out: dict[str, int] = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = f"{prefix}{child.name}"
                if _param_count(child) > MAX_PARAMS:
                    out[f"{rel}:{name}"] = _param_count(child)
                visit(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(path.read_text(), str(path)), "")
    return out


def _all_long() -> dict[str, int]:
    found: dict[str, int] = {}
    for p in sorted(PKG.rglob("*.py")):
        found.update(long_signatures(p, p.relative_to(PKG).as_posix()))
    return found


def test_no_function_takes_more_than_eight_parameters():
    bad = {k: n for k, n in _all_long().items() if k not in ALLOWED}
    assert not bad, (f"functions with more than {MAX_PARAMS} parameters (group options of one kind "
                     "into a frozen dataclass):\n  " + "\n  ".join(f"lvs6d/{k} ({n})" for k, n in sorted(bad.items())))


def test_every_allowed_entry_is_still_needed_and_has_a_reason():
    found = _all_long()
    stale = [k for k in ALLOWED if k not in found]
    assert not stale, f"remove from ALLOWED (no longer over {MAX_PARAMS}): {stale}"
    assert all(len(why.split()) >= 5 for why in ALLOWED.values())


def test_the_count_skips_self_and_star_args_and_sees_nested_functions(tmp_path):
    p = tmp_path / "m.py"
    p.write_text("class A:\n"
                 "    def ok(self, a, b, c, d, e, f, g, h, *args, **kwargs): ...\n"
                 "    def long(self, a, b, c, d, e, f, g, h, *, i): ...\n"
                 "def outer():\n"
                 "    def inner(a, b, c, d, e, f, g, h, i, /): ...\n")
    assert long_signatures(p, "m.py") == {"m.py:A.long": 9, "m.py:outer.inner": 9}
