"""Persistent missions for a team of quadrotors (issue 17 with issue 16's missions).

* the worst-case gap of 2 vehicles on small random maps equals a literal
  brute-force reference written here: joint states with each vehicle's own
  observation (no lumping, no symmetry), rounds and the three safety rules (the
  team tests' ``_rounds``), the Büchi condition by the textbook fixpoint, and the
  gap by exhaustive min-max over (joint state, automaton state, distance since
  the last pi-visit), for integer thresholds;
* ``verify_persistent`` enumerates the team automaton against every behaviour;
* a team of one gives exactly the single vehicle's persistent results;
* on mdp files, the team's max-probability equals Storm's LTL model checking on
  a PRISM model with one module per vehicle, written here, to 1e-9 (exact arithmetic).
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import networkx as nx
import pytest

from quadlab import environment_graph, load_environment, synthesize
from quadlab.controller.persistent_control import verify_persistent
from quadlab.environment.generate import random_environment
from quadlab.environment.team_fields import Vehicle
from quadlab.spec.buchi import buchi_from_formula
from quadlab.spec.scltl import evaluate_lasso, parse
from tests.test_persistent_solvers import wins_within
from tests.test_team import _letter, _mdp, _region_formula, _rounds

SURVEILLANCE = "data/surveillance.yaml"


def _integer_graph(env) -> nx.Graph:
    """E with every edge length rounded up to whole metres (so gaps are whole numbers)."""
    E = environment_graph(env).copy()
    for _, _, d in E.edges(data=True):
        d["weight"] = float(math.ceil(d["weight"]))
    return E


def _joint_game(env, E, B, team, cost: str, sep: float):
    """The literal joint game: nodes (positions, observations, Büchi state); per node its
    rounds as (weight, successors); the initial nodes; each node's letter."""
    atoms = set(B.props)
    names = tuple(v.name for v in team)
    shows = {r.id: r.properties for r in env.regions}
    start = tuple(v.initial_region for v in team)
    initial, letter = [], {}
    for obs in itertools.product(*(shows[r] for r in start)):
        a = _letter(names, obs, atoms)
        x = (start, obs, B.step(B.initial, a))
        initial.append(x)
        letter[x] = a
    moves, todo = {}, list(initial)
    while todo:
        x = todo.pop()
        if x in moves:
            continue
        where, _, b = x
        moves[x] = []
        for targets in _rounds(env, E, where, sep):
            legs = [E.edges[u, v]["weight"] if u != v else 0.0 for u, v in zip(where, targets)]
            w = int(sum(legs) if cost == "total-distance" else max(legs))
            succ = []
            for obs in itertools.product(*((shows[t] if t != u else (None,)) for u, t in zip(where, targets))):
                a = _letter(names, obs, atoms)
                y = (targets, obs, B.step(b, a))
                letter[y] = a
                succ.append(y)
                todo.append(y)
            moves[x].append((w, succ))
    return moves, initial, letter


def brute_force_team_gap(env, E, formula: str, optimise: str, team, cost: str, sep: float, max_gap: int = 128):
    """The least whole threshold D for which the controller wins the literal joint game
    extended with the distance since the last pi-visit (above D: lost), by bisection
    (winning is monotone in D); inf if it loses at ``max_gap``."""
    B = buchi_from_formula(formula, props=sorted({a for a in _atoms(formula)}), alphabet="powerset")
    moves, initial, letter = _joint_game(env, E, B, team, cost, sep)
    pi = parse(optimise)
    is_pi = {x: evaluate_lasso(pi, [], [a]) for x, a in letter.items()}

    def wins(D: int) -> bool:
        return wins_within(D, initial, lambda x: moves[x], lambda x: is_pi[x], lambda x: x[2] != B.sink,
                           [lambda x, F=F: x[2] in F for F in B.acceptance_sets])

    if not wins(max_gap):
        return math.inf
    lo, hi = -1, max_gap  # wins(hi), not wins(lo)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if wins(mid) else (mid, hi)
    return hi


def _atoms(formula: str):
    from quadlab.spec.scltl import atoms

    return atoms(parse(formula))


