"""The whole of Sec. III in one call: environment -> E -> T -> A -> P -> mu* -> C.

Examples
--------
>>> from quadlab import synthesize
>>> s = synthesize("data/surveillance.yaml")
>>> s.sizes()["product"]
{'states': 60, 'transitions': 409}
>>> round(s.policy.worst_case, 3), s.first_action
(9.631, ('r5', 'r1'))

With probabilities (issue 9) the same call answers three more questions:

>>> m = synthesize("data/surveillance_probabilistic.yaml", objective="max-probability")
>>> m.summary()["model"], m.summary()["probability"]
('mdp', 1.0)
>>> b = synthesize("data/surveillance_probabilistic.yaml", objective="budget", budget=9.631)
>>> b.summary()["probability_within_budget"], b.summary()["budget_method"]
(1.0, 'exact')
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import networkx as nx

from quadlab.spec.automaton import DEFAULT_MAX_STATES, FSA, fsa_from_formula
from quadlab.controller.control_automaton import ControlAutomaton
from quadlab.environment.definition import Environment, load_environment
from quadlab.errors import InputError
from quadlab.abstraction.environment_graph import environment_graph
from quadlab.objectives.minmax import Policy, value_iteration, witness
from quadlab.product import ProductAutomaton, product
from quadlab.spec.scltl import FormulaError, check_co_safe, parse, unknown_atoms
from quadlab.abstraction.transition_system import TransitionSystem, transition_system

__all__ = ["OBJECTIVES", "ObjectiveError", "Synthesis", "synthesize", "UnknownAtomsWarning"]

#: The objectives of :func:`synthesize`; the paper's min-max policy is the default.
OBJECTIVES = ("worst-case", "max-probability", "expected-distance", "budget")


class ObjectiveError(InputError):
    """An unknown objective, or a budget given where it does not belong (or missing)."""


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
    objective: str = "worst-case"
    #: the objective's solution (quadlab.objectives.stochastic.StochasticPolicy); for
    #: worst-case on a probabilistic file, the min-max policy evaluated
    stochastic: object = None
    budget: float | None = None

    @property
    def first_action(self) -> tuple[str, str] | None:
        """The returned policy's first move when it does not depend on the
        initial observation (for the worst case: from the worst initial state)."""
        if self.objective == "worst-case":
            P = self.product
            if not len(P.initial):
                return None
            worst = max(P.initial, key=lambda k: self.policy.values[k])
            return self.policy.action(int(worst))
        moves = set(self.first_actions.values())
        return moves.pop() if len(moves) == 1 else None

    @property
    def first_actions(self) -> dict:
        """Per initial observation, the returned policy's first move (None: none)."""
        C = self.control_automaton
        out = {}
        for q in C.product.initial:
            out[C.label(int(q))[1]] = C.output(int(q))
        return out

    def sizes(self) -> dict:
        return {
            "ts": {"states": len(self.ts.states), "transitions": self.ts.number_of_transitions},
            "fsa": {"states": int(self.fsa.states), "transitions": int(self.fsa.states) * len(self.fsa.alphabet)},
            "product": {"states": self.product.number_of_states, "transitions": self.product.number_of_transitions},
        }

    def witness(self):
        return witness(self.policy)

    def chooser(self, seed=None, rng=None):
        """The sampled environment of a run, ``choose(run, region) -> observation``
        for ``control_automaton.run``: probabilistic regions drawn from their
        distributions, adversarial ones played by the objective's adversary
        (for worst-case: ``ControlAutomaton.worst_observation``)."""
        from quadlab.objectives.stochastic.sampling import chooser
        from quadlab.objectives.stochastic.solve import evaluate_policy

        sp = self.stochastic if self.stochastic is not None else evaluate_policy(self.product, self.policy.slot, "worst-case")
        return chooser(sp, self.control_automaton, seed=seed, rng=rng)

    def sample_run(self, seed=None, max_steps: int = 100_000):
        """One run of the control automaton against the sampled environment (it
        stops, unaccepted, where acceptance has probability 0)."""
        return self.control_automaton.run(choose=self.chooser(seed), max_steps=max_steps)

    @property
    def model(self) -> str:
        """``"nondeterministic"``, ``"mdp"`` or ``"game"``: what the file describes."""
        return getattr(self.environment, "model", "nondeterministic")

    @property
    def probability(self) -> float:
        """The probability of reaching acceptance under the returned policy."""
        if self.stochastic is None:
            return 1.0 if self.policy.realizable else 0.0
        return float(self.stochastic.probability)

    @property
    def expected_distance(self) -> float | None:
        """The expected distance under the returned policy (None: infinite)."""
        if self.stochastic is None:
            return self.policy.worst_case if self.policy.realizable else None
        return self.stochastic.expected_distance

    def summary(self) -> dict:
        """The JSON summary that ``quadlab synthesize --json`` prints."""
        wc = self.policy.worst_case
        worst = self.objective == "worst-case"
        fa = self.first_action
        out = {
            "formula": self.formula,
            "acceptance": self.acceptance,
            "sizes": self.sizes(),
            "worst_case_distance": round(wc, 9) if self.policy.realizable else None,
            "value_iteration_iterations": self.policy.iterations,
            "first_action": list(fa) if fa and (self.policy.realizable or not worst) else None,
            "realizable": self.policy.realizable,
            "objective": self.objective,
            "model": self.model,
            "probability": _round(self.probability),
            "expected_distance": _round(self.expected_distance),
            "solver_iterations": self.policy.iterations if self.stochastic is None or worst else int(self.stochastic.iterations),
        }
        if out["first_action"] is None and not worst:
            out["first_actions"] = {k: (list(v) if v else None) for k, v in self.first_actions.items()}
        if self.objective == "budget":
            B = self.stochastic.structure
            out.update(
                {
                    "budget": self.budget,
                    "probability_within_budget": out["probability"],
                    "budget_method": B.method,
                    "budget_resolution": B.resolution,
                    "sizes": {**out["sizes"], "budget_product": {"states": B.number_of_states, "transitions": B.number_of_transitions}},
                }
            )
        reason = getattr(self.stochastic, "reason", None)
        if reason and not worst:
            out["reason"] = reason
        return out


