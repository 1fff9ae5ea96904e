"""The product automaton ``P = T x A`` (paper, Def. III.3).

A state of ``P`` is a pair ``(q_T, q_A)``: where the quadrotor is and what it
sensed there, and how far the mission has progressed.  Under action ``a`` the
product moves from ``(q_T, q_A)`` to every ``(q_T', delta_A(q_A, L_T(q_T')))``
with ``(q_T, a, q_T')`` in ``T``; the weight is that of ``T``.  Only the part
reachable from the initial states ``Q_P^init = {(q_T, delta_A(q_A^init,
L_T(q_T))) | q_T in Q_T^init}`` is built; the final states are those whose
automaton component is accepting.

The product is stored flat, in numpy arrays, so that the value iteration of
:mod:`quadlab.policy` is a handful of vectorised reductions:

* ``state_ts``, ``state_fsa``: the components of each product state;
* ``slot_ptr``: the actions ``alpha_P(q)`` of state ``q`` are the *slots*
  ``slot_ptr[q] .. slot_ptr[q+1]-1``, each with ``slot_action`` (an index into
  ``T.actions``) and ``slot_weight``;
* ``succ_ptr``, ``succ``: ``Post(q, a)`` of slot ``s`` is
  ``succ[succ_ptr[s]:succ_ptr[s+1]]``.

Examples
--------
>>> from quadlab import load_environment, environment_graph, transition_system, fsa_from_formula, product
>>> env = load_environment("data/surveillance.yaml")
>>> T = transition_system(env, environment_graph(env))
>>> A = fsa_from_formula(env.mission, props=env.properties)
>>> P = product(T, A)
>>> P.state(P.initial[0])
(('r5', 'base'), 2)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from .transition_system import TransitionSystem

__all__ = ["ProductAutomaton", "product"]


@dataclass(frozen=True)
class ProductAutomaton:
    """``P = (Q_P, Q_P^init, A_P, alpha_P, delta_P, Pi_P, L_P, w_P, F_P)`` (Def. III.3)."""

    ts: TransitionSystem
    fsa: object  # quadlab.automaton.FSA
    state_ts: np.ndarray = field(repr=False)
    state_fsa: np.ndarray = field(repr=False)
    initial: np.ndarray = field(repr=False)  # Q_P^init (indices)
    final: np.ndarray = field(repr=False)  # F_P as a boolean mask
    slot_ptr: np.ndarray = field(repr=False)
    slot_action: np.ndarray = field(repr=False)
    slot_weight: np.ndarray = field(repr=False)
    succ_ptr: np.ndarray = field(repr=False)
    succ: np.ndarray = field(repr=False)

    @property
    def number_of_states(self) -> int:
        return len(self.state_ts)

    @property
    def number_of_transitions(self) -> int:
        return len(self.succ)

    def state(self, k: int):
        """Product state ``k`` as ``((region, property), automaton state)``."""
        return self.ts.states[self.state_ts[k]], int(self.state_fsa[k])

    def index(self, q) -> int:
        """Index of the product state ``((region, property), automaton state)``."""
        t = self.ts.state_index[q[0]]
        hits = np.nonzero((self.state_ts == t) & (self.state_fsa == q[1]))[0]
        if not len(hits):
            raise KeyError(f"{q} is not a reachable state of the product")
        return int(hits[0])

    def slots(self, k: int) -> range:
        """The action slots of state ``k`` (``alpha_P``)."""
        return range(int(self.slot_ptr[k]), int(self.slot_ptr[k + 1]))

    def action(self, slot: int) -> tuple[str, str]:
        """The action ``(r_i, r_j)`` of a slot."""
        return self.ts.actions[self.slot_action[slot]]

    def post(self, slot: int) -> np.ndarray:
        """``Post(q, a)`` for the slot's state and action."""
        return self.succ[self.succ_ptr[slot] : self.succ_ptr[slot + 1]]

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


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(s, s + c)`` for each start and count."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offsets = np.cumsum(counts) - counts
    return np.repeat(starts - offsets, counts) + np.arange(total)


