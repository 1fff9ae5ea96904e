"""The deterministic (generalised) Büchi automaton of a persistent mission.

The automaton is the synchronous product of one small deterministic automaton
per kind of conjunct, built without external tools:

* the scLTL conjuncts, together: today's co-safe automaton of their conjunction
  (:func:`quadlab.spec.automaton.fsa_from_formula`); its accepting states are
  absorbing, so visiting them infinitely often means reaching them;
* each invariant ``G s``: the co-safe automaton of ``F !s``, whose acceptance
  means that ``s`` has just been violated (the bad prefixes of ``G s``);
* each recurrence ``G F g``: one bit, "the letter just read satisfies ``g``";
* each response ``G (p -> F q)``: one bit, "a request ``p`` is pending" (after
  reading a letter ``a``: pending iff (pending before or ``p(a)``) and not ``q(a)``).

A violated invariant or a rejected co-safe part is the one rejecting sink.
Acceptance is state-based generalised Büchi (a run is accepted iff it visits
every acceptance set infinitely often), with the sets in this order: one per
recurrence (set ``i``: ``g_i`` was just read), one per response (no request
pending), one for the scLTL part (its automaton accepts); a mission of
invariants only gets the one set "not in the sink".

Examples
--------
>>> B = buchi_from_formula("G F a & G F b", props=["a", "b", "c"])
>>> B.number_of_states, B.acceptance_name, [sorted(s) for s in B.acceptance_sets]
(3, 'generalized-Buchi 2', [[1], [2]])
>>> B.accepts_lasso([], ["a", "b"]), B.accepts_lasso(["a"], ["b", "c"])
(True, False)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from quadlab.errors import InputError
from quadlab.spec.automaton import DEFAULT_MAX_STATES, FSA, AutomatonTooLarge, check_props, fsa_from_formula
from quadlab.spec.automaton.construction import MAX_POWERSET_PROPS
from quadlab.spec.automaton.fsa import ALPHABETS, frozen_table, powerset_letters
from quadlab.spec.buchi.fragment import Mission, classify
from quadlab.spec.scltl import Formula, atoms, holds_on_letter

__all__ = ["BuchiAutomaton", "buchi_from_formula", "buchi_from_mission"]


@dataclass(frozen=True, eq=False)
class BuchiAutomaton:
    """A complete deterministic automaton with state-based generalised Büchi acceptance.

    The vocabulary is the co-safe automaton's (:class:`quadlab.spec.automaton.FSA`):
    ``number_of_states`` (``states``: its deprecated old name), ``initial``, ``props``, ``alphabet``,
    ``delta``, ``labels``, ``formula``; plus ``acceptance_sets`` (tuple of
    frozensets of states) and ``set_names`` (what each set means).  No state ends
    the mission, so ``accepting`` is empty: the product built from it has no
    final state.
    """

    number_of_states: int
    initial: int
    props: tuple[str, ...]
    alphabet: tuple[frozenset[str], ...]
    delta: np.ndarray
    acceptance_sets: tuple[frozenset[int], ...]
    set_names: tuple[str, ...]
    formula: str
    labels: tuple[str, ...]
    sink: int | None = None

    def __post_init__(self):
        delta = frozen_table(np.asarray(self.delta, dtype=np.int64))
        if delta.shape != (self.number_of_states, len(self.alphabet)):
            raise ValueError(f"delta has shape {delta.shape}, expected {(self.number_of_states, len(self.alphabet))}")
        if len(self.set_names) != len(self.acceptance_sets) or not self.acceptance_sets:
            raise ValueError("one name per acceptance set, and at least one set")
        object.__setattr__(self, "delta", delta)

    # the letters work exactly as on the co-safe automaton (its methods, reused)
    _letter_map = FSA.__dict__["_letter_map"]
    alphabet_kind = FSA.__dict__["alphabet_kind"]

    def letter_index(self, letter: str | Iterable[str]) -> int:
        """Column of ``letter`` in ``delta`` (:meth:`FSA.letter_index`)."""
        return FSA.letter_index(self, letter)  # type: ignore[arg-type]

    def letter_text(self, j: int) -> str:
        return FSA.letter_text(self, j)  # type: ignore[arg-type]

    def step(self, q: int, letter: str | Iterable[str]) -> int:
        """The successor of ``q`` on ``letter``."""
        return FSA.step(self, q, letter)  # type: ignore[arg-type]

    def run(self, word: Iterable) -> list[int]:
        """The states on ``word``, the initial first."""
        return FSA.run(self, word)  # type: ignore[arg-type]

    states = FSA.__dict__["states"]  # deprecated: number_of_states

    @property
    def number_of_transitions(self) -> int:
        """States x letters, as the co-safe automaton counts them."""
        return self.number_of_states * len(self.alphabet)

    @property
    def accepting(self) -> frozenset[int]:
        """No state ends a persistent mission (what the product reads as ``final``)."""
        return frozenset()

    @property
    def acceptance_name(self) -> str:
        """The HOA ``acc-name``: ``Buchi`` or ``generalized-Buchi k``."""
        k = len(self.acceptance_sets)
        return "Buchi" if k == 1 else f"generalized-Buchi {k}"

    @cached_property
    def acceptance_mask(self) -> np.ndarray:
        """``mask[i, q]``: state ``q`` is in acceptance set ``i`` (read-only)."""
        m = np.zeros((len(self.acceptance_sets), self.number_of_states), dtype=bool)
        for i, s in enumerate(self.acceptance_sets):
            m[i, sorted(s)] = True
        m.setflags(write=False)
        return m

    def accepts_lasso(self, prefix: Sequence, loop: Sequence) -> bool:
        """Whether the infinite word ``prefix loop^omega`` is accepted."""
        if not len(loop):
            raise InputError("the loop of a lasso word must not be empty")
        q = self.initial
        for a in prefix:
            q = int(self.delta[q, self.letter_index(a)])
        cols = [self.letter_index(a) for a in loop]
        seen: dict[tuple[int, int], int] = {}
        trace: list[int] = []
        i = 0
        while (q, i) not in seen:
            seen[(q, i)] = len(trace)
            q = int(self.delta[q, cols[i]])
            trace.append(q)
            i = (i + 1) % len(cols)
        cycle = set(trace[seen[(q, i)]:])
        return all(cycle & s for s in self.acceptance_sets)

    def __repr__(self):
        return (f"BuchiAutomaton(formula={self.formula!r}, states={self.number_of_states}, "
                f"acceptance={self.acceptance_name!r}, props={self.props!r})")


def buchi_from_formula(formula: str | Formula, props: Iterable[str] | None = None, alphabet: str = "singleton", *,
                       max_states: int = DEFAULT_MAX_STATES) -> BuchiAutomaton:
    """The deterministic generalised Büchi automaton of a persistent mission.

    Raises
    ------
    FormulaError
        For a syntax error or a formula outside the fragment; an scLTL formula is
        refused too (it has the co-safe automaton).
    AutomatonTooLarge
        Past ``max_states`` states.
    """
    mission = classify(formula)
    if not mission.persistent:
        raise InputError(f"{mission.formula.text!r} is co-safe: it has the co-safe automaton (fsa_from_formula)")
    return buchi_from_mission(mission, props, alphabet, max_states=max_states)


def _letters(props: tuple[str, ...], alphabet: str) -> tuple[frozenset[str], ...]:
    if alphabet not in ALPHABETS:
        raise InputError(f"alphabet must be one of {', '.join(ALPHABETS)}, got {alphabet!r}")
    if alphabet == "powerset":
        if len(props) > MAX_POWERSET_PROPS:
            raise AutomatonTooLarge(f"the powerset alphabet over {len(props)} propositions has 2^{len(props)} letters "
                                    f"(limit 2^{MAX_POWERSET_PROPS}); use the singleton alphabet")
        return powerset_letters(props)
    return tuple(frozenset((p,)) for p in props)


def buchi_from_mission(mission: Mission, props: Iterable[str] | None = None, alphabet: str = "singleton", *,
                       max_states: int = DEFAULT_MAX_STATES) -> BuchiAutomaton:
    """:func:`buchi_from_formula` for an already classified persistent mission."""
    f = mission.formula
    text = f.text
    props = atoms(f) if props is None else check_props(props)
    letters = _letters(props, alphabet)
    n_letters = len(letters)
    co = (fsa_from_formula(" & ".join(f"({c.text})" for c in mission.co_safe), props, alphabet, max_states=max_states)
          if mission.co_safe else None)
    inv = [fsa_from_formula(f"F !({s.text})", props, alphabet, max_states=max_states) for s in mission.invariants]
    rec = [[holds_on_letter(g, a) for a in letters] for g in mission.recurrences]
    resp = [([holds_on_letter(p, a) for a in letters], [holds_on_letter(q, a) for a in letters]) for p, q in mission.responses]

    def successor(s: tuple, j: int) -> tuple | None:
        c = None if co is None else int(co.delta[s[0], j])
        if co is not None and c == co.sink:
            return None
        qs = tuple(int(A.delta[q, j]) for A, q in zip(inv, s[1]))
        if any(q in A.accepting for A, q in zip(inv, qs)):
            return None
        bits = tuple(r[j] for r in rec)
        pend = tuple((pb or p[j]) and not q[j] for (p, q), pb in zip(resp, s[3]))
        return (c, qs, bits, pend)

    init = (None if co is None else co.initial, tuple(A.initial for A in inv), (False,) * len(rec), (False,) * len(resp))
    index: dict = {init: 0}
    order: list = [init]
    rows: list[list[int]] = []
    SINK = -1
    k = 0
    while k < len(order):
        row = []
        for j in range(n_letters):
            t = successor(order[k], j)
            if t is None:
                row.append(SINK)
                continue
            if t not in index:
                if len(index) >= max_states:
                    raise AutomatonTooLarge(f"the automaton of {text!r} exceeds {max_states} states "
                                            f"(raise the limit with --max-states)")
                index[t] = len(order)
                order.append(t)
            row.append(index[t])
        rows.append(row)
        k += 1
    n = len(order)
    delta = np.array(rows, dtype=np.int64).reshape(n, n_letters)
    sink = None
    if (delta == SINK).any():
        sink = n
        delta = np.where(delta == SINK, sink, delta)
        delta = np.vstack([delta, np.full((1, n_letters), sink, dtype=np.int64)])
    sets, names = [], []
    for i, g in enumerate(mission.recurrences):
        sets.append(frozenset(q for q, s in enumerate(order) if s[2][i]))
        names.append(f"G F {g.text}")
    for i, (p, q) in enumerate(mission.responses):
        sets.append(frozenset(k for k, s in enumerate(order) if not s[3][i]))
        names.append(f"G ({p.text} -> F {q.text})")
    if co is not None:
        sets.append(frozenset(q for q, s in enumerate(order) if s[0] in co.accepting))
        names.append(co.formula)
    if not sets:
        sets.append(frozenset(range(n)))
        names.append("never violated")
    labels = [_label(s, mission, co) for s in order] + (["false"] if sink is not None else [])
    return BuchiAutomaton(len(labels), 0, props, letters, delta, tuple(sets), tuple(names), text, tuple(labels), sink)


def _label(s: tuple, mission: Mission, co: FSA | None) -> str:
    """What state ``s`` still waits for, in words (``ok`` when nothing)."""
    parts = []
    if co is not None and s[0] not in co.accepting:
        parts.append(co.labels[s[0]])
    parts += [f"seen {g.text}" for g, b in zip(mission.recurrences, s[2]) if b]
    parts += [f"wait {q.text}" for (_, q), b in zip(mission.responses, s[3]) if b]
    return "; ".join(parts) or "ok"
