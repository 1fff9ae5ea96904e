"""The worst-case gap of a persistent mission on the product ``P = T x B``.

The optimising proposition ``pi`` is the ``g`` of one recurrence ``G F g``; a
*pi-state* of ``P`` is one whose shown property satisfies ``pi`` (its Büchi
component is in that recurrence's acceptance set).  A run's gaps are the
distances between successive pi-visits, the first from the start.  The
controller must satisfy the mission (visit every acceptance set ``F_j``
infinitely often, never the sink) against every behaviour, and among such
policies minimise the worst case of the largest gap.

For a threshold ``D`` the solver computes, without a distance counter:

* ``Z``: the pi-states from which the controller can go on forever with every
  gap at most ``D`` and every ``F_j`` visited infinitely often (a greatest
  fixpoint over pi-states);
* ``h(q)``: the budget needed at ``q`` to reach a pi-state of ``Z`` (pi-states are
  terminal: 0 in ``Z``, infinite outside);
* ``B_j(q)``: the budget needed at ``q`` to reach ``F_j`` and then ``Z``, in
  levels: level-1 pi-states reach it within one gap, level-``l`` pi-states
  within one gap to ``F_j`` or to a pi-state of a lower level (``h`` on ``F_j``;
  the pi-states of lower levels are terminal 0, the others terminal infinity);

each a min-max reachability value computed by Bellman sweeps
(:func:`budget_sweeps`).  ``Z`` keeps the pi-states that have a level for every
``j``.  The strategy has memory ``(j, returning)`` or ``(j, seeking, level)``:
seek ``F_j`` with the slots of the origin's level (so levels fall and ``F_j`` is
reached); once it is visited, return to ``Z`` along ``h`` and seek ``F_{j+1}``.
Its worst gap is exact (the min-max values are attained by the adversary);
rounds then ask for a strictly smaller threshold until none is feasible.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field

import numpy as np

from quadlab.objectives.minmax import TIE
from quadlab.structure import TransitionStructure, ranges

__all__ = ["GapSolution", "GapStrategy", "budget_sweeps", "solve_gap"]


class _Sweeper:
    """Bellman values of the slot-class representatives only (the states of a class
    have the same slots), spread to every state."""

    def __init__(self, P: TransitionStructure):
        reps, self.of = P.class_representatives
        count = P.slot_ptr[reps + 1] - P.slot_ptr[reps]
        idx = ranges(P.slot_ptr[reps], count)
        self.weight, self.sets = P.slot_weight[idx], P.slot_set[idx]
        self.has = count > 0
        self.starts = (np.cumsum(count) - count)[self.has]
        self.n_reps = len(reps)
        self.P = P

    def best(self, J: np.ndarray) -> np.ndarray:
        P = self.P
        worst = np.maximum.reduceat(J[P.set_succ], P.set_ptr[:-1]) if P.number_of_sets else np.zeros(0)
        out = np.full(self.n_reps, np.inf)
        if self.has.any():
            out[self.has] = np.minimum.reduceat(self.weight + worst[self.sets], self.starts)
        return out[self.of]


_SWEEPERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _sweeper(P: TransitionStructure) -> _Sweeper:
    sw = _SWEEPERS.get(P)
    if sw is None:
        sw = _SWEEPERS[P] = _Sweeper(P)
    return sw


def _within(x: np.ndarray, D: float) -> np.ndarray:
    """``x`` is finite and at most ``D`` (within ``TIE``)."""
    return np.isfinite(x) & (x <= D + TIE)


def budget_sweeps(P: TransitionStructure, fixed: np.ndarray, base: np.ndarray):
    """The min-max reachability values: ``J = base`` on ``fixed``, elsewhere the
    least fixpoint of ``J(q) = min_a max_{q'} (w + J(q'))`` (Bellman sweeps from
    infinity; with positive weights this is the value).

    Returns ``(J, best, sweeps)``: the values, per state ``min_a max (w + J)``
    (on fixed states too: the budget needed to start from there), and the number
    of sweeps.
    """
    J = np.where(fixed, base, np.inf)
    sweeps = 0
    sweeper = _sweeper(P)
    while True:
        sweeps += 1
        best = sweeper.best(J)
        new = np.where(fixed, base, best)
        if np.array_equal(new, J):
            return J, best, sweeps
        J = new


def best_slot(P: TransitionStructure, J: np.ndarray, q: int) -> int:
    """The first slot of ``q`` within ``TIE`` of ``min_a (w + max_{q'} J(q'))`` (-1: none finite)."""
    lo, hi = int(P.slot_ptr[q]), int(P.slot_ptr[q + 1])
    if lo == hi:
        return -1
    sets = P.slot_set[lo:hi]
    size = P.set_size[sets]
    worst = np.maximum.reduceat(J[P.set_succ[ranges(P.set_ptr[sets], size)]], np.cumsum(size) - size)
    val = P.slot_weight[lo:hi] + worst
    k = int(np.argmin(val))
    if not np.isfinite(val[k]):
        return -1
    return lo + int(np.flatnonzero(val <= val[k] + TIE)[0])


@dataclass(frozen=True)
class _Levels:
    """For one acceptance set ``F_j``: the level of each pi-state of ``Z`` (0: none) and,
    per level ``l``, the values and fresh-start budgets of its segments."""

    level: np.ndarray
    values: list
    best: list
    sweeps: int


def _seek_levels(P, pi: np.ndarray, Z: np.ndarray, F: np.ndarray, h: np.ndarray, D: float) -> _Levels:
    n = P.number_of_states
    level = np.zeros(n, dtype=np.int64)
    established = np.zeros(n, dtype=bool)
    fixed = F | pi
    on_F = np.where(pi, np.where(Z, 0.0, np.inf), h)
    values, bests = [], []
    sweeps = 0
    while True:
        J, best, s = budget_sweeps(P, fixed, np.where(F, on_F, np.where(established, 0.0, np.inf)))
        sweeps += s
        values.append(J)
        bests.append(best)
        new = pi & Z & (level == 0) & _within(best, D)
        level[new] = len(values)
        if not (new & ~F).any():
            return _Levels(level, values, bests, sweeps)
        established |= new & ~F


def _feasible(P, pi: np.ndarray, sets: np.ndarray, D: float):
    """The fixpoint ``Z`` for threshold ``D``: ``(Z, h, levels per set, sweeps)``."""
    Z = pi.copy()
    sweeps = 0
    while True:
        h, _, s = budget_sweeps(P, pi, np.where(Z, 0.0, np.inf))
        sweeps += s
        levels = [_seek_levels(P, pi, Z, F, h, D) for F in sets]
        sweeps += sum(lv.sweeps for lv in levels)
        keep = Z & np.logical_and.reduce([lv.level > 0 for lv in levels])
        if np.array_equal(keep, Z):
            return Z, h, levels, sweeps
        Z = keep


@dataclass(frozen=True)
class GapStrategy:
    """The finite-memory strategy.  Memory ``m < k``: returning to ``Z``, then seeking
    ``F_m``; ``m = k + j L + (l - 1)``: seeking ``F_j`` from a level-``l`` origin.
    Initially returning, with ``F_0`` next."""

    product: TransitionStructure = field(repr=False)
    pi: np.ndarray = field(repr=False)  # per product state: shows pi
    sets: np.ndarray = field(repr=False)  # (k, n): the acceptance sets
    level: np.ndarray = field(repr=False)  # (k, n): the level of each pi-state of Z per set
    return_values: np.ndarray = field(repr=False)  # h
    seek_values: np.ndarray = field(repr=False)  # (k, L, n): the values of each level's segments
    initial_memory: int = 0
    _slots: dict = field(default_factory=dict, repr=False, compare=False)  # (values row, q) -> slot

    @property
    def k(self) -> int:
        return len(self.sets)

    @property
    def levels(self) -> int:
        return self.seek_values.shape[1]

    @property
    def memory_size(self) -> int:
        return self.k * (1 + self.levels)

    def _decode(self, m: int) -> tuple[int, int]:
        """``(j, level)``; level 0 while returning."""
        if m < self.k:
            return m, 0
        j, lv = divmod(m - self.k, self.levels)
        return j, lv + 1

    def update(self, m: int, q: int) -> int:
        """The memory after arriving at product state ``q`` with memory ``m``."""
        j, lv = self._decode(m)
        if self.pi[q]:
            for _ in range(max(1, self.k - 1)):  # the sets visited here, leaving one to seek
                if not self.sets[j, q]:
                    break
                j = (j + 1) % self.k
            new = int(self.level[j, q])
            return self.k + j * self.levels + new - 1 if new > 0 else m
        if lv and self.sets[j, q]:
            return (j + 1) % self.k
        return m

    def slot(self, m: int, q: int) -> int:
        j, lv = self._decode(m)
        key = (j, lv, q)
        s = self._slots.get(key)
        if s is None:
            J = self.seek_values[j, lv - 1] if lv else self.return_values
            s = self._slots[key] = best_slot(self.product, J, q)
        return s

    def describe(self, m: int) -> str:
        j, lv = self._decode(m)
        return f"seek set {j} (level {lv})" if lv else f"return (set {j} next)"


@dataclass(frozen=True)
class GapSolution:
    """The gap-optimal strategy and its worst-case gap (inf: unrealizable)."""

    strategy: GapStrategy | None
    worst_case_gap: float
    rounds: int
    sweeps: int
    winning: np.ndarray = field(repr=False)  # product states from which the mission is won (threshold infinity)
    thresholds: tuple[float, ...] = ()
    return_values: np.ndarray | None = field(default=None, repr=False)  # h of the last feasible round
    seek_values: np.ndarray | None = field(default=None, repr=False)  # (k, L, n)
    seek_best: np.ndarray | None = field(default=None, repr=False)  # (k, L, n)

    @property
    def realizable(self) -> bool:
        return self.strategy is not None

    def value(self, q: int, m: int) -> float:
        """What is left of the current gap's worst case at product state ``q`` with
        memory ``m`` (0 at a pi-state: the gap ends there)."""
        st, h, seek = self.strategy, self.return_values, self.seek_values
        assert st is not None and h is not None and seek is not None
        if st.pi[q]:
            return 0.0
        j, lv = st._decode(m)
        return float(seek[j, lv - 1, q] if lv else h[q])


def _pad(rows: list, L: int, fill) -> np.ndarray:
    return np.stack(rows + [np.full_like(rows[0], fill)] * (L - len(rows)))


def _strategy_gap(P, st: GapStrategy, h: np.ndarray, seek_best: np.ndarray, initial) -> float:
    """The exact worst gap of the strategy: the largest segment value over the
    reachable (state, memory) pairs (each min-max value is attained)."""
    worst = max((float(h[q]) for q in initial), default=math.inf)
    seen: set = set()
    stack = [(int(q), st.update(st.initial_memory, int(q))) for q in initial]
    while stack:
        q, m = stack.pop()
        if (q, m) in seen:
            continue
        seen.add((q, m))
        if st.pi[q]:
            j, lv = st._decode(m)
            if not lv:
                return math.inf
            worst = max(worst, float(seek_best[j, lv - 1, q]))
        s = st.slot(m, q)
        if s < 0:
            return math.inf
        stack.extend((q2, st.update(m, q2)) for q2 in P.successors(s).tolist())
    return worst


def solve_gap(P: TransitionStructure, pi: np.ndarray, sets: np.ndarray, initial: np.ndarray,
              max_rounds: int = 100_000) -> GapSolution:
    """Minimise the worst-case largest gap (see the module docstring).

    ``pi`` (mask over product states) and ``sets`` (k masks) must exclude the
    rejecting sink; ``initial`` are the states the environment may start in.
    """
    D = math.inf
    best = None
    rounds = sweeps = 0
    thresholds = []
    winning = np.zeros(P.number_of_states, dtype=bool)
    initial = np.asarray(initial, dtype=np.int64)
    while rounds < max_rounds:
        rounds += 1
        Z, h, levels, s = _feasible(P, pi, sets, D)
        sweeps += s
        if rounds == 1:
            winning = np.isfinite(h)
        if not len(initial) or not _within(h[initial], D).all():
            break
        L = max(len(lv.values) for lv in levels)
        seek_values = np.stack([_pad(lv.values, L, np.inf) for lv in levels])
        seek_best = np.stack([_pad(lv.best, L, np.inf) for lv in levels])
        st = GapStrategy(P, pi, sets, np.stack([lv.level for lv in levels]), h, seek_values)
        gap = _strategy_gap(P, st, h, seek_best, initial.tolist())
        if not math.isfinite(gap):  # pragma: no cover - a feasible threshold has a bounded strategy
            raise RuntimeError("the gap strategy of a feasible threshold has an unbounded gap")
        best = (st, gap, h, seek_values, seek_best)
        thresholds.append(gap)
        D = gap - 2 * TIE
        if D < 0:
            break
    if best is None:
        return GapSolution(None, math.inf, rounds, sweeps, winning)
    return GapSolution(best[0], best[1], rounds, sweeps, winning, tuple(thresholds), best[2], best[3], best[4])
