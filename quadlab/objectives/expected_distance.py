"""The least expected distance among the policies that accept almost surely
(Storm's ``R{"distance"}min=? [F "accepting"]``).

The solver is :func:`quadlab.objectives.stochastic.expected_distance` on the
product (adversarial regions maximise the distance, and play so in sampled
runs); where no policy accepts with probability 1 it returns the
max-probability policy with a ``reason``.  A persistent mission is never
accepted, so it is refused (``check_model``).

Examples
--------
>>> from quadlab import synthesize
>>> from quadlab.objectives import ExpectedDistance
>>> s = synthesize("data/surveillance_probabilistic.yaml", objective=ExpectedDistance())
>>> round(s.expected_distance, 3), s.flight_refusal()
(4.376, None)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from quadlab.objectives.base import Adversary, MissionClass, ModelKind, Objective, ObjectiveName, Solution

if TYPE_CHECKING:  # pragma: no cover
    from quadlab.objectives.minmax import Policy
    from quadlab.product import ProductAutomaton

__all__ = ["ExpectedDistance"]


class ExpectedDistance(Objective):
    """The policy that minimises the expected distance to acceptance."""

    name: ClassVar[ObjectiveName] = "expected-distance"
    adversary: ClassVar[Adversary] = "maximise"
    measures: ClassVar[str | None] = "the distance flown until a co-safe mission is accepted"

    def solve(self, P: ProductAutomaton, minmax: Policy, *, model: ModelKind,
              mission_class: MissionClass = "co-safe") -> Solution:
        from quadlab.objectives.stochastic.solve import expected_distance

        return self._solution_of(expected_distance(P))

    def storm_property(self) -> str:
        return 'R{"distance"}min=? [F "accepting"]'
