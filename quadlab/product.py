"""The product automaton ``P = T x A`` (paper, Def. III.3).

A state of ``P`` is a pair ``(q_T, q_A)``: where the quadrotor is and what it
sensed there, and how far the mission has progressed.  Under action ``a`` the
product moves from ``(q_T, q_A)`` to every ``(q_T', delta_A(q_A, L_T(q_T')))``
with ``(q_T, a, q_T')`` in ``T``; the weight is that of ``T``.  Only the part
reachable from the initial states ``Q_P^init = {(q_T, delta_A(q_A^init,
L_T(q_T))) | q_T in Q_T^init}`` is built; the final states are those whose
automaton component is accepting.

:func:`product` is one construction for every model: it reads ``T`` only as a
:class:`quadlab.structure.TransitionStructure` (slots, successor sets and,
where there are any, probabilities) with a letter per state, so the paper's
nondeterministic ``T``, the probabilistic one and a team's ``T`` give their
products through the same code.  ``P`` is itself such a structure (its
attributes ``slot_ptr``, ``slot_action``, ``slot_weight``, ``succ_ptr``,
``succ``, ``succ_prob``, ...), with ``state_ts`` and ``state_fsa`` (the two
components of each state), ``initial`` and ``initial_prob`` (``Q_P^init`` and
the probability of each; NaN where the environment chooses; None for a
nondeterministic model) and ``final`` (``F_P`` as a mask).

The successors of a product slot depend only on the successor set of the
``T`` slot (for the paper: the target region) and on ``q_A``, so ``P`` keeps one
successor set per such pair, shared by all slots that lead to it.  Likewise
the slots of ``(q_T, q_A)`` depend only on the slot class of ``q_T`` (for the
paper: its region) and on ``q_A``: that pair is the slot class of the product
state.  :func:`product` works in two passes over numpy arrays:

1. breadth first, it expands the first state of each new product class found
   in the frontier (the states found by the previous step, in index order):
   per slot, the key ``(T set, q_A)`` of its product set; the keys seen for the
   first time become new product sets, whose members ``(q_T', delta_A(q_A,
   L_T(q_T')))`` are looked up in (or added to) the index of product states;
   the members added are the next frontier.  A later state of an expanded
   class would find only known sets, hence no new state.
2. it then fills the slot arrays of every state, copied from its ``T``
   state's, with the product set of each slot.

Examples
--------
>>> from quadlab import load_environment, environment_graph, transition_system, fsa_from_formula, product
>>> env = load_environment("data/surveillance.yaml")
>>> T = transition_system(env, environment_graph(env))
>>> A = fsa_from_formula(env.mission, props=env.properties)
>>> P = product(T, A)
>>> P.state(P.initial[0]), P.label(P.initial[0])
((('r5', 'base'), 2), 'base')
>>> P.number_of_states, P.number_of_transitions
(60, 409)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import networkx as nx
import numpy as np

from quadlab.structure import CHUNK_SLOTS, INDEX, TransitionStructure, ranges, slot_runs

__all__ = ["Automaton", "LabelledStructure", "ProductAutomaton", "product"]


class LabelledStructure(Protocol):
    """What :func:`product` needs from the structure it multiplies: a
    :class:`~quadlab.structure.TransitionStructure` whose states carry a letter.

    The paper's ``T`` (:class:`quadlab.abstraction.transition_system.TransitionSystem`)
    is one; a team's structure (states = tuples of the members' states, letter =
    the union of their properties) is another.  ``product`` reads the slot and
    set arrays, the slot classes, the initial states with their probabilities,
    and the letter of each state, nothing else; ``P.ts`` is the structure given,
    and ``C`` reads ``P.ts.states[k]`` as the sensed ``(region, property)``.
    """

    @property
    def slot_ptr(self) -> np.ndarray:
        """Int64, n + 1."""
        ...

    @property
    def slot_action(self) -> np.ndarray:
        """Per slot."""
        ...

    @property
    def slot_weight(self) -> np.ndarray:
        """Per slot."""
        ...

    @property
    def slot_set(self) -> np.ndarray:
        """Per slot: its successor set."""
        ...

    @property
    def set_ptr(self) -> np.ndarray:
        """Int64, m + 1."""
        ...

    @property
    def set_succ(self) -> np.ndarray:
        """The members of the sets."""
        ...

    @property
    def set_prob(self) -> np.ndarray | None:
        """Aligned with set_succ (NaN: adversarial), None: nondeterministic."""
        ...

    @property
    def slot_class(self) -> np.ndarray | None:
        """Per state, or None."""
        ...

    @property
    def initial(self) -> np.ndarray:
        """The initial states (indices)."""
        ...

    @property
    def initial_prob(self) -> np.ndarray | None:
        """Aligned with initial."""
        ...

    @property
    def number_of_states(self) -> int: ...

    @property
    def number_of_sets(self) -> int: ...

    @property
    def state_letters(self) -> Sequence[frozenset[str]]:
        """Per state, its letter: the set of propositions that hold there (``L_T``)."""
        ...

    def label(self, k: int) -> str:
        """The property shown in state ``k``."""
        ...


class Automaton(Protocol):
    """What :func:`product` needs from the automaton: a complete deterministic
    transition table over letters.

    :class:`quadlab.spec.automaton.FSA` (the scLTL automaton, Def. III.2) is one;
    a Büchi automaton for persistent missions is another (``accepting`` then
    names the states whose repeated visit is accepting, and ``P.final`` marks
    them).  Letters are the ``state_letters`` of the structure.
    """

    @property
    def initial(self) -> int: ...

    @property
    def accepting(self) -> frozenset[int]: ...

    @property
    def delta(self) -> np.ndarray:
        """Int, (number_of_states, letters): the successor per state and letter index."""
        ...

    @property
    def number_of_states(self) -> int: ...

    def letter_index(self, letter: frozenset[str]) -> int:
        """The column of ``delta`` of a letter."""
        ...


#: Largest number of (T state, automaton state) pairs that get a dense index
#: array (one int32 per pair, 200 MB at the limit); beyond it, a sorted index.
DENSE_KEYS = 50_000_000

#: From this many slots per state on average, pass 2 copies each state's slots as
#: blocks (one Python step per state) instead of gathering them slot by slot.
BLOCK_DEGREE = 128


@dataclass(frozen=True, eq=False, kw_only=True)
class ProductAutomaton(TransitionStructure):
    """``P = (Q_P, Q_P^init, A_P, alpha_P, delta_P, Pi_P, L_P, w_P, F_P)`` (Def. III.3)."""

    ts: Any  # T: a LabelledStructure whose states, state_index and action() name the states and actions
    fsa: Any  # A: an Automaton (quadlab.spec.automaton.FSA)
    state_ts: np.ndarray = field(repr=False)  # the T state of each product state
    state_fsa: np.ndarray = field(repr=False)  # the automaton state of each product state
    final: np.ndarray = field(repr=False)  # F_P as a mask
    # (and from TransitionStructure: initial = Q_P^init as indices, initial_prob)

    def state(self, k: int):
        """Product state ``k`` as ``(T state, automaton state)``: ``((region, property), q_A)``."""
        return self.ts.states[self.state_ts[k]], int(self.state_fsa[k])

    def label(self, k: int) -> str:
        """``L_P``: the property shown in product state ``k`` (that of its ``T`` state)."""
        return self.ts.label(int(self.state_ts[k]))

    def index(self, q) -> int:
        """Index of the product state ``((region, property), automaton state)``."""
        t = self.ts.state_index[q[0]]
        hits = np.nonzero((self.state_ts == t) & (self.state_fsa == q[1]))[0]
        if not len(hits):
            raise KeyError(f"{q} is not a reachable state of the product")
        return int(hits[0])

    def action(self, slot: int) -> tuple[str, str]:
        """The action ``(r_i, r_j)`` of a slot."""
        return self.ts.action(self.slot_action[slot])

    def post(self, slot: int) -> np.ndarray:
        """``Post(q, a)`` for the slot's state and action."""
        return self.successors(slot)

    def to_networkx(self) -> nx.MultiDiGraph:
        """``P`` as a networkx multigraph: nodes ``((region, property), q_A)``,
        edges with ``action`` and ``weight``; node attributes ``initial``, ``final``."""
        G = nx.MultiDiGraph()
        init = set(self.initial.tolist())
        for k in range(self.number_of_states):
            G.add_node(self.state(k), initial=k in init, final=bool(self.final[k]))
        for k in range(self.number_of_states):
            for s in self.slots(k):
                for k2 in self.post(s):
                    G.add_edge(self.state(k), self.state(int(k2)), action=self.action(s), weight=float(self.slot_weight[s]))
        return G


