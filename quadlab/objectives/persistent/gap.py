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
from dataclasses import dataclass, field

import numpy as np

from quadlab.objectives.minmax import TIE
from quadlab.structure import TransitionStructure

__all__ = ["GapSolution", "GapStrategy", "budget_sweeps", "solve_gap"]


def _bellman(P: TransitionStructure, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per slot ``w + max_{q' in Post} J(q')``, and per state the least over its slots (inf: none)."""
    if P.number_of_sets:
        worst = np.maximum.reduceat(J[P.set_succ], P.set_ptr[:-1])
    else:
        worst = np.zeros(0)
    slot_val = P.slot_weight + worst[P.slot_set]
    counts = np.diff(P.slot_ptr)
    has = counts > 0
    best = np.full(P.number_of_states, np.inf)
    if has.any():
        best[has] = np.minimum.reduceat(slot_val, P.slot_ptr[:-1][has])
    return slot_val, best


def _within(x: np.ndarray, D: float) -> np.ndarray:
    """``x`` is finite and at most ``D`` (within ``TIE``)."""
    return np.isfinite(x) & (x <= D + TIE)


def budget_sweeps(P: TransitionStructure, fixed: np.ndarray, base: np.ndarray):
    """The min-max reachability values: ``J = base`` on ``fixed``, elsewhere the
    least fixpoint of ``J(q) = min_a max_{q'} (w + J(q'))`` (Bellman sweeps from
    infinity; with positive weights this is the value).

    Returns ``(J, best, slot_val, sweeps)``: the values, per state
    ``min_a max (w + J)`` (on fixed states too: the budget needed to start from
    there), per slot ``w + max J``, and the number of sweeps.
    """
    J = np.where(fixed, base, np.inf)
    sweeps = 0
    while True:
        sweeps += 1
        slot_val, best = _bellman(P, J)
        new = np.where(fixed, base, best)
        if np.array_equal(new, J):
            return J, best, slot_val, sweeps
        J = new


def _argmin(P: TransitionStructure, slot_val: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Per state the first slot within ``TIE`` of its best value (-1: none or infinite)."""
    out = np.full(P.number_of_states, -1, dtype=np.int64)
    owner = P.slot_state.astype(np.int64)
    cand = np.flatnonzero(np.isfinite(slot_val) & (slot_val <= best[owner] + TIE))
    if len(cand):
        states, first = np.unique(owner[cand], return_index=True)
        out[states] = cand[first]
    return out


@dataclass(frozen=True)
class _Levels:
    """For one acceptance set ``F_j``: the level of each pi-state of ``Z`` (0: none) and,
    per level ``l``, the values, fresh-start budgets and slots of its segments."""

    level: np.ndarray
    values: list
    best: list
    slots: list
    sweeps: int


def _seek_levels(P, pi: np.ndarray, Z: np.ndarray, F: np.ndarray, h: np.ndarray, D: float) -> _Levels:
    n = P.number_of_states
    level = np.zeros(n, dtype=np.int64)
    established = np.zeros(n, dtype=bool)
    fixed = F | pi
    on_F = np.where(pi, np.where(Z, 0.0, np.inf), h)
    values, bests, slots = [], [], []
    sweeps = 0
    while True:
        J, best, val, s = budget_sweeps(P, fixed, np.where(F, on_F, np.where(established, 0.0, np.inf)))
        sweeps += s
        values.append(J)
        bests.append(best)
        slots.append(_argmin(P, val, best))
        new = pi & Z & (level == 0) & _within(best, D)
        level[new] = len(values)
        if not (new & ~F).any():
            return _Levels(level, values, bests, slots, sweeps)
        established |= new & ~F


def _feasible(P, pi: np.ndarray, sets: np.ndarray, D: float):
    """The fixpoint ``Z`` for threshold ``D``: ``(Z, (h, h_slots), levels per set, sweeps)``."""
    Z = pi.copy()
    sweeps = 0
    while True:
        h, hbest, hval, s = budget_sweeps(P, pi, np.where(Z, 0.0, np.inf))
        sweeps += s
        levels = [_seek_levels(P, pi, Z, F, h, D) for F in sets]
        sweeps += sum(lv.sweeps for lv in levels)
        keep = Z & np.logical_and.reduce([lv.level > 0 for lv in levels])
        if np.array_equal(keep, Z):
            return Z, (h, _argmin(P, hval, hbest)), levels, sweeps
        Z = keep


@dataclass(frozen=True)
class GapStrategy:
    """The finite-memory strategy.  Memory ``m < k``: returning to ``Z``, then seeking
    ``F_m``; ``m = k + j L + (l - 1)``: seeking ``F_j`` from a level-``l`` origin.
    Initially returning, with ``F_0`` next."""

    pi: np.ndarray = field(repr=False)  # per product state: shows pi
    sets: np.ndarray = field(repr=False)  # (k, n): the acceptance sets
    level: np.ndarray = field(repr=False)  # (k, n): the level of each pi-state of Z per set
    return_slot: np.ndarray = field(repr=False)
    seek_slot: np.ndarray = field(repr=False)  # (k, L, n)
    initial_memory: int = 0

    @property
    def k(self) -> int:
        return len(self.sets)

    @property
    def levels(self) -> int:
        return self.seek_slot.shape[1]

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
            if self.sets[j, q]:
                j = (j + 1) % self.k
            new = int(self.level[j, q])
            return self.k + j * self.levels + new - 1 if new > 0 else m
        if lv and self.sets[j, q]:
            return (j + 1) % self.k
        return m

    def slot(self, m: int, q: int) -> int:
        j, lv = self._decode(m)
        return int(self.seek_slot[j, lv - 1, q] if lv else self.return_slot[q])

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
        Z, (h, h_slot), levels, s = _feasible(P, pi, sets, D)
        sweeps += s
        if rounds == 1:
            winning = np.isfinite(h)
        if not len(initial) or not _within(h[initial], D).all():
            break
        L = max(len(lv.slots) for lv in levels)
        seek_slot = np.stack([_pad(lv.slots, L, -1) for lv in levels])
        seek_best = np.stack([_pad(lv.best, L, np.inf) for lv in levels])
        st = GapStrategy(pi, sets, np.stack([lv.level for lv in levels]), h_slot, seek_slot)
        gap = _strategy_gap(P, st, h, seek_best, initial.tolist())
        if not math.isfinite(gap):  # pragma: no cover - a feasible threshold has a bounded strategy
            raise RuntimeError("the gap strategy of a feasible threshold has an unbounded gap")
        best = (st, gap, h, np.stack([_pad(lv.values, L, np.inf) for lv in levels]), seek_best)
        thresholds.append(gap)
        D = gap - 2 * TIE
        if D < 0:
            break
    if best is None:
        return GapSolution(None, math.inf, rounds, sweeps, winning)
    return GapSolution(best[0], best[1], rounds, sweeps, winning, tuple(thresholds), best[2], best[3], best[4])
