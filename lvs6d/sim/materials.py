"""Physical defaults: density per category (kg/m^3) and contact friction.

Densities are bulk values of the whole object (its closed mesh volume times the density gives
its mass), so hollow things (cups, bowls, teapots, laptops) get a low effective density: their
procedural meshes are closed solids, while the real object is mostly air.
"""

from __future__ import annotations

from dataclasses import dataclass

# kg/m^3, effective density of the closed mesh volume (water = 1000).
DENSITY_KG_M3: dict[str, float] = {
    "ball": 100.0,          # inflated rubber ball
    "banana": 950.0,
    "bottle": 400.0,        # plastic bottle, half full
    "bowl": 600.0,          # ceramic, mesh volume includes the inside
    "box": 300.0,           # cardboard box with contents
    "cake": 500.0,
    "can": 700.0,           # full drink can ~ 0.35 kg / 0.4 l
    "cheese_wedge": 1100.0,
    "clock": 500.0,
    "cup": 400.0,
    "egg": 1030.0,
    "fork": 7800.0,         # stainless steel
    "keyboard": 600.0,
    "knife": 7800.0,
    "laptop": 800.0,
    "medicine_bottle": 300.0,
    "mug": 700.0,
    "orange": 850.0,
    "pineapple": 900.0,
    "plate": 2000.0,        # ceramic, nearly solid
    "scissors": 3000.0,
    "soap": 1050.0,
    "spoon": 7800.0,
    "teapot": 400.0,
    "teddy_bear": 150.0,
    "toy_figure": 1000.0,   # solid plastic
}
DEFAULT_DENSITY_KG_M3 = 500.0  # any category not in the table


@dataclass(frozen=True)
class Friction:
    """Contact friction coefficients (dimensionless), MuJoCo's three.

    sliding : Coulomb coefficient (wood / plastic ~ 0.5 - 1).
    torsional : spin resistance, metres (MuJoCo's unit for it).
    rolling : rolling resistance, metres; non-zero so round objects on a facet stay put.
    """

    sliding: float = 0.8
    torsional: float = 0.01
    rolling: float = 0.001


def density_kg_m3(category: str) -> float:
    """Effective density of a category (kg/m^3); DEFAULT_DENSITY_KG_M3 when unknown."""
    return float(DENSITY_KG_M3.get(category, DEFAULT_DENSITY_KG_M3))


def build_friction() -> Friction:
    """The default friction of every contact."""
    return Friction()
