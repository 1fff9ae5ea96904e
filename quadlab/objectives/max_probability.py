"""The highest probability of accepting the mission (Storm's ``Pmax=? [F "accepting"]``).

The solver is :func:`quadlab.objectives.stochastic.max_probability` on the
product (adversarial regions minimise the probability, and play so in sampled
runs); the control automaton runs its policy, with no move where acceptance
has probability 0 (:func:`~quadlab.objectives.stochastic.sampling.objective_policy`).
On a persistent mission the solver is
:func:`quadlab.objectives.persistent.persistent_max_probability` on ``T x B``
(the almost-sure region of the Büchi acceptance, then reachability).

Examples
--------
>>> from quadlab import synthesize
>>> from quadlab.objectives import MaxProbability
>>> s = synthesize("data/surveillance_probabilistic.yaml", "F rwd1", objective=MaxProbability())
>>> s.probability, s.minmax_policy.realizable, s.flight_refusal()
(1.0, False, None)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from quadlab.objectives.base import Adversary, MissionClass, ModelKind, Objective, ObjectiveName, Solution

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from quadlab.objectives.minmax import Policy
    from quadlab.objectives.persistent.probability import ProbabilitySolution
    from quadlab.product import ProductAutomaton

__all__ = ["MaxProbability"]


class MaxProbability(Objective):
    """The policy that maximises the probability of acceptance."""

    name: ClassVar[ObjectiveName] = "max-probability"
    adversary: ClassVar[Adversary] = "minimise"
    mission_classes: ClassVar[tuple[MissionClass, ...]] = ("co-safe", "persistent")

    def solve(self, P: ProductAutomaton, minmax: Policy, *, model: ModelKind,
              mission_class: MissionClass = "co-safe") -> Solution:
        from quadlab.objectives.stochastic.solve import max_probability

        return self._solution_of(max_probability(P))

    def solve_persistent(self, P: ProductAutomaton, sets: np.ndarray, alive: np.ndarray,
                         pi: int | None) -> ProbabilitySolution:
        """The largest probability that the run visits every acceptance set infinitely often."""
        from quadlab.objectives.persistent.probability import persistent_max_probability

        return persistent_max_probability(P, sets, alive)

    def storm_property(self) -> str:
        return 'Pmax=? [F "accepting"]'
