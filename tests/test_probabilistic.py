"""Issue 9 solvers on hand-built and random generic structures, cross-checked
against Storm (MDPs, exact arithmetic) and against enumerating every memoryless
strategy pair with a dense evaluator written here (games)."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest

from quadlab.errors import InputError
from quadlab.objectives.stochastic import evaluate_policy, expected_distance, max_probability
from quadlab.objectives.stochastic.budget_product import budget_policy, budget_product
from quadlab.objectives.stochastic.attractors import almost_sure, prob0
from quadlab.structure import Arrays, TransitionStructure


def random_structure(rng, n=8, game=False, int_weights=False, p_final=0.2, max_slots=3, max_succ=3):
    """A random structure: loops, dead ends, several initial states, and (game)
    adversarial slots and possibly an adversarial start."""
    final = rng.random(n) < p_final
    final[rng.integers(n)] = True
    slot_ptr, w, succ_ptr, succ, prob = [0], [], [0], [], []
    for q in range(n):
        k = 0 if final[q] and rng.random() < 0.5 else int(rng.integers(0, max_slots + 1))
        for _ in range(k):
            m = int(rng.integers(1, max_succ + 1))
            t = rng.choice(n, size=min(m, n), replace=False)
            w.append(float(rng.integers(1, 5)) if int_weights else float(np.round(rng.uniform(0.3, 3.0), 3)))
            succ.extend(t.tolist())
            if game and len(t) > 1 and rng.random() < 0.5:
                prob.extend([np.nan] * len(t))
            else:
                c = rng.integers(1, 10, size=len(t))
                prob.extend(float(Fraction(int(x), int(c.sum()))) for x in c)
            succ_ptr.append(len(succ))
        slot_ptr.append(len(w))
    ni = int(rng.integers(1, 3))
    init = rng.choice(n, size=ni, replace=False)
    if game and ni > 1 and rng.random() < 0.5:
        ip = np.full(ni, np.nan)
    else:
        c = rng.integers(1, 5, size=ni)
        ip = c / c.sum()
    return TransitionStructure.from_successors(np.array(slot_ptr), np.array(w), np.array(succ_ptr), np.array(succ, dtype=np.int64),
                     np.array(prob), init.astype(np.int64), ip, final)


# --------------------------------------------------------------------------- an independent evaluator


def dense_values(S, choice, adv_entry, kind):
    """Reachability probability or expected distance of a fixed strategy pair,
    by dense linear algebra and a plain graph search (no quadlab code)."""
    n = len(S.slot_ptr) - 1
    P = np.zeros((n, n))
    cost = np.zeros(n)
    for q in range(n):
        s = choice[q]
        if S.final[q] or s < 0:
            continue
        lo, hi = S.succ_ptr[s], S.succ_ptr[s + 1]
        pr = np.asarray(S.succ_prob[lo:hi], dtype=float)
        if hi - lo > 1 and np.isnan(pr).any():
            P[q, S.succ[adv_entry[s]]] += 1.0
        else:
            for e in range(lo, hi):
                P[q, S.succ[e]] += 1.0 if hi - lo == 1 else pr[e - lo]
        cost[q] = S.slot_weight[s]
    edge = P > 0
    reach = np.asarray(S.final, dtype=bool).copy()
    while True:
        new = reach | (edge & reach[None, :]).any(axis=1)
        if (new == reach).all():
            break
        reach = new
    if kind == "probability":
        out = np.where(S.final, 1.0, 0.0)
        M = np.flatnonzero(reach & ~S.final)
        if len(M):
            b = P[np.ix_(M, np.flatnonzero(S.final))].sum(axis=1)
            out[M] = np.linalg.solve(np.eye(len(M)) - P[np.ix_(M, M)], b)
        return out
    bad = ~reach
    while True:  # states that may reach a state that cannot reach acceptance
        new = bad | (edge & bad[None, :]).any(axis=1)
        new &= ~S.final
        if (new == bad).all():
            break
        bad = new
    out = np.where(S.final, 0.0, np.inf)
    M = np.flatnonzero(~bad & ~S.final)
    if len(M):
        out[M] = np.linalg.solve(np.eye(len(M)) - P[np.ix_(M, M)], cost[M])
    return out


def start(S, V, adversary):
    init, ip = np.asarray(S.initial), S.initial_prob
    if ip is not None and not np.isnan(ip).any():
        if np.isinf(V[init][ip > 0]).any():
            return math.inf
        return float(np.dot(ip, V[init]))
    return float(V[init].min() if adversary == "min" else V[init].max())


def adversarial_slots(S):
    out = []
    for s in range(len(S.succ_ptr) - 1):
        lo, hi = S.succ_ptr[s], S.succ_ptr[s + 1]
        if hi - lo > 1 and np.isnan(np.asarray(S.succ_prob[lo:hi], dtype=float)).any():
            out.append(s)
    return out


def enumerate_game(S, kind):
    """max over controller strategies of min over adversary strategies (probability),
    or min of max (distance), at the start."""
    n = len(S.slot_ptr) - 1
    options = [[-1] if S.final[q] or S.slot_ptr[q] == S.slot_ptr[q + 1] else list(range(S.slot_ptr[q], S.slot_ptr[q + 1])) for q in range(n)]
    adv = adversarial_slots(S)
    adv_options = [list(range(S.succ_ptr[s], S.succ_ptr[s + 1])) for s in adv]
    best = -math.inf if kind == "probability" else math.inf
    for choice in itertools.product(*options):
        worst = math.inf if kind == "probability" else -math.inf
        for pick in itertools.product(*adv_options):
            entry = np.full(len(S.succ_ptr) - 1, -1)
            entry[adv] = pick
            v = start(S, dense_values(S, np.array(choice), entry, kind), "min" if kind == "probability" else "max")
            worst = min(worst, v) if kind == "probability" else max(worst, v)
        best = max(best, worst) if kind == "probability" else min(best, worst)
    return best


def worst_adversary(S, choice, kind):
    """The policy's value against its worst memoryless adversary (enumerated)."""
    adv = adversarial_slots(S)
    vals = []
    for pick in itertools.product(*[list(range(S.succ_ptr[s], S.succ_ptr[s + 1])) for s in adv]):
        entry = np.full(len(S.succ_ptr) - 1, -1)
        entry[adv] = pick
        vals.append(start(S, dense_values(S, choice, entry, kind), "min" if kind == "probability" else "max"))
    return min(vals) if kind == "probability" else max(vals)