class _KeyIndex:
    """Maps integer keys to consecutive indices in order of first insertion."""

    def __init__(self, universe: int):
        self.dense = np.full(universe, -1, dtype=np.int64) if universe <= 50_000_000 else None
        self.sorted_keys = np.zeros(0, dtype=np.int64)
        self.sorted_ids = np.zeros(0, dtype=np.int64)
        self.size = 0

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        if self.dense is not None:
            return self.dense[keys]
        pos = np.searchsorted(self.sorted_keys, keys)
        pos = np.minimum(pos, max(len(self.sorted_keys) - 1, 0))
        found = len(self.sorted_keys) > 0
        out = np.full(len(keys), -1, dtype=np.int64)
        if found:
            hit = self.sorted_keys[pos] == keys
            out[hit] = self.sorted_ids[pos[hit]]
        return out

    def add_new(self, keys: np.ndarray) -> np.ndarray:
        """Insert the keys not yet known (first-occurrence order); return all ids."""
        ids = self.lookup(keys)
        unknown = ids < 0
        if unknown.any():
            uk, first = np.unique(keys[unknown], return_index=True)
            new_keys = uk[np.argsort(first, kind="stable")]
            new_ids = np.arange(self.size, self.size + len(new_keys))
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


def product(ts: TransitionSystem, fsa) -> ProductAutomaton:
    """The reachable part of ``T x A`` (Def. III.3), built breadth first.

    States are numbered in the order they are discovered (initial states first,
    in the order of ``Q_T^init``); slots follow the order of ``T``'s actions, so
    ties between actions fall to the earlier target region in the file.
    """
    n_fsa = int(fsa.states)
    delta = np.asarray(fsa.delta, dtype=np.int64)
    letter = np.array([fsa.letter_index(frozenset({ts.props[p]})) for p in ts.state_label], dtype=np.int64)
    accepting = np.zeros(n_fsa, dtype=bool)
    accepting[list(fsa.accepting)] = True

    region_size = np.array([len(s) for s in ts.region_states], dtype=np.int64)
    region_start = np.concatenate([[0], np.cumsum(region_size)[:-1]]).astype(np.int64)
    region_flat = np.concatenate(ts.region_states).astype(np.int64) if ts.region_states else np.zeros(0, np.int64)
    act_ptr = ts.region_action_ptr

    index = _KeyIndex(len(ts.states) * n_fsa)
    init_t = np.array([ts.state_index[q] for q in ts.initial], dtype=np.int64)
    init_a = delta[fsa.initial, letter[init_t]] if len(init_t) else np.zeros(0, np.int64)
    initial = index.add_new(init_t * n_fsa + init_a)
    order = np.argsort(initial)
    ft, fa = init_t[order], init_a[order]
    state_ts, state_fsa = [ft], [fa]
    slot_action, slot_weight, slot_count, succ_parts, succ_count = [], [], [], [], []

    while len(ft):
        # expand the frontier (the states discovered last, in index order)
        reg = ts.state_region[ft]
        n_act = act_ptr[reg + 1] - act_ptr[reg]
        acts = _ranges(act_ptr[reg], n_act)
        tgt = ts.action_target[acts]
        n_succ = region_size[tgt]
        st = region_flat[_ranges(region_start[tgt], n_succ)]
        sa = delta[np.repeat(np.repeat(fa, n_act), n_succ), letter[st]]
        before = index.size
        ids = index.add_new(st * n_fsa + sa)
        slot_action.append(acts)
        slot_weight.append(ts.action_weight[acts])
        slot_count.append(n_act)
        succ_parts.append(ids)
        succ_count.append(n_succ)
        new = np.arange(before, index.size)
        order = np.argsort(ids, kind="stable")
        first_pos = order[np.searchsorted(ids[order], new)]
        ft, fa = st[first_pos], sa[first_pos]
        state_ts.append(ft)
        state_fsa.append(fa)

    state_ts_arr = np.concatenate(state_ts)
    state_fsa_arr = np.concatenate(state_fsa)
    slot_count_arr = np.concatenate(slot_count) if slot_count else np.zeros(0, np.int64)
    succ_count_arr = np.concatenate(succ_count) if succ_count else np.zeros(0, np.int64)
    return ProductAutomaton(
        ts=ts,
        fsa=fsa,
        state_ts=state_ts_arr,
        state_fsa=state_fsa_arr,
        initial=np.asarray(initial, dtype=np.int64),
        final=accepting[state_fsa_arr],
        slot_ptr=np.concatenate([[0], np.cumsum(slot_count_arr)]).astype(np.int64),
        slot_action=np.concatenate(slot_action) if slot_action else np.zeros(0, np.int64),
        slot_weight=np.concatenate(slot_weight) if slot_weight else np.zeros(0),
        succ_ptr=np.concatenate([[0], np.cumsum(succ_count_arr)]).astype(np.int64),
        succ=np.concatenate(succ_parts) if succ_parts else np.zeros(0, np.int64),
    )
