"""The budget objective: the highest probability of acceptance within D metres.

The policy depends on the distance already flown, so the product is augmented
with it: a state of the budget product is ``(q, d)``, a product state and the
distance spent to reach it.  A slot of ``q`` with distance ``w`` stays a slot of
``(q, d)`` when ``d + w <= D`` (inclusive, 1e-9 m tolerance); its successors are
``(q', d + w)``.  Final states are not expanded (the mission is accepted).
Because every slot costs a positive distance, the budget product is acyclic and
the finite set of sums ``<= D`` reachable from the start makes it finite.  It is
again a generic structure (:mod:`.structure`), so the solvers and the control
automaton read it unchanged.

Two ways to count the distance (``budget_method``):

* ``"exact"`` (default, ``resolution=None``): sums of the edge lengths are
  tracked exactly (identified up to 1e-9 m).  ``D >= J*`` gives probability 1.
* ``"discretised"`` (``resolution=delta``): every edge length is rounded *up*
  to a whole number of units of ``delta`` metres and the budget *down* to
  ``floor(D / delta + 1e-9)`` units, so the answer is a guaranteed lower bound of
  the exact one; the product then has at most ``floor(D/delta)+1`` copies of each
  product state.

Examples
--------
>>> import numpy as np
>>> from quadlab.structure import TransitionStructure
>>> # 0 --1.5 m--> {final 1: 0.5, 0: 0.5}
>>> S = TransitionStructure.from_successors(np.array([0, 1, 1]), np.array([1.5]), np.array([0, 2]), np.array([1, 0]),
...               np.array([0.5, 0.5]), np.array([0]), np.array([1.0]), np.array([False, True]))
>>> B = budget_product(S, 3.0)
>>> B.number_of_states, B.state_spent.tolist()
(5, [0.0, 1.5, 1.5, 3.0, 3.0])
>>> budget_policy(B).value
0.75
>>> budget_policy(budget_product(S, 3.0, resolution=1.0)).value  # 1.5 m counts as 2 units
0.5
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from quadlab.errors import BudgetError
from quadlab.structure import TransitionStructure
from quadlab.structure import Arrays, ranges

__all__ = ["BudgetError", "BudgetProduct", "budget_product", "budget_policy", "discretised", "MAX_BUDGET_STATES"]

#: Tolerance (m) of "within D".
TOLERANCE = 1e-9
#: Largest budget product built (states); beyond it, use a resolution.
MAX_BUDGET_STATES = 4_000_000



@dataclass(frozen=True, eq=False, kw_only=True)
class BudgetProduct(TransitionStructure):
    """The product augmented with the distance spent: a
    :class:`~quadlab.structure.TransitionStructure` (one successor set per slot)
    whose ``initial_prob`` is the product's and whose ``final`` states are the
    copies of the product's final states.

    ``state_base`` is the product state of each budget state and ``state_spent``
    the distance spent (m; in the discretised method, units times ``resolution``);
    ``slot_base`` the product slot each slot copies.
    """

    base: object
    budget: float
    method: str
    resolution: float | None
    state_base: np.ndarray = field(repr=False)
    state_spent: np.ndarray = field(repr=False)
    slot_base: np.ndarray = field(repr=False)

    # what the control automaton reads of a product (its T, its automaton and the
    # two components of each state), from the product this one augments
    @property
    def ts(self):
        """The transition system of the base product."""
        return self.base.ts

    @property
    def fsa(self):
        """The automaton of the base product."""
        return self.base.fsa

    @cached_property
    def state_ts(self) -> np.ndarray:
        """The ``T`` state of each budget state (that of its product state)."""
        return np.asarray(self.base.state_ts)[self.state_base]

    @cached_property
    def state_fsa(self) -> np.ndarray:
        """The automaton state of each budget state (that of its product state)."""
        return np.asarray(self.base.state_fsa)[self.state_base]

    def state(self, k: int):
        """``(product state, distance spent)`` of budget state ``k`` (the product
        state as ``base.state`` gives it)."""
        return self.base.state(int(self.state_base[k])), float(self.state_spent[k])

    def label(self, k: int) -> str:
        """The property shown in budget state ``k`` (that of its product state)."""
        return self.base.label(int(self.state_base[k]))

    def action(self, slot: int):
        return self.base.action(int(self.slot_base[slot]))


def _check(budget, resolution):
    try:
        D = float(budget)
    except (TypeError, ValueError):
        raise BudgetError.naming("{budget}: {given} is not a number of metres", ("budget",), given=repr(budget)) from None
    if not math.isfinite(D) or D < 0:
        raise BudgetError.naming("{budget}: {given} must be a finite distance >= 0 (metres)", ("budget",), given=repr(budget))
    if resolution is not None:
        try:
            r = float(resolution)
        except (TypeError, ValueError):
            raise BudgetError.naming("{budget_resolution}: {given} is not a number of metres", ("budget_resolution",),
                                     given=repr(resolution)) from None
        if not math.isfinite(r) or r <= 0:
            raise BudgetError.naming("{budget_resolution}: {given} must be a positive distance (metres)", ("budget_resolution",),
                                     given=repr(resolution))
        return D, r
    return D, None


def discretised(weights: np.ndarray, budget: float, resolution: float) -> tuple[np.ndarray, int]:
    """The discretised method's distances: each weight in whole units of
    ``resolution`` (rounded up) and the budget in units (rounded down).

    >>> units, limit = discretised(np.array([1.5, 0.5]), 3.0, 1.0)
    >>> units.tolist(), limit
    ([2.0, 1.0], 3)
    """
    units = np.ceil(np.asarray(weights, dtype=float) / resolution - 1e-9)
    return units, math.floor(budget / resolution + 1e-9)


def budget_product(P, budget: float, *, resolution: float | None = None, max_states: int = MAX_BUDGET_STATES) -> BudgetProduct:
    """The reachable part of ``P`` x {distances spent <= budget}, layer by layer."""
    D, delta = _check(budget, resolution)
    A = Arrays.of(P)
    w = A.slot_weight
    if delta is None:
        scale = 1e9  # identify sums that agree to 1e-9 m
        step = w
        limit = D + TOLERANCE
    else:
        step, limit = discretised(w, D, delta)
    sp = None if P.succ_prob is None else np.asarray(P.succ_prob, dtype=float)

    index: dict = {}
    base_l, spent_l = [], []

    def add(bases: np.ndarray, spent: np.ndarray) -> np.ndarray:
        keys = np.round(spent * scale).astype(np.int64) if delta is None else spent.astype(np.int64)
        ids = np.empty(len(bases), dtype=np.int64)
        new_b, new_s = [], []
        for i, (b, k) in enumerate(zip(bases.tolist(), keys.tolist())):
            j = index.get((b, k))
            if j is None:
                j = index[(b, k)] = len(index)
                new_b.append(b)
                new_s.append(spent[i])
            ids[i] = j
        base_l.extend(new_b)
        spent_l.extend(new_s)
        if len(index) > max_states:
            raise BudgetError.naming(
                "{budget}: the budget product would exceed {limit} states; use a coarser budget resolution "
                "({budget_resolution}, metres)", ("budget", "budget_resolution"), limit=max_states)
        return ids

    init = add(A.initial, np.zeros(len(A.initial)))
    rows_slot, rows_count, succ_parts, prob_parts, slot_state = [], [], [], [], []
    frontier = np.unique(init)
    while len(frontier):
        fb = np.asarray(base_l, dtype=np.int64)[frontier]
        fs = np.asarray(spent_l, dtype=float)[frontier]
        live = ~A.final[fb]
        frontier, fb, fs = frontier[live], fb[live], fs[live]
        cnt = A.slot_ptr[fb + 1] - A.slot_ptr[fb]
        slots = ranges(A.slot_ptr[fb], cnt)
        owner = np.repeat(frontier, cnt)
        spent2 = np.repeat(fs, cnt) + step[slots]
        ok = spent2 <= limit
        slots, owner, spent2 = slots[ok], owner[ok], spent2[ok]
        ecnt = A.succ_ptr[slots + 1] - A.succ_ptr[slots]
        ent = ranges(A.succ_ptr[slots], ecnt)
        before = len(index)
        ids = add(A.succ[ent], np.repeat(spent2, ecnt))
        rows_slot.append(slots)
        slot_state.append(owner)
        rows_count.append(ecnt)
        succ_parts.append(ids)
        if sp is not None:
            prob_parts.append(sp[ent])
        frontier = np.arange(before, len(index))

    n = len(index)
    slot_state_arr = np.concatenate(slot_state) if slot_state else np.zeros(0, np.int64)
    # slots grouped by state (stable, so each state's slots keep the product's order)
    order = np.argsort(slot_state_arr, kind="stable")
    slot_base = (np.concatenate(rows_slot) if rows_slot else np.zeros(0, np.int64))[order]
    ecount = (np.concatenate(rows_count) if rows_count else np.zeros(0, np.int64))
    eptr = np.concatenate([[0], np.cumsum(ecount)]).astype(np.int64)
    ent = ranges(eptr[:-1][order], ecount[order])
    succ = (np.concatenate(succ_parts) if succ_parts else np.zeros(0, np.int64))[ent]
    succ_prob = (np.concatenate(prob_parts) if prob_parts else np.zeros(0))[ent] if sp is not None else None
    per_state = np.bincount(slot_state_arr, minlength=n)
    state_base = np.asarray(base_l, dtype=np.int64)
    spent = np.asarray(spent_l, dtype=float)
    sa = P.slot_action
    return BudgetProduct(
        base=P,
        budget=D,
        method="exact" if delta is None else "discretised",
        resolution=delta,
        state_base=state_base,
        state_spent=spent if delta is None else spent * delta,
        slot_ptr=np.concatenate([[0], np.cumsum(per_state)]).astype(np.int64),
        slot_action=(np.asarray(sa)[slot_base] if sa is not None else slot_base).astype(np.int32),
        slot_base=slot_base,
        slot_weight=w[slot_base],
        slot_set=np.arange(len(slot_base), dtype=np.int32),
        set_ptr=np.concatenate([[0], np.cumsum(ecount[order])]).astype(np.int64),
        set_succ=succ.astype(np.int32),
        set_prob=succ_prob,
        initial=init,
        initial_prob=P.initial_prob,
        final=A.final[state_base],
    )


def budget_policy(B: BudgetProduct):
    """The max-probability policy on the (acyclic) budget product.

    Backward value iteration: on an acyclic structure it is exact after as many
    sweeps as the longest route, and any optimal slot attains the value (there
    is no loop to get stuck in); ties go to the earlier slot."""
    from quadlab.objectives.stochastic.evaluate import _adversary_pick, slot_values
    from quadlab.objectives.stochastic.solve import _policy

    A = Arrays.of(B)
    V = A.final.astype(float)
    counts = np.diff(A.slot_ptr)
    has = (counts > 0) & ~A.final
    starts = A.slot_ptr[:-1][has]
    sweeps = 0
    while True:
        sweeps += 1
        Q = slot_values(A, V, "probability")
        new = V.copy()
        if len(starts):
            new[has] = A.per_state(Q, True, 0.0)[has]
        if np.array_equal(new, V) or sweeps > A.n + 1:
            break
        V = new
    choice = np.full(A.n, -1, dtype=np.int64)
    if len(starts):
        rb = np.repeat(V[has], counts[has])
        slot_ids = np.flatnonzero(np.repeat(has, counts))
        cand = slot_ids[Q[slot_ids] >= rb - 1e-12]
        choice[has] = cand[np.searchsorted(cand, starts)]
    adv = np.full(A.n_slots, -1, dtype=np.int64)
    adv_slots = np.flatnonzero(A.adversarial)
    if len(adv_slots):
        adv[adv_slots], _ = _adversary_pick(A, V, "probability", adv_slots)
    return _policy(A, B, "budget", choice, V, adv, sweeps, None)
