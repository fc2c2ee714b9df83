"""The evaluation protocols of ``lvs6d eval --protocol``: each name, its implementation, its options.

An evaluator factory is ``build(*, n_points, seed, min_visible_px, options) ->``
:class:`lvs6d.eval.evaluator.Evaluator`; its options dataclass is filled from ``lvs6d eval
--set KEY=VALUE``. To add a protocol (a new set of metrics), write its module and add one
``EVALUATORS.add`` line here (``docs/architecture.md``, "How to add a metric").
"""

from __future__ import annotations

from dataclasses import dataclass

from lvs6d.config.fields import option
from lvs6d.config.registry import Registry

EVALUATORS = Registry("evaluation protocol", "--protocol")


@dataclass(frozen=True)
class Lvs6dProtocolOptions:
    """``--protocol lvs6d``."""

    fscore_threshold_m: float = option(0.01, "F-Score distance threshold, metres", 1e-6, 1.0)


EVALUATORS.add("lvs6d", "lvs6d.eval.protocol_lvs6d:build_lvs6d_evaluator", options=Lvs6dProtocolOptions,
               doc="NOCS-style AP at 3D IoU 0.25 / 0.5 / 0.75, APE, Chamfer, F-Score, SPE, pose accuracy")
EVALUATORS.add("unipr", "lvs6d.eval.protocol_unipr:build_unipr_evaluator",
               doc="the UniPR authors' metric loop: AP at IoU 0.5 of hits, APE, squared Chamfer x 100, pooled per subset")
