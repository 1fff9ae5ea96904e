"""Graph pre-computations of the stochastic solvers (no numbers, only sets).

On a turn-based stochastic game (the controller picks a slot; the successor is
then drawn from the slot's distribution, or picked by the adversary for an
adversarial slot), with an MDP as the case without adversarial slots:

* :func:`attractor`: the states from which the controller reaches the target
  with positive probability (or surely, ``sure=True``) whatever the adversary
  does, with the rank (number of moves) and the slot that makes progress;
* :func:`prob0`: the states with maximal reachability probability 0;
* :func:`almost_sure`: the states from which the controller reaches the target
  with probability 1 against every adversary (the nested fixpoint
  ``nu U. mu X. target | Pre(U, X)``), with a memoryless winning strategy.

Each is a backward sweep over the reverse index, one numpy step per rank, so a
sweep costs O(transitions) plus a small cost per rank.

Examples
--------
>>> import numpy as np
>>> from quadlab.structure import Arrays, TransitionStructure
>>> # 0 -a-> {1 (1/2), 0 (1/2)}; 1 final
>>> S = TransitionStructure.from_successors(np.array([0, 1, 1]), np.array([1.0]), np.array([0, 2]), np.array([1, 0]),
...               np.array([0.5, 0.5]), np.array([0]), np.array([1.0]), np.array([False, True]))
>>> win, strategy = almost_sure(Arrays.of(S))
>>> win.tolist(), strategy.tolist()
([True, True], [0, -1])
"""

from __future__ import annotations

import numpy as np

from quadlab.structure import Arrays, ranges

__all__ = ["attractor", "prob0", "almost_sure"]


def attractor(A: Arrays, target: np.ndarray, allowed: np.ndarray | None = None, sure: bool = False):
    """Backward attractor of ``target`` for the controller.

    A slot pulls its state in once one successor is in (a probabilistic slot:
    positive probability), or once all are in (an adversarial slot; every slot
    with ``sure``).  Only ``allowed`` slots (a boolean mask over slots) count.

    Returns
    -------
    inside : bool mask over states.
    rank : per state the number of moves to the target (0 on the target, -1 outside).
    slot : per state the first (lowest-index) slot that pulled it in at its
        rank, -1 on the target and outside.
    """
    if not sure and not (A.adversarial if allowed is None else A.adversarial & allowed).any():
        return _attractor_search(A, np.asarray(target, dtype=bool), allowed)
    return _attractor_steps(A, target, allowed, sure)


def _attractor_search(A: Arrays, target: np.ndarray, allowed: np.ndarray | None):
    """:func:`attractor` where every slot that counts needs one successor in (an
    MDP's positive attractor): the rank is the breadth-first distance to the
    target on the reverse index, and each state's slot is its first with a
    successor one rank closer (one compiled search, :mod:`._kernels`, instead
    of a numpy step per rank)."""
    from quadlab.objectives.stochastic._kernels import attractor_search

    ok = np.ones(A.n_slots, dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
    rank, slot = attractor_search(A.slot_ptr, A.succ_ptr, A.succ, A.rev_ptr, A.rev_entry, A.entry_slot, A.slot_state,
                                  ok, np.asarray(target, dtype=bool))
    return rank >= 0, rank, slot


def _attractor_steps(A: Arrays, target: np.ndarray, allowed: np.ndarray | None, sure: bool):
    """:func:`attractor` one backward step per rank (adversarial slots, ``sure``)."""
    n = A.n
    inside = np.asarray(target, dtype=bool).copy()
    rank = np.where(inside, 0, -1).astype(np.int64)
    slot = np.full(n, -1, dtype=np.int64)
    counts = np.diff(A.succ_ptr)
    need = counts.copy() if sure else np.where(A.adversarial, counts, 1)
    if allowed is not None:
        need = np.where(allowed, need, np.iinfo(np.int64).max // 2)
    frontier = np.flatnonzero(inside)
    k = 0
    while len(frontier):
        k += 1
        fired = fired_slots(A, need, frontier)
        states = A.slot_state[fired]
        fresh = ~inside[states]
        fired, states = fired[fresh], states[fresh]
        if not len(states):
            break
        # fired is sorted, so the first occurrence of each state is its lowest slot
        new, first = np.unique(states, return_index=True)
        inside[new] = True
        rank[new] = k
        slot[new] = fired[first]
        frontier = new
    return inside, rank, slot


def fired_slots(A: Arrays, need: np.ndarray, frontier: np.ndarray) -> np.ndarray:
    """One backward step: each slot's ``need`` (how many more of its successors
    must be reached) drops by its successor entries among the ``frontier``
    states; returns, in increasing order, the slots whose need reached zero now."""
    ent = A.rev_entry[ranges(A.rev_ptr[frontier], A.rev_ptr[frontier + 1] - A.rev_ptr[frontier])]
    if not len(ent):
        return np.zeros(0, dtype=np.int64)
    slots, hits = np.unique(A.entry_slot[ent], return_counts=True)
    before = need[slots]
    need[slots] = before - hits
    return slots[(before > 0) & (before - hits <= 0)]


def prob0(A: Arrays, target: np.ndarray | None = None, allowed: np.ndarray | None = None) -> np.ndarray:
    """States from which the controller cannot reach ``target`` (default: the
    final states) with positive probability against the adversary (a mask)."""
    inside, _, _ = attractor(A, A.final if target is None else target, allowed)
    return ~inside


def _stays(A: Arrays, region: np.ndarray) -> np.ndarray:
    """Per slot: every successor lies in ``region``."""
    out = np.ones(A.n_slots, dtype=bool)
    bad = A.entry_slot[~region[A.succ]]
    out[bad] = False
    return out


def almost_sure(A: Arrays, target: np.ndarray | None = None, allowed: np.ndarray | None = None):
    """States winning with probability 1 for the controller, and a winning strategy.

    Returns
    -------
    win : bool mask over states.
    strategy : per state a slot that keeps the play in ``win`` and makes
        progress (attractor rank); -1 on the target and outside ``win``.
    """
    target = A.final if target is None else np.asarray(target, dtype=bool)
    U = np.ones(A.n, dtype=bool)
    base = np.ones(A.n_slots, dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
    while True:
        ok = base & _stays(A, U)
        X, _, slot = attractor(A, target, ok)
        if (X == U).all():
            return U, np.where(U & ~target, slot, -1)
        U = X
