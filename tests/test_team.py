"""Teams of quadrotors (issue 17): the team structure, its synthesis, its control automaton.

The reference below is written from the issue's definitions only: joint states with
each vehicle's own observation (no lumping, no symmetry), rounds enumerated with
itertools, the three safety rules checked with shapely on E's paths, and min-max
value iteration over dictionaries.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re

import networkx as nx
import numpy as np
import pytest
import shapely

from quadlab import environment_graph, load_environment, synthesize
from quadlab.abstraction.environment_graph import edge_path, nearest_neighbours
from quadlab.abstraction.team import team_structure
from quadlab.controller.team_control import verify_team
from quadlab.environment.generate import random_environment
from quadlab.environment.team_fields import Vehicle, parse_team_option
from quadlab.errors import InputError
from quadlab.spec.automaton import fsa_from_formula
from quadlab.spec.scltl import FormulaError

SURVEILLANCE = "data/surveillance.yaml"


# --------------------------------------------------------------------------- the reference
def _rounds(env, E: nx.Graph, where: tuple[str, ...], sep: float):
    """Every safe joint move from ``where``: per vehicle its target (= where: hold)."""
    centre = {r.id: r.center for r in env.regions}
    options = [[r, *sorted(E.adj[r], key=env.region_ids.index)] for r in where]
    for targets in itertools.product(*options):
        if targets == where or len(set(targets)) < len(targets):
            continue  # nobody flies / two vehicles end on one region
        bad = False
        for i, j in itertools.combinations(range(len(where)), 2):
            if targets[i] == where[j] and targets[j] == where[i]:
                bad = True  # one edge flown both ways
            if sep > 0 and (targets[i] != where[i] or targets[j] != where[j]):
                gi = shapely.LineString(edge_path(E, where[i], targets[i])) if targets[i] != where[i] else shapely.Point(centre[where[i]])
                gj = shapely.LineString(edge_path(E, where[j], targets[j])) if targets[j] != where[j] else shapely.Point(centre[where[j]])
                bad |= gi.distance(gj) < sep
        if not bad:
            yield targets


def _letter(names, observed, atoms) -> frozenset:
    """The atoms that hold when vehicle ``names[i]`` observed ``observed[i]`` (None: nothing)."""
    out = set()
    for v, p in zip(names, observed):
        if p is not None:
            out |= {a for a in (p, f"{p}@{v}") if a in atoms}
    return frozenset(out)


def reference_value(env, formula: str, team, cost: str, sep: float, E=None) -> float:
    """J* of the team by min-max value iteration on explicit joint states."""
    E = environment_graph(env) if E is None else E
    A = fsa_from_formula(formula, alphabet="powerset")
    atoms = set(A.props)
    names = tuple(v.name for v in team)
    shows = {r.id: r.properties for r in env.regions}
    start = tuple(v.initial_region for v in team)
    initial = []
    for obs in itertools.product(*(shows[r] for r in start)):
        initial.append((start, obs, A.step(A.initial, _letter(names, obs, atoms))))
    # the reachable joint states (positions, observations, automaton state) and their moves
    moves, todo, seen = {}, list(initial), set(initial)
    while todo:
        x = todo.pop()
        where, _, q = x
        moves[x] = []
        for targets in _rounds(env, E, where, sep):
            legs = [E.edges[a, b]["weight"] if a != b else 0.0 for a, b in zip(where, targets)]
            w = sum(legs) if cost == "total-distance" else max(legs)
            succ = []
            for obs in itertools.product(*((shows[t] if t != a else (None,)) for a, t in zip(where, targets))):
                y = (targets, obs, A.step(q, _letter(names, obs, atoms)))
                succ.append(y)
                if y not in seen:
                    seen.add(y)
                    todo.append(y)
            moves[x].append((w, succ))
    J = {x: (0.0 if x[2] in A.accepting else math.inf) for x in moves}
    for _ in range(len(J) + 2):
        new = {x: 0.0 if x[2] in A.accepting else min((w + max(J[y] for y in succ) for w, succ in moves[x]), default=math.inf)
               for x in moves}
        if new == J:
            break
        J = new
    return max(J[x] for x in initial)


def _region_formula(env, rid: str, vehicle: str | None = None) -> str:
    props = env.region(rid).properties
    return "(" + " | ".join(p if vehicle is None else f"{p}@{vehicle}" for p in props) + ")"


def _missions(env):
    ids = env.region_ids
    last, mid = ids[-1], ids[len(ids) // 2]
    yield f"F {_region_formula(env, last)} & F {_region_formula(env, mid)}"
    yield f"F {_region_formula(env, last, 'q2')} & F {_region_formula(env, mid, 'q1')}"
    yield f"!{_region_formula(env, mid)} U {_region_formula(env, last)}"


@pytest.mark.parametrize("seed", [0, 2, 4, 5, 7])
@pytest.mark.parametrize("cost", ["total-distance", "makespan"])
def test_two_vehicles_on_random_maps_match_the_literal_reference(seed, cost):
    env = random_environment(seed)
    ids = env.region_ids
    team = (Vehicle("q1", ids[0]), Vehicle("q2", ids[-1] if len(ids) > 2 else ids[1]))
    E = environment_graph(env)
    checked = 0
    for formula in _missions(env):
        for sep in (None, 0.0, 1.5):
            s = synthesize(env, formula, team=team, cost=cost, team_separation=sep, graph=E)
            expected = reference_value(env, formula, team, cost, 2 * env.robot.inflation if sep is None else sep, E)
            got = s.policy.worst_case
            assert (math.isinf(got) and math.isinf(expected)) or got == pytest.approx(expected, abs=1e-9), (formula, sep)
            checked += math.isfinite(expected)
    assert checked  # some mission is realizable on this map


def test_surveillance_team_matches_the_reference_and_verifies():
    env = load_environment(SURVEILLANCE)
    for cost in ("total-distance", "makespan"):
        s = synthesize(env, team="q1@r5,q2@r3", cost=cost)
        ref = reference_value(env, env.mission, parse_team_option("q1@r5,q2@r3", env), cost, 2 * env.robot.inflation)
        assert s.policy.worst_case == pytest.approx(ref, abs=1e-9) and math.isfinite(ref)
        v = verify_team(s.control_automaton)
        assert v.ok and v.runs >= 3 and v.worst_cost == pytest.approx(s.policy.worst_case, abs=1e-9)
    one = synthesize(env).policy.worst_case
    assert s.policy.worst_case < one  # two quadrotors finish sooner than one


def test_symmetry_changes_nothing_but_the_size():
    env = load_environment(SURVEILLANCE)
    E = environment_graph(env)
    team = (Vehicle("q1", "r5"), Vehicle("q2", "r3"), Vehicle("q3", "r4"))
    for formula in ("F (rwd1 | rwd2) & F rwd3 & F (rwd2 | dmg2)", env.mission):
        A = fsa_from_formula(formula, alphabet="powerset")
        from quadlab.objectives.minmax import value_iteration
        from quadlab.product import product

        sym = team_structure(env, E, team, A.props, symmetric=True, separation=0.0)
        full = team_structure(env, E, team, A.props, symmetric=False, separation=0.0)
        assert sym.number_of_classes < full.number_of_classes
        vs, vf = value_iteration(product(sym, A)), value_iteration(product(full, A))
        assert vs.worst_case == pytest.approx(vf.worst_case, abs=1e-9) and math.isfinite(vs.worst_case)


@pytest.mark.parametrize("seed", range(6))
def test_a_team_of_one_is_the_single_vehicle_pipeline(seed):
    env = random_environment(seed)
    E = environment_graph(env)
    r = env.region_ids[-1]
    for formula in (f"F {_region_formula(env, r)}", f"!{_region_formula(env, r)} U {_region_formula(env, env.region_ids[0])}",
                    f"F {_region_formula(env, r)} & F {_region_formula(env, env.region_ids[1])}"):
        single = synthesize(env, formula, graph=E)
        one = synthesize(env, formula, team=(Vehicle("q1", env.initial_region),), graph=E)
        extra = one.summary()
        assert {k: v for k, v in extra.items() if k not in ("team", "cost")} == single.summary()
        assert extra["team"] == ["q1"] and extra["cost"] == "total-distance"
        # the team structure itself, with one vehicle, has the same values as T
        from quadlab.objectives.minmax import value_iteration
        from quadlab.product import product

        A = fsa_from_formula(formula, alphabet="powerset")
        S = team_structure(env, E, (Vehicle("q1", env.initial_region),), A.props)
        got = value_iteration(product(S, A)).worst_case
        want = single.policy.worst_case
        assert (math.isinf(got) and math.isinf(want)) or got == pytest.approx(want, abs=1e-9)
        named = re.sub(r"\b(p[0-9]|base)\b", r"\1@q1", formula)  # the same mission, naming the vehicle
        assert "@q1" in named
        vehicle = synthesize(env, named, team="q1@" + env.initial_region, graph=E)
        assert vehicle.policy.worst_case == single.policy.worst_case and vehicle.formula == named


def test_without_a_team_nothing_changes():
    a = synthesize(SURVEILLANCE).summary()
    assert "team" not in a and "cost" not in a and a["first_action"] == ["r5", "r1"]


def test_vehicle_atoms_and_anonymous_atoms():
    env = load_environment(SURVEILLANCE)
    # q2 starts on r3, which shows rwd3: "F rwd3" holds at once, "F rwd3@q1" needs q1 to fly there
    s = synthesize(env, "F rwd3@q1 & F (rwd1 | rwd2)", team="q1@r5,q2@r3")
    t = synthesize(env, "F rwd3 & F (rwd1 | rwd2)", team="q1@r5,q2@r3")
    assert not s.structure.symmetric and t.structure.symmetric
    assert math.isfinite(s.policy.worst_case) and s.policy.worst_case > t.policy.worst_case
    team = parse_team_option("q1@r5,q2@r3", env)
    assert s.policy.worst_case == pytest.approx(reference_value(env, s.formula, team, "total-distance", 0.5), abs=1e-9)
    assert t.policy.worst_case == pytest.approx(reference_value(env, t.formula, team, "total-distance", 0.5), abs=1e-9)
    with pytest.raises(FormulaError) as err:
        synthesize(env, "F rwd1 & F rwd2@q7", team="q1@r5,q2@r3")
    assert err.value.position == 11 and "q7" in str(err.value)


@pytest.mark.parametrize("team, message", [
    ("q1@r5,q2@r5", "team: q2@r5: vehicles q1 and q2 both start on region 'r5'"),
    ("q1@r9", "team: q1@r9: unknown region 'r9'"),
    ("Q1@r5", "team: Q1@r5: vehicle names are"),
    ("base@r5", "team: base@r5: vehicle 'base' has the name of a property"),
    ("q1@r5,q1@r3", "team: q1@r3: vehicle 'q1' named twice"),
    ("q1", "team: expected NAME@REGION, got 'q1'"),
])
def test_bad_team_options_name_the_option(team, message):
    from quadlab.cli._common import message_of

    with pytest.raises(InputError) as err:
        synthesize(SURVEILLANCE, team=team)
    assert str(err.value).startswith(message)  # the library names the parameter, the command its flag
    assert message_of(err.value).startswith("--" + message) and err.value.parameter == "team"


def test_makespan_with_another_objective_is_refused():
    with pytest.raises(InputError, match="^cost: the makespan cost applies to the worst-case objective only"):
        synthesize("data/surveillance_probabilistic.yaml", team="q1@r5,q2@r3", cost="makespan", objective="max-probability")


def test_nearest_neighbours_keeps_k_nearest_made_symmetric():
    env = load_environment(SURVEILLANCE)
    E = environment_graph(env)
    for k in (1, 2, 3):
        G = nearest_neighbours(E, k)
        for r in E.nodes:
            near = sorted(E.adj[r], key=lambda s: (E.adj[r][s]["weight"], env.region_ids.index(s)))[:k]
            assert all(G.has_edge(r, s) for s in near)
        for a, b in G.edges:
            assert b in sorted(E.adj[a], key=lambda s: (E.adj[a][s]["weight"], env.region_ids.index(s)))[:k] or \
                a in sorted(E.adj[b], key=lambda s: (E.adj[b][s]["weight"], env.region_ids.index(s)))[:k]
    env3 = dataclasses.replace(env, graph_neighbours=2)
    assert sorted(environment_graph(env3).edges) == sorted(nearest_neighbours(E, 2).edges)


def test_team_runs_follow_the_rounds():
    s = synthesize(SURVEILLANCE, team="q1@r5,q2@r3")
    C = s.control_automaton
    adv = C.run(adversary=True)
    assert adv.accepted and adv.cost == pytest.approx(s.policy.worst_case)
    first = adv.rounds[0]
    assert first == {"q1": ("r5", "base"), "q2": ("r3", "rwd3")}
    # replaying the adversary's observations gives the same run
    obs = [{v: o for v, (_, o) in rnd.items() if o is not None} for rnd in adv.rounds]
    again = C.run(obs)
    assert again.rounds == adv.rounds and again.cost == adv.cost
    with pytest.raises(InputError, match="round 2: the vehicles that arrive are q1"):
        C.run([obs[0], {"q2": "rwd3"}])
    with pytest.raises(InputError, match="round 1: q1 is at r5, which shows base, not 'rwd1'"):
        C.run([{"q1": "rwd1", "q2": "rwd3"}])


def test_sampled_team_runs_on_an_mdp_are_accepted():
    s = synthesize("data/surveillance_probabilistic.yaml", team="q1@r5,q2@r3", objective="max-probability")
    assert s.summary()["probability"] == pytest.approx(1.0)
    C = s.control_automaton
    # as for one vehicle: C runs the objective's policy; the min-max policy is kept beside it
    assert C.policy is s.policy and s.policy is not s.minmax_policy and s.policy.objective == s.objective
    for seed in range(5):
        run = C.run(choose=C.sampler(seed))
        assert run.accepted
    np.testing.assert_allclose(s.product.initial_prob.sum(), 1.0)


# --------------------------------------------------------------------------- against Storm (mdp files)
def _mdp(env, seed: int):
    """``env`` with every region's properties given random probabilities (an mdp file)."""
    from fractions import Fraction

    rng = np.random.default_rng(seed)
    regions = []
    for r in env.regions:
        if len(r.properties) > 1:
            w = rng.integers(1, 5, len(r.properties))
            probs = tuple(Fraction(int(x), int(w.sum())) for x in w)
            r = dataclasses.replace(r, probabilities=probs)
        regions.append(r)
    return dataclasses.replace(env, regions=tuple(regions))


