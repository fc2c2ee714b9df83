"""The one configuration mechanism: option fields, validation, ``--set`` overrides, docs.

Every configurable thing in lvs6d is a frozen dataclass whose fields are made by
:func:`option` (a default, a doc string, an inclusive range or a set of choices). The run
configuration (:mod:`lvs6d.config`), the model configuration (:mod:`lvs6d.model.config`), the
box classifier's settings, post-processing, and the option sections of renderers, asset
sources, exporters and evaluators (:mod:`lvs6d.config.registry`) are all built from nested
mappings by :func:`build`, which names the dotted key of any bad value in a
:class:`ConfigError`, and are listed by :func:`field_docs` for the CLI help and the docs.

A field whose type is itself such a dataclass is a nested section (``render.blender``). A
:func:`plugin_sections` field holds one section per entry of a registry that has options, under
the entry's name, so a new backend's options appear in the config without touching it.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
import re
import typing
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import field
from pathlib import Path
from typing import Any

import yaml


class _Yaml12Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's booleans: only true / false (any case) are booleans;
    on, off, yes, no, y, n stay strings, so ``--set postprocess.meshes=off`` is the choice "off"
    (a boolean field still takes "yes" / "no", :func:`coerce_field`)."""


_Yaml12Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.copy().items()}
_Yaml12Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                                    list("tTfF"))


def load_yaml(text: str) -> Any:
    """``text`` parsed as YAML (safe; YAML 1.2 booleans, see :class:`_Yaml12Loader`)."""
    return yaml.load(text, Loader=_Yaml12Loader)


class ConfigError(ValueError):
    """A configuration key is unknown, has the wrong type, or is out of range."""


# Every seed of a run (``--seed``, ``splits.seed``, ``objects.catalogue_seed``, ``train.seed``)
# feeds numpy's SeedSequence, which takes non-negative integers only; 32 bits is the range every
# consumer (numpy, torch, coacd) accepts.
SEED_MAX = 2**32 - 1


def check_seed(value: Any, name: str = "--seed") -> int:
    """``value`` as a seed, or a :class:`ConfigError` naming ``name`` and the allowed range."""
    try:
        v = None if isinstance(value, bool) else operator.index(value)   # ints, numpy ints
    except TypeError:
        v = None
    if v is None or not 0 <= v <= SEED_MAX:
        raise ConfigError(f"{name}: expected an integer from 0 to {SEED_MAX} "
                          f"(numpy seeds are non-negative), got {value!r}")
    return v


def option(default: Any, doc: str = "", lo: float | None = None, hi: float | None = None,
           choices: Iterable[str] | None = None, *, min: float | None = None,
           max: float | None = None) -> Any:
    """A dataclass field with its doc string, its allowed range (inclusive; ``lo``/``hi`` or
    ``min``/``max``) or its choices (a tuple, or a registry's live :class:`Choices`)."""
    meta = {"doc": doc, "min": lo if min is None else min, "max": hi if max is None else max,
            "choices": choices}
    if isinstance(default, (list, tuple)):
        return field(default_factory=functools.partial(tuple, tuple(default)), metadata=meta)
    return field(default=default, metadata=meta)


def section(cls: type, doc: str = "") -> Any:
    """A nested section field: an instance of the dataclass ``cls`` (its defaults)."""
    return field(default_factory=cls, metadata={"doc": doc or (cls.__doc__ or "").strip().splitlines()[0]})


class PluginSections(Mapping):
    """A read-only mapping: a registry entry's name -> its options section (a dataclass)."""

    def __init__(self, sections: Mapping[str, Any] | None = None):
        self._d = dict(sections or {})

    def __getitem__(self, name: str) -> Any:
        return self._d[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, PluginSections) and self._d == other._d

    def __hash__(self) -> int:
        return hash(tuple(self._d.items()))

    def __repr__(self) -> str:
        return f"PluginSections({self._d!r})"


def plugin_sections(registry: Any) -> Any:
    """A field holding one options section per entry of ``registry`` (a
    :class:`lvs6d.config.registry.Registry`) that declares options; in a mapping and in
    :func:`to_dict` each appears under the entry's name, beside the section's other keys."""
    return field(default_factory=lambda: PluginSections({n: cls() for n, cls in registry.option_sections()}),
                 metadata={"plugins": registry})


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _plugin_field(cls: type) -> dataclasses.Field | None:
    for f in dataclasses.fields(cls):
        if f.metadata.get("plugins") is not None:
            return f
    return None


