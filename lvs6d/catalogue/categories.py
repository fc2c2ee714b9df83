"""The category table of scanned objects: model name -> category, category -> plausible size.

GSO has no categories, nor do the flat files and model folders of a plain folder;
OmniObject3D and category folders take theirs from folder names. A :class:`CategoryTable`
maps names to categories (:meth:`CategoryTable.classify`: exact model names first, then a
model's own ``metadata.pbtxt`` category when the table's ``metadata`` names it (the specific
ones: "Shoe", "Headphones"), then keywords on the name's words, then any other metadata
category through the keywords or as a slug ("Toys", "Consumer Goods"), then
:data:`FALLBACK_CATEGORY`) and gives each category the plausible
range of its largest bounding-box extent (the table's ``sizes_m``, else the procedural
generator's ``size_range_m``, else ``fallback_size_m``). A word matches a keyword word as it
is or without a plural "s" / "es" ("cups" is a "cup"). The bundled table is
``data/categories.yaml``; ``objects.category_table`` names a user table merged over it (its
entries win). :func:`sizes_m_line` writes the table line that accepts a given size.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from lvs6d.untrusted import check_name, is_safe_name

BUNDLED_TABLE = Path(__file__).with_name("data") / "categories.yaml"
FALLBACK_CATEGORY = "object"
_CAMEL = re.compile(r"(?<=[a-z])(?=[A-Z])")
_SPLIT = re.compile(r"[^0-9a-zA-Z]+")


def name_words(name: str) -> tuple[str, ...]:
    """Lower-case words of a model name: split at non-alphanumerics and camelCase humps.

    "Diamond_Visions_Scissors_Red" -> ("diamond", "visions", "scissors", "red").
    """
    return tuple(w.lower() for part in _SPLIT.split(name) for w in _CAMEL.split(part) if w)


def category_slug(text: str) -> str:
    """A category name from free text: "Shoe" -> "shoe", "Action Figures" -> "action_figures"."""
    return "_".join(name_words(text)) or FALLBACK_CATEGORY


def _word_forms(word: str) -> tuple[str, ...]:
    """A name word and its singulars: "cups" -> (cups, cup), "boxes" -> (boxes, boxe, box)."""
    forms = [word]
    if len(word) > 3 and word.endswith("s") and not word.endswith("ss"):
        forms.append(word[:-1])
        if word.endswith("es"):
            forms.append(word[:-2])
    return tuple(forms)


def _keyword_at(words: tuple[str, ...], kw: tuple[str, ...]) -> bool:
    """Whether the keyword's words appear as consecutive words (plurals allowed)."""
    n = len(kw)
    forms = [_word_forms(w) for w in words]
    return any(all(kw[j] in forms[i + j] for j in range(n)) for i in range(len(words) - n + 1))


@dataclass(frozen=True)
class CategoryChoice:
    """How a model's category was chosen.

    category : the category. rule : "model" (exact name), "keyword" (a keyword of the name),
    "metadata" (the metadata category: by the table's metadata, a keyword, or slugged) or "fallback"
    (:data:`FALLBACK_CATEGORY`). matched : the keyword or text that decided ("" for model and
    fallback). words : the name's words tried. metadata : the metadata category seen, or None.
    """

    category: str
    rule: str
    matched: str
    words: tuple[str, ...]
    metadata: str | None

    def describe(self) -> str:
        """One phrase: "keyword 'mug'", "metadata 'Shoe'", "no rule matched words a, b"."""
        if self.rule == "model":
            return "its model name in the table"
        if self.rule == "keyword":
            return f"keyword {self.matched!r} of its name"
        if self.rule == "metadata":
            return f"its metadata category {self.metadata!r}"
        meta = f"; metadata category {self.metadata!r}" if self.metadata else "; no metadata category"
        return f"no model, keyword or metadata rule matched (words tried: {', '.join(self.words) or 'none'}{meta})"


def _round_sig(x: float, up: bool) -> float:
    """``x`` rounded down or up to two significant digits (0.0806 -> 0.08, 0.0976 up -> 0.098)."""
    step = 10.0 ** (math.floor(math.log10(x)) - 1)
    n = math.ceil(x / step - 1e-9) if up else math.floor(x / step + 1e-9)
    return float(f"{n * step:.12g}")


def widened_range(size_range_m: tuple[float, float], size_m: float, margin: float = 0.1) -> tuple[float, float]:
    """``size_range_m`` (metres) widened to hold ``size_m`` with ``margin`` (a fraction) to spare,
    the new bound rounded outwards to two significant digits; the other bound is kept."""
    lo, hi = size_range_m
    if size_m < lo:
        lo = _round_sig(size_m / (1.0 + margin), up=False)
    if size_m > hi:
        hi = _round_sig(size_m * (1.0 + margin), up=True)
    return lo, hi


def yaml_key(name: str) -> str:
    """``name`` as a YAML mapping key that reads back as this string ("no" and "1.5" quoted)."""
    import yaml
    try:
        plain = list(yaml.safe_load(f"{name}: 0")) == [name]
    except yaml.YAMLError:
        plain = False
    return name if plain else "'" + name.replace("'", "''") + "'"


def sizes_m_line(category: str, size_range_m: tuple[float, float]) -> str:
    """The ``objects.category_table`` line giving ``category`` this range:
    ``sizes_m: {bowl: [0.08, 0.3]}``."""
    lo, hi = size_range_m
    return f"sizes_m: {{{yaml_key(category)}: [{lo:g}, {hi:g}]}}"


