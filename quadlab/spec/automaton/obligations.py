"""Interned obligations and the Boolean algebra of canonical DNFs.

The states of the progression automaton are formulas kept in a canonical
form: a *DNF* is a frozenset of *cubes*, a cube a frozenset of obligation ids.
An obligation is a literal ``p`` / ``!p`` or one of the temporal formulas
``X d``, ``F d`` and ``d1 U d2`` whose operands ``d`` are themselves DNFs.
:class:`Obligations` interns them (one integer id each) and does the Boolean
algebra with ``true``/``false`` absorption, idempotence, subsumption
(``x | x & y = x``) and ``p & !p = false``: the canonical form of a monotone
Boolean function (``p`` and ``!p`` counting as separate variables), so the
reachable state set is finite.

An obligation's operands are interned before it, so they have smaller ids:
code that needs the operands of ``a`` first can visit :meth:`Obligations.below`
in increasing order instead of recursing on the formula's depth.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import contextmanager

from quadlab.spec import scltl
from quadlab.spec.scltl import Formula

__all__ = ["Dnf", "TRUE", "FALSE", "LIT", "NEXT", "EVENTUALLY", "UNTIL", "absorb", "Obligations",
           "OperandsFirst", "DEEP"]

#: Nesting depth after which a memoised recursion switches to operands-first order.
DEEP = 50

Dnf = frozenset
TRUE: Dnf = frozenset({frozenset()})
FALSE: Dnf = frozenset()
LIT, NEXT, EVENTUALLY, UNTIL = "lit", "X", "F", "U"


def absorb(cubes) -> Dnf:
    """Drop duplicate cubes and cubes that contain a smaller one (``x | x&y = x``).

    Examples
    --------
    >>> sorted(map(sorted, absorb([frozenset({1}), frozenset({1, 2}), frozenset({3})])))
    [[1], [3]]
    """
    if len(cubes) <= 1:
        return frozenset(cubes)
    unique = set(cubes)
    if len(unique) == 1 or len({len(c) for c in unique}) == 1:
        return frozenset(unique)                # equal sizes: no proper containment
    kept: list[frozenset] = []
    for c in sorted(unique, key=len):
        n = len(c)
        for k in kept:
            if len(k) >= n:
                kept.append(c)
                break
            if k <= c:
                break
        else:
            kept.append(c)
    return frozenset(kept)


class Obligations:
    """The obligations of one construction, and DNFs over them.

    ``kind[a]`` is ``LIT``, ``NEXT``, ``EVENTUALLY`` or ``UNTIL``;
    ``data[a]`` is ``(bit, positive)`` for a literal, the operand DNF for
    ``X``/``F`` and ``(left, right)`` for ``U``; ``support[a]`` is the bitmask
    of the propositions that progressing the obligation reads (``X`` reads
    none); ``unit[a]`` is the DNF ``{{a}}``.

    Examples
    --------
    >>> ob = Obligations(["a", "b"])
    >>> d = ob.convert(scltl.check_co_safe("F a & !b"))
    >>> len(d), [ob.kind[x] for x in sorted(next(iter(d)))]
    (1, ['F', 'lit'])
    """

    def __init__(self, props: Sequence[str]):
        self.bit = {p: 1 << i for i, p in enumerate(props)}
        self.ids: dict[tuple, int] = {}
        self.kind: list[str] = []
        self.data: list = []
        self.support: list[int] = []
        self.unit: list[Dnf] = []
        self.complement: dict[int, int] = {}
        self._and: dict[tuple[Dnf, Dnf], Dnf] = {}
        self._dnf_support: dict[Dnf, int] = {}
        self._order: dict[frozenset, tuple[int, ...]] = {}

    # -- interning ---------------------------------------------------------------
    def obligation(self, key: tuple, kind: str, data, support: int) -> Dnf:
        aid = self.ids.get(key)
        if aid is None:
            aid = len(self.kind)
            self.ids[key] = aid
            self.kind.append(kind)
            self.data.append(data)
            self.support.append(support)
            self.unit.append(frozenset({frozenset({aid})}))
            if kind == LIT:
                other = self.ids.get((LIT, key[1], not key[2]))
                if other is not None:
                    self.complement[aid] = other
                    self.complement[other] = aid
        return self.unit[aid]

    def literal(self, name: str, positive: bool) -> Dnf:
        bit = self.bit.get(name)
        if bit is None:                       # not a proposition: always false
            return FALSE if positive else TRUE
        return self.obligation((LIT, name, positive), LIT, (bit, positive), bit)

    def convert(self, f: Formula) -> Dnf:
        """Canonical DNF of a co-safe NNF formula (iterative, operands first)."""
        done: list[Dnf] = []
        stack: list[tuple[Formula, bool]] = [(f, False)]
        while stack:
            node, ready = stack.pop()
            op = node.op
            if not ready and node.args and op != scltl.NOT:
                stack.append((node, True))
                stack.extend((a, False) for a in reversed(node.args))
                continue
            if op == scltl.TRUE:
                done.append(TRUE)
            elif op == scltl.FALSE:
                done.append(FALSE)
            elif op == scltl.ATOM:
                done.append(self.literal(str(node.name), True))
            elif op == scltl.NOT:
                done.append(self.literal(str(node.args[0].name), False))
            elif op in (scltl.AND, scltl.OR, scltl.UNTIL):
                b = done.pop()
                a = done.pop()
                if op == scltl.AND:
                    done.append(self.and_(a, b))
                elif op == scltl.OR:
                    done.append(self.or_(a, b))
                else:
                    support = self.dnf_support(a) | self.dnf_support(b)
                    done.append(b and self.obligation((UNTIL, a, b), UNTIL, (a, b), support))
            elif op == scltl.NEXT:
                d = done.pop()
                done.append(d and self.obligation((NEXT, d), NEXT, d, 0))
            elif op == scltl.EVENTUALLY:
                d = done.pop()
                done.append(d and self.obligation((EVENTUALLY, d), EVENTUALLY, d,
                                                  self.dnf_support(d)))
            else:
                raise ValueError(f"operator {op!r} is not allowed in a co-safe NNF formula")
        return done[0]

    def operands(self, a: int):
        """The obligations appearing in the operands of ``a``."""
        kind, data = self.kind[a], self.data[a]
        if kind == LIT:
            return ()
        dnfs = data if kind == UNTIL else (data,)
        return {b for d in dnfs for cube in d for b in cube}

    def below(self, a: int) -> list[int]:
        """Every obligation that ``a`` contains (not ``a``), in increasing id order.

        Each one's operands come before it, so computing a memoised function
        over this list visits operands first and never recurses deeply.
        """
        seen: set[int] = set()
        stack = [a]
        while stack:
            for b in self.operands(stack.pop()):
                if b not in seen:
                    seen.add(b)
                    stack.append(b)
        return sorted(seen)

    # -- Boolean operations ----------------------------------------------------------
    def consistent(self, cube) -> bool:
        comp = self.complement
        return not comp or not any(comp.get(x) in cube for x in cube)

    def or_(self, d1: Dnf, d2: Dnf) -> Dnf:
        if not d1 or d2 == TRUE:
            return d2
        if not d2 or d1 == TRUE:
            return d1
        if frozenset() in d1 or frozenset() in d2:
            return TRUE
        return absorb(d1 | d2)

    def and_(self, d1: Dnf, d2: Dnf) -> Dnf:
        if not d1 or not d2:
            return FALSE
        if d1 == TRUE:
            return d2
        if d2 == TRUE:
            return d1
        key = (d1, d2)
        r = self._and.get(key)
        if r is None:
            cubes = [c for c1 in d1 for c2 in d2 if self.consistent(c := c1 | c2)]
            r = self._and[key] = absorb(cubes)
        return r

    def dnf_support(self, d: Dnf) -> int:
        s = self._dnf_support.get(d)
        if s is None:
            s = 0
            for cube in d:
                for a in cube:
                    s |= self.support[a]
            self._dnf_support[d] = s
        return s

    def ordered(self, cube) -> tuple[int, ...]:
        """The cube's obligations, literals first (they decide ``false`` cheaply)."""
        t = self._order.get(cube)
        if t is None:
            t = self._order[cube] = tuple(sorted(cube, key=lambda a: self.kind[a] != LIT))
        return t