def team_prism(env, formula: str, team, sep: float, E, unit: float | None = None) -> str:
    """A PRISM mdp with one module per vehicle (its region and what it observed),
    one module for the mission's automaton, and one synchronised command per safe
    joint move (the reference's rounds).  Phase 2: the initial observations;
    phase 0: the team moves; phase 1: the automaton reads the round's letter.
    With ``unit``, rewards are whole units (each round's distance rounded up)."""
    A = fsa_from_formula(formula, alphabet="powerset")
    atoms = set(A.props)
    names = [v.name for v in team]
    ids = list(env.region_ids)
    props = list(env.properties)
    none = len(props)
    reg = {r.id: r for r in env.regions}

    def observe(i, r):
        R = reg[r]
        probs = R.probabilities or (1,) * len(R.properties)
        return " + ".join(f"{p.numerator}/{p.denominator}:(o{i}'={props.index(x)})" if hasattr(p, "numerator") and not isinstance(p, int)
                          else f"1:(o{i}'={props.index(x)})" for x, p in zip(R.properties, probs))

    lines = ["mdp"]
    moves = []  # (label, where, targets, weight)
    positions = set(itertools.permutations(ids, len(team)))
    for where in sorted(positions):
        for targets in _rounds(env, E, where, sep):
            legs = [E.edges[a, b]["weight"] if a != b else 0.0 for a, b in zip(where, targets)]
            moves.append((f"m{len(moves)}", where, targets, sum(legs)))
    for i, v in enumerate(team):
        lines += [f"module veh{i}", f"  x{i} : [0..{len(ids) - 1}] init {ids.index(v.initial_region)};",
                  f"  o{i} : [0..{none}] init {none};",
                  f"  [start] true -> {observe(i, v.initial_region)};"]
        for label, where, targets, _ in moves:
            if targets[i] == where[i]:
                lines.append(f"  [{label}] x{i}={ids.index(where[i])} -> (o{i}'={none});")
            else:
                upd = observe(i, targets[i]).replace(":(o", f":(x{i}'={ids.index(targets[i])})&(o")
                lines.append(f"  [{label}] x{i}={ids.index(where[i])} -> {upd};")
        lines.append("endmodule")
    lines += ["module mission", f"  q : [0..{A.number_of_states - 1}] init {A.initial};", "  ph : [0..2] init 2;",
              "  [start] ph=2 -> (ph'=1);"]
    lines += [f"  [{label}] ph=0 -> (ph'=1);" for label, *_ in moves]
    for combo in itertools.product(range(none + 1), repeat=len(team)):
        letter = _letter(names, [props[c] if c < none else None for c in combo], atoms)
        guard = " & ".join(f"o{i}={c}" for i, c in enumerate(combo))
        for q in range(A.number_of_states):
            lines.append(f"  [] ph=1 & q={q} & {guard} -> (q'={A.step(q, letter)})&(ph'=0);")
    lines.append("endmodule")
    acc = " | ".join(f"q={q}" for q in sorted(A.accepting)) or "false"
    lines.append(f'label "accepting" = ph=0 & ({acc});')
    lines.append('rewards "distance"')
    lines += [f"  [{label}] true : {repr(w) if unit is None else math.ceil(w / unit - 1e-9)};" for label, _, _, w in moves]
    lines.append("endrewards")
    return "\n".join(lines) + "\n"


