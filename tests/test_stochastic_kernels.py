"""The block engine's compiled Gauss-Seidel kernels (quadlab.objectives.stochastic._kernels)
against an independent exact solver: every memoryless strategy of a small random
block enumerated, each evaluated in exact rational arithmetic (Fractions), the
optimum per state; and the whole solver on grids and random MDPs against Storm's
exact mode."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest

from quadlab.objectives.stochastic import expected_distance, max_probability
from quadlab.structure import Arrays, TransitionStructure


def random_block(rng, kind):
    """A block as the kernels read it: per state its slots (rows) ``lo[i]:hi[i]``,
    per row its successors inside (exact probabilities, summing to at most 1),
    and its constant part ``c`` (distance: its weight plus the exit mass times the
    exit's value; probability: the exit mass times the exit's value).  Ties:
    some rows repeat another row of the same state.  Zero weights only on rows
    that leave at once (no zero-cost cycle)."""
    n = int(rng.integers(2, 6))
    rows, lo, hi = [], [], []
    for _ in range(n):
        lo.append(len(rows))
        for _ in range(int(rng.integers(1, 4))):
            if rows and len(rows) > lo[-1] and rng.random() < 0.25:
                rows.append(rows[-1])  # a tie: the same row again
                continue
            k = int(rng.integers(1, 4))
            succ = rng.choice(n, size=min(k, n), replace=False).tolist()
            weights = rng.integers(0 if rng.random() < 0.5 else 1, 6, size=len(succ) + 1)
            if weights.sum() == 0:
                weights[-1] = 1
            total = int(weights.sum())
            probs = [Fraction(int(w), total) for w in weights[:-1]]
            exit_mass = Fraction(int(weights[-1]), total)
            if kind == "distance":
                w = Fraction(int(rng.integers(0, 4)) if exit_mass == 1 else int(rng.integers(1, 4)))
                exit_value = Fraction(int(rng.integers(0, 5)))
                c = w + exit_mass * exit_value
            else:
                w, exit_value = Fraction(0), Fraction(int(rng.integers(0, 3)), 2)
                c = exit_mass * exit_value
            inside = [(s, p) for s, p in zip(succ, probs) if p > 0]
            rows.append((c, inside, w, exit_value if exit_mass > 0 else None))
        hi.append(len(rows))
    return n, rows, lo, hi


def exact_chain(n, rows, strategy, kind):
    """Per state the exact value of one strategy (a row per state), Fractions:
    probability: the least fixed point (0 where no positive constant is
    reachable); distance: inf where the exit is not reached almost surely."""
    succ = {i: [s for s, _ in rows[strategy[i]][1]] for i in range(n)}

    def can_reach(goal):
        reach = set(goal)
        while True:
            more = {i for i in range(n) if i not in reach and any(s in reach for s in succ[i])}
            if not more:
                return reach
            reach |= more

    if kind == "distance":  # almost surely out: no path to a state that cannot leave
        leak = {i for i in range(n) if sum(p for _, p in rows[strategy[i]][1]) < 1}
        stuck = set(range(n)) - can_reach(leak)
        keep = sorted(set(range(n)) - can_reach(stuck))
    else:  # the least fixed point: 0 where no positive constant is reachable
        keep = sorted(can_reach({i for i in range(n) if rows[strategy[i]][0] > 0}))
    idx = {q: k for k, q in enumerate(keep)}
    m = len(keep)
    M = [[Fraction(int(a == b)) for b in range(m)] + [rows[strategy[keep[a]]][0]] for a in range(m)]
    for a, q in enumerate(keep):
        for s, p in rows[strategy[q]][1]:
            if s in idx:
                M[a][idx[s]] -= p
    for col in range(m):  # Gauss-Jordan, exact
        piv = next(r for r in range(col, m) if M[r][col] != 0)
        M[col], M[piv] = M[piv], M[col]
        M[col] = [v / M[col][col] for v in M[col]]
        for r in range(m):
            if r != col and M[r][col] != 0:
                f = M[r][col]
                M[r] = [a - f * b for a, b in zip(M[r], M[col])]
    out = [math.inf if kind == "distance" else 0.0] * n
    for a, q in enumerate(keep):
        out[q] = M[a][m]
    return out


def exact_optimum(n, rows, lo, hi, kind):
    """Per state the best value over every memoryless strategy (exhaustive)."""
    best = None
    for strategy in itertools.product(*[range(lo[i], hi[i]) for i in range(n)]):
        v = exact_chain(n, rows, strategy, kind)
        best = v if best is None else [min(a, b) if kind == "distance" else max(a, b) for a, b in zip(best, v)]
    return best


def kernel_arrays(n, rows, lo, hi):
    indptr, indices, data = [0], [], []
    for _, succ, *_ in rows:
        for s, p in succ:
            indices.append(s)
            data.append(float(p))
        indptr.append(len(indices))
    c = np.array([float(r[0]) for r in rows])
    return (np.array(lo, dtype=np.int64), np.array(hi, dtype=np.int64), np.array(indptr, dtype=np.int32),
            np.array(indices, dtype=np.int32), np.array(data), c)


@pytest.mark.parametrize("kind", ["distance", "probability"])
@pytest.mark.parametrize("seed", range(25))
def test_gauss_seidel_value_iteration_meets_the_exact_optimum_in_any_order(seed, kind):
    from quadlab.objectives.stochastic._kernels import bellman_residual, gauss_seidel

    rng = np.random.default_rng(7000 + seed)
    n, rows, lo, hi = random_block(rng, kind)
    ref = exact_optimum(n, rows, lo, hi, kind)
    # (every generated block has a strategy that leaves almost surely: the
    # engine's blocks are almost-sure states; infinite distances are the end-to-end test's)
    assert all(math.isfinite(v) for v in ref)
    args = kernel_arrays(n, rows, lo, hi)
    minimise = kind == "distance"
    for order in (np.arange(n), np.arange(n)[::-1].copy(), rng.permutation(n)):
        x = np.zeros(n)
        sweeps, change = gauss_seidel(order, *args, x, minimise, 100_000, 1e-15)
        assert change <= 1e-15 and 1 <= sweeps < 100_000
        assert np.allclose(x, [float(v) for v in ref], rtol=1e-9, atol=1e-12)
        assert bellman_residual(*args, x, minimise) <= 1e-12 * (1 + np.abs(x).max())
    # one sweep at most moves each value once, and reports that move
    y = np.zeros(n)
    one, change = gauss_seidel(np.arange(n), *args, y, minimise, 1, 0.0)
    assert one == 1 and change == pytest.approx(np.max(np.abs(y) / (1 + np.abs(y))), rel=1e-12)


@pytest.mark.parametrize("seed", range(15))
def test_the_residual_is_the_bellman_operators_largest_move(seed):
    # bellman_residual against the operator written out with numpy
    from quadlab.objectives.stochastic._kernels import bellman_residual

    rng = np.random.default_rng(7100 + seed)
    kind = "distance" if seed % 2 else "probability"
    n, rows, lo, hi = random_block(rng, kind)
    args = kernel_arrays(n, rows, lo, hi)
    x = rng.uniform(0, 5, size=n)
    q = np.array([float(c) + sum(float(p) * x[s] for s, p in succ) for c, succ, *_ in rows])
    op = np.minimum if kind == "distance" else np.maximum
    best = np.array([op.reduce(q[lo[i]:hi[i]]) for i in range(n)])
    assert bellman_residual(*args, x, kind == "distance") == pytest.approx(np.abs(best - x).max(), rel=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_the_block_lower_bound_is_the_min_plus_fixed_point_below_the_optimum(seed):
    # Dijkstra from a block's exits against a plain Bellman-Ford of
    # d[i] = min over rows of min(length + exit value, length + min d[successor]),
    # and never above the exact optimal expected distance
    from quadlab.objectives.stochastic._kernels import dijkstra

    rng = np.random.default_rng(7300 + seed)
    n, rows, lo, hi = random_block(rng, "distance")
    length = np.array([float(r[2]) for r in rows])
    base = np.array([float(r[2] + r[3]) if r[3] is not None else np.inf for r in rows])
    owner = np.repeat(np.arange(n), np.diff(np.r_[lo, len(rows)]))
    col = [[k for k, r in enumerate(rows) if any(s == j for s, _ in r[1])] for j in range(n)]
    colptr = np.r_[0, np.cumsum([len(c) for c in col])].astype(np.int32)
    rows_of = np.array([k for c in col for k in c], dtype=np.int32)
    got = dijkstra(colptr, rows_of, owner, length, np.minimum.reduceat(base, np.array(lo)))
    d = np.full(n, np.inf)
    for _ in range(n + 1):
        for i in range(n):
            for k in range(lo[i], hi[i]):
                d[i] = min(d[i], base[k], min((length[k] + d[s] for s, _ in rows[k][1]), default=np.inf))
    assert np.array_equal(np.isfinite(got), np.isfinite(d)) and np.allclose(got[np.isfinite(d)], d[np.isfinite(d)], rtol=1e-12)
    ref = np.array([float(v) for v in exact_optimum(n, rows, lo, hi, "distance")])
    assert (got <= ref + 1e-9).all()


def grid(N, traps):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("bench_probabilistic", Path(__file__).parent.parent / "benchmarks" / "bench_probabilistic.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench.grid_structure(N, bench.traps_of(N, seed=1, density=0.2) if traps else None)


@pytest.mark.parametrize("setting", ["defaults", "factorisations only", "sweeps only"])
def test_block_evaluations_by_sweeps_or_by_lu_give_storms_exact_values(setting, tmp_path, monkeypatch):
    # a slip grid of one block per automaton layer, solved with Gauss-Seidel
    # evaluations, with LU factorisations only, and with a large sweep budget
    from quadlab.objectives.stochastic import components
    from quadlab.objectives.stochastic.storm import storm_value

    monkeypatch.setattr(components, "LARGE_BLOCK", 1)  # (the grid is small: one block per layer, still in sweep order)
    if setting == "factorisations only":
        monkeypatch.setattr(components, "EVAL_SWEEPS", 0)
    elif setting == "sweeps only":
        monkeypatch.setattr(components, "EVAL_SWEEPS", 10**6)
    for traps in (False, True):
        S = grid(8, traps)
        path = tmp_path / f"g{int(traps)}.prism"
        assert max_probability(S).value == pytest.approx(storm_value(S, path, "max-probability"), abs=1e-9)
        ref = storm_value(S, path, "expected-distance")
        ed = expected_distance(S)
        assert ed.expected_distance == pytest.approx(ref, rel=1e-9) if math.isfinite(ref) else ed.expected_distance is None


@pytest.mark.parametrize("seed", range(10))
def test_a_chain_solved_by_sweeps_equals_a_dense_solve(seed):
    # the Gauss-Seidel evaluation of a strategy against numpy's dense solve; a
    # budget too small for the chain refuses (None) instead of returning a guess
    from quadlab.objectives.stochastic import components
    from quadlab.objectives.stochastic.attractors import almost_sure
    from test_probabilistic import layered_structure

    rng = np.random.default_rng(7200 + seed)
    A = Arrays.of(layered_structure(rng, layers=2, per_layer=int(rng.integers(8, 14))))
    win, strategy = almost_sure(A)
    live = win & ~A.final
    engine = components.BlockEngine(A, "distance", np.ones(A.n_slots, dtype=bool), live, strategy, min_block=10**6)
    if not engine.blocks:
        return
    blk = engine._block(0)
    blk.fix_exits(np.where(A.final, 0.0, np.inf))
    fb = engine._local(blk, strategy[engine.blocks[0]])
    ch = blk.proper(fb, fb)
    x = blk._chain_sweeps(ch, np.zeros(len(ch)))
    ref = np.linalg.solve(np.eye(len(ch)) - blk.chain(ch).toarray(), blk.c[ch])
    if x is not None:
        assert np.allclose(x, ref, rtol=1e-11, atol=1e-12)
    old = components.EVAL_SWEEPS
    try:
        components.EVAL_SWEEPS = 1
        if np.abs(ref).max() > 0:
            assert blk._chain_sweeps(ch, np.zeros(len(ch))) is None
    finally:
        components.EVAL_SWEEPS = old


def test_ties_unreachable_targets_and_infinite_distances_end_to_end(tmp_path):
    # two identical slots (a tie), a state that cannot reach acceptance, and a
    # start from which acceptance is not almost sure
    from quadlab.objectives.stochastic.storm import storm_value

    # 0: slots a, a' (tie) -> {1: 1/2, 0: 1/2}; slot b -> 3 (dead end)
    # 1: -> 2 (final) or 3 with 1/4; 3: self-loop only (cannot reach)
    S = TransitionStructure.from_successors(
        np.array([0, 3, 4, 4, 5]), np.array([1.0, 1.0, 2.0, 3.0, 1.0]), np.array([0, 2, 4, 5, 7, 8]),
        np.array([1, 0, 1, 0, 3, 2, 3, 3]), np.array([0.5, 0.5, 0.5, 0.5, 1.0, 0.75, 0.25, 1.0]),
        np.array([0]), np.array([1.0]), np.array([False, False, True, False]))
    mp = max_probability(S)
    assert mp.value == pytest.approx(0.75, abs=1e-12) == pytest.approx(storm_value(S, tmp_path / "a.prism", "max-probability"))
    assert mp.values[3] == 0.0 and mp.slot[0] == 0  # the first of the tied slots
    ed = expected_distance(S)
    assert ed.expected_distance is None and ed.reason
    assert math.isinf(storm_value(S, tmp_path / "a.prism", "expected-distance"))


@pytest.mark.parametrize("seed", range(10))
def test_the_compiled_dijkstra_equals_scipys_on_dense_random_graphs(seed):
    # many more improvements than states (the heap grows), several sources,
    # zero lengths, unreachable states
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra as scipy_dijkstra

    from quadlab.objectives.stochastic._kernels import dijkstra

    rng = np.random.default_rng(7400 + seed)
    n, m = 40, 600
    owner = rng.integers(0, n, size=m)  # per row (slot) its state, reaching one state each
    reach = rng.integers(0, n, size=m)
    length = np.where(rng.random(m) < 0.1, 0.0, rng.uniform(0, 10, size=m))
    dist0 = np.where(rng.random(n) < 0.1, rng.uniform(0, 5, size=n), np.inf)
    dist0[n - 5:] = np.inf  # (and states 35..39 reached only if some row leads there)
    order = np.argsort(reach, kind="stable")
    ptr = np.r_[0, np.cumsum(np.bincount(reach, minlength=n))]
    got = dijkstra(ptr, order, owner, length, dist0)
    # reference: a virtual source n with an edge to each labelled state, edges j -> owner along rows
    src = np.r_[np.full(np.isfinite(dist0).sum(), n), reach]
    dst = np.r_[np.flatnonzero(np.isfinite(dist0)), owner]
    w = np.r_[dist0[np.isfinite(dist0)], length] + 1e-300  # (scipy drops explicit zeros)
    key = src * (n + 1) + dst
    first = np.lexsort((w, key))
    first = first[np.r_[True, key[first][1:] != key[first][:-1]]]
    G = sp.csr_matrix((w[first], (src[first], dst[first])), shape=(n + 1, n + 1))
    ref = scipy_dijkstra(G, directed=True, indices=n)[:n]
    assert np.array_equal(np.isfinite(got), np.isfinite(ref))
    assert np.allclose(got[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=1e-12, atol=1e-9)
