"""Solvers of persistent missions, each cross-checked against an independent one.

* generalised-Büchi games: the winning region of the gap solver and of the
  almost-sure solver equals that of a literal textbook fixpoint written here;
* the worst-case gap equals a brute-force solver on another state space
  (product states extended with the distance flown since the last pi-visit,
  the controller losing above a threshold, thresholds searched upwards), and
  ``verify_persistent`` agrees on every instance;
* max-probability on MDPs equals Storm's LTL model checking on the MDP of T
  (built here) to 1e-9 with exact arithmetic, and Monte Carlo runs of C x MDP,
  each sampled until it enters a bottom strongly connected component, agree
  within 4 standard errors.
"""

from __future__ import annotations

import math
import random
from fractions import Fraction

import networkx as nx
import numpy as np
import pytest

from quadlab.abstraction.transition_system import transition_system
from quadlab.environment.definition import Environment, Region
from quadlab.controller.persistent_control import PersistentControlAutomaton, verify_persistent
from quadlab.objectives.persistent import almost_sure_region, persistent_max_probability, solve_gap
from quadlab.objectives.persistent.persistent_synthesis import _product_masks
from quadlab.structure import Arrays
from quadlab.product import product
from quadlab.spec.buchi import buchi_from_formula, classify
from quadlab.spec.scltl import parse

PROPS = ("a", "b", "c", "x")


class _Region:
    def __init__(self, rid, props, probabilities=None):
        self.id, self.properties, self.probabilities = rid, tuple(props), probabilities

    kind = Region.kind  # what T reads of a region, derived as on a real one


class _Env:
    def __init__(self, regions, initial):
        self.regions, self.initial_region = tuple(regions), initial
        self.region_ids = tuple(r.id for r in self.regions)
        self.properties = PROPS
        self.satisfaction = tuple((r.id, p) for r in self.regions for p in r.properties)

    model = Environment.model  # the model kind, derived as on a real environment


def random_instance(rng: random.Random, probabilistic: bool = False):
    n = rng.randrange(3, 6)
    regions = []
    for k in range(n):
        props = rng.sample(PROPS, rng.choice([1, 1, 2, 2, 3]))
        probs = None
        if probabilistic and len(props) > 1:
            w = [rng.randrange(1, 4) for _ in props]
            probs = tuple(Fraction(x, sum(w)) for x in w)
        regions.append(_Region(f"r{k}", props, probs))
    E = nx.Graph()
    E.add_nodes_from(r.id for r in regions)
    for k in range(1, n):  # connected
        E.add_edge(f"r{k}", f"r{rng.randrange(k)}", weight=float(rng.randrange(1, 5)))
    for _ in range(rng.randrange(n)):
        u, v = rng.sample(range(n), 2)
        E.add_edge(f"r{u}", f"r{v}", weight=float(rng.randrange(1, 5)))
    return _Env(regions, "r0"), E


def random_mission(rng: random.Random) -> str:
    def prop():
        return rng.choice(["a", "b", "c", "x", "a | b", "!x", "b | c"])

    parts = [f"G F ({prop()})"]
    parts += rng.sample([f"G F ({prop()})", f"G ({prop()} -> F ({prop()}))", "G !x", "G !(x & X x)", "F c",
                         f"G ({prop()} -> X !x)"], rng.randrange(3))
    return " & ".join(parts)


def _setup(env, E, formula):
    T = transition_system(env, E)
    B = buchi_from_formula(formula, props=PROPS)
    P = product(T, B)
    sets, alive = _product_masks(P, B)
    return T, B, P, sets, alive


# ---------------------------------------------------------------- literal textbook solvers


def textbook_generalized_buchi(nodes, moves, sets, alive):
    """Emerson-Lei, literally: nu Z. /\\_j mu Y. CPre(Y | (F_j & Z)) with
    CPre(X) = {v : some move of v has all its successors in X}.
    ``moves[v]`` is a list of successor lists; ``sets`` a list of node sets."""
    Z = {v for v in nodes if v in alive}
    while True:
        newZ = set(Z)
        for F in sets:
            target = F & Z
            Y: set = set()
            while True:
                X = Y | target
                Y2 = {v for v in nodes if v in alive and any(all(w in X for w in succ) for succ in moves[v])}
                if Y2 == Y:
                    break
                Y = Y2
            newZ &= Y
        if newZ == Z:
            return Z
        Z = newZ


def _moves(P):
    return {q: [P.successors(s).tolist() for s in P.slots(q)] for q in range(P.number_of_states)}


