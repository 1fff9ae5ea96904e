"""The highest probability of accepting within a distance budget ``D``
(Storm's ``Pmax=? [F{"distance"}<=D "accepting"]``).

The solver is :func:`quadlab.objectives.stochastic.budget_product.budget_policy`
on the product augmented with the distance spent
(:func:`~quadlab.objectives.stochastic.budget_product.budget_product`), with the
distances counted exactly (``method="exact"``) or in whole units of
``resolution`` metres (``method="discretised"``: edges rounded up, ``D`` down,
a guaranteed lower bound).  A persistent mission is never accepted, so it is
refused (``check_model``).

Examples
--------
>>> from quadlab import synthesize
>>> from quadlab.objectives import Budget
>>> Budget(6), Budget(6, method="discretised", resolution=0.5)
(Budget(6.0), Budget(6.0, method='discretised', resolution=0.5))
>>> s = synthesize("data/surveillance_probabilistic.yaml", objective=Budget(9.631))
>>> s.summary()["probability_within_budget"], s.summary()["budget_method"]
(1.0, 'exact')
>>> Budget(6, method="exact", resolution=0.5)
Traceback (most recent call last):
...
quadlab.errors.ObjectiveError: resolution: the exact budget method takes no resolution (give method='discretised')
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar, Literal

from quadlab.objectives.base import Adversary, MissionClass, ModelKind, Objective, ObjectiveError, ObjectiveName, Solution

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from quadlab.objectives.minmax import Policy
    from quadlab.product import ProductAutomaton
    from quadlab.synthesis import Synthesis

__all__ = ["Budget", "BudgetMethod"]

#: How the budget product counts distances.
BudgetMethod = Literal["exact", "discretised"]


class Budget(Objective):
    """The policy that maximises the probability of acceptance within ``distance`` metres.

    Parameters
    ----------
    distance : the budget D (m), finite and >= 0.
    method : ``"exact"`` (default) or ``"discretised"``.
    resolution : the unit (m) of the discretised method; None for the exact one.
    """

    name: ClassVar[ObjectiveName] = "budget"
    takes_budget: ClassVar[bool] = True
    adversary: ClassVar[Adversary] = "minimise"
    storm_only_initial: ClassVar[bool] = True
    measures: ClassVar[str | None] = "the probability that a co-safe mission is accepted within a distance flown"

    def __init__(self, distance: float, method: BudgetMethod = "exact", resolution: float | None = None):
        from quadlab.objectives.stochastic.budget_product import _check

        if method not in ("exact", "discretised"):
            raise ObjectiveError.naming("{method}: {given} is not one of exact, discretised", ("method",), given=repr(method))
        if method == "exact" and resolution is not None:
            raise ObjectiveError.naming("{resolution}: the exact budget method takes no resolution (give method='discretised')",
                                        ("resolution",))
        if method == "discretised" and resolution is None:
            raise ObjectiveError.naming("{resolution}: the discretised budget method needs a resolution (metres)",
                                        ("resolution",))
        self.distance, self.resolution = _check(distance, resolution)
        self.method: BudgetMethod = method

    def __repr__(self) -> str:
        if self.method == "exact":
            return f"Budget({self.distance!r})"
        return f"Budget({self.distance!r}, method={self.method!r}, resolution={self.resolution!r})"

    @classmethod
    def from_parameters(cls, *, budget: float | None = None, budget_resolution: float | None = None) -> Budget:
        if budget is None:
            raise ObjectiveError.naming("{budget}: the budget objective needs a distance budget D (metres)", ("budget",))
        return cls(budget, "exact" if budget_resolution is None else "discretised", budget_resolution)

    def keyword_arguments(self) -> dict[str, Any]:
        return {"objective": self.name, "budget": self.distance, "budget_resolution": self.resolution}

    def solve(self, P: ProductAutomaton, minmax: Policy, *, model: ModelKind,
              mission_class: MissionClass = "co-safe") -> Solution:
        from quadlab.objectives.stochastic.budget_product import budget_policy, budget_product

        return self._solution_of(budget_policy(budget_product(P, self.distance, resolution=self.resolution)))

    def storm_property(self, bound: float | None = None) -> str:
        D = self.distance if bound is None else float(bound)
        return f'Pmax=? [F{{"distance"}}<={int(D) if D.is_integer() else D} "accepting"]'

    def storm_terms(self, slot_weight: np.ndarray) -> tuple[str, np.ndarray | None]:
        """The exact method: the budget on the distances; the discretised one: the
        budget in units on the distances in units (:func:`~quadlab.objectives.stochastic.budget_product.discretised`)."""
        if self.resolution is None:
            return self.storm_property(), None
        from quadlab.objectives.stochastic.budget_product import discretised

        units, limit = discretised(slot_weight, self.distance, self.resolution)
        return self.storm_property(limit), units

    def summary_fields(self, s: Synthesis) -> dict[str, Any]:
        B = s.stochastic.structure if s.stochastic is not None else None
        sizes = dict(s.sizes())
        if B is not None:
            sizes["budget_product"] = {"states": B.number_of_states, "transitions": B.number_of_transitions}
        return {
            "budget": self.distance,
            "probability_within_budget": _round(s.probability),
            "budget_method": self.method,
            "budget_resolution": self.resolution,
            "sizes": sizes,
        }


def _round(x: float) -> float:
    return round(float(x), 12)
