"""State labels: an obligation DNF as readable scLTL text.

Each state of the automaton is labelled with its remaining obligation.  For
display, redundant parts are dropped first (``F (a & F b) | F b`` is shown as
``F b``), then common factors are pulled out.  The text parses back with
:func:`scltl.parse`.

Redundancy is judged by the syntactic entailment of :mod:`.entailment`.

The texts are computed operands first, so deep formulas need no deep
recursion; factoring gives up (keeps a plain disjunction) past a fixed depth.
"""
from __future__ import annotations

from quadlab.spec.automaton.entailment import Entailment
from quadlab.spec.automaton.obligations import EVENTUALLY, LIT, NEXT, UNTIL, Dnf, Obligations, OperandsFirst, absorb

__all__ = ["LabelPrinter"]

#: Depth after which the display rules stop looking (the label is then less simplified).
_GIVE_UP = 64


class LabelPrinter:
    """scLTL text of DNFs over the obligations ``ob``.

    Examples
    --------
    >>> from quadlab.spec import scltl
    >>> ob = Obligations(["a", "b"])
    >>> d = ob.or_(ob.convert(scltl.check_co_safe("F (a & F b)")), ob.convert(scltl.parse("F b")))
    >>> LabelPrinter(ob).text(d)
    'F b'
    """

    def __init__(self, ob: Obligations, entailment: Entailment | None = None):
        self.ob = ob
        self.entailment = Entailment(ob) if entailment is None else entailment
        self._text: dict[int, str] = {}
        self._guard = OperandsFirst(ob)

    def text(self, d: Dnf, min_prec: int = 0) -> str:
        """The display text of ``d``, parenthesised if it binds looser than ``min_prec``."""
        text, prec = self._factor(self._display_cubes(d), 0)
        return f"({text})" if prec < min_prec else text

    def obligation_text(self, a: int) -> str:
        s = self._text.get(a)
        if s is None:
            ob = self.ob
            kind, data = ob.kind[a], ob.data[a]
            with self._guard.computing(a, self.obligation_text):
                if kind == LIT:
                    name = next(p for p, b in ob.bit.items() if b == data[0])
                    s = name if data[1] else "!" + name
                elif kind in (NEXT, EVENTUALLY):
                    s = f"{kind} {self.text(data, 4)}"
                else:
                    s = f"{self.text(data[0], 4)} U {self.text(data[1], 3)}"
            self._text[a] = s
        return s

    def _key(self, a: int):
        return (self.ob.kind[a] != LIT, self.obligation_text(a))

    def _display_cubes(self, d: Dnf) -> list[frozenset]:
        """Cubes of ``d`` without entailed conjuncts and without entailing disjuncts."""
        akey, entail = self._key, self.entailment
        cubes = list(absorb([entail.strongest(c, akey) for c in d]))
        return entail.weakest(cubes, lambda c: (len(c), sorted(akey(a) for a in c)))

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
