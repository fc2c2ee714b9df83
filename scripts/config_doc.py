"""Regenerate the key table of docs/configuration.md from the config dataclasses.

    .venv/bin/python scripts/config_doc.py          (rewrites the table in place)

Everything above the table (the first line starting with "| key |") is kept as written.
tests/test_cli.py checks that every key is listed.
"""

from __future__ import annotations

from pathlib import Path

from lvs6d.config import field_docs

DOC = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"


def main() -> None:
    text = DOC.read_text()
    head = text[:text.index("| key |")]
    rows = ["| key | default | range | meaning |", "| --- | --- | --- | --- |"]
    rows += [f"| `{k}` | `{d}` | {r} | {doc} |" for k, d, r, doc in field_docs()]
    DOC.write_text(head + "\n".join(rows) + "\n")
    print(f"wrote {DOC} ({len(rows) - 2} keys)")


if __name__ == "__main__":
    main()
