"""The deterministic finite state automaton of an scLTL mission (paper, Def. III.2).

Def. III.2 of Ulusoy et al. (ICRA 2013) is a deterministic FSA
``A = (Q_A, q_A^init, Sigma_A, delta_A, F_A)`` that "recognizes all and only
the finite words that satisfy" the scLTL formula; the paper obtained it from
scheck2.  This module builds the same object in pure Python + numpy with the
standard co-safe construction: the DFA of the **informative good prefixes**
(Kupferman & Vardi, "Model checking of safety properties", 2001).

The package, one module per piece:

=================  ===========================================================
``fsa``            :class:`FSA` (Def. III.2) and its queries
``obligations``    interned obligations, Boolean algebra of canonical DNFs
``progression``    progression of a DNF through one letter
``powerset``       the symbolic (MTBDD) successor for the powerset alphabet
``entailment``     syntactic entailment, the DNF reductions it allows
``labels``         state labels: a DNF as readable scLTL text
``construction``   :func:`fsa_from_formula`: exploring the progression DFA
``minimize``       Moore minimisation, BFS numbering, tight acceptance
``comparison``     shortest distinguishing words, informative vs tight
``exports``        DOT, HOA, JSON, the terminal table
=================  ===========================================================

Construction
------------
1. The formula is put in negation normal form and checked to be
   syntactically co-safe (:mod:`quadlab.spec.scltl`).
2. States are formulas: the obligation left after reading a prefix.  Reading
   a letter *progresses* a formula (``prog(a U b) = prog(b) | prog(a) & (a U
   b)``, ``prog(F a) = prog(a) | F a``, ``prog(X a) = a``, literals become
   ``true``/``false``).  Formulas are kept canonical: a Boolean combination is
   a set of cubes (DNF) over interned temporal obligations and literals, with
   ``true``/``false`` absorption, idempotence, subsumption (``x | x & y =
   x``) and ``p & !p = false``.  This is the canonical form of a monotone
   Boolean function (``p`` and ``!p`` counting as separate variables), so
   the reachable state set is finite.  A cube that syntactically entails
   another cube of the same state is dropped too (:mod:`.entailment`; the
   informative prefixes stay the same), so ``F (a & F (b & ...))`` does not
   gather one cube per level.  Progression is memoised and only reads the
   propositions a state actually looks at; no step recurses on the formula's
   depth, and exploring stops with :class:`AutomatonTooLarge` past
   ``max_states`` states.  For the powerset
   alphabet a state's successor function is built once as a multi-terminal
   BDD over the letter's propositions and expanded into the table row block
   by block, instead of progressing every one of the ``2^|props|`` letters.
3. The state ``true`` is accepting and absorbing, ``false`` is the rejecting
   sink; the result is complete.  It is minimised by Moore partition
   refinement (vectorised with numpy) and renumbered in BFS order from the
   initial state (state 0) over the letters in alphabet order.

Each state's label is its obligation as scLTL text, with redundant parts
dropped for display (e.g. ``F (a & F b) | F b`` is shown as ``F b``).

A finite word is accepted iff it is an informative prefix of the formula;
an infinite word satisfies the formula iff one of its prefixes is accepted.
The ``tight`` acceptance mode additionally accepts as soon as acceptance is
inevitable, whatever letters come next (:func:`make_tight`).

Alphabets
---------
``'singleton'`` (default): one letter ``{p}`` per proposition, which is what
the transition system of Def. III.1 emits (each state satisfies exactly one
property).  ``'powerset'``: all ``2^|props|`` letters, ordered by binary
counting with ``props[0]`` as the lowest bit.  Atoms of the formula that are
not in ``props`` are always false.

Examples
--------
>>> A = fsa_from_formula("F (a & F b)")
>>> A.number_of_states, A.props, A.accepting
(3, ('a', 'b'), frozenset({2}))
>>> A.accepts(["b", "a", "a", "b"]), A.accepts(["b", "a"])
(True, False)
>>> print(format_table(A))
FSA for F (a & F b)  [informative acceptance, singleton alphabet, 3 states]
state  a  b   formula
>  0   1  0   F (a & F b)
   1   1  2   F b
 * 2   2  2   true
(> initial, * accepting, x rejecting sink)
"""
from __future__ import annotations

from quadlab.spec.automaton.comparison import AcceptanceComparison, compare_acceptance, distinguishing_word, equivalent
from quadlab.spec.automaton.construction import (
    DEFAULT_MAX_STATES,
    MAX_POWERSET_PROPS,
    MAX_PROPS,
    MAX_TABLE_ENTRIES,
    AutomatonTooLarge,
    check_props,
    fsa_from_formula,
)
from quadlab.spec.automaton.formats import format_table, to_dot, to_hoa, to_json
from quadlab.spec.automaton.fsa import ACCEPTANCE_MODES, ALPHABETS, FSA, powerset_letters
from quadlab.spec.automaton.minimize import make_tight, minimize

__all__ = [
    "FSA",
    "AcceptanceComparison",
    "AutomatonTooLarge",
    "fsa_from_formula",
    "check_props",
    "minimize",
    "make_tight",
    "distinguishing_word",
    "equivalent",
    "compare_acceptance",
    "powerset_letters",
    "to_dot",
    "to_hoa",
    "to_json",
    "format_table",
    "ALPHABETS",
    "ACCEPTANCE_MODES",
    "MAX_POWERSET_PROPS",
    "MAX_PROPS",
    "DEFAULT_MAX_STATES",
    "MAX_TABLE_ENTRIES",
]
