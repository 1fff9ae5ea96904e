"""Building the automaton of an scLTL formula: explore the progression DFA.

The formula is put in negation normal form and checked to be co-safe
(:mod:`quadlab.spec.scltl`), converted to a canonical DNF over interned obligations
(:mod:`.obligations`), and the states reachable by progression
(:mod:`.progression`; :mod:`.powerset` for all ``2^|props|`` letters at once)
are explored breadth first.  The state ``true`` is accepting and absorbing,
``false`` the rejecting sink; the result is complete, labelled
(:mod:`.labels`) and minimised (:mod:`.minimize`).
"""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from quadlab.spec import scltl
from quadlab.errors import InputError, AutomatonTooLarge
from quadlab.spec.scltl import Formula
from quadlab.spec.automaton.fsa import ACCEPTANCE_MODES, ALPHABETS, FSA, frozen_table, powerset_letters
from quadlab.spec.automaton.entailment import Entailment
from quadlab.spec.automaton.labels import LabelPrinter
from quadlab.spec.automaton.minimize import make_tight, minimize_reachable, renumber
from quadlab.spec.automaton.obligations import TRUE, Dnf, Obligations
from quadlab.spec.automaton.powerset import PowersetSuccessors
from quadlab.spec.automaton.progression import Progression

__all__ = ["fsa_from_formula", "AutomatonTooLarge", "MAX_POWERSET_PROPS", "MAX_PROPS", "DEFAULT_MAX_STATES",
           "MAX_TABLE_ENTRIES", "check_props"]

#: Largest number of propositions accepted for the powerset alphabet (2^16 letters).
MAX_POWERSET_PROPS = 16
#: Largest number of propositions (the formula's atoms, or ``props``): the
#: construction compares the cubes of a state pairwise, so a formula naming
#: thousands of atoms would run for minutes before any state limit is reached.
MAX_PROPS = 400
#: Default bound on the states of the progression automaton (``max_states``).
DEFAULT_MAX_STATES = 100_000
#: Bound on states x letters of the transition table (2^27 entries: 1 GiB of int64).
MAX_TABLE_ENTRIES = 1 << 27



def check_props(props) -> tuple[str, ...]:
    """Validate propositions like region properties; return them as a tuple.

    Each name is checked by the environment's rule
    (:meth:`quadlab.environment.fields.FieldValidator.property_name`:
    ``[a-z][a-z0-9_]*``, not ``true``/``false``, not twice); there must be at
    least one.

    Raises
    ------
    InputError
        Naming the bad entry.

    Examples
    --------
    >>> check_props(["a", "b"])
    ('a', 'b')
    >>> check_props("ab")
    Traceback (most recent call last):
      ...
    quadlab.errors.InputError: props: expected a list of proposition names, not the str 'ab'
    >>> check_props(["a", "true"])
    Traceback (most recent call last):
      ...
    quadlab.errors.InputError: props[1]: 'true' is reserved in formulas and cannot name a property
    """
    from quadlab.environment.fields import EnvironmentFileError, FieldValidator

    if isinstance(props, (str, bytes)):          # repr() escapes control characters
        raise InputError(f"props: expected a list of proposition names, not the "
                         f"{type(props).__name__} {props!r}")
    try:
        names = tuple(props)
    except TypeError:
        raise InputError(f"props: expected a list of proposition names, got "
                         f"{type(props).__name__}") from None
    if not names:
        raise InputError("props: give at least one proposition")
    rule = FieldValidator("props")
    seen: list[str] = []
    for i, p in enumerate(names):
        try:
            if isinstance(p, str) and p.count("@") == 1:  # p@q1: a property observed by one vehicle
                prop, vehicle = p.split("@")
                rule.property_name(prop, f"props[{i}]", [])
                rule.vehicle_name(vehicle, f"props[{i}]")
                if p in seen:
                    rule.fail(f"props[{i}]", f"property {p!r} listed twice")
                seen.append(p)
                continue
            seen.append(rule.property_name(p, f"props[{i}]", seen))
        except EnvironmentFileError as exc:
            hint = " (props must be distinct)" if p in seen else ""
            raise InputError(f"props[{i}]: {exc.message}{hint}") from None
    return names


def _too_large(text: str, max_states: int) -> AutomatonTooLarge:
    shown = text if len(text) <= 80 else text[:77] + "..."
    return AutomatonTooLarge.naming("the automaton of {shown} exceeds {limit} states (raise the limit with {max_states})",
                                    ("max_states",), shown=repr(shown), limit=max_states)


