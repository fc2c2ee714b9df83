"""The procedural category generators and their registry.

``GENERATORS`` maps each category name to its :class:`CategorySpec`; it is the one place a
category is registered. Modules are grouped by how much geometry a category has:
:mod:`.simple`, :mod:`.medium` / :mod:`.medium_vessels` and the ``complex_*`` modules.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lvs6d.catalogue.generators import complex_devices as _dev
from lvs6d.catalogue.generators import complex_organic as _org
from lvs6d.catalogue.generators import complex_utensils as _ute
from lvs6d.catalogue.generators import glassware as _gla
from lvs6d.catalogue.generators import medium as _med
from lvs6d.catalogue.generators import medium_vessels as _ves
from lvs6d.catalogue.generators import simple as _sim
from lvs6d.catalogue.generators.spec import COMPLEXITIES, CategorySpec, GeneratedObject


def _spec(name: str, make: Callable[[np.random.Generator], GeneratedObject],
          size_range_m: tuple[float, float], complexity: str) -> tuple[str, CategorySpec]:
    """One registry entry, keyed by the spec's own name."""
    return name, CategorySpec(name=name, make=make, size_range_m=size_range_m, complexity=complexity)


GENERATORS: dict[str, CategorySpec] = dict([
    # simple
    _spec("ball", _sim.make_ball, _sim.BALL_SIZE_M, "simple"),
    _spec("orange", _sim.make_orange, _sim.ORANGE_SIZE_M, "simple"),
    _spec("egg", _sim.make_egg, _sim.EGG_SIZE_M, "simple"),
    _spec("box", _sim.make_box, _sim.BOX_SIZE_M, "simple"),
    _spec("can", _sim.make_can, _sim.CAN_SIZE_M, "simple"),
    _spec("medicine_bottle", _sim.make_medicine_bottle, _sim.MEDICINE_BOTTLE_SIZE_M, "simple"),
    _spec("cake", _sim.make_cake, _sim.CAKE_SIZE_M, "simple"),
    # medium
    _spec("bottle", _med.make_bottle, _med.BOTTLE_SIZE_M, "medium"),
    _spec("cup", _ves.make_cup, _ves.CUP_SIZE_M, "medium"),
    _spec("mug", _ves.make_mug, _ves.MUG_SIZE_M, "medium"),
    _spec("bowl", _ves.make_bowl, _ves.BOWL_SIZE_M, "medium"),
    _spec("plate", _ves.make_plate, _ves.PLATE_SIZE_M, "medium"),
    _spec("soap", _med.make_soap, _med.SOAP_SIZE_M, "medium"),
    _spec("cheese_wedge", _med.make_cheese_wedge, _med.CHEESE_WEDGE_SIZE_M, "medium"),
    _spec("teapot", _med.make_teapot, _med.TEAPOT_SIZE_M, "medium"),
    # complex
    _spec("banana", _org.make_banana, _org.BANANA_SIZE_M, "complex"),
    _spec("fork", _ute.make_fork, _ute.FORK_SIZE_M, "complex"),
    _spec("spoon", _ute.make_spoon, _ute.SPOON_SIZE_M, "complex"),
    _spec("knife", _ute.make_knife, _ute.KNIFE_SIZE_M, "complex"),
    _spec("scissors", _ute.make_scissors, _ute.SCISSORS_SIZE_M, "complex"),
    _spec("keyboard", _dev.make_keyboard, _dev.KEYBOARD_SIZE_M, "complex"),
    _spec("laptop", _dev.make_laptop, _dev.LAPTOP_SIZE_M, "complex"),
    _spec("clock", _dev.make_clock, _dev.CLOCK_SIZE_M, "complex"),
    _spec("toy_figure", _org.make_toy_figure, _org.TOY_FIGURE_SIZE_M, "complex"),
    _spec("teddy_bear", _org.make_teddy_bear, _org.TEDDY_BEAR_SIZE_M, "complex"),
    _spec("pineapple", _org.make_pineapple, _org.PINEAPPLE_SIZE_M, "complex"),
])

# Opt-in categories made of glass, clear plastic or metal (``objects.material_categories``, or
# named in ``objects.categories``): not in GENERATORS, so the default catalogue (its obj_ids)
# stays what it was.
MATERIAL_GENERATORS: dict[str, CategorySpec] = dict(
    _spec(name, make, size, complexity) for name, (make, size, complexity) in _gla.CATEGORIES.items())
ALL_GENERATORS: dict[str, CategorySpec] = {**GENERATORS, **MATERIAL_GENERATORS}

__all__ = ["ALL_GENERATORS", "COMPLEXITIES", "GENERATORS", "MATERIAL_GENERATORS", "CategorySpec",
           "GeneratedObject"]
