"""Synthesis for a team of quadrotors: team -> A -> P -> the objective -> team C.

:func:`synthesize_team` is what :func:`quadlab.synthesize` calls for a co-safe
mission when a team is involved (the file's ``team``, ``--team``, a ``cost``, a ``team_separation``, or a
mission naming a vehicle, ``p@q1``).  It reuses the whole single-vehicle pipeline
on the team structure of :mod:`quadlab.abstraction.team`: :func:`quadlab.product.product`,
:func:`quadlab.objectives.minmax.value_iteration`, and the stochastic objectives
through the same generic structure (on a game file, each round chance first, then the adversary:
:mod:`quadlab.abstraction.team`).  A team of one *is* the single-vehicle
pipeline (with the vehicle's initial region and ``p@q1`` read as ``p``), so its
results are today's; its summary only adds ``team`` and ``cost``.  A persistent
mission for a team goes the persistent way
(:mod:`quadlab.objectives.persistent.team_persistent`), with the same settings
(:func:`team_settings`).

Examples
--------
>>> from quadlab import synthesize
>>> s = synthesize("data/surveillance.yaml", team="q1@r5,q2@r3")
>>> s.summary()["team"], s.summary()["first_action"]
(['q1', 'q2'], {'q1': 'r1', 'q2': None})
>>> round(s.summary()["worst_case_distance"], 3), round(synthesize("data/surveillance.yaml").policy.worst_case, 3)
(6.709, 9.631)
"""

from __future__ import annotations

import dataclasses
import functools
import re
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import networkx as nx

from quadlab.environment.team_fields import COSTS, Vehicle, parse_team_option
from quadlab.errors import InputError, ObjectiveError
from quadlab.objectives import CO_SAFE, MissionClass, Objective, WorstCase, as_objective
from quadlab.spec.scltl import FormulaError, atoms, check_co_safe, parse
from quadlab.synthesis import acceptance_probability

if TYPE_CHECKING:  # pragma: no cover
    from quadlab.abstraction.team import TeamStructure
    from quadlab.controller.team_control import TeamControlAutomaton
    from quadlab.environment.definition import Environment
    from quadlab.objectives.minmax import Policy
    from quadlab.product import ProductAutomaton
    from quadlab.spec.automaton import FSA

__all__ = ["TeamSynthesis", "synthesize_team", "team_of_one_class", "wants_team"]

_VEHICLE_ATOM = re.compile(r"\b([a-z][a-z0-9_]*)@([a-z][a-z0-9_]*)")


def wants_team(env, formula: str | None, team, team_separation, cost) -> bool:
    """Whether :func:`quadlab.synthesize` takes the team path (otherwise: exactly today's)."""
    named = formula if formula is not None else env.mission
    return (team is not None or team_separation is not None or cost is not None or env.team is not None
            or (isinstance(named, str) and "@" in named))


@dataclass(kw_only=True, eq=False)
class TeamSynthesis:
    """Every object of the team's pipeline (two or more vehicles).

    As in :class:`quadlab.synthesis.Synthesis`, ``minmax_policy`` is the min-max
    policy on the chosen cost (value iteration) and ``policy`` the policy the team
    control automaton runs (the min-max policy for the worst case, the objective's
    solution otherwise).
    """

    environment: Environment
    formula: str
    acceptance: str
    team: tuple[Vehicle, ...]
    cost: str
    graph: nx.Graph  # E
    structure: TeamStructure
    fsa: FSA  # A
    product: ProductAutomaton  # P = team x A
    minmax_policy: Policy  # mu_P* (min-max, on the chosen cost)
    policy: Policy  # the policy C runs
    control_automaton: TeamControlAutomaton  # C
    timings: dict = field(default_factory=dict)
    unknown_atoms: tuple[str, ...] = ()
    objective: Objective = field(default_factory=WorstCase)  # the objective solved
    stochastic: Any = None  # its solver's StochasticPolicy (None: the worst case on a nondeterministic or game file)
    mission_class: MissionClass = CO_SAFE  # as a single vehicle's (a persistent team's: TeamPersistentSynthesis)

    @property
    def model(self) -> str:
        return self.environment.model

    @property
    def budget(self) -> float | None:
        """The distance budget D (m) of a budget objective (None for the others)."""
        return self.objective.keyword_arguments().get("budget")

    @property
    def probability(self) -> float:
        """The probability of acceptance under the policy ``C`` runs."""
        return acceptance_probability(self.stochastic, self.minmax_policy)

    @property
    def first_action(self) -> dict | None:
        """Per vehicle, its first region (None: hold), from the worst initial state."""
        C = self.control_automaton
        P = C.product
        if not len(P.initial):
            return None
        values = C.policy.values
        worst, _ = C.settle(max((int(k) for k in P.initial), key=lambda k: values[k]))
        return C.output(worst, C.initial_places(worst))

    def flight_refusal(self) -> str | None:
        """Why the team's policy cannot be flown (None: it can): the single vehicle's rule
        (:meth:`quadlab.objectives.Objective.flight_refusal`)."""
        return self.objective.flight_refusal(self)  # type: ignore[arg-type]

    def sizes(self) -> dict:
        S, A, P = self.structure, self.fsa, self.product
        return {
            "team": {"states": S.number_of_states, "transitions": S.number_of_transitions, "positions": S.number_of_classes},
            "fsa": {"states": A.number_of_states, "transitions": A.number_of_transitions},
            "product": {"states": P.number_of_states, "transitions": P.number_of_transitions},
        }

    def summary(self) -> dict:
        mu = self.minmax_policy
        wc, ok = mu.worst_case, mu.realizable
        key = "worst_case_makespan" if self.cost == "makespan" else "worst_case_distance"
        sp = self.stochastic
        out = {
            "formula": self.formula,
            "acceptance": self.acceptance,
            "team": [v.name for v in self.team],
            "cost": self.cost,
            "sizes": self.sizes(),
            key: round(wc, 9) if ok else None,
            "value_iteration_iterations": mu.iterations,
            "first_action": self.first_action if ok or sp is not None else None,
            "realizable": ok,
            "objective": self.objective.name,
            "model": self.model,
            "probability": _round(self.probability),
            "expected_distance": (_round(wc) if ok else None) if sp is None else _round(sp.expected_distance),
        }
        if self.cost == "makespan":  # the expected *distance* is not what this policy optimises or measures
            del out["expected_distance"]
        # the objective's own keys (the budget's), as in Synthesis.summary(); they read sizes(), probability
        # and stochastic, which a team's synthesis has as a single vehicle's does
        out.update(self.objective.summary_fields(self))  # type: ignore[arg-type]
        return out