def wins_within(D: int, initial, moves, is_pi, alive, sets) -> bool:
    """Whether the controller wins from every initial node when the distance since
    the last pi-visit may never exceed ``D``: the game on (node, distance), above
    ``D`` lost, solved by the textbook fixpoint.  ``moves(x)``: per move of node ``x``
    its whole weight and successors; ``alive(x)``; ``sets``: predicates on nodes."""
    nodes, ext = set(), {}
    start = [(x, 0) for x in initial]
    stack = list(start)
    while stack:
        v = stack.pop()
        if v in nodes:
            continue
        nodes.add(v)
        x, d = v
        ext[v] = []
        for w, succ in moves(x):
            out = [("lost",) if d + w > D else (y, 0 if is_pi(y) else d + w) for y in succ]
            ext[v].append(out)
            stack.extend(u for u in out if u != ("lost",))
    nodes.add(("lost",))
    ext[("lost",)] = []
    live = {v for v in nodes if v != ("lost",) and alive(v[0])}
    W = textbook_generalized_buchi(nodes, ext, [{v for v in live if F(v[0])} for F in sets], live)
    return all(v in W for v in start)


def brute_force_gap(P, pi, sets, alive, max_gap: int = 80):
    """The least integer threshold D for which the controller wins on (product state,
    distance since the last pi-visit <= D): thresholds searched upwards."""
    def moves(q):
        return [(int(P.slot_weight[s]), P.successors(s).tolist()) for s in P.slots(q)]

    for D in range(max_gap + 1):
        if wins_within(D, [int(q) for q in P.initial], moves, lambda q: bool(pi[q]), lambda q: bool(alive[q]),
                       [lambda q, F=F: bool(F[q]) for F in sets]):
            return D
    return math.inf


# ---------------------------------------------------------------- games


def test_winning_regions_equal_the_textbook_fixpoint():
    rng = random.Random(14)
    nonempty = 0
    for _ in range(60):
        env, E = random_instance(rng)
        T, B, P, sets, alive = _setup(env, E, random_mission(rng))
        ref = textbook_generalized_buchi(range(P.number_of_states), _moves(P),
                                         [set(np.flatnonzero(F).tolist()) for F in sets], set(np.flatnonzero(alive).tolist()))
        want = np.zeros(P.number_of_states, dtype=bool)
        want[list(ref)] = True
        gap = solve_gap(P, sets[0], sets, P.initial)
        assert np.array_equal(gap.winning, want)
        W, _ = almost_sure_region(Arrays.of(P), sets, alive)  # no chance: sure winning
        assert np.array_equal(W, want)
        nonempty += bool(want.any())
    assert 10 < nonempty < 55


def test_worst_case_gap_equals_brute_force_and_verification():
    rng = random.Random(16)
    realizable = 0
    for _ in range(40):
        env, E = random_instance(rng)
        formula = random_mission(rng)
        T, B, P, sets, alive = _setup(env, E, formula)
        sol = solve_gap(P, sets[0], sets, P.initial)
        ref = brute_force_gap(P, sets[0], sets, alive)
        assert sol.worst_case_gap == ref, formula
        if sol.realizable:
            realizable += 1
            C = PersistentControlAutomaton(P, sol.strategy, classify(formula).recurrences[0], sol.value)
            v = verify_persistent(C)
            assert v.ok, v.failures
            assert v.worst_case_gap == pytest.approx(sol.worst_case_gap, abs=1e-9)
            run = C.run(adversary=True, visits=30)
            assert max(run.gaps, default=0.0) <= sol.worst_case_gap + 1e-9
    assert 8 < realizable < 38


def test_the_optimum_needs_a_detour_through_other_pi_visits():
    """F_j reached over two gaps (a level-2 origin): the strategy must not cycle between pi-states."""
    env = _Env([_Region("r0", ["a"]), _Region("r1", ["b"]), _Region("r2", ["a"]), _Region("r3", ["c"])], "r0")
    E = nx.Graph()
    E.add_weighted_edges_from([("r0", "r1", 1.0), ("r1", "r2", 1.0), ("r2", "r3", 1.0), ("r0", "r2", 1.5)])
    T, B, P, sets, alive = _setup(env, E, "G F a & G F c")
    sol = solve_gap(P, sets[0], sets, P.initial)
    assert sol.worst_case_gap == brute_force_gap(P, sets[0], sets, alive) == 2
    C = PersistentControlAutomaton(P, sol.strategy, parse("a"), sol.value)
    assert verify_persistent(C).ok
    assert "r3" in C.run(adversary=True, visits=10).regions


