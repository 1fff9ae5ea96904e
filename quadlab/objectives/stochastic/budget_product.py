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
from typing import Any

import numpy as np

from quadlab.errors import BudgetError
from quadlab.structure import TransitionStructure
from quadlab.structure import Arrays, ranges

__all__ = ["BudgetError", "BudgetProduct", "budget_product", "budget_policy", "discretised", "MAX_BUDGET_STATES",
           "MAX_BUDGET_UNITS"]

#: Tolerance (m) of "within D".
TOLERANCE = 1e-9
#: Largest budget product built (states); beyond it, use a resolution.
MAX_BUDGET_STATES = 4_000_000
#: States of one layer expanded at a time (bounds the arrays of a wide layer).
_CHUNK = 100_000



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

    base: Any  # the product augmented (ProductAutomaton, or any TransitionStructure)
    budget: float
    method: str
    resolution: float | None
    state_base: np.ndarray = field(repr=False)
    state_spent: np.ndarray = field(repr=False)
    final: np.ndarray = field(repr=False)  # the copies of the product's final states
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


#: Most units of ``resolution`` a discretised budget may hold: unit counts
#: stay exact integers in float64 (and in int64) below it.
MAX_BUDGET_UNITS = 2**52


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
        # the discretised answer is a lower bound only while the units are exact
        # whole numbers and the budget holds at least one of them
        if D > 0 and r > D:
            raise BudgetError.naming("{budget_resolution}: {given} m is coarser than the budget {D} m (the budget would "
                                     "hold no unit); give a resolution <= the budget", ("budget_resolution",),
                                     given=repr(resolution), D=f"{D:g}")
        if D / r > MAX_BUDGET_UNITS:
            raise BudgetError.naming("{budget_resolution}: {given} m is too fine for the budget {D} m ({units} units; at "
                                     "most {top} are counted exactly)", ("budget_resolution",), given=repr(resolution),
                                     D=f"{D:g}", units=f"{D / r:.3g}", top=MAX_BUDGET_UNITS)
        return D, r
    return D, None


def discretised(weights: np.ndarray, budget: float, resolution: float) -> tuple[np.ndarray, int]:
    """The discretised method's distances: each weight in whole units of
    ``resolution`` (rounded up, and a positive weight to at least one unit) and
    the budget in units (rounded down), so the answer is a lower bound of the
    exact one.  A weight above the budget is unaffordable whatever its size: it
    is capped at one unit more than the budget (no int64 overflow).

    >>> units, limit = discretised(np.array([1.5, 0.5, 1e-12, 9.0]), 3.0, 1.0)
    >>> units.tolist(), limit
    ([2.0, 1.0, 1.0, 4.0], 3)
    """
    w = np.asarray(weights, dtype=float)
    limit = math.floor(budget / resolution + 1e-9)
    units = np.ceil(w / resolution - 1e-9)
    units = np.minimum(np.maximum(units, np.where(w > 0, 1.0, 0.0)), limit + 1.0)
    return units, limit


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
        raise BudgetError.naming(
            "{budget}: the budget product would exceed {top} states (a loop of the mission fits about {loops} times "
            "in the budget); give a smaller budget or a coarser budget resolution ({budget_resolution}, metres)",
            ("budget", "budget_resolution"), top=max_states, loops=f"{limit / float(positive.max()):.3g}")


def budget_product(P, budget: float, *, resolution: float | None = None, max_states: int = MAX_BUDGET_STATES) -> BudgetProduct:
    """The reachable part of ``P`` x {distances spent <= budget}, layer by layer.

    Raises :class:`~quadlab.errors.BudgetError` for a budget or resolution that is
    not a usable distance, and before building more than ``max_states`` states."""
    D, delta = _check(budget, resolution)
    A = Arrays.of(P)
    if delta is None:
        step, limit = A.slot_weight, D + TOLERANCE
    else:
        units, whole = discretised(A.slot_weight, D, delta)
        step, limit = units, float(whole)
    _refuse_too_large(A, step, limit, max_states)
    states = _States(exact=delta is None, max_states=max_states)
    init = states.add(A.initial, np.zeros(len(A.initial)))
    layers = _Layers()
    frontier = np.unique(init)
    while len(frontier):
        before = len(states)
        for lo in range(0, len(frontier), _CHUNK):  # bounded arrays, whatever the layer's size
            _expand(A, states, layers, frontier[lo:lo + _CHUNK], step, limit)
        frontier = np.arange(before, len(states))  # the next layer: the states this one added
    return _assemble(P, A, states, layers, init, D, delta)


