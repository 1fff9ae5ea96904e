"""The paper's objective: the policy with the least worst-case distance (Prob. II.2).

On a persistent mission (runs that never end) it is the policy that satisfies
the mission against every behaviour with the least worst-case gap between
visits of the optimising proposition (:func:`quadlab.objectives.persistent.solve_gap`).

Its solver is value iteration (:func:`quadlab.objectives.minmax.value_iteration`),
which :func:`quadlab.synthesize` runs for every objective; on a probabilistic
environment the min-max policy is also evaluated under the file's
probabilities (each figure against its own worst adversary).  Its runs are
played by the min-max adversary (``ControlAutomaton.worst_observation``) at
the adversarial regions, and it is flown, exported or run only when the
mission is guaranteed (J* finite).

Examples
--------
>>> from quadlab import synthesize
>>> from quadlab.objectives import WorstCase
>>> s = synthesize("data/surveillance.yaml", objective=WorstCase())
>>> s.objective, s.policy is s.minmax_policy, s.flight_refusal()
(WorstCase(), True, None)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

from quadlab.objectives.base import Adversary, MissionClass, ModelKind, Objective, ObjectiveError, ObjectiveName, Solution

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from quadlab.controller.control_automaton import ControlAutomaton
    from quadlab.objectives.minmax import Policy
    from quadlab.objectives.persistent.gap import GapSolution
    from quadlab.product import ProductAutomaton
    from quadlab.synthesis import Synthesis

__all__ = ["WorstCase"]


class WorstCase(Objective):
    """The least distance that is guaranteed whatever the environment shows."""

    name: ClassVar[ObjectiveName] = "worst-case"
    adversary: ClassVar[Adversary] = "worst-observation"
    needs_guarantee: ClassVar[bool] = True
    mission_classes: ClassVar[tuple[MissionClass, ...]] = ("co-safe", "persistent")

    def solve(self, P: ProductAutomaton, minmax: Policy, *, model: ModelKind,
              mission_class: MissionClass = "co-safe") -> Solution:
        if model == "nondeterministic":
            return Solution(None, minmax, minmax.iterations)
        from quadlab.objectives.stochastic.solve import evaluate_policy

        return Solution(evaluate_policy(P, minmax.slot, self.name), minmax, minmax.iterations)

    def solve_persistent(self, P: ProductAutomaton, sets: np.ndarray, alive: np.ndarray,
                         pi: int | None) -> GapSolution:
        """The gap solver: the least worst-case gap between visits of the set ``pi``."""
        from quadlab.objectives.persistent.gap import solve_gap

        if pi is None:
            raise ObjectiveError.naming("{objective}: worst-case needs a recurrence conjunct G F g to optimise",
                                        ("objective",))
        return solve_gap(P, sets[pi], sets, P.initial)

    def first_moves(self, C: ControlAutomaton) -> dict[str, Any]:
        """The move from the worst initial state (the adversary shows it); None
        when no policy guarantees the mission."""
        P, mu = C.product, C.policy
        if not len(P.initial) or not mu.realizable:
            return {"first_action": None}
        worst = max(P.initial, key=lambda k: mu.values[k])
        return {"first_action": mu.action(int(worst))}

    def _refusal(self, s: Synthesis) -> str | None:
        if not s.minmax_policy.realizable:
            return "no policy guarantees this mission (J* = infinity); nothing to fly"
        return None
