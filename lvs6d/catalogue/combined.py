"""Several object sources behind one catalogue.

``objects.catalogue: combined`` with ``objects.sources: [gso, procedural]`` lists the keys
of each source in the order given, each source's own keys in its own fixed order, so the BOP
obj_ids are those of the first source, then of the second offset by the first's count, and
so on: deterministic for a given config and set of files (adding a file to an earlier source
shifts the ids after it; keep the order of ``sources`` fixed across runs of one dataset).
"""

from __future__ import annotations

from typing import Sequence

from lvs6d.catalogue.base import Catalogue, ObjectAsset, ObjectKey
from lvs6d.config.registry import load_ref
from lvs6d.config.sources import SOURCES, is_scanned


class CombinedCatalogue(Catalogue):
    """The keys of ``parts`` one after the other; ``load`` asks the part that listed a key."""

    def __init__(self, parts: Sequence[Catalogue]):
        if not parts:
            raise ValueError("a combined catalogue needs at least one source")
        self.parts = tuple(parts)
        self._owner: dict[ObjectKey, Catalogue] | None = None

    def _owners(self) -> dict[ObjectKey, Catalogue]:
        if self._owner is None:
            owner = {}
            for part in self.parts:
                for k in part.keys():
                    if k in owner:
                        raise ValueError(f"object {k} is listed by two sources")
                    owner[k] = part
            self._owner = owner
        return self._owner

    def categories(self) -> list[str]:
        return sorted({k.category for k in self._owners()})

    def keys(self) -> list[ObjectKey]:
        return list(self._owners())

    def load(self, key: ObjectKey) -> ObjectAsset:
        part = self._owners().get(key)
        if part is None:
            raise KeyError(f"{key} is not in this catalogue")
        return part.load(key)

    def problems(self) -> list:
        """The bad assets of every scanned part."""
        return [p for part in self.parts for p in getattr(part, "problems", lambda: [])()]


def build_combined_catalogue(objects_cfg) -> CombinedCatalogue:
    """Factory: the sources of ``objects.sources``, in order, for ``objects.catalogue: combined``.

    ``objects.categories`` filters every source; the procedural part gets the listed names it
    has a generator for (none of them: it is left out).
    """
    from lvs6d.catalogue import build_source

    sources = tuple(objects_cfg.sources)
    if not sources:
        raise ValueError("objects.sources: empty; catalogue=combined needs e.g. [gso, procedural]")
    if len(set(sources)) != len(sources):
        raise ValueError(f"objects.sources: a source is listed twice in {list(sources)}")
    parts = []
    for s in sources:
        entry = SOURCES.get(s)
        known = entry.meta.get("known_categories")
        if known is not None and not is_scanned(entry):
            names = load_ref(known)
            cats = tuple(c for c in objects_cfg.categories if c in names)
            if objects_cfg.categories and not cats:
                continue
            parts.append(build_source(objects_cfg, s, cats))
        else:
            parts.append(build_source(objects_cfg, s))
    if not parts:
        raise ValueError(f"objects.categories: none of {list(objects_cfg.categories)} is in sources {list(sources)}")
    return CombinedCatalogue(parts)
