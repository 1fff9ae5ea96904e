"""Max-probability of a persistent mission on MDPs and games.

The mission is won with probability 1 from the states of the almost-sure
generalised-Büchi region ``W`` (the greatest ``W`` such that from every state
of ``W``, for every acceptance set ``F_j``, the controller can reach ``F_j``
again, in at least one move, with probability 1 against every adversary,
staying in ``W``: :func:`quadlab.objectives.stochastic.attractors.almost_sure`).
On a game without chance (a nondeterministic file) that is the sure winning
region.  For this prefix-independent objective the value is the largest
probability of reaching ``W`` (the adversary minimising it), computed by the
existing reachability solver
(:func:`quadlab.objectives.stochastic.max_probability`).

The policy has memory: before ``W`` it follows the reachability policy; in ``W``
it seeks ``F_0``, then ``F_1``, ... along the almost-sure strategies, round and
round.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadlab.objectives.stochastic import StochasticPolicy, max_probability
from quadlab.objectives.stochastic.attractors import _stays, almost_sure
from quadlab.structure import Arrays, TransitionStructure

__all__ = ["ProbabilityStrategy", "almost_sure_region", "persistent_max_probability"]


def _structure(P, final: np.ndarray) -> TransitionStructure:
    return TransitionStructure.from_successors(slot_ptr=P.slot_ptr, slot_weight=P.slot_weight, succ_ptr=P.succ_ptr, succ=P.succ,
                     succ_prob=P.succ_prob, initial=P.initial, initial_prob=P.initial_prob, final=final)


def _first_slot(A: Arrays, ok: np.ndarray) -> np.ndarray:
    """Per state its first slot in ``ok`` (-1: none)."""
    out = np.full(A.n, -1, dtype=np.int64)
    cand = np.flatnonzero(ok)
    if len(cand):
        states, first = np.unique(A.slot_state[cand], return_index=True)
        out[states] = cand[first]
    return out


def almost_sure_region(A: Arrays, sets: np.ndarray, alive: np.ndarray):
    """``(W, seek)``: the almost-sure generalised-Büchi region and, per set ``j``
    and state of ``W``, the slot that heads for ``F_j`` (``seek[j]``)."""
    W = alive.copy()
    while True:
        stays = _stays(A, W)
        reach, seek = [], []
        for F in sets:
            Y, slot = almost_sure(A, F & W, stays)
            again = stays & _stays(A, Y)  # slots whose every successor reaches F_j a.s.
            X = np.zeros(A.n, dtype=bool)
            X[A.slot_state[again]] = True
            reach.append(X & W)
            seek.append(np.where(slot >= 0, slot, _first_slot(A, again)))
        new = np.logical_and.reduce(reach)
        if np.array_equal(new, W):
            return W, np.stack(seek)
        W = new


@dataclass(frozen=True)
class ProbabilityStrategy:
    """Memory ``0``: reaching ``W``; memory ``1 + j``: in ``W``, seeking ``F_j``."""

    sets: np.ndarray = field(repr=False)
    region: np.ndarray = field(repr=False)
    reach_slot: np.ndarray = field(repr=False)
    seek_slot: np.ndarray = field(repr=False)
    initial_memory: int = 0

    @property
    def k(self) -> int:
        return len(self.sets)

    @property
    def memory_size(self) -> int:
        return 1 + self.k

    def update(self, m: int, q: int) -> int:
        if m == 0:
            if not self.region[q]:
                return 0
            m = 1
        j = m - 1
        return 1 + (j + 1) % self.k if self.sets[j, q] else m

    def slot(self, m: int, q: int) -> int:
        return int(self.reach_slot[q] if m == 0 else self.seek_slot[m - 1, q])

    def describe(self, m: int) -> str:
        return "reach" if m == 0 else f"seek {m - 1}"


@dataclass(frozen=True)
class ProbabilitySolution:
    """The max-probability strategy, the probability from the initial states and
    per product state (``values``), and the reachability policy into ``W``."""

    strategy: ProbabilityStrategy
    probability: float
    values: np.ndarray = field(repr=False)
    reach: StochasticPolicy = field(repr=False)

    @property
    def winning(self) -> np.ndarray:
        """The product states from which the mission is won with probability 1 (``W``)."""
        return self.strategy.region

    def value(self, q: int, m: int) -> float:
        """What the adversary plays against at product state ``q`` (larger is worse
        for the controller): the probability of the mission, negated."""
        return -float(self.values[q])


def persistent_max_probability(P, sets: np.ndarray, alive: np.ndarray) -> ProbabilitySolution:
    """The largest probability of the mission and a finite-memory policy attaining it."""
    A = Arrays.of(_structure(P, np.zeros(P.number_of_states, dtype=bool)))
    W, seek = almost_sure_region(A, sets, alive)
    reach = max_probability(_structure(P, W))
    strategy = ProbabilityStrategy(sets, W, np.where(W, -1, reach.slot), seek)
    return ProbabilitySolution(strategy, float(reach.value), reach.values, reach)
