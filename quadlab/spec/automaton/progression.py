"""Formula progression: the successor of an obligation DNF on one letter.

Reading a letter *progresses* a formula: ``prog(a U b) = prog(b) | prog(a) &
(a U b)``, ``prog(F a) = prog(a) | F a``, ``prog(X a) = a``, and literals
become ``true``/``false``.  Progression is memoised and only reads the
propositions an obligation looks at (its support), so a letter is given as the
bitmask of its true propositions restricted to that support.

Progressing ``F (a & F (a & ...))`` descends through every level; past
:data:`.obligations.DEEP` nested levels the operands are progressed first
(:class:`.obligations.OperandsFirst`), so the recursion stays shallow whatever
the formula's depth.
"""
from __future__ import annotations

from quadlab.spec.automaton.obligations import (
    EVENTUALLY,
    FALSE,
    LIT,
    NEXT,
    TRUE,
    Dnf,
    Obligations,
    OperandsFirst,
    absorb,
)

__all__ = ["Progression"]


class Progression:
    """Memoised progression over the obligations ``ob``.

    ``reduce``, if given, is applied to each obligation's progression (e.g.
    :meth:`Entailment.reduce_large`: fewer cubes, the same informative
    prefixes), so that ``F (a & F (a & ...))`` does not gather one cube per
    level on its way up.

    Examples
    --------
    >>> from quadlab.spec import scltl
    >>> ob = Obligations(["a", "b"])
    >>> d = ob.convert(scltl.check_co_safe("F (a & F b)"))
    >>> prog = Progression(ob)
    >>> prog.progress(d, 0b10) == d, prog.progress(prog.progress(d, 0b01), 0b10) == TRUE
    (True, True)
    """

    def __init__(self, ob: Obligations, reduce=None):
        self.ob = ob
        self.reduce = reduce            # optional: shrink a large result (same language)
        self._dnf: dict[tuple[Dnf, int], Dnf] = {}
        self._obligation: dict[tuple[int, int], Dnf] = {}
        self._idle: dict[int, bool] = {}
        self._guard = OperandsFirst(ob)

    def progress(self, d: Dnf, mask: int) -> Dnf:
        """Progress ``d`` through the letter whose true propositions are ``mask``."""
        mask &= self.ob.dnf_support(d)
        key = (d, mask)
        r = self._dnf.get(key)
        if r is not None:
            return r
        cubes: list[frozenset] = []
        for cube in d:
            part = self._progress_cube(cube, mask)
            if part == TRUE:
                self._dnf[key] = TRUE
                return TRUE
            cubes.extend(part)
        r = self._dnf[key] = absorb(cubes)
        return r

    def _progress_cube(self, cube, mask: int) -> Dnf:
        ob = self.ob
        support, idle = ob.support, self._idle
        base: set[int] = set()            # union of the single-cube results
        multi = []
        for a in ob.ordered(cube):
            if not support[a] & mask:
                # a letter that a does not read: if a is its own progression on the
                # empty letter (F b, b U c with b, c unread), it stays as it is
                stays = idle.get(a)
                if stays is None:
                    stays = idle[a] = self.progress_obligation(a, 0) == ob.unit[a]
                if stays:
                    base.add(a)
                    continue
            p = self.progress_obligation(a, mask)
            if not p:
                return FALSE
            if len(p) == 1:
                base.update(next(iter(p)))
            else:
                multi.append(p)
        if not ob.consistent(base):
            return FALSE
        r = frozenset({frozenset(base)})
        for p in multi:
            r = ob.and_(r, p)
            if not r:
                break
        return r

    def progress_obligation(self, a: int, mask: int) -> Dnf:
        ob = self.ob
        kind = ob.kind[a]
        if kind == LIT:
            bit, positive = ob.data[a]
            return TRUE if bool(mask & bit) == positive else FALSE
        if kind == NEXT:
            return ob.data[a]
        mask &= ob.support[a]
        key = (a, mask)
        r = self._obligation.get(key)
        if r is None:
            with self._guard.computing(a, lambda b: self.progress_obligation(b, mask)):
                if kind == EVENTUALLY:
                    r = ob.or_(self.progress(ob.data[a], mask), ob.unit[a])
                else:
                    left, right = ob.data[a]
                    r = ob.or_(self.progress(right, mask),
                               ob.and_(self.progress(left, mask), ob.unit[a]))
            if self.reduce is not None:
                r = self.reduce(r)
            self._obligation[key] = r
        return r