def _storm(text: str, prop: str, path) -> float:
    stormpy = pytest.importorskip("stormpy")
    path.write_text(text)
    prog = stormpy.parse_prism_program(str(path))
    props = stormpy.parse_properties(prop, prog)
    model = stormpy.build_model(prog, props)
    res = stormpy.model_checking(model, props[0], only_initial_states=True)
    return float(res.get_value(model.initial_states[0]))


@pytest.mark.parametrize("seed", [0, 2, 5])
def test_team_objectives_on_mdp_files_equal_storms(seed, tmp_path):
    env = _mdp(random_environment(seed), seed)
    assert env.model == "mdp"
    ids = env.region_ids
    team = (Vehicle("q1", ids[0]), Vehicle("q2", ids[-1]))
    E = environment_graph(env)
    for formula in _missions(env):
        text = team_prism(env, formula, team, 2 * env.robot.inflation, E)
        mp = synthesize(env, formula, team=team, objective="max-probability", graph=E).summary()["probability"]
        assert mp == pytest.approx(_storm(text, 'Pmax=? [F "accepting"]', tmp_path / "m.prism"), abs=1e-6)
        ed = synthesize(env, formula, team=team, objective="expected-distance", graph=E).summary()["expected_distance"]
        ref = _storm(text, 'R{"distance"}min=? [F "accepting"]', tmp_path / "m.prism")
        assert (ed is None and math.isinf(ref)) or ed == pytest.approx(ref, rel=1e-5), formula


