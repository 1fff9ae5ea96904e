"""The generic transition structure as the stochastic solvers read it.

The product ``P`` (Def. III.3), and the product augmented with the distance
spent (:mod:`quadlab.objectives.stochastic.budget_product`), expose the same flat arrays:

* ``slot_ptr``: the action slots of state ``q`` are ``slot_ptr[q] .. slot_ptr[q+1]-1``;
* ``slot_weight``: the distance of each slot (an edge of ``E``);
* ``succ_ptr``, ``succ``: the successors of slot ``s`` are ``succ[succ_ptr[s]:succ_ptr[s+1]]``;
* ``succ_prob``: aligned with ``succ``, the probability of each successor, NaN
  where an adversary chooses the successor, or None when every successor is
  chosen by the adversary (the paper's nondeterministic model);
* ``initial``, ``initial_prob`` (same convention over the initial states), ``final``.

:class:`Arrays` derives, once, what every solver needs from them: the state of
each slot, which slots are the adversary's, the reverse index and the slot of
each successor entry.

Examples
--------
>>> import numpy as np
>>> from quadlab.objectives.stochastic.structure import Arrays, Structure
>>> S = Structure(slot_ptr=np.array([0, 1, 1]), slot_weight=np.array([2.0]),
...               succ_ptr=np.array([0, 2]), succ=np.array([0, 1]), succ_prob=np.array([0.5, 0.5]),
...               initial=np.array([0]), initial_prob=np.array([1.0]), final=np.array([False, True]))
>>> A = Arrays.of(S)
>>> A.n, A.slot_state.tolist(), A.adversarial.tolist()
(2, [0], [False])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadlab.structure import ranges

__all__ = ["Arrays", "Structure", "ranges"]


@dataclass(frozen=True)
class Structure:
    """A bare generic transition structure (the arrays and nothing else).

    The solvers accept any object with these attributes; this class is the
    smallest such object, used to build models by hand and for the budget
    product's bookkeeping.
    """

    slot_ptr: np.ndarray
    slot_weight: np.ndarray
    succ_ptr: np.ndarray
    succ: np.ndarray
    succ_prob: np.ndarray | None
    initial: np.ndarray
    initial_prob: np.ndarray | None
    final: np.ndarray
    slot_action: np.ndarray | None = None

    @property
    def number_of_states(self) -> int:
        return len(self.slot_ptr) - 1

    @property
    def number_of_transitions(self) -> int:
        return len(self.succ)


@dataclass(frozen=True)
class Arrays:
    """The structure's arrays plus the derived indices the solvers share."""

    n: int
    slot_ptr: np.ndarray = field(repr=False)
    slot_weight: np.ndarray = field(repr=False)
    succ_ptr: np.ndarray = field(repr=False)
    succ: np.ndarray = field(repr=False)
    prob: np.ndarray = field(repr=False)  # per entry; 0 on adversarial entries
    adversarial: np.ndarray = field(repr=False)  # per slot: its successor is the adversary's choice
    slot_state: np.ndarray = field(repr=False)  # per slot: its state
    entry_slot: np.ndarray = field(repr=False)  # per successor entry: its slot
    rev_entry: np.ndarray = field(repr=False)  # entries sorted by successor state
    rev_ptr: np.ndarray = field(repr=False)  # per state: its entries in rev_entry
    final: np.ndarray = field(repr=False)
    initial: np.ndarray = field(repr=False)
    initial_prob: np.ndarray | None = field(repr=False)  # None: the adversary picks the initial state

    @classmethod
    def of(cls, S) -> Arrays:
        slot_ptr = np.asarray(S.slot_ptr, dtype=np.int64)
        succ_ptr = np.asarray(S.succ_ptr, dtype=np.int64)
        succ = np.asarray(S.succ, dtype=np.int64)
        n = len(slot_ptr) - 1
        n_slots = len(succ_ptr) - 1
        counts = np.diff(succ_ptr)
        entry_slot = np.repeat(np.arange(n_slots), counts)
        sp = getattr(S, "succ_prob", None)
        if sp is None:
            adversarial = counts > 1
            prob = np.where(np.repeat(adversarial, counts), 0.0, 1.0)
        else:
            sp = np.asarray(sp, dtype=float)
            nan = np.isnan(sp)
            # a slot is the adversary's when its successors carry NaN (a single
            # successor is certain whatever it carries)
            adv_entries = np.zeros(n_slots, dtype=np.int64)
            np.add.at(adv_entries, entry_slot[nan], 1)
            adversarial = (adv_entries > 0) & (counts > 1)
            prob = np.where(np.repeat(adversarial, counts), 0.0, np.where(nan, 1.0, sp))
        order = np.argsort(succ, kind="stable")
        rev_ptr = np.searchsorted(succ[order], np.arange(n + 1))
        ip = getattr(S, "initial_prob", None)
        initial = np.asarray(S.initial, dtype=np.int64)
        if ip is not None:
            ip = np.asarray(ip, dtype=float)
            if len(ip) and (np.isnan(ip).any() and len(ip) > 1):
                ip = None
            elif len(ip) == 1:
                ip = np.ones(1)
        elif len(initial) == 1:
            ip = np.ones(1)
        return cls(
            n=n,
            slot_ptr=slot_ptr,
            slot_weight=np.asarray(S.slot_weight, dtype=float),
            succ_ptr=succ_ptr,
            succ=succ,
            prob=prob,
            adversarial=adversarial,
            slot_state=np.repeat(np.arange(n), np.diff(slot_ptr)),
            entry_slot=entry_slot,
            rev_entry=order,
            rev_ptr=rev_ptr,
            final=np.asarray(S.final, dtype=bool),
            initial=initial,
            initial_prob=ip,
        )

    def per_state(self, Q: np.ndarray, maximise: bool, empty: float) -> np.ndarray:
        """Per state the max (or min) of ``Q`` over its slots; ``empty`` where it has none."""
        counts = np.diff(self.slot_ptr)
        has = counts > 0
        out = np.full(self.n, empty, dtype=float)
        if has.any():
            out[has] = (np.maximum if maximise else np.minimum).reduceat(Q, self.slot_ptr[:-1][has])
        return out

    @property
    def n_slots(self) -> int:
        return len(self.succ_ptr) - 1

    @property
    def is_game(self) -> bool:
        return bool(self.adversarial.any()) or (self.initial_prob is None and len(self.initial) > 1)

    def start_value(self, values: np.ndarray, adversary: str) -> float:
        """The value before the initial property is sensed: the expectation over
        the initial distribution, or the adversary's pick (``"min"``/``"max"``)."""
        v = values[self.initial]
        if not len(v):
            return 0.0 if adversary == "min" else float("inf")
        if self.initial_prob is None:
            return float(v.min() if adversary == "min" else v.max())
        with np.errstate(invalid="ignore"):
            p = self.initial_prob
            if np.isinf(v[p > 0]).any():
                return float("inf")
            return float(np.dot(p[p > 0], v[p > 0]))
