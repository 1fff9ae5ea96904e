"""Straightforward dict-of-networkx versions of the product and value iteration.

These follow Def. III.3 and the paper's value iteration literally, with Python
dicts and a networkx graph, the way a first implementation (or LOMAP) would.
They are the baseline of ``benchmarks/bench_synthesis.py`` and a second,
independent implementation for the tests; :mod:`quadlab.product` and
:mod:`quadlab.objectives.minmax` are the ones to use.
"""

from __future__ import annotations

import math
from collections import deque

import networkx as nx

__all__ = ["product_networkx", "value_iteration_networkx"]


def product_networkx(ts, fsa) -> nx.MultiDiGraph:
    """``P = T x A`` as a networkx multigraph; nodes ``((region, prop), q_A)``.

    Graph attributes ``initial`` and ``final`` hold the state sets; every edge has
    ``action``, ``weight`` and ``prob`` (the probability that the environment
    shows that successor's property, NaN where an adversary chooses it, None
    for a nondeterministic environment).
    """
    probability = {}
    if getattr(ts, "state_prob", None) is not None:
        probability = dict(zip(ts.states, ts.state_prob.tolist()))
    G = nx.MultiDiGraph()
    initial = []
    for qt in (ts.states[k] for k in ts.initial.tolist()):
        q = (qt, fsa.step(fsa.initial, frozenset({qt[1]})))
        initial.append(q)
        G.add_node(q)
    queue = deque(initial)
    seen = set(initial)
    while queue:
        q = queue.popleft()
        qt, qa = q
        for a in ts.enabled(qt):
            w = ts.weight(a)
            for qt2 in ts.post(qt, a):
                q2 = (qt2, fsa.step(qa, frozenset({qt2[1]})))
                G.add_edge(q, q2, action=a, weight=w, prob=probability.get(qt2))
                if q2 not in seen:
                    seen.add(q2)
                    queue.append(q2)
    G.graph["initial"] = initial
    G.graph["final"] = {q for q in G.nodes if fsa.is_accepting(q[1])}
    return G


def value_iteration_networkx(G: nx.MultiDiGraph, thr: float = 0.0, max_iterations: int | None = None):
    """The paper's value iteration on a networkx product.

    Returns ``(values, policy, iterations)``: dicts from node to ``J(q, mu(q))``
    and to the chosen action.
    """
    final = G.graph["final"]
    post: dict = {}
    for q, q2, d in G.edges(data=True):
        post.setdefault(q, {}).setdefault(d["action"], (d["weight"], []))[1].append(q2)
    V = {q: (0.0 if q in final else math.inf) for q in G.nodes}
    mu = {q: None for q in G.nodes}
    limit = max_iterations if max_iterations is not None else G.number_of_nodes() + 1
    k = 0
    while k < limit:
        k += 1
        newV = {}
        for q in G.nodes:
            if q in final:
                newV[q] = 0.0
                continue
            best, arg = math.inf, None
            for a, (w, succ) in post.get(q, {}).items():
                j = w + max(V[q2] for q2 in succ)
                if j < best - 1e-9 or arg is None:
                    best, arg = j, a
            newV[q], mu[q] = best, arg
        change = max((0.0 if (math.isinf(newV[q]) and math.isinf(V[q])) else abs(newV[q] - V[q])) for q in G.nodes)
        V = newV
        if change <= thr:
            break
    return V, mu, k
