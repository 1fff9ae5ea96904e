"""Approximate minimum expected distances by value iteration, to warm-start
strategy iteration.

Strategy iteration evaluates each strategy exactly (a sparse LU factorisation);
started from a strategy far from optimal, it needs many such rounds on large
MDPs.  Vectorised Bellman sweeps (Jacobi, no Gauss-Seidel; about as many as
the moves of the longest path, e.g. ~1250 on the 10^6-transition grid of
``benchmarks/bench_probabilistic.py``, each a sparse product and a few
minimums) give values whose greedy strategy is usually optimal already, so
strategy iteration then settles in one round there instead of ~94.  Nothing here decides a result: the values
only choose the first strategy, which is then evaluated and improved exactly.

Examples
--------
>>> import numpy as np
>>> from quadlab.structure import Arrays, TransitionStructure
>>> # 0 --(1 m)--> {1: 0.5, 0: 0.5}; 1 final: the expected distance is 2 m
>>> S = TransitionStructure.from_successors(np.array([0, 1, 1]), np.array([1.0]), np.array([0, 2]), np.array([1, 0]),
...               np.array([0.5, 0.5]), np.array([0]), np.array([1.0]), np.array([False, True]))
>>> V = min_distance_sweeps(Arrays.of(S), np.zeros(2), np.array([True]), max_sweeps=200)
>>> round(float(V[0]), 6)
2.0
"""

from __future__ import annotations

import numpy as np

from quadlab.structure import Arrays

__all__ = ["min_distance_sweeps"]


def min_distance_sweeps(
    A: Arrays, V0: np.ndarray, allowed: np.ndarray, max_sweeps: int, rtol: float = 1e-12, check_every: int = 10
) -> np.ndarray:
    """Jacobi value iteration ``V(q) <- min over allowed slots s of q of
    w(s) + sum_j p_j V(succ_j)`` on a structure without adversarial slots.

    Parameters
    ----------
    A : the structure's arrays (probabilistic slots only).
    V0 : per state the start values (finite; 0 at final states).
    allowed : per slot whether it may be chosen (its successors must be states
        whose values matter, e.g. the almost-sure states).
    max_sweeps : at most this many sweeps.
    rtol : stop once no value moves by more than ``rtol * (1 + |V|)`` in a sweep.
    check_every : sweeps between two such checks.

    Returns
    -------
    numpy.ndarray
        Per state the approximate value; ``V0`` where a state has no allowed
        slot, 0 at final states.
    """
    import scipy.sparse as sp

    n = A.n
    # the allowed slots of the non-final states, in slot order (grouped by state)
    use = np.asarray(allowed, dtype=bool) & ~A.final[A.slot_state]
    slots = np.flatnonzero(use)
    V = np.where(A.final, 0.0, np.asarray(V0, dtype=float))
    if not len(slots) or max_sweeps <= 0:
        return V
    # P: row i holds the successor distribution of slot slots[i]
    P = sp.csr_matrix((A.prob, A.succ, A.succ_ptr), shape=(A.n_slots, n))[slots]
    w = A.slot_weight[slots]  # the distance of each such slot
    owner = A.slot_state[slots]  # the state of each such slot (non-decreasing)
    first = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])  # start of each state's run
    states = owner[first]  # the states updated by the sweeps
    count = np.diff(np.r_[first, len(slots)])  # allowed slots per such state
    width = int(count.max())
    if width <= 8:
        # per rank j the position of each state's j-th allowed slot (or of the
        # +inf pad past the end): a few gathers and minimums are much faster
        # than minimum.reduceat over short runs
        cols = [np.where(j < count, first + j, len(slots)) for j in range(width)]
        q = np.full(len(slots) + 1, np.inf)  # per allowed slot its value, then the pad

        def best(P_V):
            q[:-1] = w + P_V
            out = q[cols[0]]
            for c in cols[1:]:
                np.minimum(out, q[c], out=out)
            return out
    else:

        def best(P_V):
            return np.minimum.reduceat(w + P_V, first)

    for k in range(1, max_sweeps + 1):
        new = best(P @ V)
        if k % check_every == 0 or k == max_sweeps:
            old = V[states]
            V[states] = new
            if np.all(np.abs(new - old) <= rtol * (1 + np.abs(new))):
                break
        else:
            V[states] = new
    return V