# --------------------------------------------------------------------------- hand-built cases


def test_ties_prefer_progress_over_a_loop():
    # states 0 and 1: first slot to each other (the earlier region), second to final 2.
    # "ties to the earlier slot" alone gives 0 -> 1 -> 0 ... with probability 1 "on paper"
    S = TransitionStructure.from_successors(np.array([0, 2, 4, 4]), np.array([1.0, 5.0, 1.0, 5.0]), np.array([0, 1, 2, 3, 4]),
                  np.array([1, 2, 0, 2]), np.array([1.0, 1.0, 1.0, 1.0]), np.array([0]), np.array([1.0]),
                  np.array([False, False, True]))
    r = max_probability(S)
    assert r.value == 1.0
    assert r.slot[0] == 1 or r.slot[1] == 3
    assert start(S, dense_values(S, r.slot, np.full(4, -1), "probability"), "min") == 1.0
    assert expected_distance(S).value == 5.0


def test_expected_distance_infinite_gives_the_max_probability_policy_and_a_reason():
    # 0 -> {final 1: 0.3, trap 2: 0.7}; or 0 -> {final 1: 0.6, trap 2: 0.4}
    S = TransitionStructure.from_successors(np.array([0, 2, 2, 2]), np.array([1.0, 3.0]), np.array([0, 2, 4]), np.array([1, 2, 1, 2]),
                  np.array([0.3, 0.7, 0.6, 0.4]), np.array([0]), np.array([1.0]), np.array([False, True, False]))
    r = expected_distance(S)
    assert r.expected_distance is None and "probability 1" in r.reason
    assert r.probability == pytest.approx(0.6) and r.slot[0] == 1
    assert prob0(Arrays.of(S)).tolist() == [False, False, True]
    assert almost_sure(Arrays.of(S))[0].tolist() == [False, True, False]


