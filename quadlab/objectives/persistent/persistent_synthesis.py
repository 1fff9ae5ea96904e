"""The persistent pipeline: environment -> E -> T -> Büchi automaton B -> P = T x B -> solver -> C.

:func:`synthesize_persistent` is what :func:`quadlab.synthesize` runs for a
persistent mission; its result :class:`PersistentSynthesis` has the same
reading vocabulary (``summary()``, ``sizes()``, ``control_automaton``,
``first_action``, ``realizable``, ``probability``, ``witness()``).  The
objective (an :class:`~quadlab.objectives.Objective` whose ``mission_classes``
include ``"persistent"``) checks that it applies and solves the product
(:meth:`~quadlab.objectives.Objective.solve_persistent`).

Examples
--------
>>> s = synthesize_persistent("data/surveillance.yaml", "G F rwd3 & G F base")
>>> s.mission_class, s.optimise, round(s.worst_case_gap, 3), s.first_action
('persistent', 'rwd3', 8.336, ('r5', 'r3'))
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadlab.controller.persistent_control import PersistentControlAutomaton
from quadlab.environment.definition import Environment, load_environment
from quadlab.errors import InputError
from quadlab.objectives.base import PERSISTENT, MissionClass, ModelKind, Objective, ObjectiveError, ObjectiveName, as_objective
from quadlab.objectives.minmax import Policy, Witness
from quadlab.objectives.persistent.gap import GapSolution
from quadlab.objectives.persistent.probability import ProbabilitySolution
from quadlab.spec.automaton import DEFAULT_MAX_STATES
from quadlab.spec.buchi import BuchiAutomaton, Mission, buchi_from_mission, classify, mission_key
from quadlab.spec.scltl import FormulaError, Formula

__all__ = ["PersistentSynthesis", "optimising_index", "solve_persistent", "synthesize_persistent"]


def optimising_index(mission: Mission, optimise: str | None, where: str | None = None) -> int | None:
    """The recurrence conjunct whose ``g`` is pi: ``optimise`` compared with each
    ``g`` up to whitespace and parentheses; default the first (None: there is none).
    ``where``: what a message names (default: the parameter ``optimise``, which the
    command writes as its option; a file's field is given as ``"FILE: optimise"``)."""
    recs = mission.recurrences
    if optimise is None:
        return 0 if recs else None

    def refuse(template: str, **values) -> InputError:
        if where is None:
            return InputError.naming("{optimise}: " + template, ("optimise",), **values)
        return InputError(f"{where}: " + template.format(**values))

    if not isinstance(optimise, str):
        raise refuse("expected the g of a recurrence conjunct G F g, got {got}", got=repr(optimise))
    key = mission_key(optimise)
    for i, g in enumerate(recs):
        if mission_key(g.text) == key or mission_key(str(g)) == key:
            return i
    listed = ", ".join(f"G F {g.text}" for g in recs) or "none"
    raise refuse("{got} is not the g of a recurrence conjunct of the mission (its recurrence conjuncts: {listed})",
                 got=repr(optimise), listed=listed)


def check_objective(mission: Mission, objective: Objective, model: ModelKind) -> None:
    """Refuse, before any work, an objective that a persistent mission cannot
    have, saying why: one without the persistent mission class (the objective's
    own refusal), or one that needs a guarantee (the worst-case gap between
    visits of a recurrence's ``g``) on a mission without a recurrence."""
    objective.check_model(model, PERSISTENT)
    if objective.needs_guarantee and not mission.recurrences:
        raise ObjectiveError.naming("{objective}: {formula} is not co-safe, and {name} needs a recurrence conjunct "
                                    "G F g to optimise (the gaps between visits of g); max-probability accepts it",
                                    ("objective",), formula=repr(mission.formula.text), name=objective.name)


@dataclass
class PersistentSynthesis:
    """Every object of the persistent pipeline for one environment and mission."""

    environment: Environment
    formula: str
    mission: Mission
    graph: Any
    ts: Any
    fsa: BuchiAutomaton  # the Büchi automaton B (named as on co-safe syntheses)
    product: Any
    objective: Objective
    pi_index: int | None
    solution: GapSolution | ProbabilitySolution
    control_automaton: PersistentControlAutomaton | None
    policy: Policy  # the winning region as values (0 / inf), for the counter-strategy
    timings: dict = field(default_factory=dict)
    unknown_atoms: tuple[str, ...] = ()
    mission_class: MissionClass = PERSISTENT
    acceptance: str = "informative"
    budget: None = None

    @property
    def pi(self) -> Formula | None:
        return None if self.pi_index is None else self.mission.recurrences[self.pi_index]

    @property
    def optimise(self) -> str | None:
        return None if self.pi is None else str(self.pi)

    @property
    def model(self) -> str:
        return self.environment.model

    @property
    def realizable(self) -> bool:
        if isinstance(self.solution, GapSolution):
            return self.solution.realizable
        return self.policy.realizable

    @property
    def worst_case_gap(self) -> float:
        return self.solution.worst_case_gap if isinstance(self.solution, GapSolution) else math.inf

    @property
    def probability(self) -> float:
        if isinstance(self.solution, ProbabilitySolution):
            return self.solution.probability
        return 1.0 if self.realizable else 0.0

    @property
    def first_actions(self) -> dict:
        C = self.control_automaton
        if C is None:
            return {}
        data = C.table()
        out = {}
        for obs, c in data["initial"]["on_observation"].items():
            r = C.row(c)
            out[obs] = None if r["next_region"] is None else (r["region"], r["next_region"])
        return out

    @property
    def first_action(self) -> tuple[str, str] | None:
        moves = set(self.first_actions.values())
        return moves.pop() if len(moves) == 1 else None

    def witness(self) -> Witness:
        """The environment's counter-strategy: it keeps the run in the losing region,
        preferring the successor in the fewest acceptance sets."""
        P = self.product
        losing = ~np.isfinite(self.policy.values)
        sets, _ = _product_masks(P, self.fsa)
        score = sets.sum(axis=0)
        counter = {}
        for q in np.flatnonzero(losing).tolist():
            for s in P.slots(q):
                succ = P.successors(s)
                bad = succ[losing[succ]]
                pool = bad if len(bad) else succ
                counter[s] = int(pool[np.argmin(score[pool])])
        return Witness(P, losing, counter)

    def sizes(self) -> dict:
        B = self.fsa
        return {
            "ts": {"states": self.ts.number_of_states, "transitions": self.ts.number_of_transitions},
            "fsa": {"states": B.number_of_states, "transitions": B.number_of_transitions,
                    "acceptance_sets": len(B.acceptance_sets)},
            "product": {"states": self.product.number_of_states, "transitions": self.product.number_of_transitions},
        }

    def summary(self) -> dict:
        """The JSON summary that ``quadlab synthesize --json`` prints."""
        sol = self.solution
        gap = self.worst_case_gap
        fa = self.first_action
        rounds = sol.rounds if isinstance(sol, GapSolution) else int(sol.reach.iterations)
        out = {
            "formula": self.formula,
            "acceptance": self.fsa.acceptance_name,
            "mission_class": self.mission_class,
            "sizes": self.sizes(),
            "worst_case_distance": None,
            "value_iteration_iterations": sol.sweeps if isinstance(sol, GapSolution) else 0,
            "first_action": list(fa) if fa and self.realizable else None,
            "realizable": self.realizable,
            "objective": self.objective.name,
            "model": self.model,
            "probability": round(float(self.probability), 12),
            "expected_distance": None,
            "solver_iterations": rounds,
            "optimise": self.optimise,
            "worst_case_gap": round(gap, 9) if math.isfinite(gap) else None,
        }
        if out["first_action"] is None and not self.objective.needs_guarantee:  # no guarantee: each start's move
            out["first_actions"] = {k: (list(v) if v else None) for k, v in self.first_actions.items()}
        return out

    def sample_run(self, seed=None, visits: int = 100):
        """A run of ``visits`` observations: probabilistic regions drawn (seeded),
        adversarial ones played by the adversary."""
        C = self._require_controller()
        rng = np.random.default_rng(seed)
        regions = {r.id: r for r in self.environment.regions}

        def choose(run, region):
            r = regions[region]
            if r.kind != "probabilistic":
                return C.worst_observation(run, region)
            p = np.array([float(x) for x in r.probabilities], dtype=float)
            return r.properties[int(rng.choice(len(p), p=p / p.sum()))]

        return C.run(choose=choose, visits=visits)

    def _require_controller(self) -> PersistentControlAutomaton:
        if self.control_automaton is None:
            raise InputError(f"{self.environment.source}: no policy guarantees the mission {self.formula!r}; "
                             "there is no controller")
        return self.control_automaton


def persistent_mission(env: Environment, formula: str | None, optimise: str | None, acceptance: str) -> Mission | None:
    """The classified mission if it is persistent (None if it is scLTL).

    Raises for ``optimise`` on an scLTL mission (given, or the file's when the
    file's mission is used) and for tight acceptance on a persistent one.
    """
    text = env.mission if formula is None else formula
    if text is None:
        return None
    mission = classify(text)
    if not mission.persistent:
        if optimise is not None:
            raise InputError(f"optimise: {optimise!r}: the mission {text!r} is co-safe (scLTL); optimise names the g "
                             f"of a recurrence conjunct G F g of a persistent mission")
        if formula is None and env.optimise is not None:
            raise InputError(f"{env.source}: optimise: the file's mission is co-safe (scLTL); optimise names the g "
                             f"of a recurrence conjunct G F g of a persistent mission")
        return None
    if acceptance == "tight":
        raise InputError("acceptance: tight acceptance is for co-safe (scLTL) missions; this mission is persistent "
                         "(its runs never end), so it has a Büchi automaton")
    return mission


def _product_masks(P, B: BuchiAutomaton):
    alive = np.ones(P.number_of_states, dtype=bool) if B.sink is None else P.state_fsa != B.sink
    sets = B.acceptance_mask[:, P.state_fsa] & alive
    return sets, alive


def synthesize_persistent(env: Environment | str | Path, formula: str | None = None, *, mission: Mission | None = None,
                          objective: Objective | ObjectiveName = "worst-case", optimise: str | None = None,
                          alphabet: str = "singleton",
                          max_states: int = DEFAULT_MAX_STATES, graph=None, strict: bool = False,
                          unknown_atoms: tuple[str, ...] = ()) -> PersistentSynthesis:
    """Solve a persistent mission for ``objective`` (an objective of
    :mod:`quadlab.objectives` or its name whose mission classes include
    ``"persistent"``: worst-case gap or max-probability).

    ``optimise`` names pi (default: the file's ``optimise`` when the file's
    mission is used, else the first recurrence's ``g``).

    Raises
    ------
    FormulaError
        A formula outside the fragment (or a co-safe one: use ``quadlab.synthesize``).
    ObjectiveError
        An objective the mission cannot have (why is said).
    InputError
        An ``optimise`` that is no recurrence's ``g``.
    """
    from quadlab.abstraction.environment_graph import environment_graph
    from quadlab.abstraction.transition_system import transition_system

    goal = as_objective(objective)
    if not isinstance(env, Environment):
        env = load_environment(env)
    where = None  # the parameter optimise (the command's --optimise)
    if formula is None:
        formula = env.mission
        if optimise is None:
            optimise, where = env.optimise, f"{env.source}: optimise"
    if formula is None:
        raise InputError(f"{env.source}: mission: no formula given, and the environment has no 'mission' field")
    mission = mission if mission is not None else classify(formula)
    if not mission.persistent:
        raise FormulaError(formula, 0, "the mission is co-safe (scLTL): use quadlab.synthesize")
    check_objective(mission, goal, env.model)
    index = optimising_index(mission, optimise, where)
    t0 = time.perf_counter()
    E = graph if graph is not None else environment_graph(env)
    T = transition_system(env, E)
    B = buchi_from_mission(mission, env.properties, alphabet, max_states=max_states)
    return solve_persistent(env, formula, mission, goal, index, E, T, B, t0, unknown_atoms=tuple(unknown_atoms))


def solve_persistent(env, formula: str, mission: Mission, goal: Objective, index: int | None, E, T, B: BuchiAutomaton,
                     t0: float, *, unknown_atoms: tuple[str, ...] = (), cls: type[PersistentSynthesis] = PersistentSynthesis,
                     controller=None, **extra) -> PersistentSynthesis:
    """``P = T x B``, the objective's solver and ``C``, for any labelled structure ``T``
    (the paper's, or a team's); ``controller(P, policy)`` gives ``C``'s per-vehicle
    view (None: one vehicle); ``cls`` and ``extra`` make the result."""
    from quadlab.product import product

    P = product(T, B)
    t1 = time.perf_counter()
    sets, alive = _product_masks(P, B)
    sol = goal.solve_persistent(P, sets, alive, index)
    t2 = time.perf_counter()
    policy = Policy(P, np.where(sol.winning, 0.0, np.inf), np.full(P.number_of_states, -1, dtype=np.int64),
                    method="persistent (winning region)", objective=goal)
    C = None
    if sol.strategy is not None:  # (a gap strategy exists only for a finite worst-case gap)
        pi = None if index is None else mission.recurrences[index]
        C = PersistentControlAutomaton(P, sol.strategy, pi, sol.value, goal, formula,
                                       sol.worst_case_gap if isinstance(sol, GapSolution) else math.inf,
                                       team=None if controller is None else controller(P, policy))
    timings = {"product": t1 - t0, "solver": t2 - t1}
    return cls(env, formula, mission, E, T, B, P, goal, index, sol, C, policy, timings, tuple(unknown_atoms), **extra)
