"""Exact evaluation of fixed memoryless strategies (a Markov chain), and the
adversary's best response to a fixed controller strategy.

The controller's strategy is a slot per state (-1: none); the adversary's is a
successor entry per adversarial slot (-1 elsewhere).  Fixing both leaves a
Markov chain, whose reachability probabilities and expected distances are the
solution of a sparse linear system (LU factorisation; exact up to rounding).
States that cannot reach the final states in the chain get probability 0, and
states that may fail to reach them get an infinite expected distance: these are
found on the graph first, so the system is always non-singular.

Examples
--------
>>> import numpy as np
>>> from quadlab.structure import Arrays, TransitionStructure
>>> # 0 --(1 m)--> {1: 0.5, 0: 0.5}; 1 final.  P = 1, E[distance] = 2 m
>>> S = TransitionStructure.from_successors(np.array([0, 1, 1]), np.array([1.0]), np.array([0, 2]), np.array([1, 0]),
...               np.array([0.5, 0.5]), np.array([0]), np.array([1.0]), np.array([False, True]))
>>> A = Arrays.of(S)
>>> choice = np.array([0, -1])
>>> chain_values(A, choice, np.full(1, -1), "probability").tolist()
[1.0, 1.0]
>>> chain_values(A, choice, np.full(1, -1), "distance").tolist()
[2.0, 0.0]
"""

from __future__ import annotations

import numpy as np

from quadlab.objectives.stochastic.attractors import almost_sure, attractor
from quadlab.structure import Arrays, ranges

__all__ = ["chain_values", "slot_values", "best_response"]


def _chain_edges(A: Arrays, choice: np.ndarray, adv_choice: np.ndarray):
    """Rows, columns and probabilities of the chain (final states absorbing)."""
    states = np.flatnonzero((choice >= 0) & ~A.final)
    slots = choice[states]
    adv = A.adversarial[slots]
    # probabilistic slots: all their entries
    ps, pq = slots[~adv], states[~adv]
    cnt = A.succ_ptr[ps + 1] - A.succ_ptr[ps]
    ent = ranges(A.succ_ptr[ps], cnt)
    rows = [np.repeat(pq, cnt)]
    cols = [A.succ[ent]]
    vals = [A.prob[ent]]
    # adversarial slots: the adversary's entry
    asl, aq = slots[adv], states[adv]
    if len(asl):
        e = adv_choice[asl]
        if (e < 0).any():
            raise ValueError("the adversary has no choice for a slot the controller uses")
        rows.append(aq)
        cols.append(A.succ[e])
        vals.append(np.ones(len(e)))
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)


