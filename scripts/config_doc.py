"""Regenerate the generated part of docs/configuration.md from the registries and the config dataclasses.

    .venv/bin/python scripts/config_doc.py          (rewrites it in place)

Everything above the line "<!-- generated: scripts/config_doc.py -->" is kept as written; below
it come the registered renderers, object sources, export formats and evaluation protocols
(:mod:`lvs6d.config.registry`) and the key table. tests/test_cli.py checks that every key and
every registered name is listed.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from lvs6d.config import field_docs
from lvs6d.config.evaluators import EVALUATORS
from lvs6d.config.exporters import EXPORTERS
from lvs6d.config.renderers import RENDERERS
from lvs6d.config.sources import SOURCES

DOC = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"
MARK = "<!-- generated: scripts/config_doc.py -->"
KINDS = (("Renderers (`render.renderer`, `--renderer`)", RENDERERS, "render"),
         ("Object sources (`objects.catalogue`, `objects.sources`)", SOURCES, "objects"),
         ("Export formats (`lvs6d export --format`)", EXPORTERS, None),
         ("Evaluation protocols (`lvs6d eval --protocol`)", EVALUATORS, None))


def registry_tables() -> list[str]:
    lines = ["## Registered extensions", "",
             "Each kind is one registry in `lvs6d/config/` (`docs/architecture.md`, \"How to add a renderer / "
             "source / format / metric\"); its options are a section named after the entry.", ""]
    for title, reg, section in KINDS:
        lines += [f"### {title}", "", "| name | what | options | implementation |", "| --- | --- | --- | --- |"]
        for e in reg.entries():
            if e.options is None:
                opts = ""
            elif section:
                opts = f"`{section}.{e.name}.*`"
            else:
                opts = ", ".join(f"`{f.name}`" for f in dataclasses.fields(e.options))
            target = e.target if isinstance(e.target, str) else repr(e.target)
            lines.append(f"| `{e.name}` | {e.doc} | {opts} | `{target}` |")
        lines.append("")
    return lines


def main() -> None:
    text = DOC.read_text()
    head = text[:text.index(MARK)] if MARK in text else text[:text.index("| key |")]
    rows = [MARK, "", *registry_tables(), "## Keys", "", "| key | default | range | meaning |", "| --- | --- | --- | --- |"]
    rows += [f"| `{k}` | `{d}` | {r} | {doc} |" for k, d, r, doc in field_docs()]
    DOC.write_text(head.rstrip("\n") + "\n\n" + "\n".join(rows) + "\n")
    print(f"wrote {DOC} ({len(field_docs())} keys)")


if __name__ == "__main__":
    main()