def test_surveillance_team_on_the_probabilistic_file_equals_storm(tmp_path):
    env = load_environment("data/surveillance_probabilistic.yaml")
    team = parse_team_option("q1@r5,q2@r3", env)
    E = environment_graph(env)
    text = team_prism(env, env.mission, team, 2 * env.robot.inflation, E)
    ed = synthesize(env, team=team, objective="expected-distance", graph=E).summary()
    assert ed["probability"] == pytest.approx(_storm(text, 'Pmax=? [F "accepting"]', tmp_path / "m.prism"), abs=1e-6)
    assert ed["expected_distance"] == pytest.approx(_storm(text, 'R{"distance"}min=? [F "accepting"]', tmp_path / "m.prism"), rel=1e-5)
    # the discretised budget (Storm's reward bounds want whole units): rounds rounded up to 0.5 m, D = 5 m = 10 units
    b = synthesize(env, team=team, objective="budget", budget=5.0, budget_resolution=0.5, graph=E).summary()
    units = team_prism(env, env.mission, team, 2 * env.robot.inflation, E, unit=0.5)
    assert b["probability_within_budget"] == pytest.approx(_storm(units, 'Pmax=? [F{"distance"}<=10 "accepting"]', tmp_path / "m.prism"), abs=1e-6)


def test_three_vehicles_match_the_reference_and_map_places_to_vehicles():
    env = load_environment(SURVEILLANCE)
    team = parse_team_option("q1@r5,q2@r2,q3@r1", env)
    for formula, cost in [("F rwd3 & F (rwd2 | dmg2)", "total-distance"), ("F rwd3 & F (rwd2 | dmg2)", "makespan"),
                          ("F rwd3@q1", "total-distance")]:
        s = synthesize(env, formula, team=team, cost=cost, team_separation=0.0)
        ref = reference_value(env, formula, team, cost, 0.0)
        assert math.isfinite(ref) and s.policy.worst_case == pytest.approx(ref, abs=1e-9), (formula, cost)
        assert verify_team(s.control_automaton).ok
    # under symmetry the vehicle on r2 (q2, place 1 in file order) is the one sent to r3
    s = synthesize(env, "F rwd3", team=team, team_separation=0.0)
    assert s.structure.symmetric and s.first_action == {"q1": None, "q2": "r3", "q3": None}