def _explore(ob: Obligations, init: Dnf, masks: list[int], powerset: bool, max_states: int,
             text: str, entailment: Entailment):
    """Reachable progression DFA: (states as DNFs, delta), initial state 0.

    Large states and progression results are reduced by entailment
    (:meth:`Entailment.reduce_large`: the same informative prefixes, fewer
    cubes).
    """
    reduce = entailment.reduce_large
    init = reduce(init)
    index = {init: 0}
    states = [init]
    letters = len(masks)
    limit = max_states
    if letters and MAX_TABLE_ENTRIES // letters < limit:
        limit = MAX_TABLE_ENTRIES // letters
    delta = np.empty((min(16, limit + 1), letters), dtype=np.int64)    # grown by doubling

    def target(nd: Dnf) -> int:
        nd = reduce(nd)
        t = index.get(nd)
        if t is None:
            t = len(states)
            if t >= limit:
                if limit < max_states:
                    raise AutomatonTooLarge(
                        f"the automaton of {text[:80]!r} needs more than {limit} "
                        f"states x {letters} letters (a table of {MAX_TABLE_ENTRIES} entries); "
                        f"use fewer propositions or the singleton alphabet")
                raise _too_large(text, max_states)
            index[nd] = t
            states.append(nd)
        return t

    successors = PowersetSuccessors(ob, reduce) if powerset else None
    prog = None if powerset else Progression(ob, reduce)
    i = 0
    while i < len(states):
        if i == len(delta):
            delta = np.concatenate([delta, np.empty((min(len(delta), limit + 1 - len(delta)),
                                                     letters), dtype=np.int64)])
        d = states[i]
        if successors is not None:
            successors.fill_row(d, delta[i], target)
        else:
            # the successor depends only on the letter restricted to the support
            support = ob.dnf_support(d)
            cache: dict[int, int] = {}
            row = delta[i]
            for j, m in enumerate(masks):
                k = m & support
                t = cache.get(k)
                if t is None:
                    t = cache[k] = target(prog.progress(d, k))  # type: ignore[union-attr]  # (prog: not powerset)
                row[j] = t
        i += 1
    return states, delta[:len(states)]


def fsa_from_formula(formula: str | Formula, props: Iterable[str] | None = None,
                     alphabet: str = "singleton", acceptance: str = "informative", *,
                     minimal: bool = True, max_states: int = DEFAULT_MAX_STATES) -> FSA:
    """Build the deterministic FSA of an scLTL formula (Def. III.2).

    Parameters
    ----------
    formula : str or Formula
        The mission; it must be syntactically co-safe after negation normal
        form.
    props : list of str, optional
        The propositions ``Pi`` (e.g. the environment's properties), named
        like region properties (see :func:`check_props`).  Default: the
        formula's atoms in order of first appearance.  Atoms not in ``props``
        are always false.
    alphabet : {'singleton', 'powerset'}
        One letter ``{p}`` per proposition (what the transition system emits),
        or all subsets of ``props``.
    acceptance : {'informative', 'tight'}
        Accept the informative good prefixes, or also accept as soon as
        acceptance is inevitable (see :func:`make_tight`).
    minimal : bool
        Minimise (default).  ``False`` returns the reachable progression
        automaton itself, one state per distinct progressed formula (reduced
        by :mod:`.entailment`; tight automata are always minimised).
    max_states : int
        Refuse, while exploring, a progression automaton with more states
        (default :data:`DEFAULT_MAX_STATES`); the command's ``--max-states``.

    Returns
    -------
    FSA
        Complete, with initial state 0 and states in BFS order.

    Raises
    ------
    FormulaError, NotCoSafeError
        For a malformed or not co-safe formula.
    AutomatonTooLarge
        When the automaton exceeds ``max_states`` states (or its table
        :data:`MAX_TABLE_ENTRIES` entries, or the powerset alphabet
        :data:`MAX_POWERSET_PROPS` propositions).
    InputError
        For bad ``props``/``alphabet``/``acceptance``/``max_states``.

    Examples
    --------
    >>> A = fsa_from_formula("X (a | b)", alphabet="powerset")
    >>> A.number_of_states, [sorted(a) for a in A.alphabet], A.sink
    (4, [[], ['a'], ['b'], ['a', 'b']], 2)
    >>> fsa_from_formula("X (a | b)", acceptance="tight").number_of_states   # singleton: any word satisfies it
    1
    """
    if alphabet not in ALPHABETS:
        raise InputError(f"alphabet must be one of {', '.join(ALPHABETS)}, got {alphabet!r}")
    if acceptance not in ACCEPTANCE_MODES:
        raise InputError(f"acceptance must be one of {', '.join(ACCEPTANCE_MODES)}, got "
                         f"{acceptance!r}")
    if isinstance(max_states, bool) or not isinstance(max_states, (int, np.integer)) \
            or max_states < 1:
        raise InputError(f"max_states must be a positive whole number, got {max_states!r}")
    max_states = int(max_states)
    text = formula if isinstance(formula, str) else str(formula)
    normal = scltl.check_co_safe(formula)
    props = scltl.atoms(normal) if props is None else check_props(props)
    if len(props) > MAX_PROPS:
        raise AutomatonTooLarge(f"the automaton of {text[:80]!r} would have {len(props)} propositions, more than "
                                f"the limit of {MAX_PROPS}")

    if alphabet == "powerset":
        if len(props) > MAX_POWERSET_PROPS:
            raise AutomatonTooLarge(f"the powerset alphabet over {len(props)} propositions has "
                                    f"2^{len(props)} letters (limit 2^{MAX_POWERSET_PROPS}); "
                                    f"use the singleton alphabet")
        letters = powerset_letters(props)
        masks = list(range(len(letters)))
    else:
        letters = tuple(frozenset((p,)) for p in props)
        masks = [1 << i for i in range(len(props))]

    ob = Obligations(props)
    entailment = Entailment(ob)
    states, delta = _explore(ob, ob.convert(normal), masks, alphabet == "powerset", max_states,
                             text, entailment)
    accepting = frozenset(q for q, d in enumerate(states) if d == TRUE)
    printer = LabelPrinter(ob, entailment)
    labels = tuple(printer.text(d) for d in states)
    del ob, entailment, printer, states                 # free the progression tables before minimising
    fsa = FSA(len(labels), 0, props, letters, frozen_table(delta), accepting, text,
              "informative", labels)
    del delta
    if acceptance == "tight":
        return make_tight(fsa)
    return minimize_reachable(fsa) if minimal else renumber(fsa)    # all states are reachable