def test_budget_exact_and_discretised_bounds():
    # 0 --1.4 m--> {final 1: 0.5, 0: 0.5}: within D the mission needs ceil-many tries
    S = TransitionStructure.from_successors(np.array([0, 1, 1]), np.array([1.4]), np.array([0, 2]), np.array([1, 0]),
                  np.array([0.5, 0.5]), np.array([0]), np.array([1.0]), np.array([False, True]))
    for D, p in ((1.3, 0.0), (1.4, 0.5), (2.8, 0.75), (4.2 - 1e-12, 0.875)):
        assert budget_policy(budget_product(S, D)).value == pytest.approx(p)
    # discretised: 1.4 m -> 2 units of 1 m, D = 4.2 -> 4 units: two tries only (a lower bound)
    B = budget_product(S, 4.2, resolution=1.0)
    assert (B.method, B.resolution) == ("discretised", 1.0)
    assert budget_policy(B).value == pytest.approx(0.75)
    with pytest.raises(InputError, match="budget"):
        budget_product(S, -1)
    with pytest.raises(InputError, match="budget_resolution"):
        budget_product(S, 1, resolution=0)
    with pytest.raises(InputError, match="would exceed"):
        budget_product(S, 1000.0, max_states=50)


def test_worst_case_policy_evaluated_against_its_own_adversaries():
    # a game: slot 0 of state 0 is adversarial between final 1 and the trap 2
    S = TransitionStructure.from_successors(np.array([0, 2, 2, 2]), np.array([1.0, 4.0]), np.array([0, 2, 4]), np.array([1, 2, 1, 2]),
                  np.array([np.nan, np.nan, 0.9, 0.1]), np.array([0]), np.array([1.0]), np.array([False, True, False]))
    r = evaluate_policy(S, np.array([0, -1, -1]))
    assert r.probability == 0.0 and r.expected_distance is None
    mp = max_probability(S)
    assert mp.value == pytest.approx(0.9) and mp.slot[0] == 1


# --------------------------------------------------------------------------- against Storm (MDPs)

stormpy = pytest.importorskip("stormpy")


@pytest.mark.parametrize("seed", range(24))
def test_random_mdps_agree_with_storm_on_all_three_objectives(seed, tmp_path):
    from quadlab.objectives.stochastic.storm import storm_value

    rng = np.random.default_rng(seed)
    S = random_structure(rng, n=int(rng.integers(3, 13)), int_weights=True)
    path = tmp_path / "m.prism"
    mp = max_probability(S)
    assert mp.value == pytest.approx(storm_value(S, path, "max-probability"), abs=1e-9)
    # the returned policy, evaluated on its own, attains the value
    assert start(S, dense_values(S, mp.slot, np.full(len(S.slot_weight), -1), "probability"), "min") == pytest.approx(mp.value, abs=1e-9)
    ed = expected_distance(S)
    ref = storm_value(S, path, "expected-distance")
    if math.isinf(ref):
        assert ed.expected_distance is None and ed.reason
    else:
        assert ed.expected_distance == pytest.approx(ref, rel=1e-9, abs=1e-9)
        assert start(S, dense_values(S, ed.slot, np.full(len(S.slot_weight), -1), "distance"), "max") == pytest.approx(ref, rel=1e-9)
    D = int(rng.integers(0, 10))
    bp = budget_policy(budget_product(S, float(D)))
    assert bp.value == pytest.approx(storm_value(S, path, "budget", budget=D), abs=1e-9)
    assert bp.probability == bp.value


@pytest.mark.parametrize("seed", range(8))
def test_discretised_budget_agrees_with_storm_on_the_rounded_model(seed, tmp_path):
    from quadlab.objectives.stochastic.storm import storm_value

    rng = np.random.default_rng(100 + seed)
    S = random_structure(rng, n=int(rng.integers(3, 10)))
    delta, D = 0.25, float(np.round(rng.uniform(0.5, 8.0), 2))
    units = np.ceil(S.slot_weight / delta - 1e-9)
    B = budget_product(S, D, resolution=delta)
    ours = budget_policy(B).value
    assert ours == pytest.approx(storm_value(S, tmp_path / "m.prism", "budget", budget=math.floor(D / delta + 1e-9), weights=units), abs=1e-9)
    # the objective writes the same rounded model itself
    from quadlab.objectives import Budget

    assert ours == pytest.approx(storm_value(S, tmp_path / "b.prism", Budget(D, method="discretised", resolution=delta)), abs=1e-9)
    assert ours <= budget_policy(budget_product(S, D)).value + 1e-12  # a guaranteed lower bound


