"""Object materials as plain data: glass, clear plastic, metal, glossy ceramic, or the asset's own.

A :class:`MaterialSpec` says how a renderer shades one placed object. It is scene data (frozen,
JSON-ready through :meth:`MaterialSpec.to_dict`), consumed by the backends and recorded per
object in ``scene_gt_lvs6d.json``; it never changes the geometry, so the ground-truth pass
(depth, masks, gt_info) is exact whatever the material.

Kinds (``MATERIAL_KINDS``):

- ``"asset"``: the asset's own :class:`~lvs6d.catalogue.base.Material` and colours, unchanged
  (the default of every object; :func:`asset_material` records its roughness / metalness).
- ``"glass"``: a dielectric seen through. Cycles renders it with the Principled BSDF's
  transmission (``transmission`` = 1), index of refraction ``ior`` (soda-lime glass 1.5 to
  1.53, borosilicate 1.47), an optional ``tint_rgb`` (linear RGB transmittance colour; white =
  clear) and low ``roughness`` (0 = polished, up to ~0.15 = frosted). The light crosses the
  object's real walls (the mesh is closed and vessels have modelled wall thickness), so the
  refraction offset follows the geometry; nothing here fakes a thickness.
- ``"plastic"``: clear plastic (PET, polycarbonate): transmission with ``ior`` 1.49 to 1.59,
  a little rougher than glass, often tinted.
- ``"metal"``: a conductor: ``metallic`` = 1, ``base_rgb`` its reflectance colour (linear RGB
  F0 of steel, aluminium, copper, brass, gold), ``roughness`` 0.05 (polished) to 0.45
  (brushed); ``anisotropy`` > 0 streaks the highlight along the brushing direction.
- ``"ceramic"``: glossy glazed ceramic: the asset's colours under a clear ``coat`` layer
  (weight 0..1, ``coat_roughness`` low), which gives the sharp reflections of a glaze.

``alpha`` is what a rasteriser that cannot refract draws instead of transmission: the
pyrender backend blends the object at this opacity with a strong specular (an approximation,
said so in ``docs/rendering.md``); 1 for every opaque kind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MATERIAL_KINDS = ("asset", "glass", "plastic", "metal", "ceramic")
TRANSPARENT_KINDS = ("glass", "plastic")

# Linear-RGB normal-incidence reflectance (F0) of common metals, rounded from published
# optical constants (e.g. Hoffman, "Physics and Math of Shading", 2013). Name -> (r, g, b).
METAL_F0_RGB: dict[str, tuple[float, float, float]] = {
    "steel": (0.56, 0.57, 0.58),
    "aluminium": (0.91, 0.92, 0.92),
    "chrome": (0.55, 0.56, 0.55),
    "copper": (0.95, 0.64, 0.54),
    "brass": (0.91, 0.78, 0.42),
    "gold": (1.00, 0.77, 0.34),
}

# Tints of glass and clear plastic, linear RGB transmittance per unit path (white = clear).
GLASS_TINTS_RGB: dict[str, tuple[float, float, float]] = {
    "clear": (1.0, 1.0, 1.0),
    "green": (0.80, 0.95, 0.82),
    "amber": (0.95, 0.72, 0.40),
    "blue": (0.78, 0.88, 1.0),
    "grey": (0.80, 0.80, 0.80),
}


@dataclass(frozen=True)
class MaterialSpec:
    """How one object is shaded (see the module docstring for each kind).

    kind : one of ``MATERIAL_KINDS``.
    roughness : 0..1, the surface's (GGX) roughness.
    metallic : 0..1.
    transmission : 0..1, the fraction of light that refracts through (glass, plastic: 1).
    ior : index of refraction, 1.0..3.0 (glass 1.47-1.53).
    tint_rgb : (3,) linear RGB transmittance colour, 0..1; white = clear.
    base_rgb : (3,) linear RGB base colour replacing the asset's colours (metal: F0), or None
        to keep the asset's colours / texture.
    anisotropy : 0..1, brushed metal's highlight streak.
    coat : 0..1 weight of a clear coat (glazed ceramic); ``coat_roughness`` 0..1.
    alpha : 0..1 opacity a rasteriser draws instead of transmission.
    name : a label (the metal or tint name, "asset"), recorded, not used for shading.
    """

    kind: str = "asset"
    roughness: float = 0.5
    metallic: float = 0.0
    transmission: float = 0.0
    ior: float = 1.45
    tint_rgb: tuple[float, float, float] = (1.0, 1.0, 1.0)
    base_rgb: tuple[float, float, float] | None = None
    anisotropy: float = 0.0
    coat: float = 0.0
    coat_roughness: float = 0.03
    alpha: float = 1.0
    name: str = "asset"

    def __post_init__(self) -> None:
        if self.kind not in MATERIAL_KINDS:
            raise ValueError(f"material kind must be one of {MATERIAL_KINDS}, got {self.kind!r}")
        for field_name in ("roughness", "metallic", "transmission", "anisotropy", "coat",
                           "coat_roughness", "alpha"):
            v = getattr(self, field_name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"material {self.kind}: {field_name} must be in [0, 1], got {v!r}")
        if not (math.isfinite(self.ior) and 1.0 <= self.ior <= 3.0):
            raise ValueError(f"material {self.kind}: ior must be in [1, 3], got {self.ior!r}")
        for field_name in ("tint_rgb", "base_rgb"):
            v = getattr(self, field_name)
            if v is None and field_name == "base_rgb":
                continue
            if len(v) != 3 or not all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in v):
                raise ValueError(f"material {self.kind}: {field_name} must be 3 values in [0, 1], got {v!r}")

    @property
    def transparent(self) -> bool:
        """Whether light passes through (glass, plastic)."""
        return self.transmission > 0.0

    def to_dict(self) -> dict:
        """The JSON-ready record (``scene_gt_lvs6d.json``'s per-object ``material``)."""
        return {"kind": self.kind, "name": self.name, "roughness": float(self.roughness),
                "metallic": float(self.metallic), "transmission": float(self.transmission),
                "ior": float(self.ior), "tint_rgb": [float(c) for c in self.tint_rgb],
                "base_rgb": None if self.base_rgb is None else [float(c) for c in self.base_rgb],
                "anisotropy": float(self.anisotropy), "coat": float(self.coat),
                "coat_roughness": float(self.coat_roughness), "alpha": float(self.alpha)}

    @classmethod
    def from_dict(cls, d: dict, where: str = "material") -> "MaterialSpec":
        """Inverse of :meth:`to_dict`; a malformed record raises ValueError naming ``where``."""
        if not isinstance(d, dict):
            raise ValueError(f"{where}: expected a mapping, got {type(d).__name__}")
        try:
            base = d.get("base_rgb")
            return cls(kind=str(d["kind"]), roughness=float(d["roughness"]), metallic=float(d["metallic"]),
                       transmission=float(d["transmission"]), ior=float(d["ior"]),
                       tint_rgb=tuple(float(c) for c in d["tint_rgb"]),
                       base_rgb=None if base is None else tuple(float(c) for c in base),
                       anisotropy=float(d.get("anisotropy", 0.0)), coat=float(d.get("coat", 0.0)),
                       coat_roughness=float(d.get("coat_roughness", 0.03)),
                       alpha=float(d.get("alpha", 1.0)), name=str(d.get("name", d["kind"])))
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{where}: not a material record ({e})") from None


def asset_material(roughness: float = 0.5, metallic: float = 0.0) -> MaterialSpec:
    """The spec of an object shaded with its asset's own material (roughness, metalness)."""
    return MaterialSpec(kind="asset", roughness=float(np.clip(roughness, 0, 1)),
                        metallic=float(np.clip(metallic, 0, 1)), name="asset")


def _pick(rng: np.random.Generator, table: dict) -> str:
    names = sorted(table)
    return names[int(rng.integers(len(names)))]


def sample_glass(rng: np.random.Generator, *, tint_probability: float = 0.3) -> MaterialSpec:
    """Glass: ior U(1.47, 1.53), roughness mostly polished (10 % frosted up to 0.15), clear or
    (``tint_probability``) one of ``GLASS_TINTS_RGB``."""
    tint = _pick(rng, {k: v for k, v in GLASS_TINTS_RGB.items() if k != "clear"}) \
        if rng.uniform() < tint_probability else "clear"
    frosted = rng.uniform() < 0.1
    rough = rng.uniform(0.06, 0.15) if frosted else rng.uniform(0.0, 0.02)
    return MaterialSpec(kind="glass", roughness=float(rough), transmission=1.0,
                        ior=float(rng.uniform(1.47, 1.53)), tint_rgb=GLASS_TINTS_RGB[tint],
                        alpha=float(rng.uniform(0.15, 0.3)), name=f"{tint}_glass")


def sample_plastic(rng: np.random.Generator, *, tint_probability: float = 0.5) -> MaterialSpec:
    """Clear plastic: ior U(1.49, 1.59) (PMMA to polycarbonate), roughness U(0.02, 0.12)."""
    tint = _pick(rng, {k: v for k, v in GLASS_TINTS_RGB.items() if k != "clear"}) \
        if rng.uniform() < tint_probability else "clear"
    return MaterialSpec(kind="plastic", roughness=float(rng.uniform(0.02, 0.12)), transmission=1.0,
                        ior=float(rng.uniform(1.49, 1.59)), tint_rgb=GLASS_TINTS_RGB[tint],
                        alpha=float(rng.uniform(0.25, 0.45)), name=f"{tint}_plastic")


def sample_metal(rng: np.random.Generator, *, brushed_probability: float = 0.4) -> MaterialSpec:
    """Metal: one of ``METAL_F0_RGB``; polished (roughness U(0.03, 0.12)) or brushed
    (U(0.2, 0.45), anisotropy U(0.5, 0.9))."""
    name = _pick(rng, METAL_F0_RGB)
    brushed = rng.uniform() < brushed_probability
    rough = rng.uniform(0.2, 0.45) if brushed else rng.uniform(0.03, 0.12)
    return MaterialSpec(kind="metal", roughness=float(rough), metallic=1.0, base_rgb=METAL_F0_RGB[name],
                        anisotropy=float(rng.uniform(0.5, 0.9)) if brushed else 0.0,
                        name=f"{'brushed' if brushed else 'polished'}_{name}")


def sample_ceramic(rng: np.random.Generator) -> MaterialSpec:
    """Glazed ceramic: the asset's colours, roughness U(0.15, 0.4) under a clear coat of weight
    U(0.6, 1.0) and roughness U(0.0, 0.05)."""
    return MaterialSpec(kind="ceramic", roughness=float(rng.uniform(0.15, 0.4)), ior=1.5,
                        coat=float(rng.uniform(0.6, 1.0)), coat_roughness=float(rng.uniform(0.0, 0.05)),
                        name="glazed_ceramic")


SAMPLERS = {"glass": sample_glass, "plastic": sample_plastic, "metal": sample_metal,
            "ceramic": sample_ceramic}


def sample_object_material(rng: np.random.Generator, *, transparent_fraction: float = 0.0,
                           metal_fraction: float = 0.0, glossy_fraction: float = 0.0,
                           plastic_share: float = 0.3, roughness: float = 0.5,
                           metallic: float = 0.0) -> MaterialSpec:
    """One object's material: transparent with probability ``transparent_fraction`` (glass, or
    clear plastic with probability ``plastic_share``), metal with ``metal_fraction``, glazed
    ceramic with ``glossy_fraction``, else the asset's own (``roughness``, ``metallic``).

    The fractions are probabilities per object and must sum to at most 1. With all three 0
    (the default) no number is drawn from ``rng``, so a run without material randomisation
    consumes its streams exactly as before.
    """
    fr = (transparent_fraction, metal_fraction, glossy_fraction)
    if any(not 0.0 <= f <= 1.0 for f in fr) or sum(fr) > 1.0 + 1e-9:
        raise ValueError(f"material fractions must be in [0, 1] and sum to at most 1, got "
                         f"transparent {transparent_fraction}, metal {metal_fraction}, glossy {glossy_fraction}")
    if sum(fr) == 0.0:
        return asset_material(roughness, metallic)
    u = rng.uniform()
    if u < transparent_fraction:
        return sample_plastic(rng) if rng.uniform() < plastic_share else sample_glass(rng)
    if u < transparent_fraction + metal_fraction:
        return sample_metal(rng)
    if u < sum(fr):
        return sample_ceramic(rng)
    return asset_material(roughness, metallic)


def build_material(kind: str, rng: np.random.Generator, roughness: float = 0.5,
                   metallic: float = 0.0) -> MaterialSpec:
    """Factory: a material of ``kind`` drawn from ``rng`` ("asset": the asset's own)."""
    if kind == "asset":
        return asset_material(roughness, metallic)
    if kind not in SAMPLERS:
        raise ValueError(f"material kind must be one of {MATERIAL_KINDS}, got {kind!r}")
    return SAMPLERS[kind](rng)
