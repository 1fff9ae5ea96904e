"""The nondeterministic weighted transition system ``T`` (paper, Def. III.1).

The states of ``T`` are the pairs of the satisfaction relation ``~``: a state
``(r, pi)`` means "the quadrotor is over region ``r`` and senses ``pi`` there".
Its actions are the edges of the environment graph ``E`` (in both directions);
the action ``(r_i, r_j)`` is enabled at every state over ``r_i`` and leads,
nondeterministically, to every state ``(r_j, pi_j)``: the environment chooses
which of its properties ``r_j`` shows when the quadrotor gets there.  The weight
of the transition is ``w_E(r_i, r_j)``.  Where the environment gives a
region's properties probabilities, the successors over that region carry them
(``state_prob``); an adversarial region's successors carry NaN.

``T`` is a :class:`quadlab.structure.TransitionStructure`: state ``k`` is
``states[k]``, its slots are the actions of its region, and the successor set
of an action into ``r_j`` is the set of states over ``r_j`` (one set per
region, shared by every action into it).

Examples
--------
>>> from quadlab import load_environment, environment_graph, transition_system
>>> env = load_environment("data/surveillance.yaml")
>>> T = transition_system(env, environment_graph(env))
>>> T.number_of_states, T.initial.tolist(), T.state(8), T.number_of_transitions
(9, [8], ('r5', 'base'), 62)
>>> T.state(4), T.label(4)
(('r2', 'dmg1'), 'dmg1')
>>> [q for q in T.post(("r5", "base"), ("r5", "r1"))]
[('r1', 'rwd1'), ('r1', 'rwd2')]
>>> T.succ_prob is None  # the paper's environment is purely nondeterministic
True
"""

from __future__ import annotations

import math
from itertools import repeat
from dataclasses import dataclass, field
from functools import cached_property

import networkx as nx
import numpy as np

from quadlab.environment.definition import Environment
from quadlab.errors import InputError, GraphError
from quadlab.structure import INDEX, TransitionStructure, ranges

__all__ = ["GraphError", "TransitionSystem", "transition_system"]

State = tuple[str, str]
Action = tuple[str, str]



