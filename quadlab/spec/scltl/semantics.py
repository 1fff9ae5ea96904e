"""The textbook LTL semantics on lasso words, the oracle of the cross-checks."""
from __future__ import annotations

from collections.abc import Iterable, Sequence

from quadlab.errors import InputError
from quadlab.spec.scltl.formula import (
    ALWAYS,
    AND,
    ATOM,
    EVENTUALLY,
    FALSE,
    IMPLIES,
    NEXT,
    NOT,
    OR,
    RELEASE,
    TRUE,
    UNTIL,
    Formula,
)
from quadlab.spec.scltl.parser import _coerce

__all__ = ["letter", "evaluate_lasso", "holds_on_letter"]


# --------------------------------------------------------------------------
# Direct semantics on lasso words
# --------------------------------------------------------------------------
def letter(value: str | Iterable[str]) -> frozenset[str]:
    """Normalise a letter: a proposition name or a collection of true propositions.

    Raises
    ------
    TypeError
        For anything else (a number, ``None``).

    Examples
    --------
    >>> sorted(letter("a")), sorted(letter({"a", "b"})), letter([])
    (['a'], ['a', 'b'], frozenset())
    """
    if isinstance(value, frozenset):
        return value
    if isinstance(value, str):
        return frozenset((value,))
    try:
        return frozenset(value)
    except TypeError:
        raise TypeError(f"a letter is a set of propositions or a proposition name, "
                        f"got {value!r}") from None


def holds_on_letter(formula: Formula | str, value) -> bool:
    """A propositional formula on one letter (:func:`letter`: a proposition name, or the
    propositions that are true): the formula at a visit, as the recurrences and
    responses of a persistent mission read it.

    >>> holds_on_letter("rwd1 | rwd2", "rwd2"), holds_on_letter("a & b", {"a"})
    (True, False)
    """
    return evaluate_lasso(formula, [], [value])


def evaluate_lasso(formula: Formula | str, prefix: Sequence, loop: Sequence) -> bool:
    """Whether the infinite word ``prefix · loop^omega`` satisfies ``formula``.

    Standard LTL semantics, computed for every subformula as the set of lasso
    positions where it holds (a bitset over ``prefix + loop``; the successor
    of the last position is the first loop position).  ``U`` and ``F`` are
    least fixpoints, ``R`` and ``G`` greatest fixpoints.  Works for full LTL,
    not only scLTL, and does not use negation normal form or progression.

    Parameters
    ----------
    formula : Formula or str
    prefix, loop : sequences of letters
        A letter is a proposition name or a collection (e.g. frozenset) of the
        propositions that are true; ``loop`` must not be empty.

    Examples
    --------
    >>> evaluate_lasso("a U b", ["a", "a"], ["b"])
    True
    >>> evaluate_lasso("G F b", [], ["a", "b"]), evaluate_lasso("F G b", [], ["a", "b"])
    (True, False)
    """
    f = _coerce(formula)
    word = [letter(x) for x in prefix] + [letter(x) for x in loop]
    if len(word) == len(prefix):
        raise InputError("the loop of a lasso word must not be empty")
    n, start = len(word), len(prefix)
    full = (1 << n) - 1

    def nxt(s: int) -> int:
        """Positions whose successor is in ``s``."""
        return (s >> 1) | (((s >> start) & 1) << (n - 1))

    def lfp_until(a: int, b: int) -> int:
        z = 0
        while True:
            z2 = b | (a & nxt(z))
            if z2 == z:
                return z
            z = z2

    def gfp_release(a: int, b: int) -> int:
        z = full
        while True:
            z2 = b & (a | nxt(z))
            if z2 == z:
                return z
            z = z2

    sat: dict[int, int] = {}              # id(node) -> positions where it holds
    stack = [(f, False)]                  # post-order: operands before the node
    while stack:
        node, ready = stack.pop()
        if id(node) in sat:
            continue
        if not ready:
            stack.append((node, True))
            stack.extend((a, False) for a in node.args if id(a) not in sat)
            continue
        op = node.op
        x = sat[id(node.args[0])] if node.args else 0
        y = sat[id(node.args[1])] if len(node.args) > 1 else 0
        if op == TRUE:
            s = full
        elif op == FALSE:
            s = 0
        elif op == ATOM:
            s = sum(1 << i for i, w in enumerate(word) if node.name in w)
        elif op == NOT:
            s = full & ~x
        elif op == AND:
            s = x & y
        elif op == OR:
            s = x | y
        elif op == IMPLIES:
            s = (full & ~x) | y
        elif op == NEXT:
            s = nxt(x)
        elif op == EVENTUALLY:
            s = lfp_until(full, x)
        elif op == ALWAYS:
            s = gfp_release(0, x)
        elif op == UNTIL:
            s = lfp_until(x, y)
        elif op == RELEASE:
            s = gfp_release(x, y)
        else:  # pragma: no cover - the parser creates no other nodes
            raise ValueError(f"unknown operator {op!r}")
        sat[id(node)] = s
    return bool(sat[id(f)] & 1)
