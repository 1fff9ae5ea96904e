"""The same model in Storm, the probabilistic model checker (cross-checks only).

:func:`to_prism` writes a generic structure (an MDP: no adversarial slot) as a
PRISM program with one state variable: one command per slot, labelled by its
slot, with its distance as the reward ``"distance"`` of that command, and a
start state whose single zero-distance command draws the initial state (the
value "before the initial property is sensed").  :func:`storm_value` builds it
with stormpy (exact rational arithmetic by default) and checks one objective:

* ``max-probability``: ``Pmax=? [F "accepting"]``;
* ``expected-distance``: ``R{"distance"}min=? [F "accepting"]``;
* ``budget``: ``Pmax=? [F{"distance"}<=D "accepting"]``.

stormpy 2.0's bindings take no stochastic games, so this is for MDPs only.

Examples
--------
>>> import numpy as np
>>> from quadlab.structure import TransitionStructure
>>> S = TransitionStructure.from_successors(np.array([0, 1, 1]), np.array([1.5]), np.array([0, 2]), np.array([1, 0]),
...               np.array([0.5, 0.5]), np.array([0]), np.array([1.0]), np.array([False, True]))
>>> print(to_prism(S))  # doctest: +NORMALIZE_WHITESPACE
mdp
module m
  s : [0..2] init 2;
  [a0] s=0 -> 1/2:(s'=1) + 1/2:(s'=0);
  [start] s=2 -> 1:(s'=0);
endmodule
label "accepting" = s=1;
rewards "distance"
  [start] true : 0;
  [a0] true : 3/2;
endrewards
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from quadlab.io.writing import write_text
from quadlab.objectives import Objective, as_objective
from quadlab.structure import Arrays

__all__ = ["to_prism", "storm_value", "storm_model"]


def _num(x: float, denominator: int | None) -> str:
    f = Fraction(float(x)) if denominator is None else Fraction(float(x)).limit_denominator(denominator)
    return str(f.numerator) if f.denominator == 1 else f"{f.numerator}/{f.denominator}"


def to_prism(S, *, weights=None, denominator: int | None = 10**6) -> str:
    """PRISM text of an MDP structure; ``weights`` overrides the slot distances
    (e.g. whole units for a discretised budget); probabilities are written as
    fractions (``limit_denominator(denominator)``; None: the floats exactly)."""
    A = S if isinstance(S, Arrays) else Arrays.of(S)
    if A.adversarial.any():
        raise ValueError("Storm's Python bindings take no stochastic games")
    n = A.n
    w = A.slot_weight if weights is None else np.asarray(weights)
    lines = ["mdp", "module m", f"  s : [0..{n}] init {n};"]
    succ, prob, ptr = A.succ.tolist(), A.prob.tolist(), A.succ_ptr.tolist()
    for s, q in enumerate(A.slot_state.tolist()):
        if A.final[q]:
            continue
        upd = " + ".join(f"{_num(prob[e], denominator)}:(s'={succ[e]})" for e in range(ptr[s], ptr[s + 1]))
        lines.append(f"  [a{s}] s={q} -> {upd};")
    if A.initial_prob is None:
        raise ValueError("an adversarial initial state is a game")
    upd = " + ".join(f"{_num(p, denominator)}:(s'={q})" for q, p in zip(A.initial.tolist(), A.initial_prob.tolist()) if p > 0)
    lines.append(f"  [start] s={n} -> {upd};")
    lines.append("endmodule")
    fin = np.flatnonzero(A.final)
    lines.append('label "accepting" = ' + (" | ".join(f"s={q}" for q in fin.tolist()) if len(fin) else "false") + ";")
    lines.append('rewards "distance"')
    lines.append("  [start] true : 0;")
    for s, q in enumerate(A.slot_state.tolist()):
        if not A.final[q]:
            lines.append(f"  [a{s}] true : {_num(w[s], None if weights is None else 1)};")
    lines.append("endrewards")
    return "\n".join(lines) + "\n"


def storm_model(S, path, objective: Objective | str, *, budget=None, weights=None, exact: bool = True):
    """Write ``S`` to ``path`` as PRISM and build it in Storm with the objective's
    property (:meth:`~quadlab.objectives.Objective.storm_terms`; an objective or
    its name and ``budget``; a discretised :class:`~quadlab.objectives.Budget`
    writes the distances in units); returns ``(model, property)``."""
    import stormpy

    goal = as_objective(objective, budget=budget)
    prop, units = goal.storm_terms(Arrays.of(S).slot_weight)
    if weights is None:
        weights = units
    write_text(path, to_prism(S, weights=weights))
    prog = stormpy.parse_prism_program(str(path))
    props = stormpy.parse_properties(prop, prog)
    model = stormpy.build_model[stormpy.Rational](prog, props) if exact else stormpy.build_model(prog, props)
    return model, props[0]


def storm_value(S, path, objective: Objective | str, *, budget=None, weights=None, exact: bool = True) -> float:
    """Storm's value of ``objective`` at the start (inf for an infinite distance)."""
    import stormpy

    goal = as_objective(objective, budget=budget)
    model, prop = storm_model(S, path, goal, weights=weights, exact=exact)
    import stormpy.environments

    env = stormpy.environments.exact() if exact else stormpy.environments.default(model)
    res = stormpy.model_checking(model, prop, only_initial_states=goal.storm_only_initial, environment=env)
    v = res.get_value(model.initial_states[0])
    try:
        return float(v)
    except (TypeError, ValueError):
        s = str(v)
        if "inf" in s:
            return float("inf")
        return float(Fraction(s))
