"""The HDRIs of a folder: found, split into train / test, decoded once, corrupt ones skipped.

Every ``.hdr`` / ``.exr`` under the folder (recursively) is an HDRI, named by its path
relative to the folder (so the split survives moving it). The train / test split is
:func:`lvs6d.splits.instances.hdri_split` over those names (``splits.hdri_test_fraction``,
``splits.seed``). A map is decoded when first used (:meth:`HdriLibrary.lighting`, kept per
process); a file that does not decode is logged as a warning naming it, recorded in
:attr:`HdriLibrary.problems` and never offered again. ``lvs6d hdri check DIR`` decodes all
of them up front.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

from lvs6d.hdri.io import HDRI_SUFFIXES, HdriError, read_hdri
from lvs6d.hdri.lighting import HdriLighting, analyse_hdri

log = logging.getLogger("lvs6d.hdri")


def find_hdris(root: str | Path) -> list[Path]:
    """The HDRI files under ``root``, sorted by relative path; FileNotFoundError if none."""
    root = Path(root).expanduser()
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: render.hdri_dir is not a folder")
    files = sorted((p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in HDRI_SUFFIXES
                    and not p.name.startswith(".")), key=lambda p: p.relative_to(root).as_posix())
    if not files:
        raise FileNotFoundError(f"{root}: no {' / '.join(HDRI_SUFFIXES)} files")
    return files


@functools.lru_cache(maxsize=2)
def load_map(path: str):
    """(H, W, 3) float32 linear map of ``path``, read-only, cached (the two last used)."""
    img = read_hdri(path)
    img.setflags(write=False)
    return img


@functools.lru_cache(maxsize=4096)
def lighting_of(path: str) -> HdriLighting:
    """The lighting summary of ``path`` (decoded once per process)."""
    return analyse_hdri(load_map(path))


class HdriLibrary:
    """The HDRIs of ``root`` and their split (see the module docstring).

    Parameters
    ----------
    root : folder of HDRIs. test_fraction, seed : the split (``SplitsConfig`` fields).
    """

    def __init__(self, root: str | Path, *, test_fraction: float, seed: int):
        from lvs6d.splits.instances import hdri_split

        self.root = Path(root).expanduser()
        self.files = find_hdris(self.root)
        self.names = [p.relative_to(self.root).as_posix() for p in self.files]
        self.split = hdri_split(self.names, test_fraction=test_fraction, seed=seed)
        self.problems: dict[str, str] = {}     # name -> reason

    def path_of(self, name: str) -> Path:
        return self.root / name

    def names_for(self, split: str) -> list[str]:
        """Names of ``split`` ("test": the held-out ones; anything else: train), sorted."""
        want = "test" if split == "test" else "train"
        names = [n for n in self.names if self.split[n] == want]
        if not names:
            raise ValueError(f"render.hdri_dir: {self.root} has no {want} HDRIs "
                             f"({len(self.names)} files; splits.hdri_test_fraction decides)")
        return names

    def lighting(self, name: str) -> HdriLighting | None:
        """The summary of ``name``; None (and a warning, once) when it does not decode."""
        if name in self.problems:
            return None
        try:
            return lighting_of(str(self.path_of(name)))
        except HdriError as e:
            self.problems[name] = e.reason
            log.warning("HDRI skipped: %s", e)
            return None

    def check_all(self) -> dict[str, str]:
        """Decode every file; name -> problem for the bad ones."""
        for n in self.names:
            self.lighting(n)
        return dict(self.problems)


_LIBRARIES: list[HdriLibrary] = []


@functools.lru_cache(maxsize=8)
def _library(root: str, test_fraction: float, seed: int) -> HdriLibrary:
    lib = HdriLibrary(root, test_fraction=test_fraction, seed=seed)
    _LIBRARIES.append(lib)
    del _LIBRARIES[:-8]
    return lib


def known_hdri_problems() -> dict[str, str]:
    """path -> reason of every HDRI found corrupt by this process's libraries so far (for the
    end-of-run summary; out-of-process workers report theirs in their own logs)."""
    out = {}
    for lib in list(_LIBRARIES):
        for name, reason in lib.problems.items():
            out[str(lib.path_of(name))] = reason
    return out


def build_hdri_library(render_cfg, splits_cfg) -> HdriLibrary:
    """Factory: the library of ``render.hdri_dir`` (one per process and folder)."""
    if not render_cfg.hdri_dir:
        raise ValueError("render.hdri_dir: empty; render.environment=hdri needs a folder of .hdr / .exr files")
    return _library(str(Path(render_cfg.hdri_dir).expanduser()), float(splits_cfg.hdri_test_fraction),
                    int(splits_cfg.seed))

