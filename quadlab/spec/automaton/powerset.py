"""The symbolic successor function for the powerset alphabet.

With all ``2^|props|`` letters, progressing a state once per letter repeats
the same work many times.  Instead, the successor of a state as a function of
the letter is built once as a multi-terminal BDD (MTBDD) over the letter's
propositions, and the table row is filled block by block while descending it.

Internal nodes test proposition ``var`` (index into props, smallest at the
root); leaves hold successor DNFs.  Node 0 is the ``false`` leaf, node 1 the
``true`` leaf.
"""
from __future__ import annotations

import numpy as np

from quadlab.spec.automaton.obligations import EVENTUALLY, FALSE, LIT, NEXT, TRUE, Dnf, Obligations, OperandsFirst

__all__ = ["PowersetSuccessors"]

_LEAF_VAR = 1 << 30           # variable index of MTBDD leaves (below every proposition)


class PowersetSuccessors:
    """MTBDDs of ``letter -> progress(d, letter)`` over the obligations ``ob``.

    Examples
    --------
    >>> from quadlab.spec import scltl
    >>> ob = Obligations(["a", "b"])
    >>> d = ob.convert(scltl.check_co_safe("F (a & b)"))
    >>> row = np.empty(4, dtype=np.int64)
    >>> PowersetSuccessors(ob).fill_row(d, row, lambda s: 1 if s == TRUE else 0)
    >>> row.tolist()                       # letters {}, {a}, {b}, {a, b}
    [0, 0, 0, 1]
    """

    def __init__(self, ob: Obligations, reduce=None):
        self.ob = ob
        self.reduce = reduce            # optional: shrink a large leaf (same language)
        self.var: list[int] = []
        self.lo: list[int] = []
        self.hi: list[int] = []
        self.leaf_dnf: list[Dnf | None] = []
        self._unique: dict[tuple, int] = {}
        self._and: dict[tuple[int, int], int] = {}
        self._or: dict[tuple[int, int], int] = {}
        self._obligation: dict[int, int] = {}
        self._dnf: dict[Dnf, int] = {}
        self._guard = OperandsFirst(ob)
        self.leaf(FALSE)
        self.leaf(TRUE)

    def leaf(self, d: Dnf) -> int:
        key = ("leaf", d)
        n = self._unique.get(key)
        if n is None:
            n = self._unique[key] = len(self.var)
            self.var.append(_LEAF_VAR)
            self.lo.append(-1)
            self.hi.append(-1)
            self.leaf_dnf.append(d)
        return n

    def node(self, var: int, lo: int, hi: int) -> int:
        if lo == hi:
            return lo
        key = (var, lo, hi)
        n = self._unique.get(key)
        if n is None:
            n = self._unique[key] = len(self.var)
            self.var.append(var)
            self.lo.append(lo)
            self.hi.append(hi)
            self.leaf_dnf.append(None)
        return n

    def _apply(self, x: int, y: int, conj: bool) -> int:
        """Conjunction or disjunction of two MTBDDs (recursion depth: the number of props)."""
        absorbing, neutral = (0, 1) if conj else (1, 0)
        if x == absorbing or y == absorbing:
            return absorbing
        if x == neutral or x == y:
            return y
        if y == neutral:
            return x
        if x > y:
            x, y = y, x
        memo = self._and if conj else self._or
        r = memo.get((x, y))
        if r is None:
            vx, vy = self.var[x], self.var[y]
            if vx == _LEAF_VAR and vy == _LEAF_VAR:
                op = self.ob.and_ if conj else self.ob.or_
                dx, dy = self.leaf_dnf[x], self.leaf_dnf[y]
                assert dx is not None and dy is not None  # (leaves carry their DNF)
                d = op(dx, dy)
                r = self.leaf(d if self.reduce is None else self.reduce(d))
            else:
                v = min(vx, vy)
                x0, x1 = (self.lo[x], self.hi[x]) if vx == v else (x, x)
                y0, y1 = (self.lo[y], self.hi[y]) if vy == v else (y, y)
                r = self.node(v, self._apply(x0, y0, conj), self._apply(x1, y1, conj))
            memo[(x, y)] = r
        return r

    def successor_bdd(self, d: Dnf) -> int:
        """The MTBDD node of ``letter -> progress(d, letter)``."""
        r = self._dnf.get(d)
        if r is None:
            r = 0
            for cube in d:
                c = 1
                for a in self.ob.ordered(cube):
                    c = self._apply(c, self._obligation_bdd(a), True)
                    if c == 0:
                        break
                r = self._apply(r, c, False)
                if r == 1:
                    break
            self._dnf[d] = r
        return r

    def _obligation_bdd(self, a: int) -> int:
        r = self._obligation.get(a)
        if r is None:
            ob = self.ob
            kind, data = ob.kind[a], ob.data[a]
            with self._guard.computing(a, self._obligation_bdd):
                if kind == LIT:
                    bit, positive = data
                    var = bit.bit_length() - 1
                    r = self.node(var, 0, 1) if positive else self.node(var, 1, 0)
                elif kind == NEXT:
                    r = self.leaf(data)
                elif kind == EVENTUALLY:
                    r = self._apply(self.successor_bdd(data), self.leaf(ob.unit[a]), False)
                else:
                    left, right = data
                    r = self._apply(self.successor_bdd(right),
                                    self._apply(self.successor_bdd(left), self.leaf(ob.unit[a]),
                                                True),
                                    False)
            self._obligation[a] = r
        return r

    def fill_row(self, d: Dnf, row: np.ndarray, target) -> None:
        """Write ``target(successor of d)`` for every powerset letter into ``row``.

        Letter ``j`` contains ``props[i]`` iff bit ``i`` of ``j`` is set.  The
        row, viewed as an array of shape ``(2,) * n_props`` (axis 0 is the
        highest bit), is filled block by block while descending the MTBDD
        (with an explicit stack; its depth is at most the number of props).
        """
        n_props = len(self.ob.bit)
        stack = [(self.successor_bdd(d), row.reshape((2,) * n_props),
                  list(range(n_props - 1, -1, -1)))]
        while stack:
            n, view, axes = stack.pop()
            var = self.var[n]
            if var == _LEAF_VAR:
                view[...] = target(self.leaf_dnf[n])
                continue
            a = axes.index(var)
            rest = axes[:a] + axes[a + 1:]
            head = (slice(None),) * a
            # low branch first, as in a depth-first descent
            stack.append((self.hi[n], view[head + (1, ...)], rest))
            stack.append((self.lo[n], view[head + (0, ...)], rest))