@dataclass(frozen=True, eq=False, kw_only=True)
class TransitionSystem(TransitionStructure):
    """``T = (Q_T, Q_T^init, A_T, alpha_T, delta_T, Pi_T, L_T, w_T)`` (Def. III.1).

    Attributes
    ----------
    regions : region ids in file order (the order that breaks ties).
    states : ``Q_T``, the pairs ``(region, property)`` of ``~`` in file order
        (``state(k)`` is ``states[k]``).
    initial : ``Q_T^init`` (indices): the states over the initial region.
    props : ``Pi_T``.
    model : ``"nondeterministic"``, ``"mdp"`` or ``"game"`` (from the environment).
    actions, weights : ``A_T`` (the edges of ``E`` in both directions, ordered by
        source region, then by target region in file order) and ``w_E`` per action.

    The indexed form: ``state_region`` / ``state_label`` (region and property
    index per state), ``region_ptr`` (the states over region ``k`` are
    ``region_ptr[k] .. region_ptr[k+1]-1``), ``region_action_ptr`` (the actions of
    region ``k``), ``action_source`` / ``action_target`` / ``action_weight`` per
    action, ``initial_prob`` (aligned with ``initial``),
    ``state_prob`` (probability per state of being shown when its region is
    visited; NaN: adversarial; None: nondeterministic model).
    """

    regions: tuple[str, ...]
    states: tuple[State, ...]
    props: tuple[str, ...]
    model: str = "nondeterministic"
    state_region: np.ndarray = field(repr=False)
    state_label: np.ndarray = field(repr=False)
    region_ptr: np.ndarray = field(repr=False)
    region_action_ptr: np.ndarray = field(repr=False)
    action_source: np.ndarray = field(repr=False)
    action_target: np.ndarray = field(repr=False)
    action_weight: np.ndarray = field(repr=False)
    state_prob: np.ndarray | None = field(default=None, repr=False)

    # ------------------------------------------------------------------ the definition
    @cached_property
    def actions(self) -> tuple[Action, ...]:
        """``A_T`` as ``(r_i, r_j)`` pairs."""
        r = self.regions
        return tuple((r[i], r[j]) for i, j in zip(self.action_source.tolist(), self.action_target.tolist()))

    @cached_property
    def weights(self) -> tuple[float, ...]:
        return tuple(self.action_weight.tolist())

    def action(self, a: int) -> Action:
        """Action number ``a`` as ``(r_i, r_j)``."""
        return self.regions[self.action_source[a]], self.regions[self.action_target[a]]

    def state(self, k: int) -> State:
        """State ``k`` as ``(region, property)``."""
        return self.states[k]

    def label(self, k: int) -> str:
        """``L_T``: the property satisfied at state ``k``."""
        return self.states[k][1]

    @cached_property
    def state_letters(self) -> tuple[frozenset, ...]:
        """``L_T`` per state as the automaton's letter (the set of properties holding)."""
        return tuple(frozenset({p}) for _, p in self.states)

    def enabled(self, q: State) -> tuple[Action, ...]:
        """``alpha_T(q)``: the actions enabled at ``q`` (those leaving its region)."""
        k = self._region_index.get(q[0]) if isinstance(q, tuple) and len(q) == 2 else None
        if k is None or q not in self.state_index:
            raise InputError(f"{q!r} is not a state (region, property) of T")
        lo, hi = self.region_action_ptr[k], self.region_action_ptr[k + 1]
        return tuple(self.action(a) for a in range(lo, hi))

    def post(self, q: State, a: Action) -> tuple[State, ...]:
        """The states ``T`` may reach from ``q`` under action ``a``."""
        if a not in self.enabled(q):
            raise InputError(f"action {a} is not enabled at state {q}")
        return tuple(self.states[s] for s in self.region_states[self._region_index[a[1]]])

    def weight(self, a: Action) -> float:
        """``w_T`` of any transition under action ``a`` (= ``w_E`` of the edge)."""
        return float(self.action_weight[self._action_index[a]])

    @cached_property
    def _action_index(self) -> dict[Action, int]:
        return {a: k for k, a in enumerate(self.actions)}

    @cached_property
    def _region_index(self) -> dict[str, int]:
        return {r: k for k, r in enumerate(self.regions)}

    @cached_property
    def state_index(self) -> dict[State, int]:
        return {q: k for k, q in enumerate(self.states)}

    @cached_property
    def region_states(self) -> tuple[np.ndarray, ...]:
        """The state indices over each region."""
        return tuple(np.arange(self.region_ptr[k], self.region_ptr[k + 1]) for k in range(len(self.regions)))

    @property
    def transitions(self):
        """``delta_T`` with weights: an iterator of ``(q, a, q', w)``."""
        for q in self.states:
            for a in self.enabled(q):
                w = self.weight(a)
                for q2 in self.post(q, a):
                    yield q, a, q2, w

    def to_networkx(self) -> nx.MultiDiGraph:
        """``T`` as a networkx multigraph (edge attributes ``action``, ``weight``)."""
        initial = tuple(self.states[k] for k in self.initial.tolist())
        G = nx.MultiDiGraph(initial=initial)
        for q in self.states:
            G.add_node(q, label=q[1], initial=q in initial)
        for q, a, q2, w in self.transitions:
            G.add_edge(q, q2, action=a, weight=w)
        return G


def _state_probabilities(env: Environment) -> tuple[str, np.ndarray | None]:
    """The model (``env.model``, the one place it is derived) and, unless it is
    nondeterministic, each state's probability."""
    model = env.model
    if model == "nondeterministic":
        return model, None
    probs: list[float] = []
    for r in env.regions:
        kind = r.kind
        if kind == "probabilistic" and r.probabilities is not None:
            probs.extend(float(p) for p in r.probabilities)
        elif kind == "adversarial":
            probs.extend([math.nan] * len(r.properties))
        else:
            probs.extend([1.0] * len(r.properties))
    return model, np.array(probs, dtype=float)