class _KeyIndex:
    """Maps integer keys in ``[0, universe)`` to consecutive ids in order of first insertion.

    A dense array of ``universe`` entries when that is at most ``DENSE_KEYS``,
    otherwise a sorted key array searched with ``searchsorted``.
    """

    def __init__(self, universe: int):
        self.dense = np.full(universe, -1, dtype=INDEX) if universe <= DENSE_KEYS else None
        self.sorted_keys = np.zeros(0, dtype=np.int64)
        self.sorted_ids = np.zeros(0, dtype=INDEX)
        self.size = 0

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        if self.dense is not None:
            return self.dense[keys]
        out = np.full(len(keys), -1, dtype=INDEX)
        if len(self.sorted_keys):
            pos = np.minimum(np.searchsorted(self.sorted_keys, keys), len(self.sorted_keys) - 1)
            hit = self.sorted_keys[pos] == keys
            out[hit] = self.sorted_ids[pos[hit]]
        return out

    def add_new(self, keys: np.ndarray) -> np.ndarray:
        """Insert the keys not yet known (first-occurrence order); return the ids of all."""
        ids = self.lookup(keys)
        unknown = ids < 0
        if unknown.any():
            uk, first = np.unique(keys[unknown], return_index=True)
            new_keys = uk[np.argsort(first, kind="stable")]
            new_ids = np.arange(self.size, self.size + len(new_keys), dtype=INDEX)
            self.size += len(new_keys)
            if self.dense is not None:
                self.dense[new_keys] = new_ids
            else:
                allk = np.concatenate([self.sorted_keys, new_keys])
                alli = np.concatenate([self.sorted_ids, new_ids])
                order = np.argsort(allk, kind="stable")
                self.sorted_keys, self.sorted_ids = allk[order], alli[order]
            ids = self.lookup(keys)
        return ids


