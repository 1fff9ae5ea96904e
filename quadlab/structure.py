"""The one transition structure that ``T``, ``P`` and the solvers share.

A :class:`TransitionStructure` is a finite set of states ``0 .. n-1`` in which

* each state has its *action slots*: state ``k`` owns the slots
  ``slot_ptr[k] .. slot_ptr[k+1]-1``, each with an action (``slot_action``, an
  index into the owner's list of actions) and a weight (``slot_weight``);
* each slot leads to a *successor set*: ``slot_set[s]`` names one of the sets
  ``set_succ[set_ptr[j] : set_ptr[j+1]]``, with, where the model has any, the
  probability of each successor (``set_prob``, aligned with ``set_succ``; NaN
  where an adversary chooses the successor; ``None`` for a purely
  nondeterministic model).

Slots share successor sets: in the paper's ``T`` every action into region
``r_j`` leads to the same set (the states over ``r_j``), and in ``P`` every
action into ``r_j`` taken in automaton state ``q_A`` does.  So a product of
10^7 transitions keeps a few thousand successor sets, and the solvers compute
the worst (or the expected) successor value once per set, not once per
transition.  ``succ_ptr``, ``succ`` and ``succ_prob`` give the same
successors expanded per slot, for code that wants them that way.

``T`` (Def. III.1: states ``(region, property)``, sets = the states over a
region, probabilities from the environment), ``P`` (Def. III.3: built by
:func:`quadlab.product.product` from any such structure and an automaton),
and a team of quadrotors (states = tuples) are uses of this one structure.

Examples
--------
>>> import numpy as np
>>> S = TransitionStructure(
...     slot_ptr=np.array([0, 2, 2]), slot_action=np.array([0, 1], dtype=np.int32),
...     slot_weight=np.array([1.0, 2.5]), slot_set=np.array([0, 0], dtype=np.int32),
...     set_ptr=np.array([0, 2]), set_succ=np.array([0, 1], dtype=np.int32), set_prob=None)
>>> S.number_of_states, S.number_of_slots, S.number_of_transitions
(2, 2, 4)
>>> S.successors(1).tolist(), S.succ_ptr.tolist()
([0, 1], [0, 2, 4])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["TransitionStructure", "ranges"]

#: Index arrays of states, slots and successor sets are int32 (half the memory of
#: int64 on the large products); pointer arrays are int64.
INDEX = np.int32


def ranges(starts: np.ndarray, counts: np.ndarray, dtype=np.int64) -> np.ndarray:
    """The concatenation of ``arange(s, s + c)`` for each start ``s`` and count ``c``.

    >>> ranges(np.array([5, 0]), np.array([2, 3])).tolist()
    [5, 6, 0, 1, 2]
    """
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=dtype)
    offsets = np.cumsum(counts) - counts  # where each run starts in the output
    work = dtype if total < 2**31 else np.int64  # (the positions in the output must fit)
    out = np.arange(total, dtype=work)
    out += np.repeat((np.asarray(starts, dtype=np.int64) - offsets).astype(work, copy=False), counts)
    return out.astype(dtype, copy=False)


@dataclass(frozen=True, eq=False)
class TransitionStructure:
    """States with action slots; slots with weights and a shared successor set.

    Attributes
    ----------
    slot_ptr : int64, ``n + 1``: the slots of state ``k`` are ``slot_ptr[k] .. slot_ptr[k+1]-1``.
    slot_action : int32 per slot: the action (an index into the owner's actions).
    slot_weight : float64 per slot: the weight of every transition of the slot.
    slot_set : int32 per slot: its successor set.
    set_ptr : int64, ``m + 1``: set ``j`` is ``set_succ[set_ptr[j] : set_ptr[j+1]]``.
    set_succ : int32: the members of the successor sets (state indices).
    set_prob : float64 aligned with ``set_succ`` (NaN where an adversary picks the
        successor), or None when the model is purely nondeterministic.
    slot_class : int32 per state, or None: states with the same class have the same
        slots (actions, weights and successor sets, in the same order), so the
        solvers and the product need to look at one of them only (the solvers
        also take them to agree on being final, as states of ``P`` of one class
        do: a class of ``P`` includes the automaton state).  In the paper's
        ``T`` the class of a state is its region.  None: every state its own class.
    """

    slot_ptr: np.ndarray = field(repr=False)
    slot_action: np.ndarray = field(repr=False)
    slot_weight: np.ndarray = field(repr=False)
    slot_set: np.ndarray = field(repr=False)
    set_ptr: np.ndarray = field(repr=False)
    set_succ: np.ndarray = field(repr=False)
    set_prob: np.ndarray | None = field(default=None, repr=False)
    slot_class: np.ndarray | None = field(default=None, repr=False)

    # ------------------------------------------------------------------ sizes
    @property
    def number_of_states(self) -> int:
        return len(self.slot_ptr) - 1

    @property
    def number_of_slots(self) -> int:
        return len(self.slot_action)

    @property
    def number_of_sets(self) -> int:
        return len(self.set_ptr) - 1

    @cached_property
    def set_size(self) -> np.ndarray:
        """The number of successors of each set."""
        return np.diff(self.set_ptr)

    @cached_property
    def slots_into(self) -> np.ndarray:
        """Per successor set, the number of slots that lead to it (counted in chunks:
        ``bincount`` would copy the whole of ``slot_set`` to int64 first)."""
        out = np.zeros(self.number_of_sets, dtype=np.int64)
        step = 1 << 20
        for lo in range(0, self.number_of_slots, step):
            out += np.bincount(self.slot_set[lo : lo + step], minlength=self.number_of_sets)
        return out

    @cached_property
    def number_of_transitions(self) -> int:
        """``sum over slots of |Post(slot)|``: what the definitions count."""
        return int(self.slots_into @ self.set_size)

    # ------------------------------------------------------------------ per state / slot
    def slots(self, k: int) -> range:
        """The action slots of state ``k``."""
        return range(int(self.slot_ptr[k]), int(self.slot_ptr[k + 1]))

    def successors(self, slot: int) -> np.ndarray:
        """The successor states of a slot."""
        j = self.slot_set[slot]
        return self.set_succ[self.set_ptr[j] : self.set_ptr[j + 1]]

    def probabilities(self, slot: int) -> np.ndarray | None:
        """The probabilities of the slot's successors (NaN: adversarial), or None."""
        if self.set_prob is None:
            return None
        j = self.slot_set[slot]
        return self.set_prob[self.set_ptr[j] : self.set_ptr[j + 1]]

    @cached_property
    def class_representatives(self) -> tuple[np.ndarray, np.ndarray]:
        """``(reps, of)``: the first state of each slot class, ascending, and for every
        state the position of its class's representative in ``reps``."""
        n = self.number_of_states
        if self.slot_class is None:
            return np.arange(n), np.arange(n)
        _, first, inverse = np.unique(self.slot_class, return_index=True, return_inverse=True)
        order = np.argsort(first, kind="stable")  # classes by their first state
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        return first[order], rank[inverse.reshape(-1)]

    @cached_property
    def slot_state(self) -> np.ndarray:
        """The state that owns each slot."""
        return np.repeat(np.arange(self.number_of_states, dtype=INDEX), np.diff(self.slot_ptr))

    # ------------------------------------------------------------------ expanded per slot
    @cached_property
    def succ_ptr(self) -> np.ndarray:
        """Per slot, its successors are ``succ[succ_ptr[s] : succ_ptr[s+1]]``."""
        out = np.zeros(self.number_of_slots + 1, dtype=np.int64)
        np.cumsum(self.set_size[self.slot_set], out=out[1:])
        return out

    @cached_property
    def succ(self) -> np.ndarray:
        """The successors of every slot, slot after slot (int32)."""
        return self.set_succ[self._expanded]

    @cached_property
    def succ_prob(self) -> np.ndarray | None:
        """The probability of each entry of :attr:`succ` (NaN: adversarial), or None."""
        return None if self.set_prob is None else self.set_prob[self._expanded]

    @property
    def _expanded(self) -> np.ndarray:
        """Per transition (slot after slot), its position in ``set_succ``."""
        dtype = INDEX if len(self.set_succ) < 2**31 else np.int64
        return ranges(self.set_ptr[:-1][self.slot_set], self.set_size[self.slot_set], dtype=dtype)

    # ------------------------------------------------------------------ reverse
    def set_members_of(self) -> tuple[np.ndarray, np.ndarray]:
        """Per state ``q``, the sets that contain it: ``sets[ptr[q] : ptr[q+1]]``."""
        owner = np.repeat(np.arange(self.number_of_sets, dtype=INDEX), self.set_size)
        order = np.argsort(self.set_succ, kind="stable")
        ptr = np.searchsorted(self.set_succ[order], np.arange(self.number_of_states + 1))
        return owner[order], ptr

    def slots_of_set(self) -> tuple[np.ndarray, np.ndarray]:
        """Per set ``j``, the slots that lead to it: ``slots[ptr[j] : ptr[j+1]]`` (in slot order)."""
        order = np.argsort(self.slot_set, kind="stable").astype(INDEX, copy=False)
        ptr = np.zeros(self.number_of_sets + 1, dtype=np.int64)
        np.cumsum(self.slots_into, out=ptr[1:])
        return order, ptr
