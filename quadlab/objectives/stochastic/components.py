"""Max-probability and expected-distance MDPs solved component by component.

The product of a transition system with an automaton is layered: the
automaton only moves forward, so its strongly connected components (SCCs) come
in a topological order (the last layer first).  Each *block* of consecutive
components (small ones merged, so that the Python work stays per block, not
per state) is solved once everything it can reach is solved, with the values
of its exits fixed:

1. (distance) Jacobi value iteration on the block only, from the optimistic
   distances (shortest paths, a lower bound), for about 1.5 times as many
   sweeps as the block is wide in moves; a sweep is one sparse product and one
   minimum over the block's matrix kept rank-major (the j-th slots of all
   states together), so no gathers;
2. strategy iteration on the block: the greedy strategy (made to leave the
   block with positive probability from every state, by the progress slots
   where it would not), evaluated exactly, then improved where strictly better;
3. each evaluation is a sparse LU factorisation of the block's chain
   ``M = I - P`` (minimum degree on ``M + M^T``, no pivoting: a chain that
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

try:  # scipy's compiled CSR product y += A x (private; the public product otherwise)
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - another scipy layout
    _csr_matvec = None

__all__ = ["BlockEngine", "topological_blocks"]

#: blocks hold at least this many states (consecutive SCCs are merged up to it)
MIN_BLOCK = 4096
#: blocks whose states have at most this many slots keep their matrix rank-major
RANK_MAJOR_SLOTS = 8
#: value-iteration sweeps per move of a block's width (distance), and their cap
SWEEPS_PER_MOVE = 1.5
MAX_SWEEPS = 2000
#: sweeps after each exact evaluation of the first rounds, before the greedy
#: improvement (more made the grids' max-probability rounds flip more states)
ROUND_SWEEPS = 50
_LOOKAHEAD_ROUNDS = 3
#: a later strategy reuses the last factorisation (a low-rank update, k + 1
#: triangular solves; one costs about a fortieth of a factorisation on the grids)
#: when at most this many states switched since it was made
_UPDATE_ROWS = 12
#: a solution is accepted when ``|b - M x| <= _RESIDUAL * (1 + |x|)`` (max norms)
_RESIDUAL = 1e-13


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
    """One block: its allowed slots, their successors inside (a sparse matrix)
    and the fixed contribution of those outside, and a reusable factorisation."""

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
        count = np.diff(np.r_[self.first, len(sl)])
        n, most = len(states), int(count.max())
        # the matrix's rows: rank-major (row j n + i: state i's j-th slot, an empty
        # pad row where it has fewer) when states have few slots, so that a sweep
        # is one product and one minimum over a (ranks, states) view; else one
        # row per slot, in order, and minimum.reduceat
        self.ranks = most if most <= RANK_MAJOR_SLOTS else 0
        self.row = (np.arange(len(sl)) - self.first[owner]) * n + owner if self.ranks else np.arange(len(sl))
        self._pad = np.inf if kind == "distance" else -np.inf
        ecnt = A.succ_ptr[sl + 1] - A.succ_ptr[sl]
        ent = ranges(A.succ_ptr[sl], ecnt)
        eslot = np.repeat(np.arange(len(sl)), ecnt)
        t, p = A.succ[ent], A.prob[ent]
        tl = pos[t]
        inside = (tl >= 0) & (p > 0)
        out = (tl < 0) & (p > 0)
        shape = (self.ranks * n if self.ranks else len(sl), n)
        self.P = sp.csr_matrix((p[inside], (self.row[eslot[inside]], tl[inside])), shape=shape)
        self.out_slot, self.out_succ, self.out_prob = eslot[out], t[out], p[out]
        self.exit = np.bincount(self.out_slot, weights=self.out_prob, minlength=len(sl)) > 0
        self.weight = A.slot_weight[sl] if kind == "distance" else np.zeros(len(sl))
        self.lu: Any = None  # scipy's SuperLU object of the last factorised chain
        self.lu_choice: Any = None  # and the strategy it belongs to
        pos[states] = -1

    def fix_exits(self, V: np.ndarray) -> None:
        """The constant part of each slot's value: its distance and its successors
        outside (``c`` per slot, ``cr`` per row of the matrix, pads at the worst)."""
        self.c = self.weight + np.bincount(self.out_slot, weights=self.out_prob * V[self.out_succ], minlength=len(self.slots))
        self.cr = np.full(self.P.shape[0], self._pad)
        self.cr[self.row] = self.c

    def chain(self, choice: np.ndarray):
        """The rows of the slots ``choice`` (one per state): the strategy's moves inside."""
        return self.P[self.row[choice]]

    def _best_rows(self, R: np.ndarray) -> np.ndarray:
        op = np.minimum if self.kind == "distance" else np.maximum
        if self.ranks:
            return op.reduce(R.reshape(self.ranks, len(self.states)), axis=0)
        return op.reduceat(R, self.first)

    def _rows_plus(self, x: np.ndarray, buf: np.ndarray) -> np.ndarray:
        """``cr + P x`` into ``buf``: scipy's compiled product accumulates into
        it directly (no zeroed temporary, no second pass), where it exists."""
        np.copyto(buf, self.cr)
        P = self.P
        if _csr_matvec is not None and P.dtype == np.float64 and x.dtype == np.float64:
            _csr_matvec(P.shape[0], P.shape[1], P.indptr, P.indices, P.data, x, buf)
            return buf
        return np.add(buf, P @ x, out=buf)

    def q(self, x: np.ndarray) -> np.ndarray:
        """Per slot its value given the block's values ``x``."""
        return (self.cr + self.P @ x)[self.row] if self.ranks else self.c + self.P @ x

    def sweeps(self, x: np.ndarray, count: int, rtol: float = 1e-9) -> np.ndarray:
        buf = np.empty(self.P.shape[0])
        for k in range(1, count + 1):
            new = self._best_rows(self._rows_plus(x, buf))
            if k % 10 == 0 and np.all(np.abs(new - x) <= rtol * (1 + np.abs(new))):
                return new
            x = new
        return x

    def greedy(self, x: np.ndarray, choice: np.ndarray | None):
        """Per state the first slot within rounding of the best; with ``choice``,
        only where that is strictly better than the current slot."""
        R = self.cr + self.P @ x
        b = self._best_rows(R)
        Q = R[self.row] if self.ranks else R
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
        import scipy.sparse as sp
        from scipy.sparse.linalg import splu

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
                 min_block: int = MIN_BLOCK):
        self.A, self.kind, self.ok = A, kind, ok
        self.fallback = fallback
        self.blocks = topological_blocks(A, ok, live, min_block)
        self._pos = np.full(A.n, -1, dtype=np.int64)
        self._made: dict[int, _Block] = {}

    def _block(self, i: int) -> _Block:
        if i not in self._made:
            self._made[i] = _Block(self.A, self.blocks[i], self.ok, self.kind, self._pos)
        return self._made[i]

    def _local(self, blk: _Block, global_slots: np.ndarray) -> np.ndarray:
        return np.searchsorted(blk.slots, global_slots)

    def solve(self, V: np.ndarray, start: np.ndarray, h: np.ndarray | None):
        """Optimal values and slots. ``V``: the values of the states that are not
        live (updated in place with the others); ``start``: per state a first
        slot (used where it is ``ok``); ``h``: optimistic distances to start
        value iteration from (distance), or None (no sweeps).

        Returns ``(V, choice, rounds)``, rounds the most any block needed."""
        choice = np.full(self.A.n, -1, dtype=np.int64)
        most = 0
        w_ok = self.A.slot_weight[self.ok]
        w_min = float(w_ok[w_ok > 0].min()) if (w_ok > 0).any() else 1.0  # (weight 0: a team's intermediate node)
        for i, states in enumerate(self.blocks):
            blk = self._block(i)
            blk.fix_exits(V)
            fb = self._local(blk, self.fallback[states])
            if h is not None:
                x = h[states].astype(float)
                width = (x.max() - x.min()) / max(w_min, 1e-300) if len(x) else 0.0
                x = blk.sweeps(x, int(min(SWEEPS_PER_MOVE * width + 20, MAX_SWEEPS)))
                ch, _ = blk.greedy(x, None)
            else:
                st = start[states]
                loc = self._local(blk, np.maximum(st, 0))
                valid = (st >= 0) & (loc < len(blk.slots))
                valid[valid] = blk.slots[loc[valid]] == st[valid]
                ch = np.where(valid, loc, fb)
                x = np.zeros(len(states))
            rounds = 0
            while True:
                rounds += 1
                ch = blk.proper(ch, fb)
                x = blk.evaluate(ch, x)
                improved, changed = blk.greedy(x, ch)
                if not changed:
                    break
                ch = improved
                if rounds <= _LOOKAHEAD_ROUNDS:
                    # look further than one step: sweeps from the exact values
                    # (monotone towards the optimum), then their greedy strategy;
                    # only in the first rounds (it need not improve, so strategy
                    # iteration alone has the last word and terminates)
                    ahead, moved = blk.greedy(blk.sweeps(x, ROUND_SWEEPS, rtol=0.0), ch)
                    ch = ahead if moved else improved
            most = max(most, rounds)
            V[states] = x
            choice[states] = blk.slots[ch]
        return V, choice, most
