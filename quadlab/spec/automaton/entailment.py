"""Syntactic entailment between obligations, and the DNF reductions it allows.

``x |= y`` is decided by sufficient syntactic rules that also preserve
informative prefixes (every informative prefix of ``x`` is one of ``y``)::

    x |= F e      if x |= e, or x = F d / X d with d |= F e, or x = a U b with b |= F e
    x |= a U b    if x |= b, or x = a1 U b1 with a1 |= a and b1 |= b
    X d |= X e    if d |= e

So a conjunct entailed by another conjunct of its cube can be dropped
(:meth:`Entailment.strongest`), and so can a cube that entails another cube
of the DNF (:meth:`Entailment.weakest`), without changing the informative
prefixes.  The labels use both for display; the construction uses the second
on large states and progression results (:meth:`Entailment.reduce_large`),
which keeps ``F (a & F (b & ...))`` from accumulating one cube per level.

The rules recurse on the operands; past a fixed depth they answer "not
known" (``False``), which only makes a reduction less complete.
"""
from __future__ import annotations

from quadlab.spec.automaton.obligations import EVENTUALLY, NEXT, TRUE, UNTIL, Dnf, Obligations, absorb

__all__ = ["Entailment", "REDUCE_ABOVE"]

#: Depth after which the rules stop looking.
_GIVE_UP = 16
#: States and progression results with more cubes than this are reduced
#: during construction (always, so that equal states get equal forms).
REDUCE_ABOVE = 1


class Entailment:
    """Memoised syntactic entailment over the obligations ``ob``.

    Examples
    --------
    >>> from quadlab.spec import scltl
    >>> ob = Obligations(["a", "b"])
    >>> (x,) = ob.convert(scltl.parse("F (a & F b)"))     # DNFs of one cube each
    >>> (y,) = ob.convert(scltl.parse("F b"))
    >>> e = Entailment(ob)
    >>> e.cube_entails(x, y), e.cube_entails(y, x)
    (True, False)
    >>> e.reduce(frozenset({x, y})) == frozenset({y})     # F (a & F b) | F b  ->  F b
    True
    """

    def __init__(self, ob: Obligations):
        self.ob = ob
        self._entail: dict[tuple[int, int], bool] = {}
        self._reduced: dict[Dnf, Dnf] = {}

    def entails(self, x: int, y: int, depth: int = 0) -> bool:
        """Whether obligation ``x`` entails obligation ``y`` (by the rules above)."""
        if x == y:
            return True
        key = (x, y)
        r = self._entail.get(key)
        if r is None:
            if depth > _GIVE_UP:
                return False                          # not known
            ob, d = self.ob, depth + 1
            kx, ky = ob.kind[x], ob.kind[y]
            if ky == EVENTUALLY:
                r = (self.dnf_entails(ob.unit[x], ob.data[y], d)
                     or (kx in (EVENTUALLY, NEXT) and self.dnf_entails(ob.data[x], ob.unit[y], d))
                     or (kx == UNTIL and self.dnf_entails(ob.data[x][1], ob.unit[y], d)))
            elif ky == UNTIL:
                a, b = ob.data[y]
                r = (self.dnf_entails(ob.unit[x], b, d)
                     or (kx == UNTIL and self.dnf_entails(ob.data[x][0], a, d)
                         and self.dnf_entails(ob.data[x][1], b, d)))
            elif ky == NEXT:
                r = kx == NEXT and self.dnf_entails(ob.data[x], ob.data[y], d)
            else:
                r = False
            self._entail[key] = r
        return r

    def cube_entails(self, c1, c2, depth: int = 0) -> bool:
        """Whether the conjunction ``c1`` entails the conjunction ``c2``."""
        return all(any(self.entails(x, y, depth) for x in c1) for y in c2)

    def dnf_entails(self, d: Dnf, e: Dnf, depth: int = 0) -> bool:
        if not d or e == TRUE:
            return True
        if not e or d == TRUE:
            return False
        return all(any(self.cube_entails(c, c2, depth) for c2 in e) for c in d)

    def strongest(self, cube: frozenset, key) -> frozenset:
        """The conjuncts of ``cube`` not entailed by another one (ties: smallest ``key``)."""
        if len(cube) < 2:
            return cube
        return frozenset(_undominated(cube, key, self.entails))

    def weakest(self, cubes, key) -> list[frozenset]:
        """The cubes not entailing another cube (ties: smallest ``key``), in input order."""
        cubes = list(cubes)
        if len(cubes) < 2:
            return cubes
        keep = set(_undominated(cubes, key, lambda o, c: self.cube_entails(c, o)))
        return [c for c in cubes if c in keep]

    def reduce(self, d: Dnf) -> Dnf:
        """``d`` without the cubes that entail another (same informative prefixes)."""
        r = self._reduced.get(d)
        if r is None:
            r = self._reduced[d] = absorb(self.weakest(d, lambda c: (len(c), sorted(c))))
        return r

    def reduce_large(self, d: Dnf) -> Dnf:
        """:meth:`reduce` if ``d`` has more than :data:`REDUCE_ABOVE` cubes, else ``d``."""
        return self.reduce(d) if len(d) > REDUCE_ABOVE else d


def _undominated(items, key, dominates) -> list:
    """The items no other item dominates, the smallest ``key`` winning among equals.

    Greedy in ``key`` order, so the work grows with the number of items kept,
    not with the square of the number of items.
    """
    kept: list = []
    for c in sorted(items, key=key):
        if any(dominates(o, c) for o in kept):
            continue
        kept = [o for o in kept if not dominates(c, o)]
        kept.append(c)
    return kept