class _States:
    """The budget states ``(product state, spent)`` found so far, numbered in order
    of discovery; exact sums are identified up to 1e-9 m, units exactly."""

    def __init__(self, exact: bool, max_states: int):
        self.exact, self.max_states = exact, max_states
        self.index: dict[tuple[int, int], int] = {}
        self.base: list[int] = []
        self.spent: list[float] = []

    def __len__(self) -> int:
        return len(self.index)

    def add(self, bases: np.ndarray, spent: np.ndarray) -> np.ndarray:
        """The ids of the states ``(bases[i], spent[i])``, adding the new ones."""
        keys = np.round(spent * 1e9).astype(np.int64) if self.exact else spent.astype(np.int64)
        ids = np.empty(len(bases), dtype=np.int64)
        index = self.index
        for i, (b, k) in enumerate(zip(bases.tolist(), keys.tolist())):
            j = index.get((b, k))
            if j is None:
                if len(index) >= self.max_states:  # refused at the first state too many, not after the layer
                    raise BudgetError.naming(
                        "{budget}: the budget product would exceed {limit} states; use a coarser budget resolution "
                        "({budget_resolution}, metres)", ("budget", "budget_resolution"), limit=self.max_states)
                j = index[(b, k)] = len(index)
                self.base.append(b)
                self.spent.append(float(spent[i]))
            ids[i] = j
        return ids


@dataclass
class _Layers:
    """The slots found layer after layer: the product slot each copies, its owner,
    its number of successors, the successors' ids and the product entries they copy."""

    slot: list[np.ndarray] = field(default_factory=list)
    owner: list[np.ndarray] = field(default_factory=list)
    count: list[np.ndarray] = field(default_factory=list)
    succ: list[np.ndarray] = field(default_factory=list)
    entry: list[np.ndarray] = field(default_factory=list)


def _expand(A: Arrays, states: _States, layers: _Layers, frontier: np.ndarray, step: np.ndarray, limit: float) -> None:
    """Part of one layer: the slots of the ``frontier`` states that stay within
    the budget (final states are not expanded) and their successors, added to
    ``states`` and ``layers``."""
    fb = np.asarray(states.base, dtype=np.int64)[frontier]
    fs = np.asarray(states.spent, dtype=float)[frontier]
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
    layers.succ.append(states.add(A.succ[ent], np.repeat(spent2, ecnt)))
    layers.slot.append(slots)
    layers.owner.append(owner)
    layers.count.append(ecnt)
    layers.entry.append(ent)


def _assemble(P, A: Arrays, states: _States, layers: _Layers, init: np.ndarray, D: float,
              delta: float | None) -> BudgetProduct:
    """The budget product of the layers: slots grouped by state (stable, so each
    state's slots keep the product's order), one successor set per slot."""
    def cat(parts, dtype=np.int64):
        return np.concatenate(parts) if parts else np.zeros(0, dtype)

    slot_state = cat(layers.owner)
    order = np.argsort(slot_state, kind="stable")
    slot_base = cat(layers.slot)[order]
    ecount = cat(layers.count)
    eptr = np.concatenate([[0], np.cumsum(ecount)]).astype(np.int64)
    ent = ranges(eptr[:-1][order], ecount[order])
    succ = cat(layers.succ)[ent]
    sp = None if P.succ_prob is None else np.asarray(P.succ_prob, dtype=float)
    succ_prob = None if sp is None else sp[cat(layers.entry)][ent]
    per_state = np.bincount(slot_state, minlength=len(states))
    state_base = np.asarray(states.base, dtype=np.int64)
    spent = np.asarray(states.spent, dtype=float)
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
        slot_weight=A.slot_weight[slot_base],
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
