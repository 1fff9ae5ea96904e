"""The nondeterministic weighted transition system ``T`` (paper, Def. III.1).

The states of ``T`` are the pairs of the satisfaction relation ``~``: a state
``(r, pi)`` means "the quadrotor is over region ``r`` and senses ``pi`` there".
Its actions are the edges of the environment graph ``E`` (in both directions);
the action ``(r_i, r_j)`` is enabled at every state over ``r_i`` and leads,
nondeterministically, to every state ``(r_j, pi_j)``: the environment chooses
which of its properties ``r_j`` shows when the quadrotor gets there.  The weight
of the transition is ``w_E(r_i, r_j)``.

Besides the tuples of the definition, :class:`TransitionSystem` keeps an indexed
form (numpy arrays) that the product construction works on.

Examples
--------
>>> from quadlab import load_environment, environment_graph, transition_system
>>> env = load_environment("data/surveillance.yaml")
>>> T = transition_system(env, environment_graph(env))
>>> len(T.states), T.initial
(9, (('r5', 'base'),))
>>> T.label(("r2", "dmg1"))
'dmg1'
>>> [q for q in T.post(("r5", "base"), ("r5", "r1"))]
[('r1', 'rwd1'), ('r1', 'rwd2')]
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import networkx as nx
import numpy as np

from .environment import Environment

__all__ = ["TransitionSystem", "transition_system"]

State = tuple[str, str]
Action = tuple[str, str]


@dataclass(frozen=True)
class TransitionSystem:
    """``T = (Q_T, Q_T^init, A_T, alpha_T, delta_T, Pi_T, L_T, w_T)`` (Def. III.1).

    Attributes
    ----------
    regions : region ids in file order (the order that breaks ties).
    states : ``Q_T``, the pairs ``(region, property)`` of ``~`` in file order.
    initial : ``Q_T^init``, the states over the initial region.
    actions : ``A_T``, the edges of ``E`` in both directions, ordered by source
        region, then by target region (file order).
    weights : ``w_E`` per action.
    props : ``Pi_T``.
    """

    regions: tuple[str, ...]
    states: tuple[State, ...]
    initial: tuple[State, ...]
    actions: tuple[Action, ...]
    weights: tuple[float, ...]
    props: tuple[str, ...]
    # indexed form
    state_region: np.ndarray = field(repr=False)  # region index of each state
    state_label: np.ndarray = field(repr=False)  # property index of each state
    region_states: tuple[np.ndarray, ...] = field(repr=False)  # state indices of each region
    region_action_ptr: np.ndarray = field(repr=False)  # actions of region k: [ptr[k], ptr[k+1])
    action_target: np.ndarray = field(repr=False)  # target region index per action
    action_weight: np.ndarray = field(repr=False)

    # ------------------------------------------------------------------ the definition
    def label(self, q: State) -> str:
        """``L_T(q)``: the property satisfied at state ``q``."""
        return q[1]

    def enabled(self, q: State) -> tuple[Action, ...]:
        """``alpha_T(q)``: the actions enabled at ``q`` (those leaving its region)."""
        k = self.regions.index(q[0])
        lo, hi = self.region_action_ptr[k], self.region_action_ptr[k + 1]
        return self.actions[lo:hi]

    def post(self, q: State, a: Action) -> tuple[State, ...]:
        """The states ``T`` may reach from ``q`` under action ``a``."""
        if a not in self.enabled(q):
            raise ValueError(f"action {a} is not enabled at state {q}")
        k = self.regions.index(a[1])
        return tuple(self.states[s] for s in self.region_states[k])

    def weight(self, a: Action) -> float:
        """``w_T`` of any transition under action ``a`` (= ``w_E`` of the edge)."""
        return self.weights[self._action_index[a]]

    @cached_property
    def _action_index(self) -> dict[Action, int]:
        return {a: k for k, a in enumerate(self.actions)}

    @cached_property
    def state_index(self) -> dict[State, int]:
        return {q: k for k, q in enumerate(self.states)}

    @property
    def transitions(self):
        """``delta_T`` with weights: an iterator of ``(q, a, q', w)``."""
        for q in self.states:
            for a in self.enabled(q):
                w = self.weight(a)
                for q2 in self.post(q, a):
                    yield q, a, q2, w

    @property
    def number_of_transitions(self) -> int:
        """``|delta_T|``: each action of region ``r_i`` counts once per state over
        ``r_i`` and once per property its target may show."""
        per_region = np.array([len(s) for s in self.region_states])
        source = np.repeat(np.arange(len(self.regions)), np.diff(self.region_action_ptr))
        return int((per_region[source] * per_region[self.action_target]).sum())

    def to_networkx(self) -> nx.MultiDiGraph:
        """``T`` as a networkx multigraph (edge attributes ``action``, ``weight``)."""
        G = nx.MultiDiGraph(initial=self.initial)
        for q in self.states:
            G.add_node(q, label=self.label(q), initial=q in self.initial)
        for q, a, q2, w in self.transitions:
            G.add_edge(q, q2, action=a, weight=w)
        return G


def transition_system(env: Environment, E: nx.Graph) -> TransitionSystem:
    """Build ``T`` from the environment's relation ``~`` and its graph ``E``."""
    regions = env.region_ids
    props = env.properties
    rindex = {r: k for k, r in enumerate(regions)}
    pindex = {p: k for k, p in enumerate(props)}
    states = env.satisfaction
    state_region = np.array([rindex[r] for r, _ in states], dtype=np.int64)
    state_label = np.array([pindex[p] for _, p in states], dtype=np.int64)
    region_states = tuple(np.nonzero(state_region == k)[0] for k in range(len(regions)))
    initial = tuple(q for q in states if q[0] == env.initial_region)

    actions: list[Action] = []
    weights: list[float] = []
    ptr = [0]
    for r in regions:
        nbrs = sorted(E.neighbors(r), key=rindex.__getitem__) if r in E else []
        for s in nbrs:
            actions.append((r, s))
            weights.append(float(E.edges[r, s]["weight"]))
        ptr.append(len(actions))
    return TransitionSystem(
        regions=regions,
        states=states,
        initial=initial,
        actions=tuple(actions),
        weights=tuple(weights),
        props=props,
        state_region=state_region,
        state_label=state_label,
        region_states=region_states,
        region_action_ptr=np.array(ptr, dtype=np.int64),
        action_target=np.array([rindex[s] for _, s in actions], dtype=np.int64),
        action_weight=np.array(weights, dtype=float),
    )