class OperandsFirst:
    """Keeps a memoised recursion over obligations shallow, whatever the formula's depth.

    Wrap the computation of a missing memo entry for obligation ``a`` in
    ``with guard.computing(a, fill):``.  While the recursion is less than
    :data:`DEEP` levels deep nothing else happens; deeper, ``fill(b)`` is
    first called for every obligation below ``a`` in increasing id order
    (operands before the obligations that contain them), so that the
    computation of ``a`` then finds its operands memoised.

    Examples
    --------
    >>> ob = Obligations(["a"])
    >>> d = ob.convert(scltl.parse("X " * 200 + "a"))
    >>> guard, depth = OperandsFirst(ob), {}
    >>> def height(x):                      # memoised recursion on the operands
    ...     if x not in depth:
    ...         with guard.computing(x, height):
    ...             depth[x] = 1 + max((height(b) for b in ob.operands(x)), default=0)
    ...     return depth[x]
    >>> height(min(next(iter(d))))
    201
    """

    def __init__(self, ob: Obligations):
        self.ob = ob
        self.depth = 0

    @contextmanager
    def computing(self, a: int, fill: Callable[[int], object]):
        if self.depth > DEEP:
            saved, self.depth = self.depth, 0
            try:
                for b in self.ob.below(a):
                    fill(b)
            finally:
                self.depth = saved
        self.depth += 1
        try:
            yield
        finally:
            self.depth -= 1
