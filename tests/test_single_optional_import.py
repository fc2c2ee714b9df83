"""Repository rule: optional imports go through lvs6d.optional, the only module catching ImportError."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "lvs6d"
HELPER = PACKAGE / "optional.py"
IMPORT_ERRORS = {"ImportError", "ModuleNotFoundError"}
# lvs6d.cli skips its own command modules that are not built yet (lvs6d.commands.*, re-raising
# anything else): not an optional dependency.
ALLOWED = {PACKAGE / "cli.py"}


def _caught(handler: ast.ExceptHandler) -> set[str]:
    types = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
    return {t.id for t in types if isinstance(t, ast.Name)} | {t.attr for t in types if isinstance(t, ast.Attribute)}


def import_error_handlers(path: Path) -> list[str]:
    """``path:line`` of every ``except`` clause of ``path`` that names ImportError/ModuleNotFoundError."""
    tree = ast.parse(path.read_text(), filename=str(path))
    return [f"{path.relative_to(PACKAGE.parent)}:{n.lineno}" for n in ast.walk(tree)
            if isinstance(n, ast.ExceptHandler) and n.type is not None and _caught(n) & IMPORT_ERRORS]


def test_only_the_helper_catches_import_errors():
    files = sorted(PACKAGE.rglob("*.py"))
    assert HELPER in files and len(files) > 50
    assert import_error_handlers(HELPER), "the helper itself must be what catches ImportError"
    offenders = [h for f in files if f != HELPER and f not in ALLOWED for h in import_error_handlers(f)]
    assert not offenders, ("use lvs6d.optional (optional_import / try_import / is_available) instead of "
                           f"a hand-written try/except ImportError: {', '.join(offenders)}")


def test_the_scan_finds_handlers_in_every_spelling(tmp_path):
    src = tmp_path / "x.py"
    src.write_text("try:\n    import a\nexcept (ValueError, ImportError):\n    pass\n"
                   "try:\n    import b\nexcept builtins.ModuleNotFoundError:\n    pass\n"
                   "try:\n    pass\nexcept KeyError:\n    pass\n")
    tree = ast.parse(src.read_text())
    lines = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.ExceptHandler) and _caught(n) & IMPORT_ERRORS]
    assert lines == [3, 7]
