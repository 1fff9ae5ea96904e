"""The control automaton of a probabilistic objective, and sampled runs.

The control automaton (Def. III.4, :class:`quadlab.ControlAutomaton`) reads a
:class:`quadlab.objectives.minmax.Policy` on a generic structure.  :func:`objective_policy`
turns a :class:`~.solve.StochasticPolicy` into one: its slots, except that a state
from which acceptance has probability 0 gets no move (a run stops there and
counts as failed), and as values the *worst-case* distance still to fly under
that policy over the supports (inf where the environment could make it loop or
stop), so that ``C.worst_observation``, ``verify`` and the exports keep their
meaning for every objective.

:func:`chooser` is the environment of a sampled run, with the signature of
``choose`` in :meth:`quadlab.ControlAutomaton.run`: a probabilistic region's
property is drawn from its distribution; an adversarial region's is the one
the objective's optimal adversary picks (``StochasticPolicy.adversary``: the
successor that minimises the probability, or maximises the expected distance).
:func:`sample_runs` flies many such runs.

Examples
--------
>>> from quadlab import synthesize
>>> s = synthesize("data/surveillance_probabilistic.yaml", objective="max-probability")
>>> C = s.control_automaton
>>> run = C.run(choose=chooser(s.stochastic, C, adversary=s.objective.adversary, seed=1), max_steps=1000)
>>> run.accepted, run.regions[0]
(True, 'r5')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from quadlab.objectives.base import Adversary
from quadlab.objectives.minmax import Policy
from quadlab.objectives.stochastic.attractors import fired_slots
from quadlab.structure import Arrays, ranges

if TYPE_CHECKING:  # pragma: no cover
    from quadlab.objectives.stochastic.budget_product import BudgetProduct
    from quadlab.product import ProductAutomaton
    from quadlab.objectives.base import Objective
    from quadlab.objectives.stochastic.solve import StochasticPolicy

__all__ = ["ObjectivePolicy", "objective_policy", "worst_case_to_go", "chooser", "sample_runs"]


@dataclass(frozen=True)
class ObjectivePolicy(Policy):
    """A :class:`~quadlab.objectives.minmax.Policy` of an objective's solution
    (``values``: the worst-case distance to go under it) with the solver's result."""

    stochastic: StochasticPolicy | None = None


def worst_case_to_go(S, choice: np.ndarray) -> np.ndarray:
    """Per state the largest distance a fixed policy may still fly when the
    environment picks every successor among its support (inf where it may loop
    or stop before acceptance).  Kahn's order over the policy's graph."""
    A = S if isinstance(S, Arrays) else Arrays.of(S)
    allowed = np.zeros(A.n_slots, dtype=bool)
    live = (choice >= 0) & ~A.final
    allowed[choice[live]] = True
    V = np.where(A.final, 0.0, np.inf)
    need = np.where(allowed, np.diff(A.succ_ptr), np.iinfo(np.int64).max // 2)
    frontier = np.flatnonzero(A.final)
    while len(frontier):
        fired = fired_slots(A, need, frontier)
        if not len(fired):
            break
        cnt = A.succ_ptr[fired + 1] - A.succ_ptr[fired]
        worst = np.maximum.reduceat(V[A.succ[ranges(A.succ_ptr[fired], cnt)]], np.cumsum(cnt) - cnt)
        states = A.slot_state[fired]
        V[states] = A.slot_weight[fired] + worst
        frontier = states
    return V


def objective_policy(sp: StochasticPolicy, objective: Objective) -> ObjectivePolicy:
    """The :class:`ObjectivePolicy` of ``objective``'s solution ``sp`` (see the module docstring)."""
    S = sp.structure
    A = Arrays.of(S)
    choice = np.asarray(sp.slot, dtype=np.int64).copy()
    # the probability of acceptance under the policy (against its adversary)
    prob = sp.values if sp.kind == "probability" or sp.expected_distance is None else None
    if prob is None:
        from quadlab.objectives.stochastic.evaluate import best_response, chain_values

        if A.adversarial.any():
            prob = best_response(A, choice, "probability")[0]
        else:
            prob = chain_values(A, choice, np.full(A.n_slots, -1), "probability")
    choice[(prob <= 0) | A.final] = -1
    values = worst_case_to_go(A, choice)
    return ObjectivePolicy(cast("ProductAutomaton | BudgetProduct", S), values, choice, iterations=sp.iterations, method=objective.name, objective=objective,
                           stochastic=sp)


def chooser(sp: StochasticPolicy, C, *, adversary: Adversary | None = None, seed=None, rng=None):
    """``choose(run, region) -> observation`` for :meth:`ControlAutomaton.run`:
    probabilistic regions drawn from their distributions (``numpy`` generator
    from ``seed``), adversarial ones played by ``adversary`` (default: the
    adversary of the objective ``sp`` solves, :attr:`Objective.adversary`)."""
    if adversary is None:
        from quadlab.objectives import objective_class

        adversary = objective_class(sp.objective).adversary
    A = Arrays.of(sp.structure)
    rng = np.random.default_rng(seed) if rng is None else rng
    P = C.product
    maximise_adv = adversary == "maximise"
    adv_values = sp.values

    def label(q: int) -> str:
        return C.label(int(q))

    def _adversarial_here(run) -> bool:
        if run.state == -1:
            return A.initial_prob is None
        return bool(A.adversarial[int(C.policy.slot[run.state])])

    def choose(run, region):
        if adversary == "worst-observation" and _adversarial_here(run):
            return C.worst_observation(run, region)
        if run.state == -1:
            init = A.initial
            if A.initial_prob is not None:
                return label(init[rng.choice(len(init), p=A.initial_prob / A.initial_prob.sum())])
            v = adv_values[init]
            return label(init[int(np.argmax(v) if maximise_adv else np.argmin(v))])
        slot = int(C.policy.slot[run.state])
        lo, hi = P.succ_ptr[slot], P.succ_ptr[slot + 1]
        if A.adversarial[slot]:
            e = int(sp.adversary[slot])
            if e < 0:  # a slot the solver's adversary never faced: pick the adversary's way
                v = adv_values[A.succ[lo:hi]]
                e = lo + int(np.argmax(v) if maximise_adv else np.argmin(v))
            return label(A.succ[e])
        p = A.prob[lo:hi]
        return label(A.succ[lo + rng.choice(hi - lo, p=p / p.sum())])

    return choose


def sample_runs(sp: StochasticPolicy, C, n: int, *, adversary: Adversary | None = None, seed=None,
                max_steps: int = 100_000):
    """Fly ``n`` sampled runs (:func:`chooser`); returns ``(distances, accepted)`` as numpy arrays."""
    rng = np.random.default_rng(seed)
    choose = chooser(sp, C, adversary=adversary, rng=rng)
    dist = np.empty(n)
    ok = np.empty(n, dtype=bool)
    for i in range(n):
        run = C.run(choose=choose, max_steps=max_steps)
        dist[i] = run.distance
        ok[i] = run.accepted
    return dist, ok
