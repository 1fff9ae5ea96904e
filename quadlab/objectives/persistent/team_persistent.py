"""Persistent missions for a team of quadrotors: team -> Büchi automaton B -> P = team x B -> solver -> C.

The team's structure (:mod:`quadlab.abstraction.team`) goes into the persistent
pipeline as ``T`` does (:func:`~quadlab.objectives.persistent.persistent_synthesis.solve_persistent`):
the Büchi automaton reads one letter per round (the powerset alphabet over the
mission's atoms, ``p`` and ``p@q1``), and the gap solver counts each round at
its weight in the team's structure, that is in the team's ``cost``: the sum of
the round's legs (``total-distance``) or its longest leg (``makespan``).  The
control automaton is the persistent one, speaking the team's per-vehicle
vocabulary (:class:`~quadlab.controller.team_control.TeamControlAutomaton`).
A team of one is the single vehicle's persistent pipeline, named as a team.

Examples
--------
>>> from quadlab import synthesize
>>> s = synthesize("data/surveillance.yaml", "G F rwd3 & G F base", team="q1@r5,q2@r3")
>>> s.summary()["team"], round(s.worst_case_gap, 3), round(synthesize("data/surveillance.yaml", "G F rwd3 & G F base").worst_case_gap, 3)
(['q1', 'q2'], 5.209, 8.336)
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadlab.objectives.minmax import Witness
from quadlab.objectives.persistent.persistent_synthesis import (PersistentSynthesis, check_objective, optimising_index,
                                                                solve_persistent)

__all__ = ["TeamOfOnePersistent", "TeamPersistentSynthesis", "synthesize_team_persistent"]


@dataclass
class TeamOfOnePersistent(PersistentSynthesis):
    """The single vehicle's persistent synthesis, named as a team of one (its summary adds ``team`` and ``cost``)."""

    team: tuple = ()
    cost: str = "total-distance"

    def summary(self) -> dict:
        out = super().summary()
        out["team"] = [v.name for v in self.team]
        out["cost"] = self.cost
        return out


@dataclass
class TeamPersistentSynthesis(PersistentSynthesis):
    """A persistent mission for two or more vehicles: ``ts`` is the team's structure,
    the worst-case gap is in the team's ``cost``, and first actions are per vehicle."""

    team: tuple = ()
    cost: str = "total-distance"

    @property
    def structure(self):
        return self.ts

    @property
    def first_actions(self) -> dict[str, dict | None]:
        """Per initial round of observations (``q1=base,q2=rwd3``), every vehicle's first region (None: hold)."""
        C = self.control_automaton
        if C is None:
            return {}
        return {text: C.row(c)["next_region"] for text, c in C.options(0).items()}

    @property
    def first_action(self) -> dict | None:  # type: ignore[override]
        """The first move when it does not depend on the initial observations (None otherwise)."""
        moves = list(self.first_actions.values())
        return moves[0] if moves and all(m == moves[0] for m in moves) else None

    def sizes(self) -> dict:
        out = super().sizes()
        S = self.ts
        del out["ts"]
        return {"team": {"states": S.number_of_states, "transitions": S.number_of_transitions,
                         "positions": S.number_of_classes}, **out}

    def summary(self) -> dict:
        out = super().summary()
        out["first_action"] = self.first_action if self.realizable else None
        if "first_actions" in out:
            out["first_actions"] = self.first_actions
        return {"formula": out.pop("formula"), "acceptance": out.pop("acceptance"), "team": [v.name for v in self.team],
                "cost": self.cost, **out}

    def witness(self):
        """The environment's counter-strategy, described in the team's words."""
        w = super().witness()
        return _TeamWitness(**{f.name: getattr(w, f.name) for f in dataclasses.fields(Witness)}, team=self.team)

    def sample_run(self, seed=None, visits: int = 100):
        """A run of ``visits`` rounds: each arriving vehicle's property drawn from its
        region's probabilities (seeded); adversarial regions played by the adversary."""
        C = self._require_controller()
        rng = np.random.default_rng(seed)
        regions = {r.id: r for r in self.environment.regions}

        def choose(run, options):
            where = run.regions[-1]
            drawn = {}
            for v in C.team.vehicles:
                r = regions[where[v]]
                if r.kind == "probabilistic" and (len(run.observations) == 0 or where[v] != run.regions[-2][v]):
                    p = np.array([float(x) for x in r.probabilities], dtype=float)
                    drawn[v] = r.properties[int(rng.choice(len(p), p=p / p.sum()))]
            fits = {t: c for t, c in options.items() if all(f"{v}={p}" in t.split(",") for v, p in drawn.items())}
            return C.worst_round(run.state, fits)

        return C.run(choose=choose, visits=visits)