# --------------------------------------------------------------------------- games against enumeration


@pytest.mark.parametrize("seed", range(16))
def test_random_games_agree_with_enumerating_memoryless_strategies(seed):
    rng = np.random.default_rng(1000 + seed)
    S = random_structure(rng, n=int(rng.integers(3, 6)), game=True, max_slots=2, max_succ=3)
    mp = max_probability(S)
    assert mp.value == pytest.approx(enumerate_game(S, "probability"), abs=1e-9)
    assert worst_adversary(S, mp.slot, "probability") == pytest.approx(mp.value, abs=1e-9)
    ed = expected_distance(S)
    ref = enumerate_game(S, "distance")
    if math.isinf(ref):
        assert ed.expected_distance is None
    else:
        assert ed.expected_distance == pytest.approx(ref, rel=1e-9)
        assert worst_adversary(S, ed.slot, "distance") == pytest.approx(ref, rel=1e-9)


# --------------------------------------------------------------------------- the component engine (.components)


def layered_structure(rng, layers=3, per_layer=5, int_weights=True):
    """A random structure whose states come in layers that only move forward
    (like a product with an automaton's progress): loops inside a layer, traps,
    the final states in the last layer."""
    n = layers * per_layer
    final = np.zeros(n, dtype=bool)
    final[n - per_layer + rng.choice(per_layer, size=2, replace=False)] = True
    slot_ptr, w, succ_ptr, succ, prob = [0], [], [0], [], []
    for q in range(n):
        layer = q // per_layer
        for _ in range(0 if final[q] else int(rng.integers(1, 4))):
            lo = layer * per_layer
            t = rng.choice(np.arange(lo, min(n, lo + 2 * per_layer)), size=int(rng.integers(1, 4)), replace=False)
            c = rng.integers(1, 10, size=len(t))
            w.append(float(rng.integers(1, 5)) if int_weights else float(np.round(rng.uniform(0.3, 3.0), 3)))
            succ.extend(t.tolist())
            prob.extend(float(Fraction(int(x), int(c.sum()))) for x in c)
            succ_ptr.append(len(succ))
        slot_ptr.append(len(w))
    return TransitionStructure.from_successors(np.array(slot_ptr), np.array(w), np.array(succ_ptr), np.array(succ, dtype=np.int64),
                                               np.array(prob), np.array([0]), np.array([1.0]), final)


ENGINE_SETTINGS = {
    "one block, defaults": {},
    "a block per component": {"MIN_BLOCK": 1},
    "no sweeps, reused factorisations": {"MIN_BLOCK": 1, "MAX_SWEEPS": 0, "EVAL_SWEEPS": 0, "_UPDATE_ROWS": 10**9},
    "loose value iteration, evaluations by sweeps": {"MIN_BLOCK": 1, "LARGE_BLOCK": 1, "SWEEP_TOL": 1e-2, "EVAL_SWEEPS": 10**6},
    "every block in sweep order, sweeps first": {"LARGE_BLOCK": 1},
    "new factorisations only": {"EVAL_SWEEPS": 0, "_UPDATE_ROWS": 0},
}


