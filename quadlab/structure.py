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

Every structure also has its initial states ``initial`` (indices), with
``initial_prob`` (the probability of each; NaN where the environment chooses;
None for a nondeterministic model), and its final states ``final`` (a mask, or
None: none).

``T`` (Def. III.1: states ``(region, property)``, sets = the states over a
region, probabilities from the environment), ``P`` (Def. III.3: built by
:func:`quadlab.product.product` from any such structure and an automaton),
the budget product and a team of quadrotors (states = tuples) are uses of this
one structure.  The solvers of :mod:`quadlab.objectives` read it through one
view, :class:`Arrays` (``S.arrays``, computed once per structure):
the state of each slot, which slots are the adversary's, the reverse index and
the slot of each successor entry.  :meth:`TransitionStructure.from_successors`
builds a structure from successor lists given per slot (one set per slot).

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

The same kind of structure from its successors per slot, with probabilities,
an initial and a final state, and the solvers' view of it:

>>> S = TransitionStructure.from_successors(
...     slot_ptr=np.array([0, 1, 1]), slot_weight=np.array([2.0]), succ_ptr=np.array([0, 2]),
...     succ=np.array([0, 1]), succ_prob=np.array([0.5, 0.5]), initial=np.array([0]),
...     initial_prob=np.array([1.0]), final=np.array([False, True]))
>>> A = S.arrays
>>> A.n, A.slot_state.tolist(), A.adversarial.tolist(), Arrays.of(S) is A
(2, [0], [False], True)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["Arrays", "TransitionStructure", "ranges", "slot_runs"]

#: Index arrays of states, slots and successor sets are int32 (half the memory of
#: int64 on the large products); pointer arrays are int64.
INDEX = np.int32

#: The product and the sweeps visit slots in runs of about this many (bounded temporaries).
CHUNK_SLOTS = 1 << 19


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


def slot_runs(slot_ptr: np.ndarray, states: np.ndarray, chunk: int = CHUNK_SLOTS, dtype=np.int64):
    """Split ``states`` (of a structure with ``slot_ptr``) into consecutive runs
    ``states[lo:hi]`` of about ``chunk`` slots each; yield ``(lo, hi, counts, slots)``:
    the number of slots of each state of the run and its slots, state after state.

    >>> [(lo, hi, c.tolist(), s.tolist()) for lo, hi, c, s in slot_runs(np.array([0, 2, 3, 6]), np.array([0, 2, 1]), 3)]
    [(0, 1, [2], [0, 1]), (1, 3, [3, 1], [3, 4, 5, 2])]
    """
    deg = slot_ptr[states + 1] - slot_ptr[states]
    ends = np.cumsum(deg)
    cuts = np.searchsorted(ends, np.arange(chunk, int(ends[-1]) if len(ends) else 0, chunk), side="right")
    bounds = [0, *np.unique(cuts).tolist(), len(states)]
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        if hi > lo:
            yield lo, hi, deg[lo:hi], ranges(slot_ptr[states[lo:hi]], deg[lo:hi], dtype=dtype)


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
    initial : the initial states (indices).
    initial_prob : float64 aligned with ``initial``: the probability of each (NaN
        where the environment chooses), or None for a nondeterministic model.
    final : bool per state (the accepting states), or None: no state is final.
    """

    slot_ptr: np.ndarray = field(repr=False)
    slot_action: np.ndarray = field(repr=False)
    slot_weight: np.ndarray = field(repr=False)
    slot_set: np.ndarray = field(repr=False)
    set_ptr: np.ndarray = field(repr=False)
    set_succ: np.ndarray = field(repr=False)
    set_prob: np.ndarray | None = field(default=None, repr=False)
    slot_class: np.ndarray | None = field(default=None, repr=False)
    initial: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=INDEX), repr=False)
    initial_prob: np.ndarray | None = field(default=None, repr=False)
    final: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_successors(cls, slot_ptr: np.ndarray, slot_weight: np.ndarray, succ_ptr: np.ndarray, succ: np.ndarray,
                        succ_prob: np.ndarray | None, initial: np.ndarray, initial_prob: np.ndarray | None,
                        final: np.ndarray, slot_action: np.ndarray | None = None) -> TransitionStructure:
        """A structure from the successors of each slot (``succ[succ_ptr[s] : succ_ptr[s+1]]``,
        with ``succ_prob`` aligned): one successor set per slot."""
        n_slots = len(succ_ptr) - 1
        return cls(
            slot_ptr=np.asarray(slot_ptr, dtype=np.int64),
            slot_action=np.arange(n_slots, dtype=INDEX) if slot_action is None else np.asarray(slot_action),
            slot_weight=np.asarray(slot_weight, dtype=float),
            slot_set=np.arange(n_slots, dtype=INDEX),
            set_ptr=np.asarray(succ_ptr, dtype=np.int64),
            set_succ=np.asarray(succ).astype(INDEX, copy=False),
            set_prob=None if succ_prob is None else np.asarray(succ_prob, dtype=float),
            initial=np.asarray(initial),
            initial_prob=None if initial_prob is None else np.asarray(initial_prob, dtype=float),
            final=np.asarray(final, dtype=bool),
        )

    @cached_property
    def arrays(self) -> Arrays:
        """The solvers' view of the structure (:class:`Arrays`), computed once."""
        return Arrays._build(self)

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
    def state(self, k: int):
        """State ``k`` as its owner describes it (here: the index itself; ``T``, ``P``
        and the budget product give their tuples)."""
        return int(k)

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


@dataclass(frozen=True)
class Arrays:
    """A structure's arrays as the solvers read them (int64 indices, one
    probability per successor entry: 0 on the adversary's entries) plus the
    derived indices they share.  ``S.arrays`` (or ``Arrays.of(S)``) makes it
    once per structure."""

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
    def of(cls, S: TransitionStructure | Arrays) -> Arrays:
        """The view of ``S`` (``S.arrays``, cached on the structure); a view as given."""
        return S if isinstance(S, Arrays) else S.arrays

    @classmethod
    def _build(cls, S: TransitionStructure) -> Arrays:
        slot_ptr = np.asarray(S.slot_ptr, dtype=np.int64)
        succ_ptr = np.asarray(S.succ_ptr, dtype=np.int64)
        succ = np.asarray(S.succ, dtype=np.int64)
        n = len(slot_ptr) - 1
        n_slots = len(succ_ptr) - 1
        counts = np.diff(succ_ptr)
        entry_slot = np.repeat(np.arange(n_slots), counts)
        sp = S.succ_prob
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
        ip = S.initial_prob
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
            final=np.zeros(n, dtype=bool) if S.final is None else np.asarray(S.final, dtype=bool),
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
