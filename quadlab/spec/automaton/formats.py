"""Exports of an :class:`FSA`: Graphviz DOT, HOA, plain JSON data, a terminal table.

Edges are grouped by target and labelled with a Boolean guard over the
propositions that holds exactly on their letters.  Formula text is written
with its non-printable characters escaped.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from quadlab.spec.scltl import printable
from quadlab.spec.automaton.fsa import FSA

__all__ = ["DotState", "dot_elements", "dot_text", "edge_guards", "to_dot", "to_hoa", "to_json", "format_table"]


def _guard(fsa: FSA, letters: Sequence[int]) -> str:
    """Boolean guard over ``props`` that holds exactly on the given letters."""
    k = len(fsa.alphabet)
    if len(letters) == k:
        return "true"
    kind = fsa.alphabet_kind
    if kind == "singleton":                  # letters are mutually exclusive
        names = [fsa.letter_text(j) for j in letters]
        missing = [fsa.letter_text(j) for j in range(k) if j not in set(letters)]
        if len(missing) < len(names) and len(missing) == 1:
            return "!" + missing[0]
        if len(missing) < len(names) - 1:
            return "!(" + " | ".join(missing) + ")"
        return " | ".join(names)
    if kind == "powerset":
        cubes = _cover(frozenset(letters), list(range(len(fsa.props))))
        return " | ".join(" & ".join((fsa.props[v] if val else "!" + fsa.props[v])
                                     for v, val in c) or "true" for c in cubes)
    return " | ".join(fsa.letter_text(j) for j in letters)


def _cover(masks: frozenset[int], bits: list[int]) -> list[list[tuple[int, bool]]]:
    """Cubes covering a set of full assignments (Shannon expansion, merging don't-cares)."""
    if not masks:
        return []
    if len(masks) == 1 << len(bits):
        return [[]]
    v, rest = bits[0], bits[1:]
    b = 1 << v
    ones = frozenset(m & ~b for m in masks if m & b)
    zeros = frozenset(m for m in masks if not m & b)
    if ones == zeros:
        return _cover(zeros, rest)
    return ([[(v, True)] + c for c in _cover(ones, rest)]
            + [[(v, False)] + c for c in _cover(zeros, rest)])


def _edges(fsa: FSA, q: int) -> list[tuple[int, list[int]]]:
    """Edges leaving ``q`` as ``(target, [letter indices])``, in letter order."""
    groups: dict[int, list[int]] = {}
    for j, t in enumerate(fsa.delta[q].tolist()):
        groups.setdefault(t, []).append(j)
    return list(groups.items())


def edge_guards(fsa: FSA) -> dict[tuple[int, int], str]:
    """``{(q, q2): guard}``: all letters from ``q`` to ``q2`` merged into one guard.

    Examples
    --------
    >>> from quadlab.spec.automaton import fsa_from_formula
    >>> g = edge_guards(fsa_from_formula("F a", props=["a", "b"]))
    >>> sorted(g.values())
    ['a', 'b', 'true']
    """
    return {(q, t): guard for q, t, guard in dot_elements(fsa)[1]}


def _escape(s: str) -> str:
    return printable(s.replace("\n", " ")).replace("\\", "\\\\").replace('"', '\\"')


def _quote(s: str) -> str:
    return '"' + _escape(s) + '"'


def to_dot(fsa: FSA) -> str:
    """Graphviz DOT text: double circles accept, the sink is dashed, edges carry guards.

    Examples
    --------
    >>> from quadlab.spec.automaton import fsa_from_formula
    >>> print(to_dot(fsa_from_formula("F a", ["a", "b"])))
    digraph FSA {
      rankdir=LR;
      label="F a  (informative)";
      labelloc=t;
      node [shape=circle];
      __start [shape=point, label=""];
      __start -> q0;
      q0 [label="0\\nF a"];
      q1 [label="1\\ntrue", shape=doublecircle];
      q0 -> q1 [label="a"];
      q0 -> q0 [label="b"];
      q1 -> q1 [label="true"];
    }
    """
    return dot_text(fsa, "FSA", f"{fsa.formula}  ({fsa.acceptance})")


class DotState(NamedTuple):
    """One state as both DOT stylings draw it (:func:`dot_text` for the CLI,
    :func:`quadlab.viz.automaton_figure.automaton_dot` for the figures)."""

    q: int
    waiting: str  #: what the state waits for (``aut.labels[q]``)
    marks: str  #: extra text under it (a Büchi state's acceptance sets), or ""
    accepting: bool
    sink: bool


def dot_elements(aut: Any, marks: Callable[[int], tuple[str, bool]] | None = None,
                 ) -> tuple[list[DotState], list[tuple[int, int, str]]]:
    """The one builder of an automaton's drawing: its states, and one edge
    ``(q, t, guard)`` per pair of states with all their letters merged into one
    guard.  ``marks(q)`` gives a state's extra text and whether it accepts
    (default: no text, accepting iff ``q in aut.accepting``).

    >>> from quadlab.spec.automaton import fsa_from_formula
    >>> states, edges = dot_elements(fsa_from_formula("F a", ["a", "b"]))
    >>> [(s.q, s.accepting) for s in states], edges
    ([(0, False), (1, True)], [(0, 1, 'a'), (0, 0, 'b'), (1, 1, 'true')])
    """
    mark = marks or (lambda q: ("", q in aut.accepting))
    states = [DotState(q, aut.labels[q], *mark(q), q == aut.sink) for q in range(aut.number_of_states)]
    edges = [(q, t, _guard(aut, js)) for q in range(aut.number_of_states) for t, js in _edges(aut, q)]
    return states, edges


def dot_text(aut: Any, graph: str, title: str, marks: Callable[[int], tuple[str, bool]] | None = None) -> str:
    """The plain DOT styling of :func:`dot_elements` (the co-safe :class:`FSA` or a
    Büchi automaton): a start arrow, each state's number and what it waits for,
    doubled where it accepts, the sink dashed, edges labelled with their guards."""
    lines = [f"digraph {graph} {{", "  rankdir=LR;", f"  label={_quote(title)};", "  labelloc=t;",
             "  node [shape=circle];", '  __start [shape=point, label=""];', f"  __start -> q{aut.initial};"]
    states, edges = dot_elements(aut, marks)
    for s in states:
        attrs = [f'label="{s.q}\\n{_escape(s.waiting)}{s.marks}"']
        if s.accepting:
            attrs.append("shape=doublecircle")
        if s.sink:
            attrs.append("style=dashed")
        lines.append(f"  q{s.q} [{', '.join(attrs)}];")
    lines += [f"  q{q} -> q{t} [label={_quote(guard)}];" for q, t, guard in edges]
    lines.append("}")
    return "\n".join(lines)


def to_hoa(fsa: FSA) -> str:
    """Hanoi Omega-Automata (v1) text, readable by Spot and Owl.

    Finite-word acceptance follows the usual convention for co-safe
    automata: Büchi acceptance (``Inf(0)``) with the accepting states marked
    ``{0}``; they are absorbing (self-loops), so an infinite word is accepted
    iff one of its prefixes is.  There is one explicit edge per state and
    letter, labelled by the letter's full minterm over the AP indices
    (``props`` order).  With the singleton alphabet the automaton is
    incomplete over ``2^AP`` (only singleton letters have edges).

    Raises
    ------
    ValueError
        If an accepting state is not absorbing (never for automata built here).

    Examples
    --------
    >>> from quadlab.spec.automaton import fsa_from_formula
    >>> print(to_hoa(fsa_from_formula("F a", ["a", "b"])))
    HOA: v1
    name: "F a"
    tool: "quadlab"
    States: 2
    Start: 0
    AP: 2 "a" "b"
    acc-name: Buchi
    Acceptance: 1 Inf(0)
    properties: trans-labels explicit-labels state-acc deterministic
    --BODY--
    State: 0 "F a"
    [0&!1] 1
    [!0&1] 0
    State: 1 "true" {0}
    [0&!1] 1
    [!0&1] 1
    --END--
    """
    for q in fsa.accepting:
        if not (fsa.delta[q] == q).all():
            raise ValueError(f"accepting state {q} is not absorbing: the Büchi reading of "
                             f"the HOA output would not match finite-word acceptance")
    n_ap = len(fsa.props)
    index = {p: i for i, p in enumerate(fsa.props)}
    labels = []
    for a in fsa.alphabet:
        if n_ap == 0:
            labels.append("t")
        else:
            labels.append("&".join(str(i) if p in a else f"!{i}" for p, i in index.items()))
    props = ["trans-labels", "explicit-labels", "state-acc", "deterministic"]
    if fsa.alphabet_kind == "powerset":
        props.append("complete")
    out = ["HOA: v1", f"name: {_quote(fsa.formula)}", 'tool: "quadlab"',
           f"States: {fsa.number_of_states}", f"Start: {fsa.initial}",
           f"AP: {n_ap}" + "".join(" " + _quote(p) for p in fsa.props),
           "acc-name: Buchi", "Acceptance: 1 Inf(0)",
           "properties: " + " ".join(props), "--BODY--"]
    for q in range(fsa.number_of_states):
        mark = " {0}" if q in fsa.accepting else ""
        out.append(f"State: {q} {_quote(fsa.labels[q])}{mark}")
        for j, t in enumerate(fsa.delta[q].tolist()):
            out.append(f"[{labels[j]}] {t}")
    out.append("--END--")
    return "\n".join(out)


def to_json(fsa: FSA) -> dict:
    """Plain-data form: one transition per state and letter of the alphabet.

    Examples
    --------
    >>> from quadlab.spec.automaton import fsa_from_formula
    >>> to_json(fsa_from_formula("F a"))
    {'states': 2, 'initial': 0, 'accepting': [1], 'props': ['a'], 'transitions': [{'from': 0, 'letter': ['a'], 'to': 1}, {'from': 1, 'letter': ['a'], 'to': 1}]}
    """
    letters = [[p for p in fsa.props if p in a] for a in fsa.alphabet]
    return {
        "states": fsa.number_of_states,
        "initial": fsa.initial,
        "accepting": sorted(fsa.accepting),
        "props": list(fsa.props),
        "transitions": [{"from": q, "letter": list(letters[j]), "to": int(t)}
                        for q in range(fsa.number_of_states)
                        for j, t in enumerate(fsa.delta[q].tolist())],
    }


def format_table(fsa: FSA, max_columns: int = 16) -> str:
    """A transition table for the terminal.

    One column per letter when there are at most ``max_columns`` letters,
    otherwise one line per state listing ``guard -> target``.  Markers:
    ``>`` initial, ``*`` accepting, ``x`` rejecting sink.
    """
    kind = fsa.alphabet_kind
    head = (f"FSA for {printable(fsa.formula)}  [{fsa.acceptance} acceptance, {kind} alphabet, "
            f"{fsa.number_of_states} state{'s' if fsa.number_of_states != 1 else ''}]")
    sink = fsa.sink

    def name(q: int) -> str:
        mark = ">" if q == fsa.initial else " "
        mark += "*" if q in fsa.accepting else ("x" if q == sink else " ")
        return f"{mark} {q}"

    names = [name(q) for q in range(fsa.number_of_states)]
    w0 = max([len("state")] + [len(s) for s in names])
    lines = [head]
    if len(fsa.alphabet) <= max_columns:
        cols = [fsa.letter_text(j) for j in range(len(fsa.alphabet))]
        width = [max(len(c), len(str(fsa.number_of_states - 1))) for c in cols]
        lines.append("  ".join(["state".ljust(w0)] + [c.rjust(w) for c, w in zip(cols, width)]
                               + [" formula"]))
        for q in range(fsa.number_of_states):
            cells = [str(t).rjust(w) for t, w in zip(fsa.delta[q].tolist(), width)]
            lines.append("  ".join([names[q].ljust(w0)] + cells + [" " + fsa.labels[q]]))
    else:
        lines.append(f"{'state'.ljust(w0)}  formula, then one line per successor: guard -> state")
        for q in range(fsa.number_of_states):
            lines.append(f"{names[q].ljust(w0)}  {fsa.labels[q]}")
            for t, js in _edges(fsa, q):
                lines.append(f"{'':{w0}}    {_guard(fsa, js)} -> {t}")
    lines.append("(> initial, * accepting, x rejecting sink)")
    return "\n".join(lines)