@pytest.mark.parametrize("setting", list(ENGINE_SETTINGS))
@pytest.mark.parametrize("seed", range(10))
def test_layered_mdps_agree_with_storm_component_by_component(seed, setting, tmp_path, monkeypatch):
    from quadlab.objectives.stochastic import components
    from quadlab.objectives.stochastic.components import topological_blocks
    from quadlab.objectives.stochastic.storm import storm_value

    for name, value in ENGINE_SETTINGS[setting].items():
        monkeypatch.setattr(components, name, value)
    rng = np.random.default_rng(500 + seed)
    S = layered_structure(rng, layers=int(rng.integers(2, 5)), per_layer=int(rng.integers(3, 7)))
    A = Arrays.of(S)
    blocks = topological_blocks(A, np.ones(A.n_slots, dtype=bool), ~A.final, min_block=1)
    # every block comes after all the blocks it can reach
    where = np.full(A.n, -1)
    for k, b in enumerate(blocks):
        where[b] = k
    src, dst = A.slot_state[A.entry_slot], A.succ
    inner = (where[src] >= 0) & (where[dst] >= 0)
    assert (where[src][inner] >= where[dst][inner]).all()
    path = tmp_path / "m.prism"
    mp = max_probability(S)
    assert mp.value == pytest.approx(storm_value(S, path, "max-probability"), abs=1e-9)
    assert start(S, dense_values(S, mp.slot, np.full(A.n_slots, -1), "probability"), "min") == pytest.approx(mp.value, abs=1e-9)
    ed = expected_distance(S)
    ref = storm_value(S, path, "expected-distance")
    if math.isinf(ref):
        assert ed.expected_distance is None and ed.reason
    else:
        assert ed.expected_distance == pytest.approx(ref, rel=1e-9, abs=1e-9)
        assert start(S, dense_values(S, ed.slot, np.full(A.n_slots, -1), "distance"), "max") == pytest.approx(ref, rel=1e-9)


