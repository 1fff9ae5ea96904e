"""Syntactically co-safe LTL (scLTL): parser, negation normal form, co-safety.

The mission of the paper (Ulusoy et al., ICRA 2013, Sec. II) is an scLTL
formula over the environment's properties; Sec. III-B turns it into the
deterministic finite state automaton of Def. III.2 (see
:mod:`quadlab.spec.automaton`, which builds the automaton of the *informative
good prefixes* of Kupferman & Vardi).  This package holds everything about
the formula itself (modules ``formula``: the AST and the errors; ``parser``;
``normal_form``: NNF, co-safety, propositions; ``semantics``: lasso words).
No stage recurses on the formula's depth; nesting beyond :data:`MAX_DEPTH`
levels is refused with one line.

* :func:`parse` reads ASCII or Unicode formulas into a :class:`Formula` AST
  whose nodes remember their source span, so errors can point at them;
* :func:`nnf` pushes negations down to the atoms (negation normal form);
* :func:`check_co_safe` / :func:`parse_scltl` reject formulas that are not
  syntactically co-safe after NNF (a ``G`` or a release ``R`` remains) and say
  which part of the source produced it;
* :func:`atoms` and :func:`unknown_atoms` list propositions;
* :func:`evaluate_lasso` is the textbook LTL semantics on an ultimately
  periodic word ``u v^omega``, computed by fixpoints over the lasso positions.
  It is deliberately independent of the automaton construction and serves as
  the oracle in the cross-checks.

Syntax
------
Atoms are ``[a-z][a-z0-9_]*`` (lowercase, so the operator letters are
unambiguous), plus the constants ``true`` and ``false``.

=================  ==============================  ========================
operator           ASCII                           Unicode
=================  ==============================  ========================
negation           ``!``                           ``¬``
conjunction        ``&``                           ``∧``
disjunction        ``|``                           ``∨``
implication        ``->``                          ``→``
next               ``X``                           ``𝐗``
eventually         ``F``                           ``𝐅``
always             ``G``                           ``𝐆``
until              ``U``                           ``𝒰`` (or ``𝐔``)
release            ``R``
=================  ==============================  ========================

Unary operators bind tightest, then ``U``/``R`` (right-associative), then
``&``, then ``|`` (both left-associative), then ``->`` (right-associative).
``G`` and ``R`` parse, but a formula is co-safe only if none survives in its
negation normal form.

Examples
--------
>>> f = parse("base & X(!base U rwd1)")
>>> str(f)
'base & X (!base U rwd1)'
>>> atoms(f)
('base', 'rwd1')
>>> str(nnf("!(a U b)"))
'!a R !b'
>>> parse_scltl("G p")
Traceback (most recent call last):
  ...
quadlab.errors.NotCoSafeError: formula position 0: 'G p' is not syntactically co-safe: G (always) is not allowed in scLTL
>>> evaluate_lasso("F b", prefix=["a"], loop=["a", "b"])
True
"""
from __future__ import annotations

from quadlab.spec.scltl.formula import (  # noqa: F401  (the operator names are part of the API)
    ALWAYS,
    AND,
    ATOM,
    ATOM_RE,
    BINARY,
    CO_SAFE_OPS,
    EVENTUALLY,
    FALSE,
    IMPLIES,
    NEXT,
    NOT,
    OR,
    RELEASE,
    TRUE,
    UNARY,
    UNTIL,
    Formula,
    FormulaError,
    NotCoSafeError,
    printable,
)
from quadlab.spec.scltl.normal_form import atoms, check_co_safe, is_co_safe, nnf, parse_scltl, unknown_atoms
from quadlab.spec.scltl.parser import MAX_DEPTH, parse
from quadlab.spec.scltl.semantics import evaluate_lasso, holds_on_letter, letter

__all__ = [
    "Formula",
    "FormulaError",
    "NotCoSafeError",
    "parse",
    "nnf",
    "check_co_safe",
    "parse_scltl",
    "is_co_safe",
    "atoms",
    "unknown_atoms",
    "evaluate_lasso",
    "holds_on_letter",
    "letter",
    "printable",
    "MAX_DEPTH",
]
