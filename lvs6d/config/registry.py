"""Registries: one table per kind of extension (renderers, asset sources, exporters, evaluators).

An :class:`Entry` maps a name to its implementation and, optionally, its options section (an
option dataclass, :mod:`lvs6d.config.fields`). The implementation is named as
``"package.module:attribute"`` and imported only when it is used, so the configuration can
list every backend without importing any of them (Blender, OpenGL, torch stay unloaded). The
config's choices (``render.renderer``), its option sections (``render.blender``), the CLI's
choices (``--renderer``, ``--format``, ``--protocol``) and the docs all read the registry, so
registering an entry is all it takes to make it appear everywhere.

Names come from this table, never from data: a config or a dataset can only pick a registered
name; nothing is imported from a path a file supplies.
"""

from __future__ import annotations

import contextlib
import importlib
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

NAME = re.compile(r"[a-z][a-z0-9_-]{0,39}")


@dataclass(frozen=True)
class Entry:
    """One registered implementation.

    name: its name in configs and on the command line; target: a callable, or
    ``"package.module:attribute"`` imported on first use; options: its option dataclass (its
    section in the config) or None; doc: one line for the docs and ``--help``; meta: what the
    kind's users need to know beyond that (e.g. a renderer's required module).
    """

    name: str
    target: Any
    options: type | None = None
    doc: str = ""
    meta: Mapping[str, Any] = field(default_factory=dict)

    def load(self) -> Any:
        """The implementation (imported now when it is named by a string)."""
        return load_ref(self.target)


def load_ref(ref: Any) -> Any:
    """``ref`` itself, or the object a ``"package.module:attribute"`` string names (imported now)."""
    if not isinstance(ref, str):
        return ref
    module, _, attr = ref.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


class Choices:
    """The live names of a registry (with ``extra`` / ``last`` ones such as "auto"), for a field's or an
    argparse option's ``choices``: an entry registered later is a valid choice too."""

    def __init__(self, registry: Registry, extra: tuple[str, ...] = (), last: tuple[str, ...] = (),
                 where: Callable[[Entry], bool] | None = None):
        self._registry, self._extra, self._last, self._where = registry, tuple(extra), tuple(last), where

    def _names(self) -> tuple[str, ...]:
        own = tuple(e.name for e in self._registry.entries() if self._where is None or self._where(e))
        return self._extra + own + self._last

    def __contains__(self, name: object) -> bool:
        return name in self._names()

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def __repr__(self) -> str:
        return repr(self._names())


class Registry:
    """Name -> :class:`Entry` for one kind of extension, in registration order."""

    def __init__(self, kind: str, key: str):
        self.kind = kind        # "renderer"
        self.key = key          # the config key or CLI option that picks one, for messages
        self._entries: dict[str, Entry] = {}

    def add(self, name: str, target: Any, *, options: type | None = None, doc: str = "", **meta: Any) -> Entry:
        """Register ``name``; a name already taken or not of the form ``[a-z][a-z0-9_-]*`` is refused."""
        if not NAME.fullmatch(name):
            raise ValueError(f"{self.kind} name {name!r}: use lower-case letters, digits, '_' and '-'")
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        entry = Entry(name=name, target=target, options=options, doc=doc, meta=dict(meta))
        self._entries[name] = entry
        return entry

    def remove(self, name: str) -> None:
        self._entries.pop(name, None)

    @contextlib.contextmanager
    def registered(self, name: str, target: Any, **kwargs: Any) -> Iterator[Entry]:
        """Register ``name`` for the duration of a ``with`` block (tests, notebooks)."""
        entry = self.add(name, target, **kwargs)
        try:
            yield entry
        finally:
            self.remove(name)

    def entries(self) -> list[Entry]:
        return list(self._entries.values())

    def names(self) -> tuple[str, ...]:
        return tuple(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def get(self, name: str) -> Entry:
        """The entry of ``name``, or a ValueError naming the key and the known names."""
        try:
            return self._entries[name]
        except KeyError:
            raise ValueError(f"{self.key}: unknown {self.kind} {name!r} (known: {', '.join(self._entries)})") from None

    def choices(self, *extra: str, last: tuple[str, ...] = (), where: Callable[[Entry], bool] | None = None) -> Choices:
        """The live names, after ``extra`` and before ``last`` (e.g. "auto", "combined");
        ``where`` keeps some entries only."""
        return Choices(self, extra, last, where)

    def option_sections(self) -> list[tuple[str, type]]:
        """(name, options dataclass) of every entry that has options, in registration order."""
        return [(e.name, e.options) for e in self._entries.values() if e.options is not None]

    def docs(self) -> list[tuple[str, str]]:
        """(name, doc) of every entry, for the docs and ``--help``."""
        return [(e.name, e.doc) for e in self._entries.values()]
