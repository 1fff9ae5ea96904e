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
  product state.  A resolution coarser than the budget, or so fine that the
  budget holds more than :data:`MAX_BUDGET_UNITS` units, is an error: the bound
  would not hold (or say nothing).

Examples
--------
>>> import numpy as np
>>> from quadlab.objectives.stochastic.structure import Structure
>>> # 0 --1.5 m--> {final 1: 0.5, 0: 0.5}
>>> S = Structure(np.array([0, 1, 1]), np.array([1.5]), np.array([0, 2]), np.array([1, 0]),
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

import numpy as np

from quadlab.errors import InputError
from quadlab.structure import TransitionStructure
from quadlab.objectives.stochastic.structure import Arrays, ranges

__all__ = ["BudgetError", "BudgetProduct", "budget_product", "budget_policy", "MAX_BUDGET_STATES", "MAX_BUDGET_UNITS"]

#: Tolerance (m) of "within D".
TOLERANCE = 1e-9
#: Largest budget product built (states); beyond it, use a resolution.
MAX_BUDGET_STATES = 4_000_000
#: States of one layer expanded at a time (bounds the arrays of a wide layer).
_CHUNK = 100_000


class BudgetError(InputError):
    """A budget or resolution that cannot be used (one line, naming the option)."""


@dataclass(frozen=True, eq=False, kw_only=True)
class BudgetProduct(TransitionStructure):
    """The product augmented with the distance spent: a
    :class:`~quadlab.structure.TransitionStructure` (one successor set per slot)
    with ``initial``, ``initial_prob`` and ``final`` like the product's.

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
    initial: np.ndarray = field(repr=False)
    initial_prob: np.ndarray | None = field(repr=False)
    final: np.ndarray = field(repr=False)

    # per-state labels of the base product, so that code reading the product's
    # state labels reads the budget product unchanged
    def __getattr__(self, name):
        if name.startswith("state_") and name not in ("state_base", "state_spent"):
            arr = getattr(self.base, name)
            return np.asarray(arr)[self.state_base]
        if name in ("ts", "fsa", "environment"):
            return getattr(self.base, name)
        raise AttributeError(name)

    def state(self, k: int):
        """``(product state, distance spent)`` of budget state ``k``."""
        base = self.base.state(int(self.state_base[k])) if hasattr(self.base, "state") else int(self.state_base[k])
        return base, float(self.state_spent[k])

    def action(self, slot: int):
        return self.base.action(int(self.slot_base[slot]))


#: Most units of ``resolution`` a discretised budget may hold: unit counts
#: stay exact integers in float64 (and in int64) below it.
MAX_BUDGET_UNITS = 2**52


def _check(budget, resolution):
    try:
        D = float(budget)
    except (TypeError, ValueError):
        raise BudgetError(f"--budget: {budget!r} is not a number of metres") from None
    if not math.isfinite(D) or D < 0:
        raise BudgetError(f"--budget: {budget!r} must be a finite distance >= 0 (metres)")
    if resolution is not None:
        try:
            r = float(resolution)
        except (TypeError, ValueError):
            raise BudgetError(f"budget_resolution: {resolution!r} is not a number of metres") from None
        if not math.isfinite(r) or r <= 0:
            raise BudgetError(f"budget_resolution: {resolution!r} must be a positive distance (metres)")
        # the discretised answer is a lower bound only while the units are exact
        # whole numbers and the budget holds at least one of them
        if D > 0 and r > D:
            raise BudgetError(f"budget_resolution: {resolution!r} m is coarser than the budget {D:g} m "
                              "(the budget would hold no unit); give a resolution <= the budget")
        if D / r > MAX_BUDGET_UNITS:
            raise BudgetError(f"budget_resolution: {resolution!r} m is too fine for the budget {D:g} m "
                              f"({D / r:.3g} units; at most {MAX_BUDGET_UNITS} are counted exactly)")
        return D, r
    return D, None


def _steps(w: np.ndarray, D: float, delta: float | None) -> tuple[np.ndarray, float]:
    """``(cost of each slot, what the budget allows)`` in metres (exact) or in
    whole units of ``delta`` (discretised: every edge rounded up, to at least
    one unit, the budget down, so the answer is a lower bound of the exact one)."""
    if delta is None:
        return w, D + TOLERANCE
    limit = math.floor(D / delta + 1e-9)
    units = np.ceil(w / delta - 1e-9)
    # a positive edge costs at least one unit; a cost above the budget is unaffordable
    # whatever its size, so it is capped there (no int64 overflow)
    units = np.minimum(np.maximum(units, np.where(w > 0, 1.0, 0.0)), limit + 1.0)
    return units, float(limit)


def _refuse_too_large(A, step: np.ndarray, limit: float, max_states: int) -> None:
    """Refuse, before building anything, a budget whose product surely exceeds
    ``max_states``: when a cycle of non-final states is reachable, a run can go
    round it as long as the budget lasts, one new (state, spent) pair per slot,
    so the product has at least ``limit / (largest slot cost)`` states."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    positive = step[step > 0]
    if not len(positive) or limit / float(positive.max()) <= max_states:
        return
    live = ~A.final[A.slot_state[A.entry_slot]]
    src, dst = A.slot_state[A.entry_slot][live], A.succ[live]
    graph = csr_matrix((np.ones(len(src)), (src, dst)), shape=(A.n, A.n))
    reach = np.zeros(A.n, dtype=bool)
    for i in np.unique(A.initial):
        reach[breadth_first_order(graph, int(i), directed=True, return_predecessors=False)] = True
    keep = reach[src] & reach[dst]
    src, dst = src[keep], dst[keep]
    n_comp, label = connected_components(csr_matrix((np.ones(len(src)), (src, dst)), shape=(A.n, A.n)),
                                         directed=True, connection="strong")
    sizes = np.bincount(label, minlength=n_comp)
    if (src == dst).any() or (sizes[label[src]] > 1).any():
        raise BudgetError(f"--budget: the budget product would exceed {max_states} states (a loop of the "
                          f"mission fits about {limit / float(positive.max()):.3g} times in the budget); give a "
                          "smaller budget or a coarser budget resolution (budget_resolution, metres)")


def budget_product(P, budget: float, *, resolution: float | None = None, max_states: int = MAX_BUDGET_STATES) -> BudgetProduct:
    """The reachable part of ``P`` x {distances spent <= budget}, layer by layer."""
    D, delta = _check(budget, resolution)
    A = Arrays.of(P)
    w = A.slot_weight
    step, limit = _steps(np.asarray(w, dtype=float), D, delta)
    scale = 1e9  # exact method: identify sums that agree to 1e-9 m
    _refuse_too_large(A, step, limit, max_states)
    sp = getattr(P, "succ_prob", None)
    sp = None if sp is None else np.asarray(sp, dtype=float)

    index: dict = {}
    base_l, spent_l = [], []

    def add(bases: np.ndarray, spent: np.ndarray) -> np.ndarray:
        keys = np.round(spent * scale).astype(np.int64) if delta is None else spent.astype(np.int64)
        ids = np.empty(len(bases), dtype=np.int64)
        for i, (b, k) in enumerate(zip(bases.tolist(), keys.tolist())):
            j = index.get((b, k))
            if j is None:
                j = index[(b, k)] = len(index)
                if j >= max_states:  # refused at the first state too many, not after the layer
                    raise BudgetError(
                        f"--budget: the budget product would exceed {max_states} states; "
                        "use a coarser budget resolution (budget_resolution, metres)"
                    )
                base_l.append(b)
                spent_l.append(spent[i])
            ids[i] = j
        return ids

    init = add(A.initial, np.zeros(len(A.initial)))
    rows_slot, rows_count, succ_parts, prob_parts, slot_state = [], [], [], [], []
    frontier = np.unique(init)
    fb_all, fs_all = np.asarray(base_l, dtype=np.int64)[frontier], np.asarray(spent_l, dtype=float)[frontier]
    while len(frontier):
        before = len(index)
        for lo in range(0, len(frontier), _CHUNK):  # bounded arrays, whatever the layer's size
            part, fb, fs = frontier[lo:lo + _CHUNK], fb_all[lo:lo + _CHUNK], fs_all[lo:lo + _CHUNK]
            live = ~A.final[fb]
            part, fb, fs = part[live], fb[live], fs[live]
            cnt = A.slot_ptr[fb + 1] - A.slot_ptr[fb]
            slots = ranges(A.slot_ptr[fb], cnt)
            owner = np.repeat(part, cnt)
            spent2 = np.repeat(fs, cnt) + step[slots]
            ok = spent2 <= limit
            slots, owner, spent2 = slots[ok], owner[ok], spent2[ok]
            ecnt = A.succ_ptr[slots + 1] - A.succ_ptr[slots]
            ent = ranges(A.succ_ptr[slots], ecnt)
            ids = add(A.succ[ent], np.repeat(spent2, ecnt))
            rows_slot.append(slots)
            slot_state.append(owner)
            rows_count.append(ecnt)
            succ_parts.append(ids)
            if sp is not None:
                prob_parts.append(sp[ent])
        # the next layer: the states this one added (only they are converted)
        frontier = np.arange(before, len(index))
        fb_all = np.asarray(base_l[before:], dtype=np.int64)
        fs_all = np.asarray(spent_l[before:], dtype=float)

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
    sa = getattr(P, "slot_action", None)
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
        initial_prob=getattr(P, "initial_prob", None),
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