def _missions(env):
    ids = env.region_ids
    last, mid = ids[-1], ids[len(ids) // 2]
    far, near = _region_formula(env, last), _region_formula(env, mid)
    yield f"G F {far} & G F base", far
    yield f"G F {_region_formula(env, last, 'q2')} & G F base@q1", _region_formula(env, last, "q2")
    yield f"G F base & G ({near} -> F {far})", "base"
    yield f"G F {near} & G !{_region_formula(env, last, 'q1')}", near


# each cost on a small map (seed 2) and on a larger one (a brute force of 15 to 27 s each)
@pytest.mark.parametrize("seed, cost", [(2, "total-distance"), (2, "makespan"), (0, "total-distance"), (7, "makespan")])
def test_two_vehicles_worst_case_gap_equals_the_brute_force_reference(seed, cost):
    env = random_environment(seed)
    ids = env.region_ids
    team = (Vehicle("q1", ids[0]), Vehicle("q2", ids[-1]))
    E = _integer_graph(env)
    finite = 0
    for formula, optimise in _missions(env):
        for sep in (0.0, 1.0):
            s = synthesize(env, formula, team=team, cost=cost, team_separation=sep, graph=E, optimise=optimise)
            ref = brute_force_team_gap(env, E, formula, optimise, team, cost, sep)
            assert s.worst_case_gap == ref or s.worst_case_gap == pytest.approx(ref, abs=1e-9), (formula, sep)
            if math.isfinite(ref):
                finite += 1
                v = verify_persistent(s.control_automaton, weight=_round_cost(E, cost))
                assert v.ok, v.failures
                assert v.worst_case_gap == pytest.approx(ref, abs=1e-9)
    assert finite  # some mission is realizable on this map


def _round_cost(E, cost: str):
    """A round's cost from E itself: the legs of the vehicles that fly, summed or their longest."""
    def weight(where, move):
        legs = [E.edges[where[v], r]["weight"] for v, r in move.items() if r is not None]
        return sum(legs) if cost == "total-distance" else max(legs)

    return weight


def test_two_vehicles_share_surveillance_and_verify():
    env = load_environment(SURVEILLANCE)
    formula = "G F rwd3 & G F base"
    one = synthesize(env, formula)
    two = synthesize(env, formula, team="q1@r5,q2@r3")
    assert two.worst_case_gap < one.worst_case_gap
    for cost in ("total-distance", "makespan"):
        s = synthesize(env, formula, team="q1@r5,q2@r3", cost=cost)
        v = verify_persistent(s.control_automaton, weight=_round_cost(environment_graph(env), cost))
        assert v.ok and v.worst_case_gap == pytest.approx(s.worst_case_gap, abs=1e-9)
        d = s.summary()
        assert d["team"] == ["q1", "q2"] and d["cost"] == cost and d["mission_class"] == "persistent"
        run = s.control_automaton.run(adversary=True, visits=12)
        assert max(run.gaps) <= s.worst_case_gap + 1e-9 and len(run.observations) == 12
        # the rounds of the adversary's run, replayed as observations, give the same run
        again = s.control_automaton.run(observations=run.observations)
        assert again.to_dict() == run.to_dict()
    assert synthesize(env, formula, team="q1@r5,q2@r3", cost="makespan").worst_case_gap <= two.worst_case_gap + 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_a_team_of_one_is_todays_persistent_pipeline(seed):
    env = random_environment(seed)
    E = environment_graph(env)
    for formula, optimise in _missions(env):
        if "@q2" in formula:
            continue
        plain = formula.replace("@q1", "")
        today = synthesize(env, plain, graph=E, optimise=optimise.replace("@q1", ""))
        one = synthesize(env, formula, team=f"q1@{env.initial_region}", graph=E, optimise=optimise)
        expect = {**today.summary(), "formula": formula, "team": ["q1"], "cost": "total-distance"}
        assert one.summary() == expect
        if today.control_automaton is not None:
            assert one.control_automaton.table() == today.control_automaton.table()


def test_a_team_of_one_on_the_probabilistic_file():
    env = load_environment("data/surveillance_probabilistic.yaml")
    formula = "G F rwd3 & G F base"
    today = synthesize(env, formula, objective="max-probability").summary()
    one = synthesize(env, formula, team="q1@r5", objective="max-probability").summary()
    assert one == {**today, "team": ["q1"], "cost": "total-distance"}


# --------------------------------------------------------------------------- against Storm (mdp files)
def team_ltl_prism(env, team, sep: float, E) -> str:
    """A PRISM mdp with one module per vehicle (its region and the property it observed
    in the last round, or none when it held) and one synchronised command per safe joint
    move (the team tests' ``_rounds``); a start command draws the initial observations.
    Labels: ``p`` (some vehicle observed p this round) and ``p__v`` for ``p@v``."""
    names = [v.name for v in team]
    ids, props = list(env.region_ids), list(env.properties)
    none = len(props)
    reg = {r.id: r for r in env.regions}

    def observe(i, r, moved_to=None):
        R = reg[r]
        probs = R.probabilities or (Fraction(1),) * len(R.properties)
        go = "" if moved_to is None else f"(x{i}'={ids.index(moved_to)})&"
        return " + ".join(f"{Fraction(p)}:{go}(o{i}'={props.index(x)})" for x, p in zip(R.properties, probs))

    moves = [(f"m{k}", w, t) for k, (w, t) in enumerate((w, t) for w in sorted(itertools.permutations(ids, len(team)))
                                                        for t in _rounds(env, E, w, sep))]
    lines = ["mdp", "module phase", "  started : bool init false;", "  [start] !started -> (started'=true);"]
    lines += [f"  [{label}] started -> true;" for label, *_ in moves]
    lines.append("endmodule")
    for i, v in enumerate(team):
        lines += [f"module veh{i}", f"  x{i} : [0..{len(ids) - 1}] init {ids.index(v.initial_region)};",
                  f"  o{i} : [0..{none}] init {none};", f"  [start] true -> {observe(i, v.initial_region)};"]
        for label, where, targets in moves:
            if targets[i] == where[i]:
                lines.append(f"  [{label}] x{i}={ids.index(where[i])} -> (o{i}'={none});")
            else:
                lines.append(f"  [{label}] x{i}={ids.index(where[i])} -> {observe(i, targets[i], targets[i])};")
        lines.append("endmodule")
    for k, p in enumerate(props):
        lines.append(f'label "{p}" = started & (' + " | ".join(f"o{i}={k}" for i in range(len(team))) + ");")
        for i, n in enumerate(names):
            lines.append(f'label "{p}__{n}" = started & o{i}={k};')  # (PRISM labels have no @)
    return "\n".join(lines) + "\n"


def storm_ltl(text: str, formula: str, path) -> float:
    pytest.importorskip("stormpy")
    import stormpy
    import stormpy.environments

    from quadlab.objectives.persistent.storm_ltl import prism_ltl

    path.write_text(text)
    prog = stormpy.parse_prism_program(str(path))
    ltl = prism_ltl(formula).replace("@", "__")
    props = stormpy.parse_properties(f"Pmax=? [X ({ltl})]", prog)
    model = stormpy.build_model[stormpy.Rational](prog, props)
    res = stormpy.model_checking(model, props[0], environment=stormpy.environments.exact())
    return float(Fraction(str(res.get_value(model.initial_states[0]))))


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_team_max_probability_on_mdp_files_equals_storms(seed, tmp_path):
    env = _mdp(random_environment(seed), seed)
    ids = env.region_ids
    team = (Vehicle("q1", ids[0]), Vehicle("q2", ids[-1]))
    E = environment_graph(env)
    text = team_ltl_prism(env, team, 0.0, E)
    values = []
    R = env.regions[1]  # a region of two or more properties, with probabilities
    p, q = R.properties[0], R.properties[1]
    risky = [f"G F base & F {p} & G !{q}", f"G F base@q1 & F {p}@q2 & G !{q}@q2", f"G F {p} & G !({q} & X {q})"]
    for formula in [f for f, _ in _missions(env)] + risky:
        got = synthesize(env, formula, team=team, team_separation=0.0, graph=E, objective="max-probability").probability
        assert got == pytest.approx(storm_ltl(text, formula, tmp_path / "team.prism"), abs=1e-9), formula
        values.append(got)
    assert any(0 < v < 1 for v in values) and any(v == 1 for v in values)
