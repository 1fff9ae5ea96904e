"""A persistent mission checked by Storm's LTL model checking on the MDP of ``T`` (cross-checks only).

:func:`mdp_of_T` writes the MDP of the transition system itself (no product, no
Büchi automaton): one state per ``(region, property)``, one command per state
and action, drawing the property shown at the target region, a start state
drawing the initial region's property, and one label per property.
:func:`storm_max_probability` checks ``Pmax=? [X phi]`` from the start state
with exact arithmetic (the ``X``: the word starts with the initial region's
property, shown after the start state).  stormpy 2.0 bundles Spot for LTL.
"""

from __future__ import annotations

from fractions import Fraction

from quadlab.io.writing import write_text
from quadlab.spec.scltl import Formula, parse

__all__ = ["mdp_of_T", "prism_ltl", "storm_max_probability"]


def prism_ltl(f: Formula | str) -> str:
    """The formula in Storm's LTL syntax (atoms as labels, ``a -> b`` as ``!(a) | b``).

    >>> prism_ltl("F a & G !b")
    '((F ("a")) & (G ((!("b")))))'
    """
    f = parse(f) if isinstance(f, str) else f
    out: list[str] = []
    stack: list = [f]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
        elif item.op == "atom":
            out.append(f'"{item.name}"')
        elif item.op in ("true", "false"):
            out.append(item.op)
        elif len(item.args) == 1:
            # the whole of "F (x)" in parentheses: in Storm's grammar a temporal operator takes
            # everything after it ("F a & b" is "F (a & b)")
            stack.extend(["))", item.operand, "(" + {"!": "!", "X": "X ", "F": "F ", "G": "G "}[item.op] + "("])
        elif item.op == "->":
            stack.extend([")", item.right, " | ", ")", item.left, "(!("])
        else:
            stack.extend([")", item.right, f" {item.op} ", item.left, "("])
    return "".join(out)


def mdp_of_T(T, env) -> str:
    """PRISM text of the MDP of ``T`` (every region of ``env`` written with probabilities
    or deterministic; an adversarial region is a game, which this does not take)."""
    prob = {}
    for r in env.regions:
        if r.probabilities is None and len(r.properties) > 1:
            raise ValueError(f"region {r.id} is adversarial: Storm's Python bindings take no games")
        for i, p in enumerate(r.properties):
            prob[(r.id, p)] = Fraction(1) if r.probabilities is None else Fraction(r.probabilities[i])
    n = len(T.states)
    lines = ["mdp", "module m", f"  s : [0..{n}] init {n};"]
    for k, q in enumerate(T.states):
        for a in T.enabled(q):
            upd = " + ".join(f"{prob[q2]}:(s'={T.state_index[q2]})" for q2 in T.post(q, a))
            lines.append(f"  [] s={k} -> {upd};")
    lines.append(f"  [] s={n} -> " + " + ".join(f"{prob[T.state(k)]}:(s'={k})" for k in T.initial.tolist()) + ";")
    lines.append("endmodule")
    for p in T.props:
        ks = [k for k, q in enumerate(T.states) if q[1] == p]
        lines.append(f'label "{p}" = ' + (" | ".join(f"s={k}" for k in ks) if ks else "false") + ";")
    return "\n".join(lines) + "\n"


def storm_max_probability(T, env, formula: Formula | str, path) -> float:
    """Storm's ``Pmax=? [X formula]`` on the MDP of ``T`` (exact arithmetic), written to ``path``."""
    import stormpy
    import stormpy.environments

    write_text(path, mdp_of_T(T, env))
    prog = stormpy.parse_prism_program(str(path))
    props = stormpy.parse_properties(f"Pmax=? [X ({prism_ltl(formula)})]", prog)
    model = stormpy.build_model[stormpy.Rational](prog, props)
    res = stormpy.model_checking(model, props[0], environment=stormpy.environments.exact())
    return float(Fraction(str(res.get_value(model.initial_states[0]))))
