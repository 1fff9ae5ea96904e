"""The whole of Sec. III in one call: environment -> E -> T -> A -> P -> mu* -> C.

Examples
--------
>>> from quadlab import synthesize
>>> s = synthesize("data/surveillance.yaml")
>>> s.sizes()["product"]
{'states': 60, 'transitions': 409}
>>> round(s.policy.worst_case, 3), s.first_action
(9.631, ('r5', 'r1'))
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import networkx as nx

from .automaton import DEFAULT_MAX_STATES, FSA, fsa_from_formula
from .control_automaton import ControlAutomaton
from .environment import Environment, load_environment
from .environment_graph import environment_graph
from .policy import Policy, value_iteration, witness
from .product import ProductAutomaton, product
from .scltl import FormulaError, check_co_safe, parse, unknown_atoms
from .transition_system import TransitionSystem, transition_system

__all__ = ["Synthesis", "synthesize", "UnknownAtomsWarning"]


class UnknownAtomsWarning(UserWarning):
    """The formula names propositions that no region of the environment shows."""


@dataclass
class Synthesis:
    """Every object of the paper's pipeline for one environment and mission."""

    environment: Environment
    formula: str
    acceptance: str
    graph: nx.Graph  # E
    ts: TransitionSystem  # T
    fsa: FSA  # A
    product: ProductAutomaton  # P
    policy: Policy  # mu_P*
    control_automaton: ControlAutomaton  # C
    timings: dict = field(default_factory=dict)
    unknown_atoms: tuple[str, ...] = ()

    @property
    def first_action(self) -> tuple[str, str] | None:
        """The action taken from the worst initial state (the start of the plan)."""
        P = self.product
        if not len(P.initial):
            return None
        worst = max(P.initial, key=lambda k: self.policy.values[k])
        return self.policy.action(int(worst))

    def sizes(self) -> dict:
        return {
            "ts": {"states": len(self.ts.states), "transitions": self.ts.number_of_transitions},
            "fsa": {"states": int(self.fsa.states), "transitions": int(self.fsa.states) * len(self.fsa.alphabet)},
            "product": {"states": self.product.number_of_states, "transitions": self.product.number_of_transitions},
        }

    def witness(self):
        return witness(self.policy)

    def summary(self) -> dict:
        """The JSON summary that ``quadlab synthesize --json`` prints."""
        wc = self.policy.worst_case
        fa = self.first_action
        return {
            "formula": self.formula,
            "acceptance": self.acceptance,
            "sizes": self.sizes(),
            "worst_case_distance": round(wc, 9) if self.policy.realizable else None,
            "value_iteration_iterations": self.policy.iterations,
            "first_action": list(fa) if fa and self.policy.realizable else None,
            "realizable": self.policy.realizable,
        }


def synthesize(
    env: Environment | str | Path,
    formula: str | None = None,
    *,
    acceptance: str = "informative",
    alphabet: str = "singleton",
    strict: bool = False,
    max_states: int = DEFAULT_MAX_STATES,
    graph: nx.Graph | None = None,
    thr: float = 0.0,
) -> Synthesis:
    """Compute the optimal satisfying control policy for a mission (Prob. II.2).

    Parameters
    ----------
    env : Environment or path to an environment YAML file.
    formula : scLTL mission; default: the environment file's ``mission``.
    acceptance : ``"informative"`` (the paper's automaton) or ``"tight"``.
    alphabet : ``"singleton"`` or ``"powerset"`` letters for the automaton.
    strict : raise instead of warning when the formula names properties that no
        region shows.
    max_states : the automaton's state limit (``fsa_from_formula``; the
        command's ``--max-states``).
    graph : a precomputed environment graph ``E``.
    thr : value-iteration threshold.

    Raises
    ------
    FormulaError
        Syntax errors, formulas that are not co-safe, or (with ``strict``)
        unknown propositions; the message gives the position.
    """
    if not isinstance(env, Environment):
        env = load_environment(env)
    if formula is None:
        if not env.mission:
            raise FormulaError("", 0, f"{env.source}: no formula given and the environment has no 'mission'")
        formula = env.mission
    timings = {}
    t0 = time.perf_counter()
    tree = check_co_safe(parse(formula))
    unknown = unknown_atoms(tree, env.properties)
    if unknown:
        msg = f"the formula names {', '.join(unknown)}, which no region of {env.name} shows"
        if strict:
            first = next(n for n in parse(formula).walk() if n.op == "atom" and n.name in unknown)
            raise FormulaError(formula, first.pos or 0, msg, length=len(unknown[0]))
        warnings.warn(msg, UnknownAtomsWarning, stacklevel=2)
    E = graph if graph is not None else environment_graph(env)
    t1 = time.perf_counter()
    T = transition_system(env, E)
    t2 = time.perf_counter()
    A = fsa_from_formula(formula, props=env.properties, alphabet=alphabet, acceptance=acceptance, max_states=max_states)
    t3 = time.perf_counter()
    P = product(T, A)
    t4 = time.perf_counter()
    mu = value_iteration(P, thr=thr)
    t5 = time.perf_counter()
    C = ControlAutomaton(mu)
    timings.update(
        {"environment_graph": t1 - t0, "transition_system": t2 - t1, "automaton": t3 - t2, "product": t4 - t3, "value_iteration": t5 - t4}
    )
    return Synthesis(env, formula, acceptance, E, T, A, P, mu, C, timings, unknown)
