"""Negation normal form, the co-safety check, and the propositions of a formula."""
from __future__ import annotations

from collections.abc import Iterable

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
    NotCoSafeError,
)
from quadlab.spec.scltl.parser import _coerce, parse

__all__ = ["nnf", "check_co_safe", "parse_scltl", "is_co_safe", "atoms", "unknown_atoms"]


# --------------------------------------------------------------------------
# Negation normal form and co-safety
# --------------------------------------------------------------------------
_DUAL = {AND: OR, OR: AND, TRUE: FALSE, FALSE: TRUE,
         EVENTUALLY: ALWAYS, ALWAYS: EVENTUALLY, UNTIL: RELEASE, RELEASE: UNTIL}


def nnf(formula: Formula | str) -> Formula:
    """Negation normal form: ``->`` removed, ``!`` only in front of atoms.

    Nodes keep the span of the source node they come from; ``negated_at``
    records the ``!``/``->`` responsible for a flipped polarity.

    Examples
    --------
    >>> str(nnf("!(a & X F b)"))
    '!a | X G !b'
    >>> str(nnf("F a -> b"))
    'G !a | b'
    >>> str(nnf("!!(a U b)"))
    'a U b'
    """
    f = _coerce(formula)
    done: list[Formula] = []            # results, in post-order
    # work items: (node, neg) to transform, or (node, neg, new_op, k) to rebuild
    # from the last k results
    todo: list[tuple] = [(f, None)]
    while todo:
        item = todo.pop()
        if len(item) == 4:
            node, neg, new_op, k = item
            args = tuple(done[-k:])
            del done[-k:]
            done.append(Formula(new_op, args, node.name, node.span, node.source, node.op_pos,
                                neg))
            continue
        node, neg = item
        while node.op == NOT:                   # !x under neg is x under the flipped neg
            node, neg = node.args[0], (None if neg is not None else node.op_pos)
        op = node.op
        if op in (TRUE, FALSE):
            done.append(Formula(_DUAL[op] if neg is not None else op, (), node.name,
                                node.span, node.source, node.op_pos, neg))
        elif op == ATOM:
            done.append(node if neg is None else
                        Formula(NOT, (node,), None, node.span, node.source, neg, neg))
        elif op == IMPLIES:                     # a -> b  ==  !a | b
            a, b = node.args
            if neg is None:
                todo.extend(((node, None, OR, 2), (b, None), (a, node.op_pos)))
            else:
                todo.extend(((node, neg, AND, 2), (b, neg), (a, None)))
        else:                                   # X is self-dual on infinite words
            new_op = _DUAL[op] if neg is not None and op != NEXT else op
            todo.append((node, neg, new_op, len(node.args)))
            todo.extend((a, neg) for a in reversed(node.args))
    return done[0]


def _violation(f: Formula, root: Formula) -> NotCoSafeError | None:
    """The first (pre-order) ``G``/``R`` node of an NNF formula, as an error."""
    for node in f.walk():
        if node.op not in (ALWAYS, RELEASE):
            continue
        source = node.source if node.source is not None else str(root)
        if node.span is not None and node.source is not None:
            pos, sub = node.span[0], node.text
        else:                                   # hand-built formula: no positions
            pos, sub = 0, str(node)
        what = "G (always)" if node.op == ALWAYS else "a release (R)"
        neg = node.negated_at
        if neg is None:
            message = f"{sub!r} is not syntactically co-safe: {what} is not allowed in scLTL"
        else:
            how = ("on the left of '->'" if source[neg] in "-→"
                   else "under the negation")
            message = (f"{sub!r} is not syntactically co-safe: {how} at position {neg} "
                       f"it becomes {what} in negation normal form")
        return NotCoSafeError(source, pos, message, subformula=sub, operator=node.op,
                              negation=neg)
    return None


def check_co_safe(formula: Formula | str) -> Formula:
    """Return the negation normal form if it is syntactically co-safe.

    After NNF only ``true``, ``false``, literals, ``&``, ``|``, ``X``, ``F``
    and ``U`` may remain.

    Raises
    ------
    NotCoSafeError
        Naming the source subformula that turns into ``G`` or ``R``.

    Examples
    --------
    >>> str(check_co_safe("!G !a"))
    'F a'
    >>> check_co_safe("!(a U b)")
    Traceback (most recent call last):
      ...
    quadlab.errors.NotCoSafeError: formula position 2: 'a U b' is not syntactically co-safe: under the negation at position 0 it becomes a release (R) in negation normal form
    """
    f = _coerce(formula)
    normal = nnf(f)
    error = _violation(normal, f)
    if error is not None:
        raise error
    return normal


def parse_scltl(text: str) -> Formula:
    """Parse ``text`` and return its co-safe negation normal form.

    Raises
    ------
    FormulaError
        On a syntax error.
    NotCoSafeError
        If the formula is not syntactically co-safe.
    """
    return check_co_safe(parse(text))


def is_co_safe(formula: Formula | str) -> bool:
    """Whether the (parsed) formula is syntactically co-safe after NNF."""
    return _violation(nnf(formula), _coerce(formula)) is None


# --------------------------------------------------------------------------
# Propositions
# --------------------------------------------------------------------------
def atoms(formula: Formula | str) -> tuple[str, ...]:
    """Atomic propositions in order of first appearance.

    Examples
    --------
    >>> atoms("F (b & X a) U b")
    ('b', 'a')
    """
    seen: dict[str, None] = {}
    for node in _coerce(formula).walk():
        if node.op == ATOM:
            seen.setdefault(node.name, None)
    return tuple(seen)


def unknown_atoms(formula: Formula | str, props: Iterable[str]) -> tuple[str, ...]:
    """Atoms of ``formula`` that are not among ``props`` (first-appearance order).

    The caller decides whether this is a warning or, e.g. under ``--strict``,
    an error; the automaton treats such atoms as always false.

    Examples
    --------
    >>> unknown_atoms("F rwd1 & F rwd9", ["rwd1", "base"])
    ('rwd9',)
    """
    known = set(props)
    return tuple(a for a in atoms(formula) if a not in known)