def _round(x):
    return None if x is None else round(float(x), 12)


def _fields(s) -> dict:
    return {f.name: getattr(s, f.name) for f in dataclasses.fields(s)}


@functools.cache
def team_of_one_class():
    """The class of a team of one's synthesis (made once: it subclasses :class:`~quadlab.synthesis.Synthesis`,
    which imports this module lazily)."""
    from quadlab.synthesis import Synthesis

    @dataclass(kw_only=True, eq=False)
    class TeamOfOne(Synthesis):
        """The single-vehicle pipeline's :class:`~quadlab.synthesis.Synthesis`, named as a team of one."""

        team: tuple[Vehicle, ...] = ()
        cost: str = "total-distance"

        def summary(self) -> dict:
            out = super().summary()
            out["team"] = [v.name for v in self.team]
            out["cost"] = self.cost
            if self.cost == "makespan":  # one leg per round: the longest leg is the distance
                out["worst_case_makespan"] = out["worst_case_distance"]
            return out

    return TeamOfOne


def __getattr__(name):
    if name == "TeamOfOne":
        return team_of_one_class()
    raise AttributeError(name)


def _check_vehicle_atoms(formula: str, tree, team) -> None:
    """``p@qX`` for a vehicle not in the team: a formula error at the atom."""
    names = {v.name for v in team}
    for node in tree.walk():
        if node.op == "atom" and "@" in node.name and node.name.split("@")[1] not in names:
            raise FormulaError(formula, node.pos or 0, f"{node.name}: no vehicle {node.name.split('@')[1]!r} in the team "
                               f"({', '.join(sorted(names))})", length=len(node.name))


def team_settings(env, team, cost, team_separation, goal) -> tuple[tuple[Vehicle, ...], str, float | None]:
    """The team, its cost and its separation: the parameters' (``team``, ``cost``,
    ``team_separation``), else the file's; refused in one line naming the parameter."""
    if isinstance(team, str):
        team = parse_team_option(team, env)
    team = tuple(team) if team is not None else (env.team or (Vehicle("q1", env.initial_region),))
    cost = cost if cost is not None else (env.cost or "total-distance")
    if cost not in COSTS:
        raise InputError.naming("{cost}: expected one of {costs}, got {got}", ("cost",), costs=", ".join(COSTS),
                                got=repr(cost))
    if cost == "makespan" and not isinstance(goal, WorstCase):
        raise ObjectiveError.naming("{cost}: the makespan cost applies to the worst-case objective only, not to {name}",
                                    ("cost",), name=goal.name)
    if team_separation is not None and (isinstance(team_separation, bool) or not team_separation >= 0):
        raise InputError.naming("{team_separation}: expected a distance >= 0 (m), got {got}", ("team_separation",),
                                got=repr(team_separation))
    return team, cost, team_separation if team_separation is not None else env.team_separation


def _alone(env, team, formula: str):
    """A team of one as the single vehicle: the environment with the vehicle's initial region, ``p@q1`` read as ``p``."""
    plain = dataclasses.replace(env, initial_region=team[0].initial_region, team=None, team_separation=None, cost=None)
    return plain, _VEHICLE_ATOM.sub(lambda m: m.group(1), formula)