def _backward(n: int, rows: np.ndarray, cols: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """States of the chain graph that can reach ``seeds`` (a mask): a breadth-first
    search from a virtual node ``n`` linked to the seeds, on the reversed graph."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order

    seeds_idx = np.flatnonzero(seeds)
    if not len(seeds_idx):
        return seeds.copy()
    r = np.concatenate([cols, np.full(len(seeds_idx), n)])
    c = np.concatenate([rows, seeds_idx])
    G = sp.csr_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n + 1, n + 1))
    order = breadth_first_order(G, n, directed=True, return_predecessors=False)
    seen = np.zeros(n + 1, dtype=bool)
    seen[order] = True
    return seen[:n] | seeds


def _solve(M, b: np.ndarray) -> np.ndarray:
    """``M x = b`` by sparse LU factorisation (exact up to rounding)."""
    from scipy.sparse.linalg import spsolve

    return spsolve(M.tocsc(), b) if len(b) > 1 else b / M.toarray()[0]


def chain_values(A: Arrays, choice: np.ndarray, adv_choice: np.ndarray, kind: str) -> np.ndarray:
    """Per state the probability of reaching a final state (``kind="probability"``)
    or the expected distance to it (``"distance"``, inf where it may never be reached)."""
    import scipy.sparse as sp

    n = A.n
    rows, cols, vals = _chain_edges(A, choice, adv_choice)
    positive = vals > 0
    rows, cols, vals = rows[positive], cols[positive], vals[positive]
    reach = _backward(n, rows, cols, A.final)
    if kind == "probability":
        out = np.where(A.final, 1.0, 0.0)
        maybe = reach & ~A.final
    else:
        out = np.where(A.final, 0.0, np.inf)
        maybe = ~_backward(n, rows, cols, ~reach) & ~A.final
    m = np.flatnonzero(maybe)
    if not len(m):
        return out
    pos = np.full(n, -1, dtype=np.int64)
    pos[m] = np.arange(len(m))
    keep = maybe[rows]
    r, c, v = pos[rows[keep]], cols[keep], vals[keep]
    inner = maybe[c]
    M = sp.identity(len(m), format="csr") - sp.csr_matrix((v[inner], (r[inner], pos[c[inner]])), shape=(len(m), len(m)))
    if kind == "probability":
        to_final = A.final[c]
        b = np.bincount(r[to_final], weights=v[to_final], minlength=len(m))
    else:
        b = A.slot_weight[choice[m]]
    out[m] = np.atleast_1d(_solve(M, b))
    if kind == "probability":
        np.clip(out, 0.0, 1.0, out=out)
    return out


def slot_values(A: Arrays, V: np.ndarray, kind: str) -> np.ndarray:
    """The value of each slot given state values ``V``: the expectation over a
    probabilistic slot's successors, the adversary's pick (min of a probability,
    max of a distance) over an adversarial slot's; plus the slot's distance for
    ``kind="distance"``."""
    if A.n_slots == 0:
        return np.zeros(0)
    vs = V[A.succ]
    starts = A.succ_ptr[:-1]
    with np.errstate(invalid="ignore"):
        exp = np.add.reduceat(np.where(A.prob > 0, vs * A.prob, 0.0), starts)
    if kind == "probability":
        ext = np.minimum.reduceat(vs, starts)
        return np.where(A.adversarial, ext, exp)
    ext = np.maximum.reduceat(vs, starts)
    return A.slot_weight + np.where(A.adversarial, ext, exp)


def _adversary_pick(A: Arrays, V: np.ndarray, kind: str, slots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each slot, the first entry with the adversary's best successor value, and that value."""
    cnt = A.succ_ptr[slots + 1] - A.succ_ptr[slots]
    ent = ranges(A.succ_ptr[slots], cnt)
    vs = V[A.succ[ent]]
    starts = np.cumsum(cnt) - cnt
    best = (np.minimum if kind == "probability" else np.maximum).reduceat(vs, starts)
    rep = np.repeat(best, cnt)
    with np.errstate(invalid="ignore"):
        fin = np.isfinite(rep)
        good = (vs == rep) | (fin & (np.abs(vs - rep) <= 1e-12 * (1 + np.abs(np.where(fin, rep, 0.0)))))
    cand = np.flatnonzero(good)
    return ent[cand[np.searchsorted(cand, starts)]], best


def best_response(A: Arrays, choice: np.ndarray, kind: str, max_rounds: int = 10_000):
    """The adversary's optimal memoryless answer to the controller's ``choice``
    (minimising the probability, or maximising the distance), by strategy
    iteration on the MDP left once ``choice`` is fixed.

    Returns ``(values, adv_choice, rounds)``.
    """
    adv_choice = np.full(A.n_slots, -1, dtype=np.int64)
    used = np.zeros(A.n_slots, dtype=bool)
    live = (choice >= 0) & ~A.final
    used[choice[live]] = True
    adv_slots = np.flatnonzero(used & A.adversarial)
    if not len(adv_slots):
        return chain_values(A, choice, adv_choice, kind), adv_choice, 0
    allowed = np.zeros(A.n_slots, dtype=bool)
    allowed[choice[live]] = True
    if kind == "probability":
        # start where the adversary keeps the play away from the final states for ever
        inside, _, _ = attractor(A, A.final, allowed)
        start = inside.astype(float)
    else:
        # where the adversary can prevent acceptance with positive probability,
        # start with a successor outside the controller's almost-sure set
        win, _ = almost_sure(A, A.final, allowed)
        start = np.where(win, 0.0, np.inf)
    adv_choice[adv_slots], _ = _adversary_pick(A, start, kind, adv_slots)
    rounds = 0
    while True:
        rounds += 1
        V = chain_values(A, choice, adv_choice, kind)
        pick, best = _adversary_pick(A, V, kind, adv_slots)
        cur = V[A.succ[adv_choice[adv_slots]]]
        tol = 1e-11 * (1 + np.abs(np.where(np.isfinite(cur), cur, 0.0)))
        with np.errstate(invalid="ignore"):
            better = (best < cur - tol) if kind == "probability" else ((best > cur + tol) | (np.isinf(best) & ~np.isinf(cur)))
        if not better.any():
            return V, adv_choice, rounds
        if rounds >= max_rounds:  # pragma: no cover - strict improvement terminates
            raise RuntimeError(f"the adversary's strategy iteration did not settle in {max_rounds} rounds")
        adv_choice[adv_slots[better]] = pick[better]