@pytest.mark.parametrize("objective, budget", [("worst-case", None), ("max-probability", None),
                                               ("expected-distance", None), ("budget", 9.0)])
def test_a_team_of_one_on_the_probabilistic_file_gives_todays_results(objective, budget):
    path = "data/surveillance_probabilistic.yaml"
    today = synthesize(path, objective=objective, budget=budget).summary()
    one = synthesize(path, objective=objective, budget=budget, team="q1@r5").summary()
    assert one.pop("team") == ["q1"] and one.pop("cost") == "total-distance" and one == today


def test_a_team_on_a_game_file_in_the_worst_case():
    """On a game file the worst case reads no probability: the team reports the min-max
    value, exactly as the reference, on a structure whose sets are all the adversary's
    (the stochastic objectives on game files: tests/test_team_game.py)."""
    from quadlab.objectives import MaxProbability

    env = load_environment("data/surveillance_probabilistic.yaml")
    env = dataclasses.replace(env, regions=tuple(dataclasses.replace(r, probabilities=None) if r.id == "r4" else r
                                                 for r in env.regions))
    assert env.model == "game"
    team = parse_team_option("q1@r5,q2@r3", env)
    s = synthesize(env, team=team)
    ref = reference_value(env, env.mission, team, "total-distance", 2 * env.robot.inflation)
    assert math.isfinite(ref) and s.policy.worst_case == pytest.approx(ref, abs=1e-9)
    assert s.stochastic is None and s.policy is s.minmax_policy
    d = s.summary()
    assert d["model"] == "game" and d["probability"] == 1.0 and d["expected_distance"] == pytest.approx(ref, abs=1e-9)
    assert verify_team(s.control_automaton).ok
    assert s.structure.silent is None and s.structure.set_prob is None
    mp = synthesize(env, team=team, objective=MaxProbability())  # chance kept: the min-max value is the same
    assert mp.structure.silent is not None and mp.minmax_policy.worst_case == pytest.approx(ref, abs=1e-9)