def _actions_from_graph(E: nx.Graph, regions: tuple[str, ...], rindex: dict[str, int]):
    """``(source, target, weight)`` arrays of the actions, by source region, then by
    target region, both in file order."""
    extra = [v for v in E.nodes if v not in rindex]
    if extra:
        raise GraphError(f"the environment graph E has a node {extra[0]!r} that is not a region of the environment")
    adj = E.adj  # networkx: node -> neighbour -> data (successors for a DiGraph)
    src: list[np.ndarray] = []
    tgt: list[np.ndarray] = []
    wts: list[np.ndarray] = []
    for k, r in enumerate(regions):
        nbrs = adj.get(r)
        if not nbrs:
            continue
        t = np.fromiter(map(rindex.__getitem__, nbrs), dtype=INDEX, count=len(nbrs))
        w = np.array(list(map(dict.get, nbrs.values(), repeat("weight"))))
        if w.dtype.kind not in "iuf":
            bad = next((s for s, d in nbrs.items() if type(d.get("weight")) not in (int, float)), next(iter(nbrs)))
            if not isinstance(nbrs[bad].get("weight"), (int, float, np.integer, np.floating)) or isinstance(nbrs[bad].get("weight"), bool):
                raise GraphError(f"the edge ({r!r}, {bad!r}) of E has no numeric 'weight'")
            w = w.astype(float)
        w = w.astype(float, copy=False)
        good = np.isfinite(w) & (w > 0)
        if not good.all():
            bad = list(nbrs)[int(np.flatnonzero(~good)[0])]
            raise GraphError(f"the edge ({r!r}, {bad!r}) of E has weight {nbrs[bad]['weight']!r}; weights must be positive and finite")
        if (t == k).any():
            raise GraphError(f"E has a self-loop at {r!r}; hovering in place is not an action")
        src.append(np.full(len(t), k, dtype=INDEX))
        tgt.append(t)
        wts.append(w)
    if not src:
        return np.zeros(0, INDEX), np.zeros(0, INDEX), np.zeros(0)
    a_src, a_tgt, a_w = np.concatenate(src), np.concatenate(tgt), np.concatenate(wts)
    key = a_src.astype(np.int64) * len(regions) + a_tgt
    if (key[1:] < key[:-1]).any():  # neighbours not already in file order
        order = np.argsort(key, kind="stable")
        a_src, a_tgt, a_w = a_src[order], a_tgt[order], a_w[order]
    return a_src, a_tgt, a_w


def transition_system(env: Environment, E: nx.Graph) -> TransitionSystem:
    """Build ``T`` from the environment's relation ``~`` and its graph ``E``.

    Raises
    ------
    GraphError
        When ``E`` has a node that is not a region of ``env``, an edge without a
        positive finite ``weight``, or a self-loop.
    """
    if not isinstance(E, nx.Graph):
        raise GraphError(f"the environment graph E must be a networkx graph, got {type(E).__name__}")
    regions = env.region_ids
    props = env.properties
    rindex = {r: k for k, r in enumerate(regions)}
    pindex = {p: k for k, p in enumerate(props)}
    states = env.satisfaction  # region-major: the states over a region are consecutive
    n_per_region = np.array([len(r.properties) for r in env.regions], dtype=np.int64)
    region_ptr = np.zeros(len(regions) + 1, dtype=np.int64)
    np.cumsum(n_per_region, out=region_ptr[1:])
    state_region = np.repeat(np.arange(len(regions), dtype=INDEX), n_per_region)
    state_label = np.array([pindex[p] for _, p in states], dtype=INDEX)
    model, state_prob = _state_probabilities(env)

    a_src, a_tgt, a_w = _actions_from_graph(E, regions, rindex)
    act_ptr = np.zeros(len(regions) + 1, dtype=np.int64)
    np.cumsum(np.bincount(a_src, minlength=len(regions)), out=act_ptr[1:])

    # the structure: state k owns the actions of its region; the successor set of an
    # action is its target region's states (set j = region j)
    reg = state_region.astype(np.int64)
    deg = act_ptr[reg + 1] - act_ptr[reg]
    slot_ptr = np.zeros(len(states) + 1, dtype=np.int64)
    np.cumsum(deg, out=slot_ptr[1:])
    slot_action = ranges(act_ptr[reg], deg, dtype=INDEX)

    k0 = rindex.get(env.initial_region)
    init_idx = np.arange(region_ptr[k0], region_ptr[k0 + 1], dtype=INDEX) if k0 is not None else np.zeros(0, INDEX)
    return TransitionSystem(
        slot_ptr=slot_ptr,
        slot_action=slot_action,
        slot_weight=a_w[slot_action],
        slot_set=a_tgt[slot_action],
        set_ptr=region_ptr,
        set_succ=np.arange(len(states), dtype=INDEX),
        set_prob=state_prob,
        slot_class=state_region,  # the states over a region share its actions
        regions=regions,
        states=states,
        props=props,
        model=model,
        state_region=state_region,
        state_label=state_label,
        region_ptr=region_ptr,
        region_action_ptr=act_ptr,
        action_source=a_src,
        action_target=a_tgt,
        action_weight=a_w,
        initial=init_idx,
        initial_prob=None if state_prob is None else state_prob[init_idx],
        state_prob=state_prob,
    )