# ---------------------------------------------------------------- MDPs: Storm and Monte Carlo


def storm_pmax(T, env, formula, tmp_path) -> float:
    pytest.importorskip("stormpy")
    from quadlab.objectives.persistent.storm_ltl import storm_max_probability

    return storm_max_probability(T, env, formula, tmp_path / "mdp.prism")


def _chain(C, T, env, B):
    """The Markov chain of C x MDP on (C state, Büchi state), and its accepting BSCCs."""
    prob = {(r.id, p): float(1 if r.probabilities is None else r.probabilities[i])
            for r in env.regions for i, p in enumerate(r.properties)}
    index, succ = {}, []
    start = [((C.delta(0, C.initial_region, p), B.step(B.initial, {p})), prob[(C.initial_region, p)])
             for p in C.possible_observations(C.initial_region)]
    stack = [u for u, _ in start]
    while stack:
        u = stack.pop()
        if u in index:
            continue
        index[u] = len(succ)
        succ.append([])
        r = C.row(u[0])
        for p in C.possible_observations(r["next_region"]):
            v = (C.delta(u[0], r["next_region"], p), B.step(u[1], {p}))
            succ[index[u]].append((v, prob[(r["next_region"], p)]))
            stack.append(v)
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    n = len(succ)
    rows = [index[u] for u in index for _ in succ[index[u]]]
    cols = [index[v] for u in index for v, _ in succ[index[u]]]
    G = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, comp = connected_components(G, directed=True, connection="strong")
    bottom = {c: True for c in comp}
    for i, j in zip(rows, cols):
        if comp[i] != comp[j]:
            bottom[comp[i]] = False
    accepting = {}
    nodes = list(index)
    for c, is_bottom in bottom.items():
        if is_bottom:
            members = [nodes[i] for i in range(n) if comp[i] == c]
            accepting[c] = all(any(u[1] in F for u in members) for F in B.acceptance_sets)
    return index, succ, comp, accepting, start


def monte_carlo(C, T, env, B, runs: int, seed: int) -> float:
    index, succ, comp, accepting, start = _chain(C, T, env, B)
    rng = np.random.default_rng(seed)
    wins = 0
    for _ in range(runs):
        u = start[rng.choice(len(start), p=[p for _, p in start])][0]
        while comp[index[u]] not in accepting:
            options = succ[index[u]]
            u = options[rng.choice(len(options), p=[p for _, p in options])][0]
        wins += accepting[comp[index[u]]]
    return wins / runs


def test_max_probability_equals_storm_and_monte_carlo(tmp_path):
    rng = random.Random(9)
    strict = 0
    for trial in range(30):
        env, E = random_instance(rng, probabilistic=True)
        if trial % 2:  # a risky start: the initial region may show x
            env = _Env((_Region("r0", ["x", "a"], (Fraction(1, 3), Fraction(2, 3))),) + env.regions[1:], "r0")
        formula = random_mission(rng) + rng.choice([" & G (x -> X !x)", " & G !(x & X x)", " & (!x U b)"])
        T, B, P, sets, alive = _setup(env, E, formula)
        sol = persistent_max_probability(P, sets, alive)
        assert sol.probability == pytest.approx(storm_pmax(T, env, formula, tmp_path), abs=1e-9), formula
        C = PersistentControlAutomaton(P, sol.strategy, None, lambda q, m: 0.0, "max-probability")
        runs = 400
        est = monte_carlo(C, T, env, B, runs, seed=trial)
        se = math.sqrt(max(sol.probability * (1 - sol.probability), 1e-12) / runs)
        assert abs(est - sol.probability) <= 4 * se + 1e-12, (formula, est, sol.probability)
        strict += 0 < sol.probability < 1
    assert strict >= 3


def test_games_without_chance_are_sure_and_mdps_need_chance():
    """The nondeterministic file is a game with no chance: 0 or 1, and 1 exactly on the sure winning region."""
    rng = random.Random(5)
    for _ in range(20):
        env, E = random_instance(rng)
        T, B, P, sets, alive = _setup(env, E, random_mission(rng))
        sol = persistent_max_probability(P, sets, alive)
        gap = solve_gap(P, sets[0], sets, P.initial)
        assert sol.probability in (0.0, 1.0)
        assert (sol.probability == 1.0) == gap.realizable
