"""Exports of a :class:`BuchiAutomaton`: a terminal table, Graphviz DOT, JSON data, HOA v1.

The guards and the escaping are those of the co-safe automaton's exports
(:mod:`quadlab.spec.automaton.formats`).

Examples
--------
>>> from quadlab.spec.buchi import buchi_from_formula
>>> print(to_hoa(buchi_from_formula("G F a", ["a", "b"])))
HOA: v1
name: "G F a"
tool: "quadlab"
States: 2
Start: 0
AP: 2 "a" "b"
acc-name: Buchi
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels state-acc deterministic
--BODY--
State: 0 "ok"
[0&!1] 1
[!0&1] 0
State: 1 "seen a" {0}
[0&!1] 1
[!0&1] 0
--END--
"""

from __future__ import annotations

from quadlab.spec.automaton.formats import _edges, _guard, _quote, dot_text
from quadlab.spec.buchi.buchi_automaton import BuchiAutomaton
from quadlab.spec.scltl import printable

__all__ = ["format_table", "to_dot", "to_hoa", "to_json"]


def _marks(B: BuchiAutomaton, q: int) -> list[int]:
    return [i for i, s in enumerate(B.acceptance_sets) if q in s]


def to_hoa(B: BuchiAutomaton) -> str:
    """HOA v1 text: state-based acceptance ``Inf(0)&...&Inf(k-1)``, one edge per state and letter."""
    n_ap = len(B.props)
    labels = ["t" if n_ap == 0 else "&".join(str(i) if p in a else f"!{i}" for i, p in enumerate(B.props))
              for a in B.alphabet]
    k = len(B.acceptance_sets)
    props = ["trans-labels", "explicit-labels", "state-acc", "deterministic"]
    if B.alphabet_kind == "powerset":
        props.append("complete")
    out = ["HOA: v1", f"name: {_quote(B.formula)}", 'tool: "quadlab"', f"States: {B.number_of_states}", f"Start: {B.initial}",
           f"AP: {n_ap}" + "".join(" " + _quote(p) for p in B.props), f"acc-name: {B.acceptance_name}",
           f"Acceptance: {k} " + "&".join(f"Inf({i})" for i in range(k)), "properties: " + " ".join(props), "--BODY--"]
    for q in range(B.number_of_states):
        marks = _marks(B, q)
        mark = (" {" + " ".join(map(str, marks)) + "}") if marks else ""
        out.append(f"State: {q} {_quote(B.labels[q])}{mark}")
        out += [f"[{labels[j]}] {t}" for j, t in enumerate(B.delta[q].tolist())]
    out.append("--END--")
    return "\n".join(out)


def to_json(B: BuchiAutomaton) -> dict:
    """Plain data: one transition per state and letter, and the acceptance sets."""
    letters = [[p for p in B.props if p in a] for a in B.alphabet]
    return {
        "states": B.number_of_states,
        "initial": B.initial,
        "acceptance": B.acceptance_name,
        "acceptance_sets": [sorted(s) for s in B.acceptance_sets],
        "acceptance_set_names": list(B.set_names),
        "props": list(B.props),
        "transitions": [{"from": q, "letter": letters[j], "to": int(t)}
                        for q in range(B.number_of_states) for j, t in enumerate(B.delta[q].tolist())],
    }


def to_dot(B: BuchiAutomaton) -> str:
    """Graphviz DOT: each state lists its acceptance sets; the sink is dashed."""
    def marks(q: int) -> tuple[str, bool]:
        sets = _marks(B, q)
        return (("\\n{" + ",".join(map(str, sets)) + "}") if sets else "", bool(sets))

    return dot_text(B, "Buchi", f"{B.formula}  ({B.acceptance_name})", marks)


def format_table(B: BuchiAutomaton, max_columns: int = 16) -> str:
    """A transition table for the terminal (``>`` initial, ``x`` the rejecting sink,
    ``{i,..}`` the acceptance sets of each state)."""
    head = (f"Büchi automaton for {printable(B.formula)}  [{B.acceptance_name} acceptance, {B.alphabet_kind} alphabet, "
            f"{B.number_of_states} state{'s' if B.number_of_states != 1 else ''}]")
    names = [(">" if q == B.initial else " ") + ("x" if q == B.sink else " ") + f" {q}" for q in range(B.number_of_states)]
    sets = ["{" + ",".join(map(str, _marks(B, q))) + "}" for q in range(B.number_of_states)]
    w0 = max([len("state")] + [len(s) for s in names])
    w1 = max([len("sets")] + [len(s) for s in sets])
    lines = [head]
    if len(B.alphabet) <= max_columns:
        cols = [B.letter_text(j) for j in range(len(B.alphabet))]
        width = [max(len(c), len(str(B.number_of_states - 1))) for c in cols]
        lines.append("  ".join(["state".ljust(w0), "sets".ljust(w1)] + [c.rjust(w) for c, w in zip(cols, width)]
                               + [" waiting for"]))
        for q in range(B.number_of_states):
            cells = [str(t).rjust(w) for t, w in zip(B.delta[q].tolist(), width)]
            lines.append("  ".join([names[q].ljust(w0), sets[q].ljust(w1)] + cells + [" " + B.labels[q]]))
    else:
        lines.append(f"{'state'.ljust(w0)}  {'sets'.ljust(w1)}  waiting for, then one line per successor: guard -> state")
        for q in range(B.number_of_states):
            lines.append(f"{names[q].ljust(w0)}  {sets[q].ljust(w1)}  {B.labels[q]}")
            lines += [f"{'':{w0}}    {_guard(B, js)} -> {t}" for t, js in _edges(B, q)]  # type: ignore[arg-type]
    lines.append("acceptance sets: " + "; ".join(f"{i}: {printable(s)}" for i, s in enumerate(B.set_names)))
    lines.append("(> initial, x rejecting sink; a run is accepted iff it visits every set infinitely often)")
    return "\n".join(lines)