def _round(x):
    return None if x is None else round(float(x), 12)


def _solve_objective(objective, P, mu, budget, budget_resolution):
    """The objective's solution on ``P`` and the policy its control automaton runs."""
    from quadlab.objectives.stochastic import evaluate_policy, expected_distance, max_probability
    from quadlab.objectives.stochastic.budget_product import budget_policy, budget_product
    from quadlab.objectives.stochastic.sampling import objective_policy

    if objective == "worst-case":
        return evaluate_policy(P, mu.slot, "worst-case"), mu
    if objective == "max-probability":
        sp = max_probability(P)
    elif objective == "expected-distance":
        sp = expected_distance(P)
    else:
        sp = budget_policy(budget_product(P, budget, resolution=budget_resolution))
    return sp, objective_policy(sp)


def _check_objective(objective, budget, budget_resolution):
    if objective not in OBJECTIVES:
        raise ObjectiveError(f"--objective: {objective!r} is not one of {', '.join(OBJECTIVES)}")
    if objective == "budget":
        if budget is None:
            raise ObjectiveError("--budget: the budget objective needs a distance budget D (metres)")
        from quadlab.objectives.stochastic.budget_product import _check

        _check(budget, budget_resolution)
    else:
        if budget is not None:
            raise ObjectiveError(f"--budget: a budget applies only to --objective budget, not to {objective}")
        if budget_resolution is not None:
            raise ObjectiveError(f"budget_resolution: applies only to --objective budget, not to {objective}")


class PerceptionIgnoredWarning(UserWarning):
    """The environment's ``perception`` table is not used (sensing is not ``camera``)."""


def _sensed(env: Environment, sensing: str) -> Environment:
    """The environment synthesis plans against: as the camera reports it with ``sensing="camera"``."""
    if sensing not in ("projector", "camera"):
        raise InputError(f"sensing must be projector or camera, got {sensing!r}")
    if not getattr(env, "perception", None):
        return env
    if sensing == "camera":
        from quadlab.environment.perception import perceived_environment

        return perceived_environment(env)
    warnings.warn(f"{env.source}: perception: the camera's error model is ignored without sensing camera",
                  PerceptionIgnoredWarning, stacklevel=3)
    return env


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
    objective: str = "worst-case",
    budget: float | None = None,
    budget_resolution: float | None = None,
    sensing: str = "projector",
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
    objective : ``"worst-case"`` (the paper's min-max policy, default),
        ``"max-probability"``, ``"expected-distance"`` or ``"budget"`` (issue 9:
        probabilities from the file; adversarial regions play against the
        policy).  The paper's value iteration runs for every objective, so
        ``policy`` and ``worst_case_distance`` keep their meaning; the
        objective's solution is ``stochastic`` and ``control_automaton`` runs it.
    budget : the distance budget D (m) of ``objective="budget"`` (required there,
        refused elsewhere).
    budget_resolution : None (exact distances, default) or a resolution delta (m)
        for the discretised budget method (edge lengths rounded up, D down).
    sensing : ``"projector"`` (default) or ``"camera"``: with ``"camera"`` the
        policy plans against what the onboard camera reports, the file's
        ``perception`` table composed with the regions
        (:func:`quadlab.environment.perception.perceived_environment`); without
        it a table is ignored, with a warning.

    Raises
    ------
    FormulaError
        Syntax errors, formulas that are not co-safe, or (with ``strict``)
        unknown propositions; the message gives the position.
    """
    _check_objective(objective, budget, budget_resolution)
    if not isinstance(env, Environment):
        env = load_environment(env)
    env = _sensed(env, sensing)
    if formula is None:
        if not env.mission:
            raise InputError(f"{env.source}: mission: no formula given, and the environment has no 'mission' field")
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
    sp, run_policy = None, mu
    if objective != "worst-case" or getattr(env, "model", "nondeterministic") != "nondeterministic":
        sp, run_policy = _solve_objective(objective, P, mu, budget, budget_resolution)
    t6 = time.perf_counter()
    C = ControlAutomaton(run_policy)
    timings.update(
        {"environment_graph": t1 - t0, "transition_system": t2 - t1, "automaton": t3 - t2, "product": t4 - t3, "value_iteration": t5 - t4}
    )
    if sp is not None:
        timings["objective"] = t6 - t5
    return Synthesis(
        env, formula, acceptance, E, T, A, P, mu, C, timings, unknown, objective, sp, None if budget is None else float(budget)
    )