def product(ts: LabelledStructure, fsa: Automaton) -> ProductAutomaton:
    """The reachable part of ``T x A`` (Def. III.3), built breadth first.

    ``ts`` is any :class:`~quadlab.structure.TransitionStructure` with
    ``state_letters`` (the letter ``L_T`` of each state), ``initial`` (indices)
    and ``initial_prob`` (:class:`LabelledStructure`); ``fsa`` any automaton with
    ``number_of_states``, ``delta``, ``letter_index``, ``initial`` and
    ``accepting`` (:class:`Automaton`).

    A state that ``ts.silent`` marks (optional: a team's intermediate node of a
    round, :mod:`quadlab.abstraction.team`) reads no letter: the automaton state
    is kept there, and it is not final.

    States are numbered in the order they are discovered (initial states first,
    in the order of ``Q_T^init``; then the successors of each state in index
    order, slot by slot); slots follow the order of ``T``'s slots, so ties
    between actions fall to the earlier target region in the file.
    """
    b = _Build.start(ts, fsa)
    initial, ft, fa = b.initial_states(fsa.initial)
    comp_t, comp_a = [ft], [fa]  # the components of every state, in id order
    # pass 1, breadth first: the states and the successor sets
    while len(ft):
        ft, fa = _expand_layer(b, ft, fa)
        comp_t.append(ft)
        comp_a.append(fa)
    # pass 2: the slots of every state, copied from its T state's, into arrays of the final size
    state_ts = np.concatenate(comp_t).astype(INDEX)
    state_fsa = np.concatenate(comp_a).astype(INDEX)
    state_class = b.expanded.lookup(b.t_class[state_ts] * b.n_fsa + state_fsa).astype(INDEX)
    slot_ptr, slot_action, slot_weight, slot_set = _fill_slots(b, state_ts, state_fsa, state_class)
    b.set_id = np.zeros(0, dtype=INDEX)  # (the key -> set table can be large: freed before the last copies)
    set_ptr = np.zeros(b.n_sets + 1, dtype=np.int64)
    np.cumsum(_cat(b.sizes, np.int64), out=set_ptr[1:])
    accepting = np.zeros(b.n_fsa, dtype=bool)
    accepting[list(fsa.accepting)] = True
    return ProductAutomaton(
        slot_ptr=slot_ptr,
        slot_action=slot_action,
        slot_weight=slot_weight,
        slot_set=slot_set,
        set_ptr=set_ptr,
        set_succ=_cat(b.members, INDEX),
        set_prob=None if ts.set_prob is None else _cat(b.probs, float),
        slot_class=state_class,
        ts=ts,
        fsa=fsa,
        state_ts=state_ts,
        state_fsa=state_fsa,
        initial=np.asarray(initial, dtype=INDEX),
        initial_prob=None if ts.initial_prob is None else np.asarray(ts.initial_prob, dtype=float),
        final=accepting[state_fsa] & (b.letter[state_ts] >= 0),
    )


def _letter_columns(ts: LabelledStructure, fsa: Automaton) -> np.ndarray:
    """Per T state, its letter's column of the automaton's table; -1 for the states
    ``ts.silent`` marks (a team's intermediate nodes: no letter, the automaton state is kept)."""
    col = np.array([fsa.letter_index(L) for L in ts.state_letters], dtype=np.int64)
    silent = getattr(ts, "silent", None)
    if silent is not None:
        col[np.asarray(silent, dtype=bool)] = -1
    return col


