"""State labels: an obligation DNF as readable scLTL text.

Each state of the automaton is labelled with its remaining obligation.  For
display, redundant parts are dropped first (``F (a & F b) | F b`` is shown as
``F b``), then common factors are pulled out.  Only the text is simplified,
never the state itself, and the text parses back with :func:`scltl.parse`.

Entailment ``x |= y`` between obligations is decided by sufficient syntactic
rules that also preserve informative prefixes (every informative prefix of
``x`` is one of ``y``)::

    x |= F e      if x |= e, or x = F d / X d with d |= F e, or x = a U b with b |= F e
    x |= a U b    if x |= b, or x = a1 U b1 with a1 |= a and b1 |= b
    X d |= X e    if d |= e

The texts are computed operands first, so deep formulas need no deep
recursion; entailment and factoring give up (keep the text as it is) past a
fixed depth.
"""
from __future__ import annotations

from .obligations import EVENTUALLY, LIT, NEXT, TRUE, UNTIL, Dnf, Obligations, absorb
from .progression import DEEP

__all__ = ["LabelPrinter"]

#: Depth after which the display rules stop looking (the label is then less simplified).
_GIVE_UP = 64


class LabelPrinter:
    """scLTL text of DNFs over the obligations ``ob``.

    Examples
    --------
    >>> from quadlab import scltl
    >>> ob = Obligations(["a", "b"])
    >>> d = ob.or_(ob.convert(scltl.check_co_safe("F (a & F b)")), ob.convert(scltl.parse("F b")))
    >>> LabelPrinter(ob).text(d)
    'F b'
    """

    def __init__(self, ob: Obligations):
        self.ob = ob
        self._text: dict[int, str] = {}
        self._entail: dict[tuple[int, int], bool] = {}
        self._depth = 0

    def text(self, d: Dnf, min_prec: int = 0) -> str:
        """The display text of ``d``, parenthesised if it binds looser than ``min_prec``."""
        text, prec = self._factor(self._display_cubes(d), 0)
        return f"({text})" if prec < min_prec else text

    def obligation_text(self, a: int) -> str:
        s = self._text.get(a)
        if s is None:
            ob = self.ob
            if self._depth > DEEP:                    # operands first, no deep recursion
                depth, self._depth = self._depth, 0
                try:
                    for b in ob.below(a):
                        self.obligation_text(b)
                finally:
                    self._depth = depth
            kind, data = ob.kind[a], ob.data[a]
            self._depth += 1
            try:
                if kind == LIT:
                    name = next(p for p, b in ob.bit.items() if b == data[0])
                    s = name if data[1] else "!" + name
                elif kind in (NEXT, EVENTUALLY):
                    s = f"{kind} {self.text(data, 4)}"
                else:
                    s = f"{self.text(data[0], 4)} U {self.text(data[1], 3)}"
            finally:
                self._depth -= 1
            self._text[a] = s
        return s

    # -- entailment, for display only -------------------------------------------------
    def _entails(self, x: int, y: int, depth: int = 0) -> bool:
        if x == y:
            return True
        key = (x, y)
        r = self._entail.get(key)
        if r is None:
            if depth > _GIVE_UP:
                return False                          # not known: keep both in the text
            ob, d = self.ob, depth + 1
            kx, ky = ob.kind[x], ob.kind[y]
            if ky == EVENTUALLY:
                r = (self._dnf_entails(ob.unit[x], ob.data[y], d)
                     or (kx in (EVENTUALLY, NEXT) and self._dnf_entails(ob.data[x], ob.unit[y], d))
                     or (kx == UNTIL and self._dnf_entails(ob.data[x][1], ob.unit[y], d)))
            elif ky == UNTIL:
                a, b = ob.data[y]
                r = (self._dnf_entails(ob.unit[x], b, d)
                     or (kx == UNTIL and self._dnf_entails(ob.data[x][0], a, d)
                         and self._dnf_entails(ob.data[x][1], b, d)))
            elif ky == NEXT:
                r = kx == NEXT and self._dnf_entails(ob.data[x], ob.data[y], d)
            else:
                r = False
            self._entail[key] = r
        return r

    def _cube_entails(self, c1, c2, depth: int = 0) -> bool:
        return all(any(self._entails(x, y, depth) for x in c1) for y in c2)

    def _dnf_entails(self, d: Dnf, e: Dnf, depth: int = 0) -> bool:
        if not d or e == TRUE:
            return True
        if not e or d == TRUE:
            return False
        return all(any(self._cube_entails(c, c2, depth) for c2 in e) for c in d)

    def _key(self, a: int):
        return (self.ob.kind[a] != LIT, self.obligation_text(a))

    def _display_cubes(self, d: Dnf) -> list[frozenset]:
        """Cubes of ``d`` without entailed conjuncts and without entailing disjuncts."""
        akey, entails, cube_entails = self._key, self._entails, self._cube_entails

        def reduce(c: frozenset) -> frozenset:
            if len(c) < 2:
                return c
            return frozenset(y for y in c if not any(
                x != y and entails(x, y) and (not entails(y, x) or akey(x) < akey(y))
                for x in c))

        cubes = list(absorb([reduce(c) for c in d]))
        if len(cubes) < 2:
            return cubes
        ckey = {c: (len(c), sorted(akey(a) for a in c)) for c in cubes}
        return [c for c in cubes if not any(
            o != c and cube_entails(c, o) and (not cube_entails(o, c) or ckey[o] < ckey[c])
            for o in cubes)]

    def _factor(self, cubes: list[frozenset], depth: int) -> tuple[str, int]:
        """Quick algebraic factoring of a set of cubes: ``(text, precedence)``."""
        if not cubes:
            return "false", 5
        if frozenset() in cubes:
            return "true", 5
        order, text = self._key, self.obligation_text
        if len(cubes) == 1:
            (cube,) = cubes
            parts = [text(a) for a in sorted(cube, key=order)]
            if len(parts) > 1:
                return " & ".join(parts), 2
            return parts[0], (3 if self.ob.kind[next(iter(cube))] == UNTIL else 4)
        if depth > _GIVE_UP:                          # no more factoring: a plain DNF
            return " | ".join(sorted(self._factor([c], 0)[0] for c in cubes)), 1
        common = frozenset.intersection(*cubes)
        if common:
            rest, _ = self._factor(list(absorb([c - common for c in cubes])), depth + 1)
            parts = [text(a) for a in sorted(common, key=order)]
            return " & ".join(parts + [f"({rest})"]), 2
        counts: dict[int, int] = {}
        for c in cubes:
            for a in c:
                counts[a] = counts.get(a, 0) + 1
        best = min(counts, key=lambda a: (-counts[a], order(a)))
        if counts[best] < 2:
            texts = sorted(self._factor([c], 0)[0] for c in cubes)
            return " | ".join(texts), 1
        inner = [c for c in cubes if best in c]
        others = [c for c in cubes if best not in c]
        with_best, _ = self._factor(inner, depth + 1)
        texts = [with_best] + ([self._factor(others, depth + 1)[0]] if others else [])
        return " | ".join(texts), 1