def synthesize_team(env, formula: str, *, team=None, team_separation=None, cost=None, acceptance="informative",
                    strict=False, max_states=None, graph=None, thr=0.0, objective="worst-case", budget=None,
                    budget_resolution=None, **single):
    """The team's synthesis; ``env`` is a loaded environment and ``formula`` the mission text."""
    from quadlab.synthesis import UnknownAtomsWarning, synthesize

    goal = as_objective(objective, budget=budget, budget_resolution=budget_resolution)
    team, cost, sep = team_settings(env, team, cost, team_separation, goal)
    tree = check_co_safe(parse(formula))
    _check_vehicle_atoms(formula, tree, team)
    limits = {} if max_states is None else {"max_states": max_states}
    common = dict(acceptance=acceptance, strict=strict, graph=graph, thr=thr, objective=goal, **limits, **single)
    if len(team) == 1:
        plain, text = _alone(env, team, formula)
        with warnings.catch_warnings():
            warnings.simplefilter("always", UnknownAtomsWarning)
            s = synthesize(plain, text, **common)
        s.formula = formula
        return team_of_one_class()(**_fields(s), team=team, cost=cost)
    return _synthesize_many(env, formula, tree, team, cost, sep, common)


def unknown_team_atoms(env, formula: str, tree, strict: bool, stacklevel: int = 4) -> tuple[str, ...]:
    """The mission's atoms (``p`` or ``p@q1``) whose property no region shows: a warning,
    or (``strict``) an error at the first."""
    from quadlab.synthesis import UnknownAtomsWarning

    unknown = tuple(a for a in atoms(tree) if a.split("@")[0] not in env.properties)
    if unknown:
        msg = f"the formula names {', '.join(unknown)}, which no region of {env.name} shows"
        if strict:
            first = next(n for n in tree.walk() if n.op == "atom" and n.name in unknown)
            raise FormulaError(formula, first.pos or 0, msg, length=len(unknown[0]))
        warnings.warn(msg, UnknownAtomsWarning, stacklevel=stacklevel)
    return unknown


def refuse_on_games(env, goal) -> None:
    """A persistent mission's objective other than the worst case for a team on a game file: one line
    naming the objective (a co-safe mission's is solved: chance first, then the adversary)."""
    if not isinstance(goal, WorstCase) and env.model == "game":
        raise ObjectiveError.naming("{objective}: {name} for a team needs every region probabilistic or deterministic "
                                    "(an mdp file) for a persistent mission; on a game file it is built for co-safe "
                                    "missions only", ("objective",), name=goal.name)


def _synthesize_many(env, formula, tree, team, cost, sep, common) -> TeamSynthesis:
    from quadlab.abstraction.environment_graph import environment_graph
    from quadlab.abstraction.team import team_structure
    from quadlab.controller.team_control import TeamControlAutomaton
    from quadlab.objectives.minmax import value_iteration
    from quadlab.product import product
    from quadlab.spec.automaton import DEFAULT_MAX_STATES, fsa_from_formula

    goal = common["objective"]
    goal.check_model(env.model)
    unknown = unknown_team_atoms(env, formula, tree, common["strict"])
    t0 = time.perf_counter()
    E = common["graph"] if common["graph"] is not None else environment_graph(env)
    t1 = time.perf_counter()
    props = atoms(tree) or None
    A = fsa_from_formula(formula, props=props, alphabet="powerset", acceptance=common["acceptance"],
                         max_states=common.get("max_states", DEFAULT_MAX_STATES))
    t2 = time.perf_counter()
    # on a game file a stochastic objective keeps chance: a round is chance first, then the adversary
    # (abstraction.team._game_structure); the worst case reads no probability and keeps every set the adversary's
    S = team_structure(env, E, team, A.props, separation=sep, cost=cost, fsa=A, chance=not isinstance(goal, WorstCase))
    t3 = time.perf_counter()
    P = product(S, A)
    t4 = time.perf_counter()
    mu = value_iteration(P, thr=common["thr"])
    t5 = time.perf_counter()
    # the worst case on a game file is solved as on a nondeterministic file (the min-max policy alone)
    solution = goal.solve(P, mu, model="nondeterministic" if env.model == "game" and isinstance(goal, WorstCase)
                          else env.model)
    sp, run_policy = solution.stochastic, solution.policy
    t6 = time.perf_counter()
    C = TeamControlAutomaton(run_policy, S, team)
    timings = {"environment_graph": t1 - t0, "automaton": t2 - t1, "team_structure": t3 - t2, "product": t4 - t3,
               "value_iteration": t5 - t4}
    if sp is not None:
        timings["objective"] = t6 - t5
    return TeamSynthesis(environment=env, formula=formula, acceptance=common["acceptance"], team=team, cost=cost, graph=E,
                         structure=S, fsa=A, product=P, minmax_policy=mu, policy=run_policy, control_automaton=C,
                         timings=timings, unknown_atoms=unknown, objective=goal, stochastic=sp)