@dataclass(eq=False)
class _Build:
    """What the two passes of :func:`product` share.

    A product successor set is named by the key ``(T set j, automaton state q) =
    j * n_fsa + q``, a product state by ``(T state t, q) = t * n_fsa + q``, and a
    product slot class by ``(class of t, q)``: states ``(t, q)`` and ``(t', q)``
    with ``t``, ``t'`` of one slot class in ``T`` have the same slots and sets.
    """

    ts: LabelledStructure
    n_fsa: int
    delta: np.ndarray  # the automaton's table
    letter: np.ndarray  # per T state, its letter's column
    key_type: type  # int32 while the set keys fit
    set_id: np.ndarray  # set key -> product set id (-1: not yet)
    states: _KeyIndex  # state key -> product state id
    t_class: np.ndarray  # per T state, its slot class (0 .. classes-1)
    expanded: _KeyIndex  # the product classes whose slots pass 1 has looked at
    members: list[np.ndarray] = field(default_factory=list)  # the product successor sets, in id order
    sizes: list[np.ndarray] = field(default_factory=list)
    probs: list[np.ndarray] = field(default_factory=list)
    n_sets: int = 0

    @classmethod
    def start(cls, ts: LabelledStructure, fsa: Automaton) -> _Build:
        n_fsa = int(fsa.number_of_states)
        t_class = ts.slot_class if ts.slot_class is not None else np.arange(ts.number_of_states)
        t_class = np.unique(t_class, return_inverse=True)[1].reshape(-1).astype(np.int64)
        return cls(
            ts=ts, n_fsa=n_fsa, delta=np.asarray(fsa.delta, dtype=INDEX),
            letter=_letter_columns(ts, fsa),
            key_type=np.int32 if ts.number_of_sets * n_fsa < 2**31 else np.int64,
            set_id=np.full(ts.number_of_sets * n_fsa, -1, dtype=INDEX),
            states=_KeyIndex(ts.number_of_states * n_fsa), t_class=t_class,
            expanded=_KeyIndex((int(t_class.max()) + 1 if len(t_class) else 0) * n_fsa),
        )

    def step(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The automaton state after reading the letter of T states ``t`` in states ``q``
        (a silent state, letter -1, keeps ``q``)."""
        col = self.letter[t]
        return np.where(col < 0, q, self.delta[q, np.maximum(col, 0)]).astype(np.int64)

    def initial_states(self, q0: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``Q_P^init`` (ids, in the order of ``Q_T^init``) and the first frontier:
        the T and automaton components of the distinct initial states, in id order."""
        init_t = np.asarray(self.ts.initial, dtype=np.int64)
        init_a = self.step(np.full(len(init_t), q0, dtype=np.int64), init_t)
        initial = self.states.add_new(init_t * self.n_fsa + init_a)
        first = np.unique(initial, return_index=True)[1]
        return initial, init_t[first], init_a[first]


def _expand_layer(b: _Build, ft: np.ndarray, fa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One breadth-first step of pass 1 from the frontier ``(ft, fa)``: only the
    first state of each new product class is expanded (a later one would find its
    sets made, and no new state); returns the next frontier."""
    ckey = b.t_class[ft] * b.n_fsa + fa
    before = b.expanded.size
    cid = b.expanded.add_new(ckey)
    new_cls = np.flatnonzero(cid >= before)
    take = new_cls[np.unique(cid[new_cls], return_index=True)[1]]  # first state of each new class
    rt, ra = ft[take], fa[take]
    found_t, found_a = [], []
    for lo, hi, _, t_slots in slot_runs(b.ts.slot_ptr, rt, CHUNK_SLOTS, INDEX):
        key = _set_keys(b.ts, t_slots, ra[lo:hi], rt[lo:hi], b.n_fsa, b.key_type)  # per slot, its product set
        fresh = b.set_id[key] < 0
        if fresh.any():
            t2, q2 = _add_sets(b, key[fresh])
            found_t.append(t2)
            found_a.append(q2)
    return (np.concatenate(found_t) if found_t else np.zeros(0, np.int64),
            np.concatenate(found_a) if found_a else np.zeros(0, np.int64))


def _add_sets(b: _Build, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Make the product sets of ``keys`` (in order of first use): their members
    ``(t2, delta(q, L(t2)))`` in the order of the T set; returns the components
    of the states found for the first time."""
    uk, pos = np.unique(keys, return_index=True)
    uk = uk[np.argsort(pos, kind="stable")].astype(np.int64)
    j, q = uk // b.n_fsa, uk % b.n_fsa
    ts = b.ts
    size = ts.set_ptr[j + 1] - ts.set_ptr[j]
    where = ranges(ts.set_ptr[j], size)  # positions in T's set_succ
    t2 = ts.set_succ[where].astype(np.int64)
    q2 = b.step(np.repeat(q, size), t2)
    before = b.states.size
    ids = b.states.add_new(t2 * b.n_fsa + q2)
    new = np.flatnonzero(ids >= before)
    firsts = new[np.unique(ids[new], return_index=True)[1]]  # first entry of each new state
    b.set_id[uk] = np.arange(b.n_sets, b.n_sets + len(uk), dtype=INDEX)
    b.n_sets += len(uk)
    b.members.append(ids)
    b.sizes.append(size)
    if ts.set_prob is not None:
        b.probs.append(ts.set_prob[where])
    return t2[firsts], q2[firsts]


def _fill_slots(b: _Build, state_ts: np.ndarray, state_fsa: np.ndarray, state_class: np.ndarray):
    """Pass 2: ``(slot_ptr, slot_action, slot_weight, slot_set)`` of every product
    state, copied from its T state's slots with the product set of each."""
    ts = b.ts
    deg = np.diff(ts.slot_ptr)[state_ts]
    slot_ptr = np.zeros(len(state_ts) + 1, dtype=np.int64)
    np.cumsum(deg, out=slot_ptr[1:])
    n_slots = int(slot_ptr[-1])
    slot_action = np.empty(n_slots, dtype=INDEX)
    slot_weight = np.empty(n_slots, dtype=float)
    slot_set = np.empty(n_slots, dtype=INDEX)
    if n_slots >= BLOCK_DEGREE * max(len(state_ts), 1):
        _copy_blocks(b, state_ts, state_fsa, state_class, slot_ptr, (slot_action, slot_weight, slot_set))
    else:
        for lo, hi, _, t_slots in slot_runs(ts.slot_ptr, state_ts, CHUNK_SLOTS, INDEX):
            out = slice(slot_ptr[lo], slot_ptr[hi])
            np.take(ts.slot_action, t_slots, out=slot_action[out], mode="clip")  # (valid indices; "clip" avoids a buffered copy)
            np.take(ts.slot_weight, t_slots, out=slot_weight[out], mode="clip")
            keys = _set_keys(ts, t_slots, state_fsa[lo:hi], state_ts[lo:hi], b.n_fsa, b.key_type)
            np.take(b.set_id, keys, out=slot_set[out], mode="clip")
    return slot_ptr, slot_action, slot_weight, slot_set


def _copy_blocks(b: _Build, state_ts, state_fsa, state_class, slot_ptr, out) -> None:
    """Pass 2 with many slots per state: copy each state's three blocks; the row of
    product sets is computed for the first state of a class and copied for the others."""
    ts, key_type = b.ts, b.key_type
    slot_action, slot_weight, slot_set = out
    first_of: dict[int, int] = {}  # class -> where its first state's slots start
    t_ptr = ts.slot_ptr.tolist()
    for t, q, c, lo_p, hi_p in zip(state_ts.tolist(), state_fsa.tolist(), state_class.tolist(), slot_ptr[:-1].tolist(),
                                   slot_ptr[1:].tolist()):
        lo, hi = t_ptr[t], t_ptr[t + 1]
        slot_action[lo_p:hi_p] = ts.slot_action[lo:hi]
        slot_weight[lo_p:hi_p] = ts.slot_weight[lo:hi]
        f = first_of.setdefault(c, lo_p)
        if f == lo_p:
            slot_set[lo_p:hi_p] = b.set_id[ts.slot_set[lo:hi].astype(key_type) * key_type(b.n_fsa) + key_type(q)]
        else:
            slot_set[lo_p:hi_p] = slot_set[f : f + hi_p - lo_p]


def _set_keys(ts, t_slots, q: np.ndarray, t: np.ndarray, n_fsa: int, key_type) -> np.ndarray:
    """The product set ``(T set, q_A)`` of each product slot, as the key
    ``j * n_fsa + q``: for the T states ``t`` in automaton states ``q``, whose T slots
    (state after state) are ``t_slots``."""
    deg = ts.slot_ptr[t + 1] - ts.slot_ptr[t]
    return ts.slot_set[t_slots].astype(key_type) * key_type(n_fsa) + np.repeat(q.astype(key_type), deg)


def _cat(parts, dtype) -> np.ndarray:
    return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(0, dtype=dtype)
