"""Minimisation, BFS numbering and tight acceptance of an :class:`FSA`.

Minimisation is Moore partition refinement, vectorised with numpy; states
are then renumbered in BFS order from the initial state (state 0) over the
letters in alphabet order.  :func:`make_tight` turns informative acceptance
into *tight* acceptance: accept as soon as acceptance is inevitable.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from quadlab.spec.automaton.fsa import FSA, frozen_table

__all__ = ["minimize", "minimize_reachable", "renumber", "make_tight"]


def _bfs_order(delta: np.ndarray, initial: int) -> tuple[np.ndarray, np.ndarray]:
    """States reachable from ``initial`` in BFS order, and old -> new index (-1: unreachable).

    BFS visits successors in letter order; it is computed level by level (a
    level's new states appear in the order of their first occurrence among
    the successors of the previous level, which is exactly queue order).
    """
    new = np.full(delta.shape[0], -1, dtype=np.int64)
    new[initial] = 0
    frontier = np.array([initial], dtype=np.int64)
    levels = [frontier]
    count = 1
    while True:
        succ = delta[frontier].ravel()
        succ = succ[new[succ] < 0]
        if not succ.size:
            break
        _, first = np.unique(succ, return_index=True)
        frontier = succ[np.sort(first)]
        new[frontier] = np.arange(count, count + frontier.size)
        count += frontier.size
        levels.append(frontier)
    return np.concatenate(levels), new


def _moore(delta: np.ndarray, accepting: np.ndarray) -> np.ndarray:
    """Moore partition refinement: class of each state of a complete DFA.

    Each round splits classes by the signature ``(class, class of each
    successor)``, compared exactly with one ``np.unique`` per round and no
    Python loop over the states.  Narrow tables fold the signature column by
    column into one int64 key (``key * count + column``, renumbered densely
    before it could overflow); wide ones compare the rows as byte strings.
    """
    n, k = delta.shape
    cls = accepting.astype(np.int64)
    count = len(np.unique(cls))
    headroom = (1 << 62) // max(n, 2)
    while True:
        succ = cls[delta]
        if k <= 8:
            key, bound = cls, count                # key < bound
            for j in range(k):
                if bound > headroom:
                    key = np.unique(key, return_inverse=True)[1].reshape(-1)
                    bound = int(key.max()) + 1
                key = key * count + succ[:, j]
                bound *= count
        else:
            rows = np.empty((n, k + 1), dtype=np.int64)
            rows[:, 0] = cls
            rows[:, 1:] = succ
            key = rows.view(np.dtype((np.void, 8 * (k + 1)))).ravel()  # type: ignore[assignment]  # (rows as opaque bytes)
        refined = np.unique(key, return_inverse=True)[1].reshape(-1)
        new_count = int(refined.max()) + 1 if n else 0
        if new_count == count:
            return refined
        cls, count = refined, new_count


def minimize(fsa: FSA) -> FSA:
    """The minimal equivalent complete DFA, states renumbered in BFS order.

    Unreachable states are dropped, equivalent ones merged (Moore partition
    refinement); a merged state keeps the shortest label of its members
    (the earliest in BFS order among equally short ones).

    Examples
    --------
    >>> from quadlab.spec.automaton import fsa_from_formula
    >>> A = fsa_from_formula("X X a | X (b U a)", props=["a", "b"], minimal=False)
    >>> A.number_of_states, A.labels       # over the letters {a}, {b}: X a | b U a accepts as b U a
    (4, ('X (b U a) | X X a', 'X a | b U a', 'true', 'b U a'))
    >>> minimize(A).labels
    ('X (b U a) | X X a', 'b U a', 'true')
    """
    return minimize_reachable(renumber(fsa))


def minimize_reachable(fsa: FSA) -> FSA:
    """:func:`minimize` for an automaton whose states are all reachable."""
    acc = np.zeros(fsa.number_of_states, dtype=bool)
    acc[list(fsa.accepting)] = True
    cls = _moore(fsa.delta, acc)
    n = int(cls.max()) + 1
    if n == fsa.number_of_states:                                   # already minimal
        return renumber(fsa)
    first = np.full(n, -1, dtype=np.int64)                # earliest member of each class
    label = [""] * n                                      # shortest label in each class
    for q in range(fsa.number_of_states - 1, -1, -1):
        c = int(cls[q])
        first[c] = q
        text = fsa.labels[q]
        if not label[c] or len(text) <= len(label[c]):
            label[c] = text
    quotient = replace(fsa, number_of_states=n, initial=int(cls[fsa.initial]),
                       delta=frozen_table(cls[fsa.delta[first]]),
                       accepting=frozenset(c for c in range(n) if acc[first[c]]),
                       labels=tuple(label))
    return renumber(quotient)


def renumber(fsa: FSA) -> FSA:
    """The reachable part of ``fsa`` with states in BFS order (initial state 0)."""
    order, new = _bfs_order(fsa.delta, fsa.initial)
    if len(order) == fsa.number_of_states and np.array_equal(order, np.arange(fsa.number_of_states)):
        return fsa                                        # already in BFS order
    return replace(
        fsa,
        number_of_states=len(order),
        initial=0,
        delta=frozen_table(new[fsa.delta[order]]),
        accepting=frozenset(int(new[q]) for q in fsa.accepting if new[q] >= 0),
        labels=tuple(fsa.labels[q] for q in order.tolist()),
    )


def make_tight(fsa: FSA) -> FSA:
    """Also accept as soon as acceptance is inevitable.

    A state is *inevitable* if every infinite path from it over the alphabet
    meets an accepting state: the complement of the greatest set of
    non-accepting states each having a successor in the set.  Inevitable
    states become absorbing and accepting, then the automaton is minimised.
    Infinite words are accepted exactly as before; finite prefixes possibly
    earlier.

    Examples
    --------
    >>> from quadlab.spec.automaton import fsa_from_formula
    >>> A = fsa_from_formula("X (a | b)")          # singleton letters {a}, {b}
    >>> A.accepts(["a"]), make_tight(A).accepts(["a"])
    (False, True)
    """
    n = fsa.number_of_states
    acc = np.zeros(n, dtype=bool)
    acc[list(fsa.accepting)] = True
    if fsa.delta.shape[1] == 0:                        # no letters, no infinite paths
        inevitable = acc
    else:
        avoid = ~acc
        while True:
            keep = avoid & avoid[fsa.delta].any(axis=1)
            if np.array_equal(keep, avoid):
                break
            avoid = keep
        inevitable = ~avoid
    idx = np.nonzero(inevitable)[0]
    delta = fsa.delta.copy()
    delta[idx] = idx[:, None]
    labels = tuple("true" if inevitable[q] else s for q, s in enumerate(fsa.labels))
    return minimize(replace(fsa, delta=frozen_table(delta), accepting=frozenset(idx.tolist()),
                           acceptance="tight", labels=labels))
