"""Max-probability and expected-distance MDPs solved component by component.

The product of a transition system with an automaton is layered: the
automaton only moves forward, so its strongly connected components (SCCs) come
in a topological order (the last layer first).  Each *block* of consecutive
components (small ones merged, so that the Python work stays per block, not
per state) is solved once everything it can reach is solved, with the values
of its exits fixed:

Each large block's states are numbered by increasing key (the optimistic distance
to acceptance: the block's exits first), its matrix is slot-major CSR, and the
sweeps are compiled Gauss-Seidel passes in that order (:mod:`._kernels`): a
state sees its successors' values of the same sweep, so one sweep carries the
values along every path that makes progress (on the benchmark's grids about a
fifth of the Jacobi sweeps).

1. (distance) value iteration on the block only, from the optimistic
   distances (shortest paths, a lower bound), until no value changes by more
   than :data:`SWEEP_TOL` relative in a sweep (at most :data:`MAX_SWEEPS`);
2. strategy iteration on the block: the greedy strategy (made to leave the
   block with positive probability from every state, by the progress slots
   where it would not), evaluated exactly, then improved where strictly better;
3. each evaluation solves the block's chain ``M x = b``, ``M = I - P``, to
   rounding: (large blocks) by Gauss-Seidel sweeps of the chain from the last values when
   two probes of ten sweeps show them reaching rounding within
   :data:`EVAL_SWEEPS` (accepted only when the residual ``|b - M x|`` is at
   rounding level); else (and for the rest of the block's rounds) by a sparse
   LU factorisation (minimum degree on ``M + M^T``, no pivoting: a chain that
   leaves the block makes ``M`` a non-singular M-matrix), reused: a later
   strategy's chain, when at most a few states switched, is solved with the
   factorisation of an earlier one and the Sherman-Morrison-Woodbury formula
   for the rows that changed, accepted only when its residual is at rounding
   level, else the block is factorised anew.

Nothing approximate decides a result: the values of the last strategy solve
its linear system to rounding, and no slot improves on them (the same fixed
point as :mod:`.solve`'s whole-structure strategy iteration).

Examples
--------
>>> import numpy as np
>>> from quadlab.structure import Arrays, TransitionStructure
>>> # 0 --(1 m)--> {1: 0.5, 0: 0.5} --> 1 --(2 m)--> 2 (final): two blocks
>>> S = TransitionStructure.from_successors(
...     np.array([0, 1, 2, 2]), np.array([1.0, 2.0]), np.array([0, 2, 3]), np.array([1, 0, 2]),
...     np.array([0.5, 0.5, 1.0]), np.array([0]), np.array([1.0]), np.array([False, False, True]))
>>> A = Arrays.of(S)
>>> live = ~A.final
>>> [b.tolist() for b in topological_blocks(A, np.ones(2, bool), live, min_block=1)]
[[1], [0]]
>>> E = BlockEngine(A, "distance", np.ones(2, bool), live, np.array([0, 1, -1]), min_block=1)
>>> V, choice, rounds = E.solve(np.array([0.0, 0.0, 0.0]), np.array([0, 1, -1]), np.zeros(3))
>>> V.tolist(), choice.tolist()
([4.0, 2.0, 0.0], [0, 1, -1])
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadlab.structure import Arrays, ranges

__all__ = ["BlockEngine", "topological_blocks"]

#: blocks hold at least this many states (consecutive SCCs are merged up to it)
MIN_BLOCK = 4096
#: blocks of at least this many states are numbered in their sweep order and
#: their chains evaluated by Gauss-Seidel sweeps where these converge; smaller
#: ones keep the state order and the LU factorisation's rounding (4.0, not
#: 3.9999999999999964, on small hand-made models)
LARGE_BLOCK = 4096
#: value iteration (Gauss-Seidel sweeps) stops at this largest relative change
#: per sweep, or after at most this many sweeps
SWEEP_TOL = 1e-6
MAX_SWEEPS = 2000
#: an exact evaluation first tries this many Gauss-Seidel sweeps of the chain
#: (accepted only when its residual is at rounding level), then factorises
EVAL_SWEEPS = 200
#: a later strategy reuses the last factorisation (a low-rank update, k + 1
#: triangular solves; one costs about a fortieth of a factorisation on the grids)
#: when at most this many states switched since it was made
_UPDATE_ROWS = 12
#: a solution is accepted when ``|b - M x| <= _RESIDUAL * (1 + |x|)`` (max norms)
_RESIDUAL = 1e-13
#: a chain's Gauss-Seidel sweeps stop at this largest relative change (rounding)
_EVAL_TOL = 1e-15
#: sweeps of each of the two probes that measure a chain's rate of convergence
_PROBE = 10


def topological_blocks(A: Arrays, ok: np.ndarray, live: np.ndarray, min_block: int = MIN_BLOCK) -> list[np.ndarray]:
    """The ``live`` states in blocks of consecutive strongly connected components
    (of the graph of the ``ok`` slots' positive-probability successors), every
    block after all the blocks it can reach; each block sorted."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    states = np.flatnonzero(live)
    if not len(states):
        return []
    slots = np.flatnonzero(ok & live[A.slot_state])
    cnt = A.succ_ptr[slots + 1] - A.succ_ptr[slots]
    ent = ranges(A.succ_ptr[slots], cnt)
    src, dst = np.repeat(A.slot_state[slots], cnt), A.succ[ent]
    keep = (A.prob[ent] > 0) & live[dst] & (src != dst)
    src, dst = src[keep], dst[keep]
    G = sp.csr_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(A.n, A.n))
    _, lab = connected_components(G, directed=True, connection="strong")
    # scipy numbers the components as they complete, successors first; where a
    # version does not, one block is still correct (only slower)
    if not (lab[src] >= lab[dst]).all():
        return [states]
    order = states[np.argsort(lab[states], kind="stable")]
    lo = lab[order]
    starts = np.flatnonzero(np.r_[True, lo[1:] != lo[:-1]])
    group = starts // max(int(min_block), 1)
    cuts = starts[np.flatnonzero(np.r_[True, group[1:] != group[:-1]])]
    bounds = np.r_[cuts, len(order)]
    return [np.sort(order[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]


class _Block:
    """One block: its allowed slots, their successors inside (a slot-major
    sparse matrix) and the fixed contribution of those outside, and a reusable
    factorisation."""

    def __init__(self, A: Arrays, states: np.ndarray, ok: np.ndarray, kind: str, pos: np.ndarray):
        import scipy.sparse as sp

        self.kind, self.states = kind, states
        pos[states] = np.arange(len(states))
        all_slots = ranges(A.slot_ptr[states], A.slot_ptr[states + 1] - A.slot_ptr[states])
        sl = all_slots[ok[all_slots]]
        self.slots = sl
        owner = pos[A.slot_state[sl]]
        self.first = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
        if len(self.first) != len(states):
            raise ValueError("every state of a block needs an allowed slot")
        self.owner = owner
        self.end = np.r_[self.first[1:], len(sl)]
        ecnt = A.succ_ptr[sl + 1] - A.succ_ptr[sl]
        ent = ranges(A.succ_ptr[sl], ecnt)
        eslot = np.repeat(np.arange(len(sl)), ecnt)
        t, p = A.succ[ent], A.prob[ent]
        tl = pos[t]
        inside = (tl >= 0) & (p > 0)
        out = (tl < 0) & (p > 0)
        # one row per slot, in order (the kernels and minimum.reduceat read it so)
        self.P = sp.csr_matrix((p[inside], (eslot[inside], tl[inside])), shape=(len(sl), len(states)))
        self.out_slot, self.out_succ, self.out_prob = eslot[out], t[out], p[out]
        self.exit = np.bincount(self.out_slot, weights=self.out_prob, minlength=len(sl)) > 0
        self.weight = A.slot_weight[sl] if kind == "distance" else np.zeros(len(sl))
        # the states are swept in their given order (the engine's key), which is
        # also their numbering: the kernels then read the arrays front to back
        self.order = np.arange(len(states))
        self._sorted = np.argsort(sl, kind="stable")
        self.sweeping = True  # evaluations try Gauss-Seidel first (until it fails once)
        self.lu: Any = None  # scipy's SuperLU object of the last factorised chain
        self.lu_choice: Any = None  # and the strategy it belongs to
        pos[states] = -1

    def local(self, global_slots: np.ndarray) -> np.ndarray:
        """The block's index of each global slot (``len(slots)`` or a slot of
        another number where it has none)."""
        i = np.searchsorted(self.slots[self._sorted], global_slots)
        return np.where(i < len(self.slots), self._sorted[np.minimum(i, len(self.slots) - 1)], len(self.slots))

    def fix_exits(self, V: np.ndarray) -> None:
        """The constant part of each slot's value ``c``: its distance and its
        successors outside."""
        self.c = self.weight + np.bincount(self.out_slot, weights=self.out_prob * V[self.out_succ], minlength=len(self.slots))

    def chain(self, choice: np.ndarray):
        """The rows of the slots ``choice`` (one per state): the strategy's moves inside."""
        return self.P[choice]

    def _best_rows(self, R: np.ndarray) -> np.ndarray:
        op = np.minimum if self.kind == "distance" else np.maximum
        return op.reduceat(R, self.first)

    def _sweep(self, lo: np.ndarray, hi: np.ndarray, x: np.ndarray, minimise: bool, count: int, tol: float):
        """Gauss-Seidel sweeps over the rows ``lo[i]:hi[i]`` of each state, in place
        (:func:`._kernels.gauss_seidel`): ``(sweeps, last change)``."""
        from quadlab.objectives.stochastic._kernels import gauss_seidel

        P = self.P
        return gauss_seidel(self.order, lo, hi, P.indptr, P.indices, P.data, self.c, x, minimise, int(count), float(tol))

    def _chain_residual(self, choice: np.ndarray, x: np.ndarray) -> float:
        """``max |b - M x|`` of the chain of ``choice``."""
        from quadlab.objectives.stochastic._kernels import bellman_residual

        P = self.P
        return float(bellman_residual(choice, choice + 1, P.indptr, P.indices, P.data, self.c, x, True))

    def lower_bound(self, V: np.ndarray) -> np.ndarray:
        """(distance) Per state the shortest path to an exit plus the exit's value
        ``V`` (every successor could be chosen): below the optimal expected
        distance, and close to it by a block's exits, unlike a shortest path
        to acceptance (Dijkstra from the exits, :mod:`._kernels`)."""
        from quadlab.objectives.stochastic._kernels import dijkstra

        base = np.full(len(self.slots), np.inf)  # per slot its length plus its best exit
        np.minimum.at(base, self.out_slot, V[self.out_succ])
        base += self.weight
        C = self.P.tocsc()  # per state the slots that reach it inside
        return dijkstra(C.indptr, C.indices, self.owner, np.asarray(self.weight, dtype=float),
                        np.minimum.reduceat(base, self.first))

    def q(self, x: np.ndarray) -> np.ndarray:
        """Per slot its value given the block's values ``x``."""
        return self.c + self.P @ x

    def sweeps(self, x: np.ndarray, count: int, rtol: float | None = None) -> np.ndarray:
        """Value iteration from ``x``: up to ``count`` Gauss-Seidel sweeps (compiled,
        :mod:`._kernels`), until a sweep changes no value by more than ``rtol``
        (default :data:`SWEEP_TOL`) relative.  Returns the new values (``x`` is
        not changed)."""
        x = np.array(x, dtype=float)
        if count > 0 and len(x):
            self._sweep(self.first, self.end, x, self.kind == "distance", count, SWEEP_TOL if rtol is None else rtol)
        return x

    def greedy(self, x: np.ndarray, choice: np.ndarray | None):
        """Per state the first slot within rounding of the best; with ``choice``,
        only where that is strictly better than the current slot."""
        Q = self.q(x)
        b = self._best_rows(Q)
        sign = 1.0 if self.kind == "distance" else -1.0
        scale = 1 + np.abs(b)
        near = sign * (Q - b[self.owner]) <= 1e-12 * scale[self.owner]
        cand = np.flatnonzero(near)
        pick = cand[np.searchsorted(cand, self.first)]
        if choice is None:
            return pick, True
        better = sign * (Q[choice] - b) > 1e-11 * scale
        if not better.any():
            return choice, False
        return np.where(better, pick, choice), True

    def proper(self, choice: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """``choice`` with the progress slot ``fallback`` wherever the chain would
        not leave the block (so that its system is non-singular)."""
        while True:
            reach = self.leaves(choice)
            if reach.all():
                return choice
            fixed = np.where(reach, choice, fallback)
            if np.array_equal(fixed, choice):
                raise ValueError("the progress slots do not leave the block")
            choice = fixed

    def leaves(self, choice: np.ndarray) -> np.ndarray:
        """Per state whether the chain of ``choice`` can leave the block from it."""
        from quadlab.objectives.stochastic.evaluate import _backward

        C = self.chain(choice).tocoo()
        return _backward(len(choice), C.row, C.col, self.exit[choice])

    def evaluate(self, choice: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """The values of the strategy ``choice``: its chain's system ``(I - P) x = c``
        solved to rounding, by Gauss-Seidel sweeps from ``x0`` where they get its
        residual to rounding level within :data:`EVAL_SWEEPS`, else by a sparse LU
        factorisation (or the last one and a low-rank update)."""
        import scipy.sparse as sp
        from scipy.sparse.linalg import splu

        if EVAL_SWEEPS > 0 and len(choice) >= max(LARGE_BLOCK, 1) and self.sweeping:
            x = self._chain_sweeps(choice, x0)
            if x is not None:
                return x
            self.sweeping = False  # this block's chains converge slowly: factorise from now on
        M = (sp.identity(len(choice), format="csr") - self.chain(choice)).tocsr()
        b = self.c[choice]
        if self.lu is not None:
            rows = np.flatnonzero(choice != self.lu_choice)
            if len(rows) <= _UPDATE_ROWS:
                x = self._update(M, b, choice, rows)
                if x is not None:
                    return x
        # on large blocks small supernodes (relax, panel_size 1): about a quarter
        # faster on the grids' chains; small blocks keep SuperLU's defaults (and
        # their rounding: a sure strategy's probability stays exactly 1 there)
        small = {"relax": 1, "panel_size": 1} if len(choice) >= MIN_BLOCK else {}
        self.lu = splu(M.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True}, **small)
        self.lu_choice = choice.copy()
        return self.lu.solve(b)

    def _chain_sweeps(self, choice: np.ndarray, x0: np.ndarray) -> np.ndarray | None:
        """Gauss-Seidel on the chain of ``choice`` until a sweep changes nothing
        beyond rounding; the values if ``|b - M x| <= _RESIDUAL (1 + |x|)``, else
        None.  Gives up early (None) when the change per sweep, extrapolated
        from two probes, would not reach rounding within :data:`EVAL_SWEEPS`."""
        x = np.array(x0, dtype=float)
        x[~np.isfinite(x)] = 0.0
        end = choice + 1
        done, d1 = self._sweep(choice, end, x, True, _PROBE, _EVAL_TOL)
        if d1 > _EVAL_TOL:
            more, d2 = self._sweep(choice, end, x, True, _PROBE, _EVAL_TOL)
            done += more
            if d2 > _EVAL_TOL:
                rate = (d2 / d1) ** (1.0 / _PROBE) if d1 > 0 else 1.0
                need = np.log(_EVAL_TOL / d2) / np.log(rate) if 0 < rate < 1 else np.inf
                if done + 1.5 * need > EVAL_SWEEPS:
                    return None
                self._sweep(choice, end, x, True, EVAL_SWEEPS - done, _EVAL_TOL)
        res = self._chain_residual(choice, x)
        return x if np.isfinite(res) and res <= _RESIDUAL * (1 + np.abs(x).max()) else None

    def _update(self, M, b: np.ndarray, choice: np.ndarray, rows: np.ndarray) -> np.ndarray | None:
        """``M x = b`` by the last factorisation (of ``M0``) and the
        Sherman-Morrison-Woodbury formula for the ``k`` rows that changed since:
        ``M = M0 + E W`` with ``E`` those unit columns and ``W`` the rows'
        difference, so ``M^-1 b = y - Z (I + W Z)^-1 W y`` with ``y = M0^-1 b``
        and ``Z = M0^-1 E`` (k + 1 triangular solves); one refinement step, then
        accepted only if the residual is at rounding level."""
        lu, k = self.lu, len(rows)
        W = self.chain(self.lu_choice[rows]) - self.chain(choice[rows])  # (I - P) - (I - P0) on those rows
        if k:
            E = np.zeros((len(b), k))
            E[rows, np.arange(k)] = 1.0
            Z = lu.solve(E)
            small = np.eye(k) + W @ Z
            try:
                inv_small = np.linalg.inv(small)
            except np.linalg.LinAlgError:  # the new chain is singular or nearly: factorise anew
                return None

        def apply(r: np.ndarray) -> np.ndarray:
            y = lu.solve(r)
            return y - Z @ (inv_small @ (W @ y)) if k else y

        x = apply(b)
        x = x + apply(b - M @ x)
        res = np.abs(b - M @ x).max() if len(b) else 0.0
        return x if np.isfinite(res) and res <= _RESIDUAL * (1 + np.abs(x).max()) else None


class BlockEngine:
    """The blocks of an MDP objective, solved in topological order.

    Parameters
    ----------
    A : the structure's arrays (no adversarial slots).
    kind : ``"distance"`` (minimise) or ``"probability"`` (maximise).
    ok : per slot whether it may be chosen.
    live : per state whether its value is unknown (the other states' values are
        given to :meth:`solve`).
    fallback : per state a progress slot (an ``ok`` slot along which the target
        is reached with positive probability).
    """

    def __init__(self, A: Arrays, kind: str, ok: np.ndarray, live: np.ndarray, fallback: np.ndarray,
                 min_block: int = MIN_BLOCK, key: np.ndarray | None = None):
        self.A, self.kind, self.ok = A, kind, ok
        self.fallback = fallback
        self.blocks = topological_blocks(A, ok, live, min_block)
        if key is not None:  # each large block's states by increasing key: its sweep order
            self.blocks = [b[np.argsort(key[b], kind="stable")] if len(b) >= LARGE_BLOCK else b for b in self.blocks]
        self._pos = np.full(A.n, -1, dtype=np.int64)
        self._made: dict[int, _Block] = {}

    def _block(self, i: int) -> _Block:
        if i not in self._made:
            self._made[i] = _Block(self.A, self.blocks[i], self.ok, self.kind, self._pos)
        return self._made[i]

    def _local(self, blk: _Block, global_slots: np.ndarray) -> np.ndarray:
        return blk.local(global_slots)

    def solve(self, V: np.ndarray, start: np.ndarray, h: np.ndarray | None):
        """Optimal values and slots. ``V``: the values of the states that are not
        live (updated in place with the others); ``start``: per state a first
        slot (used where it is ``ok``); ``h``: optimistic distances to start
        value iteration from (distance), or None (no value iteration: strategy
        iteration from ``start``).

        Returns ``(V, choice, rounds)``, rounds the most any block needed."""
        choice = np.full(self.A.n, -1, dtype=np.int64)
        most = 0
        for i, states in enumerate(self.blocks):
            blk = self._block(i)
            blk.fix_exits(V)
            fb = self._local(blk, self.fallback[states])
            if h is not None:
                lb = blk.lower_bound(V) if self.kind == "distance" else h[states]
                x = blk.sweeps(np.fmax(h[blk.states], np.where(np.isfinite(lb), lb, -np.inf)), MAX_SWEEPS)
                ch, _ = blk.greedy(x, None)
            else:
                st = start[states]
                loc = self._local(blk, np.maximum(st, 0))
                valid = (st >= 0) & (loc < len(blk.slots))
                valid[valid] = blk.slots[loc[valid]] == st[valid]
                ch = np.where(valid, loc, fb)
                x = np.zeros(len(states))
            ch, x, rounds = self._iterate(blk, ch, x, fb)
            most = max(most, rounds)
            V[states] = x
            choice[states] = blk.slots[ch]
            self._made.pop(i, None)  # its matrix and factorisation are not needed again
        return V, choice, most

    @staticmethod
    def _iterate(blk: _Block, ch: np.ndarray, x: np.ndarray, fb: np.ndarray):
        """Strategy iteration on one block from ``ch``: ``(slots, values, rounds)``."""
        rounds = 0
        while True:
            rounds += 1
            ch = blk.proper(ch, fb)
            x = blk.evaluate(ch, x)
            improved, changed = blk.greedy(x, ch)
            if not changed:
                return ch, x, rounds
            ch = improved
