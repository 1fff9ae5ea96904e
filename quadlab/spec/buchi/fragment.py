"""Which missions are persistent: the fragment and its classifier.

A mission is *co-safe* when it is scLTL (a finite flight satisfies it; today's
automaton and behaviour).  Otherwise it is *persistent* when it is a
conjunction whose conjuncts are each one of

* (a) an scLTL formula;
* (b) ``G s``, ``s`` built from propositions, ``!``, ``&``, ``|``, ``->`` and ``X``
  (a safety invariant with bounded look-ahead);
* (c) ``G F g``, ``g`` propositional (recurrence);
* (d) ``G (p -> F q)``, ``p`` and ``q`` propositional (response).

Anything else is a :class:`FormulaError` naming the fragment and the position of
the offending operator.

Examples
--------
>>> m = classify("G F rwd1 & G (dmg1 -> F base) & base")
>>> m.kind, [str(g) for g in m.recurrences], [str(c) for c in m.co_safe]
('persistent', ['rwd1'], ['base'])
>>> classify("F a").kind
'co-safe'
>>> classify("F G a")
Traceback (most recent call last):
...
quadlab.errors.FormulaError: formula position 2: 'F G a' is outside both scLTL and the persistent fragment (a conjunction of scLTL formulas, G s with s propositional and X, G F g and G (p -> F q) with g, p, q propositional): G (always) is not allowed here
"""

from __future__ import annotations

from dataclasses import dataclass

from quadlab.spec.scltl import parse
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
    TRUE,
    Formula,
    FormulaError,
    NotCoSafeError,
)
from quadlab.spec.scltl.normal_form import check_co_safe

__all__ = ["FRAGMENT", "Mission", "classify", "is_propositional", "mission_key"]

#: How the messages name the fragment.
FRAGMENT = ("a conjunction of scLTL formulas, G s with s propositional and X, G F g and G (p -> F q) "
            "with g, p, q propositional")

_PROPOSITIONAL = frozenset({TRUE, FALSE, ATOM, NOT, AND, OR, IMPLIES})
_NAMES = {ALWAYS: "G (always)", EVENTUALLY: "F (eventually)", NEXT: "X (next)", "U": "U (until)", "R": "R (release)"}


@dataclass(frozen=True)
class Mission:
    """A classified mission.

    Attributes
    ----------
    kind : ``"co-safe"`` or ``"persistent"``.
    formula : the parsed formula.
    co_safe : the scLTL conjuncts (a) (for a co-safe mission: the formula itself).
    invariants : the bodies ``s`` of the safety conjuncts ``G s`` (b).
    recurrences : the ``g`` of the recurrence conjuncts ``G F g`` (c), in order.
    responses : the pairs ``(p, q)`` of the response conjuncts ``G (p -> F q)`` (d).
    """

    kind: str
    formula: Formula
    co_safe: tuple[Formula, ...] = ()
    invariants: tuple[Formula, ...] = ()
    recurrences: tuple[Formula, ...] = ()
    responses: tuple[tuple[Formula, Formula], ...] = ()

    @property
    def persistent(self) -> bool:
        return self.kind == "persistent"


def is_propositional(f: Formula, allow_next: bool = False) -> bool:
    """Whether ``f`` uses only propositions, constants, ``!``, ``&``, ``|``, ``->`` (and ``X``)."""
    return _first_temporal(f, allow_next) is None


def _first_temporal(f: Formula, allow_next: bool = False) -> Formula | None:
    for node in f.walk():
        if node.op not in _PROPOSITIONAL and not (allow_next and node.op == NEXT):
            return node
    return None


def _conjuncts(f: Formula) -> list[Formula]:
    out, stack = [], [f]
    while stack:
        node = stack.pop()
        if node.op == AND:
            stack.extend(reversed(node.args))
        else:
            out.append(node)
    return out


def _outside(f: Formula, node: Formula, why: str) -> FormulaError:
    pos = node.op_pos if node.op_pos is not None else (node.pos or 0)
    return FormulaError(f.source if f.source is not None else str(f), pos,
                        f"{f.text!r} is outside both scLTL and the persistent fragment ({FRAGMENT}): {why}")


def _classify_always(f: Formula, c: Formula):
    """``(kind, data)`` for a conjunct ``G body``, or the error at the offending operator."""
    body = c.operand
    if body.op == EVENTUALLY:
        bad = _first_temporal(body.operand)
        if bad is None:
            return "recurrence", body.operand
        raise _outside(f, bad, f"in G F g, g must be propositional, not {_NAMES.get(bad.op, bad.op)}")
    if body.op == IMPLIES and body.right.op == EVENTUALLY and is_propositional(body.left):
        bad = _first_temporal(body.right.operand)
        if bad is None:
            return "response", (body.left, body.right.operand)
        raise _outside(f, bad, f"in G (p -> F q), q must be propositional, not {_NAMES.get(bad.op, bad.op)}")
    bad = _first_temporal(body, allow_next=True)
    if bad is None:
        return "invariant", body
    raise _outside(f, bad, f"{_NAMES.get(bad.op, bad.op)} under G is allowed only as G F g or G (p -> F q)")


def classify(formula: Formula | str) -> Mission:
    """Classify a mission as co-safe (scLTL) or persistent (the fragment above).

    Raises
    ------
    FormulaError
        On a syntax error, or a formula in neither class: the message names the
        fragment and the position of the offending operator.
    """
    f = parse(formula) if isinstance(formula, str) else formula
    try:
        check_co_safe(f)
        return Mission("co-safe", f, co_safe=(f,))
    except NotCoSafeError:
        pass
    parts: dict[str, list] = {"co_safe": [], "invariant": [], "recurrence": [], "response": []}
    for c in _conjuncts(f):
        if c.op == ALWAYS:
            kind, data = _classify_always(f, c)
            parts[kind].append(data)
            continue
        try:
            check_co_safe(c)
        except NotCoSafeError as exc:
            node = next((n for n in c.walk() if n.pos == exc.position and n.op in (ALWAYS, "R")), None)
            where = exc.negation if exc.negation is not None else exc.position
            raise FormulaError(exc.formula, where if node is None else (node.op_pos or where),
                               f"{f.text!r} is outside both scLTL and the persistent fragment ({FRAGMENT}): "
                               f"{'G (always) is' if exc.operator == ALWAYS else 'a release (R) is'} not allowed "
                               + ("here" if exc.negation is None else f"here (it comes from the negation at position {exc.negation})"),
                               length=1) from None
        parts["co_safe"].append(c)
    return Mission("persistent", f, tuple(parts["co_safe"]), tuple(parts["invariant"]),
                   tuple(parts["recurrence"]), tuple(parts["response"]))


def mission_key(text: str) -> str:
    """``text`` compared up to whitespace and parentheses (for ``optimise``)."""
    return "".join(ch for ch in text if not ch.isspace() and ch not in "()")
