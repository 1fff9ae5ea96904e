"""A team's stochastic objectives on game files (some regions adversarial, some probabilistic).

The semantics: in a round, chance draws the probabilistic arrivals' observations
first (independently per vehicle), then the adversary, seeing them, picks the
adversarial arrivals'.  The reference below is literal: explicit joint states
(positions, observations, automaton state), the rounds and the three safety
rules of :mod:`tests.test_team`, the chance-then-adversary outcome of each
round, and the stochastic game solved by value iteration to convergence
(max-probability), the almost-sure region by its fixed point and the expected
distance on it by value iteration (expected-distance), and the budget by
recursion over the distance left.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
from fractions import Fraction

import numpy as np
import pytest

from quadlab import environment_graph, load_environment, synthesize
from quadlab.controller.team_exports import export_team_json
from quadlab.environment.generate import random_environment
from quadlab.environment.team_fields import Vehicle, parse_team_option
from quadlab.spec.automaton import fsa_from_formula
from tests.test_team import _letter, _missions, _rounds, team_prism

PROBABILISTIC = "data/surveillance_probabilistic.yaml"


def _game(env, seed: int, adversarial=None):
    """``env`` with each region of several properties made adversarial or given random
    probabilities (``adversarial``: the ids to make adversarial; default: at random)."""
    rng = np.random.default_rng(seed)
    regions = []
    for r in env.regions:
        if len(r.properties) > 1:
            adv = rng.random() < 0.5 if adversarial is None else r.id in adversarial
            w = rng.integers(1, 5, len(r.properties))
            probs = None if adv else tuple(Fraction(int(x), int(w.sum())) for x in w)
            r = dataclasses.replace(r, probabilities=probs)
        regions.append(r)
    return dataclasses.replace(env, regions=tuple(regions))


# --------------------------------------------------------------------------- the reference
def _outcomes(env, where, targets):
    """A round's outcome, chance first: ``[(p, [observations per adversary answer])]``,
    each observation a tuple per vehicle (None: it held)."""
    reg = {r.id: r for r in env.regions}
    chance, adversary = [], []
    for a, t in zip(where, targets):
        if t == a:
            chance.append([(None, Fraction(1))])
            adversary.append([None])
            continue
        R = reg[t]
        if R.probabilities is None and len(R.properties) > 1:  # adversarial
            chance.append([(None, Fraction(1))])
            adversary.append(list(R.properties))
        else:
            chance.append(list(zip(R.properties, R.probabilities or (Fraction(1),))))
            adversary.append([None])
    out = []
    for draw in itertools.product(*chance):
        p = math.prod(x[1] for x in draw)
        answers = [tuple(c[0] if c[0] is not None else a for c, a in zip(draw, ans))
                   for ans in itertools.product(*adversary)]
        out.append((p, answers))
    return out


@dataclasses.dataclass
class Game:
    initial: list  # [(p, [joint states per adversary answer])]
    moves: dict  # joint state -> [(weight, [(p, [successors per answer])])]
    final: set


def reference_game(env, formula: str, team, sep: float, E) -> Game:
    A = fsa_from_formula(formula, alphabet="powerset")
    atoms = set(A.props)
    names = tuple(v.name for v in team)
    start = tuple(v.initial_region for v in team)

    def state(where, obs, q):
        return (where, obs, A.step(q, _letter(names, obs, atoms)))

    initial = [(p, [state(start, obs, A.initial) for obs in answers])
               for p, answers in _outcomes(env, tuple(None for _ in start), start)]
    moves: dict = {}
    todo = [y for _, ys in initial for y in ys]
    while todo:
        x = todo.pop()
        if x in moves:
            continue
        where, _, q = x
        moves[x] = []
        if q in A.accepting:
            continue
        for targets in _rounds(env, E, where, sep):
            legs = [E.edges[a, b]["weight"] if a != b else 0.0 for a, b in zip(where, targets)]
            branches = [(p, [state(targets, obs, q) for obs in answers]) for p, answers in _outcomes(env, where, targets)]
            moves[x].append((sum(legs), branches))
            todo += [y for _, ys in branches for y in ys if y not in moves]
    return Game(initial, moves, {x for x in moves if x[2] in A.accepting})


def _start(G: Game, V: dict, adversary) -> float:
    return float(sum(p * adversary(V[y] for y in ys) for p, ys in G.initial))


def reference_probability(G: Game) -> float:
    """Max over the controller, min over the adversary, expectation over chance: value
    iteration from 0 until it moves by less than 1e-14."""
    V = {x: 1.0 if x in G.final else 0.0 for x in G.moves}
    for _ in range(200_000):
        new = {x: 1.0 if x in G.final else max((sum(float(p) * min(V[y] for y in ys) for p, ys in br)
                                                for _, br in G.moves[x]), default=0.0) for x in G.moves}
        delta = max(abs(new[x] - V[x]) for x in V)
        V = new
        if delta < 1e-14:
            break
    return _start(G, V, min)


def almost_sure(G: Game) -> set:
    """The states from which the controller reaches a final state with probability 1
    whatever the adversary does: nu W. mu Y. final | some move staying in W whose
    some chance branch lands in Y for every answer."""
    W = set(G.moves)
    while True:
        Y = set(G.final & W)
        grew = True
        while grew:
            grew = False
            for x in W - Y:
                for _, br in G.moves[x]:
                    if all(y in W for _, ys in br for y in ys) and any(all(y in Y for y in ys) for p, ys in br if p > 0):
                        Y.add(x)
                        grew = True
                        break
        if Y == W:
            return W
        W = Y


def reference_expected_distance(G: Game) -> float:
    """Min over the controller's moves that stay almost sure, max over the adversary,
    expectation over chance, of the distance to a final state (inf when the start is
    not almost sure): value iteration from 0."""
    W = almost_sure(G)
    if any(y not in W for p, ys in G.initial if p > 0 for y in ys):
        return math.inf
    safe = {x: [(w, br) for w, br in G.moves[x] if all(y in W for _, ys in br for y in ys)] for x in W}
    V = {x: 0.0 for x in W}
    for _ in range(200_000):
        new = {x: 0.0 if x in G.final else min(w + sum(float(p) * max(V[y] for y in ys) for p, ys in br)
                                               for w, br in safe[x]) for x in W}
        delta = max(abs(new[x] - V[x]) for x in V)
        V = new
        if delta < 1e-13:
            break
    return _start(G, V, max)


def reference_budget(G: Game, D: float) -> float:
    """The highest probability of acceptance within distance ``D`` (exact distances)."""

    @functools.cache
    def value(x, left: float) -> float:
        if x in G.final:
            return 1.0
        return max((sum(float(p) * min(value(y, left - w) for y in ys) for p, ys in br)
                    for w, br in G.moves[x] if w <= left + 1e-9), default=0.0)

    return float(sum(float(p) * min(value(y, D) for y in ys) for p, ys in G.initial))


# --------------------------------------------------------------------------- the cross-checks
def _game_missions(env):
    """The missions of test_team, and one that two vehicles can only meet in one round: the first of them to
    see a property of the first probabilistic region of several properties, the second, in the same round, the
    matching property of the first adversarial one (never the mismatched pair)."""
    yield from _missions(env)
    c = next(r for r in env.regions if r.kind == "probabilistic" and len(r.properties) > 1).properties
    a = next(r for r in env.regions if r.kind == "adversarial").properties
    yield (f"(!({c[0]}@q1 & {a[1]}@q2) & !({c[1]}@q1 & {a[0]}@q2)) U "
           f"(({c[0]}@q1 & {a[0]}@q2) | ({c[1]}@q1 & {a[1]}@q2))")


#: (seed, adversarial regions, team, whether some probability is strictly between 0 and 1 there)
CASES = [(0, ("r2",), "q1@r4,q2@r2", True), (1, ("r3",), "q1@r1,q2@r2", True), (5, ("r5",), "q1@r2,q2@r5", False),
         (4, ("r3",), None, False)]


@pytest.mark.parametrize("seed, adversarial, team_text, strict", CASES)
def test_two_vehicles_on_game_files_match_the_literal_reference(seed, adversarial, team_text, strict):
    env = _game(random_environment(seed), seed, adversarial)
    assert env.model == "game"
    ids = env.region_ids
    team = parse_team_option(team_text, env) if team_text else (Vehicle("q1", ids[0]), Vehicle("q2", ids[-1]))
    E = environment_graph(env)
    mixed, between = 0, 0
    for formula in _game_missions(env):
        G = reference_game(env, formula, team, 2 * env.robot.inflation, E)
        mp = synthesize(env, formula, team=team, objective="max-probability", graph=E)
        mixed += int(mp.structure.silent.sum())
        ref_p = reference_probability(G)
        assert mp.probability == pytest.approx(ref_p, abs=1e-9), formula
        between += 1e-6 < ref_p < 1 - 1e-6
        ed = synthesize(env, formula, team=team, objective="expected-distance", graph=E).summary()["expected_distance"]
        ref = reference_expected_distance(G)
        assert (ed is None and math.isinf(ref)) or ed == pytest.approx(ref, abs=1e-9), formula
        wc = synthesize(env, formula, team=team, graph=E)  # the worst case: today's structure, no intermediate node
        assert wc.structure.silent is None and mp.minmax_policy.worst_case == pytest.approx(wc.policy.worst_case, abs=1e-9)
        D = 0.8 * wc.policy.worst_case if math.isfinite(wc.policy.worst_case) else 20.0
        b = synthesize(env, formula, team=team, objective="budget", budget=D, graph=E).summary()
        ref_b = reference_budget(G, D)
        assert b["probability_within_budget"] == pytest.approx(ref_b, abs=1e-9), formula
        between += 1e-6 < ref_b < 1 - 1e-6
    assert mixed and bool(between) == strict  # some round joins adversarial and probabilistic arrivals; some probability is not 0 or 1


MATCH = """name: match
units: m
boundary: [[0, 0], [8, 0], [8, 8], [0, 8]]
robot: {radius: 0.20, safety_margin: 0.05}
team: [{name: q1, initial_region: r1}, {name: q2, initial_region: r2}]
regions:
  - {id: r1, polygon: [[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]], properties: [base]}
  - {id: r2, polygon: [[6.5, 0.5], [7.5, 0.5], [7.5, 1.5], [6.5, 1.5]], properties: [base]}
  - {id: r3, polygon: [[0.5, 6.5], [1.5, 6.5], [1.5, 7.5], [0.5, 7.5]], properties: {x: 0.5, y: 0.5}}
  - {id: r4, polygon: [[6.5, 6.5], [7.5, 6.5], [7.5, 7.5], [6.5, 7.5]], properties: KIND}