@dataclass(frozen=True)
class CategoryTable:
    """Name -> category and category -> size rules (see the module docstring).

    models : model name -> category. keywords : (words, category) pairs, tried in order.
    sizes_m : category -> (min, max) largest extent, metres. fallback_size_m : (min, max).
    metadata : metadata category text ("Shoe") -> category, trusted before the name's words.
    """

    models: Mapping[str, str]
    keywords: tuple[tuple[tuple[str, ...], str], ...]
    sizes_m: Mapping[str, tuple[float, float]]
    fallback_size_m: tuple[float, float]
    metadata: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))

    def classify(self, model_name: str, metadata_category: str | None = None) -> CategoryChoice:
        """The category of a model and the rule that chose it (see the module docstring)."""
        words = name_words(model_name)
        # GSO writes "None" for a model without a category.
        meta = metadata_category if metadata_category and metadata_category.strip().lower() != "none" else None
        if model_name in self.models:
            return CategoryChoice(self.models[model_name], "model", model_name, words, meta)
        if meta and meta in self.metadata:
            return CategoryChoice(self.metadata[meta], "metadata", meta, words, meta)
        for kw, category in self.keywords:
            if _keyword_at(words, kw):
                return CategoryChoice(category, "keyword", " ".join(kw), words, meta)
        if meta:
            meta_words = name_words(meta)
            for kw, category in self.keywords:
                if _keyword_at(meta_words, kw):
                    return CategoryChoice(category, "metadata", " ".join(kw), words, meta)
            slug = category_slug(meta)
            if slug != FALLBACK_CATEGORY and is_safe_name(slug):
                return CategoryChoice(slug, "metadata", meta, words, meta)
        return CategoryChoice(FALLBACK_CATEGORY, "fallback", "", words, meta)

    def category_of(self, model_name: str, metadata_category: str | None = None) -> str:
        """The category of a model (:meth:`classify`'s category)."""
        return self.classify(model_name, metadata_category).category

    def size_range_m(self, category: str) -> tuple[float, float]:
        """(min, max) plausible largest bounding-box extent of ``category``, metres."""
        if category in self.sizes_m:
            return self.sizes_m[category]
        from lvs6d.catalogue.generators import ALL_GENERATORS
        if category in ALL_GENERATORS:
            return tuple(float(x) for x in ALL_GENERATORS[category].size_range_m)
        return self.fallback_size_m


def _range(path: Path, where: str, value) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: {where}: expected [min, max] in metres, got {value!r}") from None
    if not 0.0 < lo < hi:
        raise ValueError(f"{path}: {where}: expected 0 < min < max, got [{lo}, {hi}]")
    return lo, hi


def load_category_table(path: str | Path) -> dict:
    """The validated content of one table file: {models, metadata, keywords, sizes_m, fallback_size_m}.

    Raises ValueError naming the file and the entry for anything malformed.
    """
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except OSError as e:
        raise ValueError(f"{path}: cannot read the category table ({e.strerror})") from None
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not valid YAML ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping with models / keywords / sizes_m")
    unknown = sorted(set(data) - {"models", "metadata", "keywords", "sizes_m", "fallback_size_m"})
    if unknown:
        raise ValueError(f"{path}: unknown keys {unknown} (known: models, metadata, keywords, sizes_m, "
                         "fallback_size_m)")
    models = data.get("models") or {}
    if not isinstance(models, dict) or not all(isinstance(v, str) for v in models.values()):
        raise ValueError(f"{path}: models: expected a mapping of model name -> category name")
    metadata = data.get("metadata") or {}
    if not isinstance(metadata, dict) or not all(isinstance(v, str) for v in metadata.values()):
        raise ValueError(f"{path}: metadata: expected a mapping of metadata category -> category name")
    keywords = []
    for i, item in enumerate(data.get("keywords") or []):
        if not (isinstance(item, (list, tuple)) and len(item) == 2 and all(isinstance(x, str) for x in item)):
            raise ValueError(f"{path}: keywords[{i}]: expected [keyword, category], got {item!r}")
        keywords.append((name_words(item[0]), item[1]))
    sizes = {str(k): _range(path, f"sizes_m.{k}", v) for k, v in (data.get("sizes_m") or {}).items()}
    # Category names become file names downstream (models, exports): plain names only.
    for k, v in models.items():
        check_name(v, f"{path}: models.{k}")
    for k, v in metadata.items():
        check_name(v, f"{path}: metadata.{k}")
    for i, (_, category) in enumerate(keywords):
        check_name(category, f"{path}: keywords[{i}]")
    for k in sizes:
        check_name(k, f"{path}: sizes_m")
    out = {"models": {str(k): v for k, v in models.items()}, "metadata": {str(k): v for k, v in metadata.items()},
           "keywords": keywords, "sizes_m": sizes}
    if "fallback_size_m" in data:
        out["fallback_size_m"] = _range(path, "fallback_size_m", data["fallback_size_m"])
    return out


def build_category_table(user_table: str | Path | None = "") -> CategoryTable:
    """Factory: the bundled table with ``user_table`` (``objects.category_table``) merged over it."""
    base = load_category_table(BUNDLED_TABLE)
    models, keywords, sizes = dict(base["models"]), list(base["keywords"]), dict(base["sizes_m"])
    metadata = dict(base["metadata"])
    fallback = base.get("fallback_size_m", (0.01, 1.5))
    if user_table:
        user = load_category_table(user_table)
        models.update(user["models"])
        metadata.update(user["metadata"])
        keywords = list(user["keywords"]) + keywords   # the user's keywords are tried first
        sizes.update(user["sizes_m"])
        fallback = user.get("fallback_size_m", fallback)
    return CategoryTable(models=MappingProxyType(models), keywords=tuple(keywords),
                         sizes_m=MappingProxyType(sizes), fallback_size_m=tuple(fallback),
                         metadata=MappingProxyType(metadata))