def test_the_benchmark_grid_agrees_with_storm_in_blocks(tmp_path, monkeypatch):
    # the benchmark's slip grid (two automaton layers, traps), small enough for exact Storm
    import importlib.util
    from pathlib import Path

    from quadlab.objectives.stochastic import components
    from quadlab.objectives.stochastic.storm import storm_value

    spec = importlib.util.spec_from_file_location("bench_probabilistic", Path(__file__).parent.parent / "benchmarks" / "bench_probabilistic.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    monkeypatch.setattr(components, "MIN_BLOCK", 8)
    for N, traps in ((6, None), (7, bench.traps_of(7, seed=3, density=0.15))):
        S = bench.grid_structure(N, traps)
        path = tmp_path / f"g{N}.prism"
        assert max_probability(S).value == pytest.approx(storm_value(S, path, "max-probability"), abs=1e-9)
        ed = expected_distance(S)
        ref = storm_value(S, path, "expected-distance")
        assert ed.expected_distance == pytest.approx(ref, rel=1e-9) if math.isfinite(ref) else ed.expected_distance is None


@pytest.mark.parametrize("seed", range(16))
def test_block_sweeps_reach_the_exact_values_and_change_no_result(seed, monkeypatch):
    from quadlab.objectives.stochastic import components
    from quadlab.objectives.stochastic.attractors import _stays

    rng = np.random.default_rng(2000 + seed)
    S = random_structure(rng, n=int(rng.integers(6, 20)), int_weights=bool(seed % 2), p_final=0.1, max_succ=2)
    A = Arrays.of(S)
    win, strategy = almost_sure(A)
    ed = expected_distance(S)
    if ed.expected_distance is None:
        return
    allowed = _stays(A, win) & win[A.slot_state]
    live = win & ~A.final
    engine = components.BlockEngine(A, "distance", allowed, live, strategy)
    V = np.where(A.final, 0.0, np.inf)
    for k in range(len(engine.blocks)):  # value iteration alone, block by block, meets strategy iteration
        blk = engine._block(k)
        blk.fix_exits(V)
        V[blk.states] = blk.sweeps(np.zeros(len(blk.states)), 20_000, rtol=1e-14)
    assert np.allclose(V[win], ed.values[win], rtol=1e-9, atol=1e-9)
    monkeypatch.setattr(components, "MAX_SWEEPS", 0)  # no sweeps: the optimistic start alone
    cold = expected_distance(S)
    assert np.allclose(cold.values[win], ed.values[win], rtol=1e-12, atol=1e-12)
    assert cold.iterations >= ed.iterations


@pytest.mark.parametrize("seed", range(12))
def test_optimistic_distances_are_shortest_paths_below_the_exact_values(seed):
    # the Dijkstra start of value iteration: per state the shortest distance to a
    # final state when every successor may be chosen (a plain Bellman-Ford here),
    # so never above the optimal expected distance; several slots reaching the
    # same successor must not add up
    from quadlab.objectives.stochastic.attractors import _stays
    from quadlab.objectives.stochastic.solve import _optimistic

    rng = np.random.default_rng(3000 + seed)
    S = random_structure(rng, n=int(rng.integers(6, 16)), int_weights=bool(seed % 2), p_final=0.15, max_slots=4)
    A = Arrays.of(S)
    win, _ = almost_sure(A)
    allowed = _stays(A, win) & win[A.slot_state]
    h = _optimistic(A, "distance", allowed)
    if h is None:
        return
    d = np.where(A.final, 0.0, np.inf)
    for _ in range(A.n + 1):
        for s in np.flatnonzero(allowed):
            q = A.slot_state[s]
            for e in range(A.succ_ptr[s], A.succ_ptr[s + 1]):
                if A.prob[e] > 0 and not A.final[q]:
                    d[q] = min(d[q], A.slot_weight[s] + d[A.succ[e]])
    fin = np.isfinite(d)
    assert np.allclose(h[fin], d[fin], rtol=1e-12, atol=1e-12)
    ed = expected_distance(S)
    if ed.kind == "distance":
        ok = np.isfinite(ed.values) & win
        assert (h[ok] <= ed.values[ok] + 1e-9).all()


@pytest.mark.parametrize("seed", range(20))
def test_mdp_attractor_search_equals_the_step_by_step_attractor(seed):
    # the breadth-first attractor of MDPs against the numpy step per rank (the
    # games' path): same set, ranks and first progress slot, with masks
    from quadlab.objectives.stochastic.attractors import _attractor_search, _attractor_steps

    rng = np.random.default_rng(4000 + seed)
    S = random_structure(rng, n=int(rng.integers(5, 40)), p_final=0.1, max_slots=4)
    A = Arrays.of(S)
    target = A.final if seed % 2 else rng.random(A.n) < 0.15
    allowed = None if seed % 3 == 0 else rng.random(A.n_slots) < 0.7
    fast = _attractor_search(A, target, allowed)
    slow = _attractor_steps(A, target, allowed, False)
    for a, b in zip(fast, slow):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("seed", range(10))
def test_a_reused_factorisation_with_a_low_rank_update_solves_the_new_chain(seed, monkeypatch):
    # a block's second strategy, a few states switched, is solved through the
    # first one's factorisation (Sherman-Morrison-Woodbury), to the values of a
    # dense solve of its own chain
    from quadlab.objectives.stochastic import components

    rng = np.random.default_rng(5000 + seed)
    S = layered_structure(rng, layers=2, per_layer=int(rng.integers(8, 14)))
    A = Arrays.of(S)
    win, strategy = almost_sure(A)
    live = win & ~A.final
    ok = np.ones(A.n_slots, dtype=bool)
    monkeypatch.setattr(components, "EVAL_SWEEPS", 0)  # evaluations by factorisation
    engine = components.BlockEngine(A, "probability", ok, live, strategy, min_block=10**6)
    blk = engine._block(0)
    blk.fix_exits(A.final.astype(float))
    fb = engine._local(blk, strategy[engine.blocks[0]])
    first = blk.proper(fb, fb)
    blk.evaluate(first, np.zeros(len(first)))
    lu = blk.lu
    count = np.diff(np.r_[blk.first, len(blk.slots)])
    second = first.copy()
    for i in rng.permutation(np.flatnonzero(count > 1)):  # switch up to three states to another slot
        trial = second.copy()
        trial[i] = blk.first[i] + (second[i] - blk.first[i] + 1) % count[i]
        trial = blk.proper(trial, fb)
        if (trial != first).sum() <= 3:
            second = trial
    x = blk.evaluate(second, np.zeros(len(second)))
    assert 0 < (second != first).sum() <= min(3, components._UPDATE_ROWS)
    assert blk.lu is lu  # the update was accepted, no new factorisation
    P = blk.chain(second).toarray()
    ref = np.linalg.solve(np.eye(len(second)) - P, blk.c[second])
    assert np.allclose(x, ref, rtol=1e-11, atol=1e-12)