"""
#: the two vehicles must see the same property in one round, and never different ones in one round
SAME = "(!(x@q1 & y@q2) & !(y@q1 & x@q2)) U ((x@q1 & x@q2) | (y@q1 & y@q2))"


def _adversary_first(G: Game) -> float:
    """The other order (the adversary picks blind, then chance draws), for contrast: the same game with
    each round's min taken over the adversary's answers outside the expectation."""
    V = {x: 1.0 if x in G.final else 0.0 for x in G.moves}
    for _ in range(200):
        V = {x: 1.0 if x in G.final else max((min(sum(float(p) * V[ys[i]] for p, ys in br) for i in range(len(br[0][1])))
                                               for _, br in G.moves[x]), default=0.0) for x in G.moves}
    return float(sum(float(p) * min(V[y] for y in ys) for p, ys in G.initial))


@pytest.mark.parametrize("kind, expected", [("[x, y]", 0.0), ("{x: 0.5, y: 0.5}", 0.5)])
def test_the_adversary_sees_the_chance_draw(kind, expected, tmp_path):
    """r3 is a fair coin; r4 is adversarial (a game) or a second coin (an mdp).  The mission can only be met in a
    round where both vehicles arrive at once: against an adversary who sees the coin it is lost (0), against an
    adversary who picked first it would be won half the time, as against the second coin."""
    path = tmp_path / "match.yaml"
    path.write_text(MATCH.replace("KIND", kind))
    env = load_environment(str(path))
    E = environment_graph(env)
    s = synthesize(env, SAME, objective="max-probability", team_separation=0.0, graph=E)
    G = reference_game(env, SAME, env.team, 0.0, E)
    assert s.probability == pytest.approx(expected, abs=1e-9) and reference_probability(G) == pytest.approx(expected, abs=1e-9)
    assert _adversary_first(G) == pytest.approx(0.5, abs=1e-9)
    assert (s.structure.silent is not None and s.structure.silent.any()) == (env.model == "game")


def test_a_mixed_initial_round_is_chance_then_adversary():
    """Both vehicles start on regions of several properties, one adversarial, one probabilistic."""
    env = _game(random_environment(0), 0, ("r4",))
    team = parse_team_option("q1@r2,q2@r4", env)
    formula = "F p3 & F p4"
    s = synthesize(env, formula, team=team, objective="max-probability")
    S = s.structure
    assert S.silent[S.initial].all() and not np.isnan(S.initial_prob).any()
    G = reference_game(env, formula, team, 2 * env.robot.inflation, environment_graph(env))
    assert s.probability == pytest.approx(reference_probability(G), abs=1e-9)


@pytest.mark.parametrize("objective, budget", [("worst-case", None), ("max-probability", None),
                                               ("expected-distance", None), ("budget", 9.0)])
@pytest.mark.parametrize("path", [PROBABILISTIC, "random"])
def test_a_team_of_one_on_game_files_gives_todays_results(objective, budget, path):
    env = _surveillance_game() if path == PROBABILISTIC else _game(random_environment(5), 5, ("r5",))
    assert env.model == "game"
    formula = env.mission or next(iter(_missions(env)))
    today = synthesize(env, formula, objective=objective, budget=budget).summary()
    one = synthesize(env, formula, objective=objective, budget=budget, team=f"q1@{env.initial_region}").summary()
    assert one.pop("team") == ["q1"] and one.pop("cost") == "total-distance" and one == today


@pytest.mark.parametrize("seed", [0, 5])
def test_every_region_probabilistic_still_equals_storm(seed, tmp_path):
    """On an mdp file the team's structure is today's: the values are Storm's (the test of test_team, once more
    with the game code in place)."""
    from tests.test_team import _mdp, _storm

    env = _mdp(random_environment(seed), seed)
    ids = env.region_ids
    team = (Vehicle("q1", ids[0]), Vehicle("q2", ids[-1]))
    E = environment_graph(env)
    formula = next(iter(_missions(env)))
    text = team_prism(env, formula, team, 2 * env.robot.inflation, E)
    s = synthesize(env, formula, team=team, objective="max-probability", graph=E)
    assert s.structure.silent is None
    assert s.probability == pytest.approx(_storm(text, 'Pmax=? [F "accepting"]', tmp_path / "m.prism"), abs=1e-6)


# --------------------------------------------------------------------------- the controller
def _surveillance_game():
    """The probabilistic surveillance file with r4 adversarial: a round sending one vehicle
    to r4 and the other to r1 or r2 is chance then adversary."""
    env = load_environment(PROBABILISTIC)
    return dataclasses.replace(env, regions=tuple(dataclasses.replace(r, probabilities=None) if r.id == "r4" else r
                                                  for r in env.regions))


def _mixed(run, env) -> bool:
    """Whether some round of ``run`` had an adversarial and a probabilistic arrival of several properties."""
    kinds = [{env.region(r).kind for r, o in rnd.values() if o is not None and len(env.region(r).properties) > 1}
             for rnd in run.rounds[1:]]
    return any({"adversarial", "probabilistic"} <= k for k in kinds)


#: on the match map with r4 adversarial: won when the coin shows y, lost when it shows x (the adversary answers y)
COIN = "(!(x@q1 & y@q2)) U ((x@q1 & x@q2) | (y@q1 & (x@q2 | y@q2)))"


def _match(tmp_path, kind="[x, y]"):
    path = tmp_path / "match.yaml"
    path.write_text(MATCH.replace("KIND", kind))
    return path


def test_a_mixed_round_is_a_chance_set_of_intermediate_nodes(tmp_path):
    env = load_environment(str(_match(tmp_path)))
    S = synthesize(env, COIN, objective="max-probability").structure
    k0 = int(S.initial[0])
    both = next(s for s in S.slots(k0) if S.action(int(S.slot_action[s])) == (("r1", "r3"), ("r2", "r4")))
    mids = S.successors(both)
    assert S.silent[mids].all() and S.probabilities(both).tolist() == [0.5, 0.5]
    assert sorted(S.label(int(k)) for k in mids) == ["x@q1", "y@q1"]  # the coin's draw, before the adversary
    for k in mids.tolist():
        (slot,) = S.slots(k)
        assert S.slot_weight[slot] == 0 and S.action(int(S.slot_action[slot])) == ()
        assert not S.silent[S.successors(slot)].any() and np.isnan(S.probabilities(slot)).all()
    assert S.number_of_classes == len(set(map(S.positions, range(S.number_of_states))))


def test_the_team_automaton_runs_through_mixed_rounds(tmp_path):
    env = load_environment(str(_match(tmp_path)))
    s = synthesize(env, COIN, objective="max-probability")
    C = s.control_automaton
    G = reference_game(env, COIN, env.team, 2 * env.robot.inflation, s.graph)
    assert s.structure.silent.any() and s.probability == pytest.approx(0.5, abs=1e-9) == reference_probability(G)
    assert s.first_action == {"q1": "r3", "q2": "r4"}  # both at once: the mixed round
    assert export_team_json(C)["states"]  # (the machine's states: a joint move each, no intermediate node among them)
    G = s.product.to_networkx()  # an intermediate node's slot: no joint move, weight 0
    assert any(d["action"] == () and d["weight"] == 0.0 for _, _, d in G.edges(data=True))
    # sampled runs against the solver's adversary, who answers y to the coin's x: Monte Carlo within 4 standard
    # errors of the probability, and every run replays as observations, round for round
    runs = [C.run(choose=C.sampler(seed), max_rounds=50) for seed in range(400)]
    for run in runs:
        last = run.rounds[-1]
        assert last["q1"][1] is not None and last["q2"][1] is not None and run.accepted == (last["q1"][1] == "y")
    hits = sum(run.accepted for run in runs)
    assert abs(hits / len(runs) - 0.5) <= 4 * math.sqrt(0.25 / len(runs))
    for run in runs[:10]:
        again = C.run([{v: o for v, (_, o) in rnd.items() if o is not None} for rnd in run.rounds])
        assert again.regions == run.regions and again.accepted == run.accepted
    assert C.run([{"q1": "base", "q2": "base"}, {"q1": "x", "q2": "x"}]).accepted  # the adversary may answer x too


@pytest.mark.parametrize("objective", [("max-probability",), ("budget", "--budget", "20")])
def test_run_observe_reads_a_mixed_round(tmp_path, cli, objective):
    """A round's observations are one letter for the machine: the CLI reads q1=...,q2=... for a mixed round
    (on the product, and on the budget product over it)."""
    path = _match(tmp_path)
    args = ("--formula", COIN, "--objective", *objective, "--json")
    for observed, accepted in [("q1=base,q2=base/q1=y,q2=x", True), ("q1=base,q2=base/q1=x,q2=y", False)]:
        res = cli("run", str(path), *args, "--observe", observed)
        assert res.code == 0, res.err
        out = json.loads(res.out)
        assert out["regions"] == {"q1": ["r1", "r3"], "q2": ["r2", "r4"]} and out["accepted"] is accepted
    bad = cli("run", str(path), *args, "--observe", "q1=base,q2=base/q1=z,q2=x")
    assert bad.code == 2 and len(bad.err.strip().splitlines()) == 1
    sampled = cli("run", str(path), *args, "--sample", "3")
    assert sampled.code == 0 and len(json.loads(sampled.out)["rounds"]) == 2, sampled.err


def test_the_flight_supervisor_reads_a_mixed_round(tmp_path):
    """The team supervisor of a Drake flight steps the same machine (dry run: no flight)."""
    pytest.importorskip("pydrake")
    from quadlab.simulation.team_supervisor import TeamFlightRun, team_dry_run

    env = load_environment(str(_match(tmp_path)))
    C = synthesize(env, COIN, objective="max-probability").control_automaton
    assert team_dry_run(C, ["base", "base", "y", "x"]) == {"q1": ["r1", "r3"], "q2": ["r2", "r4"]}
    run = TeamFlightRun(C)
    assert run.step({"q1": "base", "q2": "base"}) == {"q1": "r3", "q2": "r4"}
    assert run.worst_observation("r4") in ("x", "y")
    assert run.step({"q1": "x", "q2": "y"}) is None and not run.accepted
