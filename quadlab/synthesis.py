"""The whole of Sec. III in one call: environment -> E -> T -> A -> P -> mu* -> C.

Examples
--------
>>> from quadlab import synthesize
>>> s = synthesize("data/surveillance.yaml")
>>> s.sizes()["product"]
{'states': 60, 'transitions': 409}
>>> round(s.policy.worst_case, 3), s.first_action
(9.631, ('r5', 'r1'))

With probabilities the same call answers three more questions (the objective
as a name or as an object of :mod:`quadlab.objectives`):

>>> m = synthesize("data/surveillance_probabilistic.yaml", objective="max-probability")
>>> m.summary()["model"], m.summary()["probability"]
('mdp', 1.0)
>>> from quadlab.objectives import Budget
>>> b = synthesize("data/surveillance_probabilistic.yaml", objective=Budget(9.631))
>>> b.summary()["probability_within_budget"], b.summary()["budget_method"]
(1.0, 'exact')
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import networkx as nx

from quadlab.abstraction.environment_graph import environment_graph
from quadlab.abstraction.transition_system import TransitionSystem, transition_system
from quadlab.controller.control_automaton import ControlAutomaton, Run
from quadlab.environment.definition import Environment, load_environment
from quadlab.errors import InputError
from quadlab.objectives import CO_SAFE, MissionClass, Objective, ObjectiveError, ObjectiveName, WorstCase, as_objective, objective_names
from quadlab.objectives.minmax import Policy, Witness, value_iteration, witness
from quadlab.objectives.stochastic.solve import StochasticPolicy
from quadlab.product import ProductAutomaton, product
from quadlab.spec.automaton import DEFAULT_MAX_STATES, FSA, fsa_from_formula
from quadlab.spec.scltl import FormulaError, check_co_safe, parse, unknown_atoms

__all__ = ["OBJECTIVES", "ObjectiveError", "Synthesis", "UnknownAtomsWarning", "acceptance_probability", "synthesize"]

#: The objectives' names (the registry of :mod:`quadlab.objectives`); the first, the paper's, is the default.
OBJECTIVES: tuple[str, ...] = objective_names()


class UnknownAtomsWarning(UserWarning):
    """The formula names propositions that no region of the environment shows."""


def acceptance_probability(stochastic, minmax_policy) -> float:
    """The probability of acceptance under the policy a control automaton runs: the
    stochastic policy's, or, without one (the worst case on a nondeterministic or
    game file), 1 when the min-max policy guarantees the mission and 0 when not.
    The one rule of a single vehicle's and a team's synthesis."""
    if stochastic is None:
        return 1.0 if minmax_policy.realizable else 0.0
    return float(stochastic.probability)


@dataclass(kw_only=True, eq=False)
class Synthesis:
    """Every object of the paper's pipeline for one environment and mission.

    ``policy`` is the policy that the control automaton ``C`` runs: the paper's
    min-max policy ``minmax_policy`` for the worst case, the objective's
    solution otherwise (``stochastic`` is the solver's result; None for the
    worst case on a nondeterministic model).  ``first_action``, ``summary()``
    and the JSON all read ``C``.
    """

    environment: Environment
    formula: str
    acceptance: str
    graph: nx.Graph  # E
    ts: TransitionSystem  # T
    fsa: FSA  # A
    product: ProductAutomaton  # P
    minmax_policy: Policy  # mu_P*, the paper's min-max policy (value iteration)
    policy: Policy  # the policy C runs
    control_automaton: ControlAutomaton  # C
    objective: Objective = field(default_factory=WorstCase)
    stochastic: StochasticPolicy | None = None
    solver_iterations: int = 0
    mission_class: MissionClass = CO_SAFE  # a PersistentSynthesis's is PERSISTENT
    timings: dict[str, float] = field(default_factory=dict)
    unknown_atoms: tuple[str, ...] = ()

    @property
    def budget(self) -> float | None:
        """The distance budget D (m) of a budget objective (None for the others)."""
        return self.objective.keyword_arguments().get("budget")

    @cached_property
    def _first_moves(self) -> dict[str, Any]:
        return self.objective.first_moves(self.control_automaton)

    @property
    def first_action(self) -> tuple[str, str] | None:
        """The first move of the policy ``C`` runs when it does not depend on the
        initial observation (for the worst case: from the worst initial state,
        None when no policy guarantees the mission)."""
        return self._first_moves["first_action"]

    @property
    def first_actions(self) -> dict[str, tuple[str, str] | None]:
        """Per initial observation, the first move of the policy ``C`` runs (None: none)."""
        C = self.control_automaton
        return {C.label(int(q)): C.output(int(q)) for q in C.product.initial}

    def sizes(self) -> dict[str, dict[str, int]]:
        return {
            "ts": {"states": self.ts.number_of_states, "transitions": self.ts.number_of_transitions},
            "fsa": {"states": self.fsa.number_of_states, "transitions": self.fsa.number_of_transitions},
            "product": {"states": self.product.number_of_states, "transitions": self.product.number_of_transitions},
        }

    def witness(self) -> Witness:
        """The environment's counter-strategy against the min-max policy."""
        return witness(self.minmax_policy)

    def chooser(self, seed: int | None = None, rng=None):
        """The sampled environment of a run, ``choose(run, region) -> observation``
        for ``control_automaton.run``: probabilistic regions drawn from their
        distributions, adversarial ones played by the objective's adversary
        (for worst-case: ``ControlAutomaton.worst_observation``)."""
        from quadlab.objectives.stochastic.sampling import chooser
        from quadlab.objectives.stochastic.solve import evaluate_policy

        sp = self.stochastic if self.stochastic is not None else evaluate_policy(self.product, self.policy.slot, self.objective.name)
        return chooser(sp, self.control_automaton, adversary=self.objective.adversary, seed=seed, rng=rng)

    def sample_run(self, seed: int | None = None, max_steps: int = 100_000) -> Run:
        """One run of the control automaton against the sampled environment (it
        stops, unaccepted, where acceptance has probability 0).  ``seed``: None
        or a whole number >= 0 (anything else is an ``InputError``)."""
        if seed is not None:
            from quadlab.simulation.config import check_int

            seed = check_int("seed", seed)
        return self.control_automaton.run(choose=self.chooser(seed), max_steps=max_steps)

    @property
    def model(self) -> str:
        """``"nondeterministic"``, ``"mdp"`` or ``"game"``: what the file describes."""
        return self.environment.model

    @property
    def probability(self) -> float:
        """The probability of reaching acceptance under the policy ``C`` runs."""
        return acceptance_probability(self.stochastic, self.minmax_policy)

    @property
    def expected_distance(self) -> float | None:
        """The expected distance under the policy ``C`` runs (None: infinite)."""
        if self.stochastic is None:
            return self.minmax_policy.worst_case if self.minmax_policy.realizable else None
        return self.stochastic.expected_distance

    def flight_refusal(self) -> str | None:
        """Why the policy cannot be flown (None: it can); the one rule of
        ``quadlab simulate`` and campaigns (:meth:`Objective.flight_refusal`)."""
        return self.objective.flight_refusal(self)

    def summary(self) -> dict[str, Any]:
        """The JSON summary that ``quadlab synthesize --json`` prints."""
        mu = self.minmax_policy
        moves = self._first_moves
        fa = moves["first_action"]
        out: dict[str, Any] = {
            "formula": self.formula,
            "acceptance": self.acceptance,
            "sizes": self.sizes(),
            "worst_case_distance": round(mu.worst_case, 9) if mu.realizable else None,
            "value_iteration_iterations": mu.iterations,
            "first_action": list(fa) if fa else None,
            "realizable": mu.realizable,
            "objective": self.objective.name,
            "model": self.model,
            "probability": _round(self.probability),
            "expected_distance": _round(self.expected_distance),
            "solver_iterations": self.solver_iterations,
            "mission_class": self.mission_class,
        }
        if "first_actions" in moves:
            out["first_actions"] = {k: (list(v) if v else None) for k, v in moves["first_actions"].items()}
        out.update(self.objective.summary_fields(self))
        reason = self.stochastic.reason if self.stochastic is not None else None
        if reason:
            out["reason"] = reason
        return out


