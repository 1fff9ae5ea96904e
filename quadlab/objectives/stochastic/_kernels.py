"""Compiled kernels of the block engine (:mod:`.components`), with numba.

Imported lazily by the engine (``import quadlab`` does not load numba).  A
block's matrix is slot-major CSR (one row per allowed slot, the state's slots
consecutive); ``lo[i]:hi[i]`` are state ``i``'s rows and ``c`` each row's
constant part (its distance and its successors outside the block).  One pass
visits each state once, in ``order``, and updates its value in place
(Gauss-Seidel): a state visited after its successors sees their new values, so
in the order of increasing distance to the block's exits one sweep carries the
values across the whole block instead of one move.

Each is made with :func:`quadlab._compiled.compiled` (``cache=True`` where numba has a writable
cache directory): compiled on the first call in a fresh checkout, loaded on later processes' first calls.
"""

from __future__ import annotations

import numpy as np

from quadlab._compiled import compiled

__all__ = ["gauss_seidel", "bellman_residual", "attractor_search", "dijkstra"]


@compiled(nogil=True, inline="always")
def _best(i, lo, hi, indptr, indices, data, c, x, minimise):  # pragma: no cover - compiled
    best = np.inf if minimise else -np.inf
    for s in range(lo[i], hi[i]):
        v = c[s]
        for e in range(indptr[s], indptr[s + 1]):
            v += data[e] * x[indices[e]]
        best = min(best, v) if minimise else max(best, v)  # (no branch on the data)
    return best


@compiled(nogil=True)
def gauss_seidel(order, lo, hi, indptr, indices, data, c, x, minimise, count, tol):  # pragma: no cover - compiled
    """Up to ``count`` in-place sweeps ``x[i] = opt_s c[s] + sum_e data[e] x[indices[e]]``
    (``opt`` min or max over the rows ``lo[i]:hi[i]``) over the states in
    ``order``; stops after a sweep whose largest change ``|new - old| / (1 + |new|)``
    is at most ``tol``.  Returns ``(sweeps, that change)``."""
    delta = np.inf
    for k in range(count):
        delta = 0.0
        for i in order:
            new = _best(i, lo, hi, indptr, indices, data, c, x, minimise)
            d = abs(new - x[i]) / (1.0 + abs(new))
            if d > delta:
                delta = d
            x[i] = new
        if delta <= tol:
            return k + 1, delta
    return count, delta


@compiled(nogil=True)
def bellman_residual(lo, hi, indptr, indices, data, c, x, minimise):  # pragma: no cover - compiled
    """``max_i |opt_s (c[s] + sum_e data[e] x[indices[e]]) - x[i]|`` (no update):
    with one row per state, the residual ``|b - M x|`` of the chain's system."""
    out = 0.0
    for i in range(len(lo)):
        d = abs(_best(i, lo, hi, indptr, indices, data, c, x, minimise) - x[i])
        if d > out:
            out = d
    return out


@compiled(nogil=True)
def attractor_search(slot_ptr, succ_ptr, succ, rev_ptr, rev_entry, entry_slot, slot_state, allowed, target):  # pragma: no cover - compiled
    """An MDP's positive attractor of ``target`` by one breadth-first search on
    the reverse index (a state joins once one successor entry of an ``allowed``
    slot is in): per state its rank (moves to the target; 0 on it, -1 outside)
    and its first slot with a successor one rank closer (-1 on the target and
    outside)."""
    n = len(target)
    rank = np.full(n, -1, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    tail = 0
    for q in range(n):
        if target[q]:
            rank[q] = 0
            queue[tail] = q
            tail += 1
    head = 0
    while head < tail:
        t = queue[head]
        head += 1
        for k in range(rev_ptr[t], rev_ptr[t + 1]):
            s = entry_slot[rev_entry[k]]
            if allowed[s]:
                q = slot_state[s]
                if rank[q] < 0:
                    rank[q] = rank[t] + 1
                    queue[tail] = q
                    tail += 1
    slot = np.full(n, -1, dtype=np.int64)
    for q in range(n):
        if rank[q] > 0:
            for s in range(slot_ptr[q], slot_ptr[q + 1]):
                if allowed[s]:
                    for e in range(succ_ptr[s], succ_ptr[s + 1]):
                        t = succ[e]
                        if rank[t] >= 0 and rank[t] == rank[q] - 1:
                            slot[q] = s
                            break
                    if slot[q] >= 0:
                        break
    return rank, slot


@compiled(nogil=True)
def dijkstra(ptr, rows, owner, length, dist0):  # pragma: no cover - compiled
    """Shortest distances backwards from given labels: ``d[i] = min(dist0[i],
    min over rows s of i reaching j of length[s] + d[j])``, where ``ptr``/``rows``
    list per state ``j`` the rows (slots) that reach it and ``owner[s]`` is a
    row's state; lengths ``>= 0``; inf where no label is reachable."""
    n = len(dist0)
    dist = dist0.copy()
    heap_d = np.empty(n + 16)  # (grown when full: it holds at most one entry per improvement)
    heap_q = np.empty(n + 16, dtype=np.int64)
    size = 0
    for i in range(n):
        if dist[i] < np.inf:
            heap_d[size], heap_q[size] = dist[i], i
            _sift_up(heap_d, heap_q, size)
            size += 1
    done = np.zeros(n, dtype=np.bool_)
    while size:
        d, j = heap_d[0], heap_q[0]
        size -= 1
        _sift_down(heap_d, heap_q, size)
        if done[j]:
            continue
        done[j] = True
        for k in range(ptr[j], ptr[j + 1]):
            s = rows[k]
            i = owner[s]
            nd = length[s] + d
            if nd < dist[i]:
                dist[i] = nd
                if size == len(heap_d):
                    heap_d, heap_q = _grown(heap_d), _grown(heap_q)
                heap_d[size], heap_q[size] = nd, i
                _sift_up(heap_d, heap_q, size)
                size += 1
    return dist


@compiled(nogil=True)
def _grown(a):  # pragma: no cover - compiled
    out = np.empty(2 * len(a), dtype=a.dtype)
    out[: len(a)] = a
    return out


@compiled(nogil=True, inline="always")
def _sift_up(hd, hq, i):  # pragma: no cover - compiled
    d, q = hd[i], hq[i]
    while i > 0:
        p = (i - 1) >> 1
        if hd[p] <= d:
            break
        hd[i], hq[i] = hd[p], hq[p]
        i = p
    hd[i], hq[i] = d, q


@compiled(nogil=True, inline="always")
def _sift_down(hd, hq, size):  # pragma: no cover - compiled
    """The heap's last element (at ``size``) moved to the root, sifted down."""
    if size == 0:
        return
    d, q = hd[size], hq[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and hd[c + 1] < hd[c]:
            c += 1
        if hd[c] >= d:
            break
        hd[i], hq[i] = hd[c], hq[c]
        i = c
    hd[i], hq[i] = d, q