@dataclass(frozen=True)
class _TeamWitness(Witness):
    """:class:`~quadlab.objectives.minmax.Witness` on a team's product: per losing start, each first
    joint move and the letter that defeats it."""

    team: tuple = ()

    def describe(self, limit: int = 12) -> str:
        from quadlab.controller.team_control import move_text

        P = self.product
        S = P.ts
        names = [v.name for v in self.team]
        lines = []
        for q in (int(k) for k in P.initial if self.losing[k]):
            t, qa = int(P.state_ts[q]), int(P.state_fsa[q])
            where = ", ".join(f"{v.name} at {v.initial_region}" for v in self.team)
            lines.append(f"if the start shows {S.label(t) or 'nothing of the mission'} with {where} (automaton state {qa}):")
            if P.fsa.sink is not None and qa == P.fsa.sink:
                lines.append("  the mission is already violated")
                continue
            slots = list(P.slots(q))
            for s in slots[:limit]:
                move = S.action(int(P.slot_action[s]))
                joint = {v: move[S.initial_place[i]][1] for i, v in enumerate(names)}
                k2 = self.counter[s]
                note = "violates the mission" if P.fsa.sink is not None and int(P.state_fsa[k2]) == P.fsa.sink else "and so on"
                lines.append(f"  {move_text(joint)}: the environment shows {S.label(int(P.state_ts[k2])) or 'nothing of the mission'} ({note})")
            if len(slots) > limit:
                lines.append(f"  ... {len(slots) - limit} more joint moves")
        return "\n".join(lines)


def synthesize_team_persistent(env, formula: str, mission, *, team=None, team_separation=None, cost=None,
                               objective: Any = "worst-case", optimise=None, where=None, graph=None,
                               strict: bool = False, max_states=None) -> PersistentSynthesis:
    """The persistent pipeline for a team (see the module docstring); ``env`` is loaded,
    ``mission`` classified, ``optimise``/``where`` as :func:`optimising_index` takes them."""
    from quadlab.objectives import as_objective
    from quadlab.spec.automaton import DEFAULT_MAX_STATES
    from quadlab.team_synthesis import _VEHICLE_ATOM, _alone, _check_vehicle_atoms, _fields, team_settings

    goal = as_objective(objective)
    team, cost, sep = team_settings(env, team, cost, team_separation, goal)
    tree = mission.formula
    _check_vehicle_atoms(formula, tree, team)
    limit = DEFAULT_MAX_STATES if max_states is None else max_states
    if len(team) == 1:
        from quadlab.objectives.persistent.persistent_synthesis import synthesize_persistent
        from quadlab.synthesis import UnknownAtomsWarning, _unknown_atoms
        from quadlab.spec.buchi import classify

        plain, text = _alone(env, team, formula)
        single = classify(text)
        with warnings.catch_warnings():
            warnings.simplefilter("always", UnknownAtomsWarning)
            unknown = _unknown_atoms(plain, single.formula, text, strict)
        if isinstance(optimise, str):
            optimise = _VEHICLE_ATOM.sub(lambda m: m.group(1), optimise)
        s = synthesize_persistent(plain, text, mission=single, objective=goal, optimise=optimise, max_states=limit,
                                  graph=graph, unknown_atoms=unknown)
        return TeamOfOnePersistent(**{**_fields(s), "formula": formula}, team=team, cost=cost)
    return _many(env, formula, mission, tree, goal, team, cost, sep, optimise, where, graph, strict, limit)


def _many(env, formula, mission, tree, goal, team, cost, sep, optimise, where, graph, strict, limit):
    from quadlab.abstraction.environment_graph import environment_graph
    from quadlab.abstraction.team import team_structure
    from quadlab.controller.team_control import TeamControlAutomaton
    from quadlab.spec.buchi import buchi_from_mission
    from quadlab.spec.scltl import atoms
    from quadlab.team_synthesis import refuse_on_games, unknown_team_atoms

    check_objective(mission, goal, env.model)
    refuse_on_games(env, goal)
    index = optimising_index(mission, optimise, where)
    unknown = unknown_team_atoms(env, formula, tree, strict, stacklevel=5)
    t0 = time.perf_counter()
    E = graph if graph is not None else environment_graph(env)
    B = buchi_from_mission(mission, atoms(tree), "powerset", max_states=limit)
    S = team_structure(env, E, team, B.props, separation=sep, cost=cost, fsa=B)
    return solve_persistent(env, formula, mission, goal, index, E, S, B, t0, unknown_atoms=unknown,
                            cls=TeamPersistentSynthesis, controller=lambda P, policy: TeamControlAutomaton(policy, S, team),
                            team=team, cost=cost)