def coerce_field(key: str, f: dataclasses.Field, hint: Any, value: Any) -> Any:
    """Convert ``value`` to the field's type and check its range; raise :class:`ConfigError`
    naming ``key``."""
    meta = f.metadata
    origin = typing.get_origin(hint)
    if origin is tuple:
        args = typing.get_args(hint)
        if isinstance(value, str):
            value = [v for v in value.split(",") if v.strip()]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            items = tuple(_scalar(key, args[0], v) for v in value)
        else:
            if len(value) != len(args):
                raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}")
            items = tuple(_scalar(key, t, v) for t, v in zip(args, value))
            if len(items) == 2 and all(isinstance(v, (int, float)) for v in items) and items[0] > items[1]:
                raise ConfigError(f"{key}: range [{items[0]}, {items[1]}] has min > max")
        for v in items:
            _check_range(key, meta, v)
        return items
    v = _scalar(key, hint, value)
    _check_range(key, meta, v)
    return v


def _scalar(key: str, t: Any, value: Any) -> Any:
    try:
        if t is bool:
            # Only a boolean (or its spelling): 2, 0.5 or [] would otherwise be stored as true.
            if isinstance(value, str):
                if value.lower() in ("true", "yes"):
                    return True
                if value.lower() in ("false", "no"):
                    return False
                raise ValueError
            if isinstance(value, bool) or type(value).__name__ == "bool_":   # a numpy bool too
                return bool(value)
            raise ValueError
        if t is int:
            if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                raise ValueError
            return int(value)
        if t is float:
            if isinstance(value, bool):
                raise ValueError
            return float(value)
        if t is str:
            if isinstance(value, bool):   # YAML read `true` as a bool: keep the spelling typed
                return "true" if value else "false"
            if not isinstance(value, (str, int, float)):
                raise ValueError
            return str(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{key}: expected {t.__name__}, got {value!r}") from None
    raise ConfigError(f"{key}: unsupported type {t}")


def _check_range(key: str, meta: Mapping, v: Any) -> None:
    choices = meta.get("choices")
    if choices is not None and v not in choices:
        raise ConfigError(f"{key}: {v!r} is not one of {', '.join(map(str, choices))}")
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        if v != v:
            raise ConfigError(f"{key}: NaN is not allowed")
        if meta.get("min") is not None and v < meta["min"]:
            raise ConfigError(f"{key}: {v} is below the minimum {meta['min']}")
        if meta.get("max") is not None and v > meta["max"]:
            raise ConfigError(f"{key}: {v} is above the maximum {meta['max']}")


def _dotted(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def build(cls: type, values: Any, prefix: str = "") -> Any:
    """An instance of the option dataclass ``cls`` from a (nested) mapping, missing keys at their
    defaults; keys are checked against the fields (and, for a :func:`plugin_sections` field,
    against the registry's entries). ``prefix`` is the section's dotted name in messages.

    A class attribute ``MOVED = {"old_key": "new.dotted.key"}`` names keys that moved: using one
    raises a :class:`ConfigError` that says where it went.
    """
    where = prefix or "top level"
    if values is None:
        values = {}
    if not isinstance(values, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {values!r}")
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.metadata.get("plugins") is None}
    plug = _plugin_field(cls)
    registry = plug.metadata["plugins"] if plug is not None else None
    plugin_classes = dict(registry.option_sections()) if registry is not None else {}
    moved: Mapping[str, str] = getattr(cls, "MOVED", {})
    kwargs: dict[str, Any] = {}
    plugins: dict[str, Any] = {}
    for k, v in values.items():
        key = _dotted(prefix, str(k))
        if k in fields:
            hint = hints[k]
            if isinstance(hint, type) and dataclasses.is_dataclass(hint):
                kwargs[k] = build(hint, v, key)
            else:
                kwargs[k] = coerce_field(key, fields[k], hint, v)
        elif k in plugin_classes:
            plugins[k] = build(plugin_classes[k], v, key)
        elif k in moved:
            raise ConfigError(f"{key}: moved to {_dotted(prefix, moved[k])}")
        else:
            known = [*fields, *plugin_classes]
            raise ConfigError(f"{key}: unknown key (known: {', '.join(known)})")
    if plug is not None:
        kwargs[plug.name] = PluginSections({n: plugins.get(n) or c() for n, c in plugin_classes.items()})
    return cls(**kwargs)


def to_dict(obj: Any) -> dict:
    """Plain nested dict of an option dataclass (tuples as lists; plugin sections under their
    entries' names), as written to ``dataset_info.json`` and checkpoints."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, PluginSections):
            for name, sec in v.items():
                out[name] = to_dict(sec)
        elif dataclasses.is_dataclass(v):
            out[f.name] = to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out


def plugin_getattr(obj: Any, name: str) -> Any:
    """``obj.<name>`` for a section with a :func:`plugin_sections` field: the entry's options
    (``cfg.render.blender``). For a section class's ``__getattr__``."""
    plug = _plugin_field(type(obj))
    if plug is not None and not name.startswith("_"):
        sections = obj.__dict__.get(plug.name)
        if sections is not None and name in sections:
            return sections[name]
    raise AttributeError(f"{type(obj).__name__} has no field or section {name!r}")


def field_docs(cls: type, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """(dotted key, default, range, doc) of every field of ``cls``, nested sections and plugin
    sections included, for the docs and ``--help``."""
    rows: list[tuple[str, str, str, str]] = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        registry = f.metadata.get("plugins")
        if registry is not None:
            for name, sub in registry.option_sections():
                rows += field_docs(sub, _dotted(prefix, name))
            continue
        hint = hints[f.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            rows += field_docs(hint, _dotted(prefix, f.name))
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        m = f.metadata
        rng = ("one of " + "|".join(m["choices"])) if m.get("choices") is not None else (
            f"[{m.get('min')}, {m.get('max')}]" if m.get("min") is not None or m.get("max") is not None else "")
        rows.append((_dotted(prefix, f.name), repr(default), rng, m.get("doc", "")))
    return rows


def parse_overrides(items: Iterable[str], flag: str = "--set") -> dict[str, Any]:
    """``["camera.baseline_m=0.12", "render.blender.samples=16"]`` -> a nested dict (values
    parsed as YAML; keys of any depth)."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"{item}: an override must look like section.key=value")
        dotted, raw = item.split("=", 1)
        parts = [p.strip() for p in dotted.strip().split(".")]
        if not all(parts):
            raise ConfigError(f"{flag} {item}: {dotted!r} is not a dotted key")
        try:
            value = load_yaml(raw) if raw.strip() else ""
        except yaml.YAMLError as e:
            raise ConfigError(f"{flag} {item}: the value is not valid YAML ({yaml_error_line(e)})") from None
        set_dotted(out, parts, value, f"{flag} {item}")
    return out


def set_dotted(tree: dict[str, Any], parts: Sequence[str], value: Any, where: str) -> None:
    """``tree[parts[0]][parts[1]]... = value``, making the mappings on the way; ConfigError
    after ``where`` when a key on the way already holds a value rather than keys."""
    node = tree
    for p in parts[:-1]:
        nxt = node.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{where}: {p} is given both a value and keys")
        node = nxt
    node[parts[-1]] = value


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge of config mappings (``over`` wins; mappings merge key by key); a new dict."""
    merged: dict[str, Any] = {k: (merge(v, {}) if isinstance(v, Mapping) else v) for k, v in (base or {}).items()}
    for k, v in (over or {}).items():
        if isinstance(v, Mapping) and isinstance(merged.get(k), Mapping):
            merged[k] = merge(merged[k], v)
        elif isinstance(v, Mapping):
            merged[k] = merge(v, {})
        else:
            merged[k] = v
    return merged


def yaml_error_line(e: Exception) -> str:
    """A YAML parse error on one line: where, and what was wrong (yaml's own text spans lines)."""
    mark = getattr(e, "problem_mark", None)
    what = getattr(e, "problem", None) or str(e).splitlines()[0]
    return f"line {mark.line + 1}, column {mark.column + 1}: {what}" if mark is not None else what


def read_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """The mapping of a YAML file, or a :class:`ConfigError` naming the file and the problem."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read config ({e.strerror})") from None
    try:
        data = load_yaml(text) or {}
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML ({yaml_error_line(e)})") from None
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: expected a mapping of sections at the top level")
    return dict(data)