def _round(x: float | None) -> float | None:
    return None if x is None else round(float(x), 12)


class PerceptionIgnoredWarning(UserWarning):
    """The environment's ``perception`` table is not used (sensing is not ``camera``)."""


def _sensed(env: Environment, sensing: str) -> Environment:
    """The environment synthesis plans against: as the camera reports it with ``sensing="camera"``."""
    if sensing not in ("projector", "camera"):
        raise InputError(f"sensing must be projector or camera, got {sensing!r}", parameter="sensing")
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
    objective: Objective | ObjectiveName = "worst-case",
    budget: float | None = None,
    budget_resolution: float | None = None,
    optimise: str | None = None,
    team=None,
    team_separation: float | None = None,
    cost: str | None = None,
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
    objective : an objective of :mod:`quadlab.objectives` (``WorstCase()``, the
        paper's min-max policy, by default; ``MaxProbability()``,
        ``ExpectedDistance()``, ``Budget(D, ...)``) or its name
        (``"worst-case"``, ``"max-probability"``, ``"expected-distance"``,
        ``"budget"``).  Probabilities come from the file; adversarial regions
        play against the policy.  The paper's value iteration runs for every
        objective (``minmax_policy``, ``worst_case_distance``); the control
        automaton runs the objective's policy (``policy``).
    budget : with ``objective="budget"``, the distance budget D (m) (required
        there, refused elsewhere).
    budget_resolution : with ``objective="budget"``, None (exact distances,
        default) or a resolution delta (m) for the discretised budget method
        (edge lengths rounded up, D down).
    optimise : the optimising proposition of a persistent mission (default: the
        file's ``optimise``, else the first recurrence conjunct's).
    team, team_separation, cost : a team of quadrotors (``"q1@r5,q2@r3"``
        or :class:`~quadlab.environment.team_fields.Vehicle`s), overriding the
        file's; see :mod:`quadlab.team_synthesis`.  With none of them, no ``team``
        in the file and no ``p@q1`` atom, the result is exactly the single vehicle's.
    sensing : ``"projector"`` (default) or ``"camera"``: with ``"camera"`` the
        policy plans against what the onboard camera reports, the file's
        ``perception`` table composed with the regions
        (:func:`quadlab.environment.perception.perceived_environment`); without
        it a table is ignored, with a warning.

    Raises
    ------
    ObjectiveError
        An unknown objective name, a budget missing or given where it does not
        belong, or an objective that does not apply to the environment's model.
    BudgetError
        A budget or resolution that is not a usable distance, or a budget product
        over its size limit.
    EnvironmentFileError, InputFileError
        The environment file cannot be read or is invalid (``load_environment``).
    InputError
        No formula is given and the environment has no ``mission``.
    FormulaError
        Syntax errors, formulas outside both scLTL and the persistent fragment
        (``NotCoSafeError`` for a formula that is neither), or (with ``strict``)
        unknown propositions; the message gives the position.
    AutomatonTooLarge
        The automaton would exceed ``max_states``.
    GraphError
        A given ``graph`` does not fit the environment.

    A persistent mission (``G F g``, ``G (p -> F q)``, ``G s`` conjuncts) is solved
    by :func:`quadlab.objectives.persistent.persistent_synthesis.synthesize_persistent`
    (``optimise`` names its optimising proposition) and returns its
    ``PersistentSynthesis``; with a team, by
    :func:`quadlab.objectives.persistent.team_persistent.synthesize_team_persistent`
    (the gap counted in rounds' cost).
    """
    goal = as_objective(objective, budget=budget, budget_resolution=budget_resolution)
    if not isinstance(env, Environment):
        env = load_environment(env)
    env = _sensed(env, sensing)
    from quadlab.team_synthesis import synthesize_team, wants_team

    teamed = dict(team=team, team_separation=team_separation, cost=cost) if wants_team(env, formula, team, team_separation, cost) else None
    persistent = _persistent(env, formula, goal, acceptance, alphabet, strict, max_states, graph, optimise, teamed)
    if persistent is not None:
        return persistent
    formula = _mission(env, formula)
    if teamed is not None:
        return synthesize_team(env, formula, team=team, team_separation=team_separation, cost=cost, acceptance=acceptance,
                               alphabet=alphabet, strict=strict, max_states=max_states, graph=graph, thr=thr,
                               objective=goal)  # the goal carries the budget
    mission_class = CO_SAFE
    goal.check_model(env.model, mission_class)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    unknown = _check_formula(env, formula, strict)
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
    solution = goal.solve(P, mu, model=env.model, mission_class=mission_class)
    t6 = time.perf_counter()
    C = ControlAutomaton(solution.policy)
    timings.update(
        {"environment_graph": t1 - t0, "transition_system": t2 - t1, "automaton": t3 - t2, "product": t4 - t3, "value_iteration": t5 - t4}
    )
    if solution.stochastic is not None:
        timings["objective"] = t6 - t5
    return Synthesis(
        environment=env, formula=formula, acceptance=acceptance, graph=E, ts=T, fsa=A, product=P, minmax_policy=mu,
        policy=solution.policy, control_automaton=C, objective=goal, stochastic=solution.stochastic,
        solver_iterations=solution.iterations, mission_class=mission_class, timings=timings, unknown_atoms=unknown,
    )


def _mission(env: Environment, formula: str | None) -> str:
    """The formula given, or the environment's ``mission``."""
    if formula is not None:
        return formula
    if not env.mission:
        raise InputError(f"{env.source}: mission: no formula given, and the environment has no 'mission' field")
    return env.mission


def _check_formula(env: Environment, formula: str, strict: bool) -> tuple[str, ...]:
    """Parse the mission, check that it is co-safe, and warn (or, ``strict``,
    raise) about the propositions that no region shows; returns them."""
    return _unknown_atoms(env, check_co_safe(parse(formula)), formula, strict)


def _unknown_atoms(env: Environment, tree, formula: str, strict: bool) -> tuple[str, ...]:
    """The propositions of ``tree`` that no region shows: a warning, or (``strict``) an error at the first."""
    unknown = unknown_atoms(tree, env.properties)
    if unknown:
        msg = f"the formula names {', '.join(unknown)}, which no region of {env.name} shows"
        if strict:
            first = next(n for n in tree.walk() if n.op == "atom" and n.name in unknown)
            raise FormulaError(formula, first.pos or 0, msg, length=len(unknown[0]))
        warnings.warn(msg, UnknownAtomsWarning, stacklevel=4)
    return unknown


def _persistent(env, formula, objective: Objective, acceptance, alphabet, strict, max_states, graph, optimise, teamed=None):
    """The persistent pipeline's result for a persistent mission (the objective
    solves it by its mission class); None for an scLTL one (after refusing an
    ``optimise`` that would have no meaning there).  ``teamed``: the team's
    keywords when a team is involved (its persistent pipeline)."""
    from quadlab.objectives.persistent.persistent_synthesis import persistent_mission, synthesize_persistent

    mission = persistent_mission(env, formula, optimise, acceptance)
    if mission is None:
        return None
    if teamed is not None:
        from quadlab.objectives.persistent.team_persistent import synthesize_team_persistent

        where = None
        if formula is None and optimise is None and env.optimise is not None:
            optimise, where = env.optimise, f"{env.source}: optimise"
        return synthesize_team_persistent(env, env.mission if formula is None else formula, mission, objective=objective,
                                          optimise=optimise, where=where, graph=graph, strict=strict,
                                          max_states=max_states, **teamed)
    unknown = _unknown_atoms(env, mission.formula, mission.formula.source or "", strict)
    return synthesize_persistent(env, formula, mission=mission, objective=objective, optimise=optimise, alphabet=alphabet,
                                 max_states=max_states, graph=graph, unknown_atoms=unknown)
