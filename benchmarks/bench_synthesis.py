"""Benchmark of the synthesis core: automaton, product, value iteration, exact solver.

Synthetic nondeterministic transition systems: an n x n grid of square regions
(4-neighbour moves of 1 m), each region showing 2 or 3 properties chosen by the
environment, with a few goal regions that always show their goal property.
Formula families over the goals g1..gk:

  sequence     F(g1 & F(g2 & ... F gk))
  conjunction  F g1 & F g2 & ... & F gk
  avoid        (!d U g1) & (!d U g2) & ...     (d may show up at a fifth of the regions)

The baseline is the straightforward dict-of-networkx product and value
iteration of quadlab.objectives.reference, measured in the same run on the same inputs.

Near the physical limit (issue 8): a paper-like instance, an n x n grid of
regions with 2 or 3 properties each (the base and nine goal regions show one),
a complete Euclidean E given by hand, and the mission
F (g1 & F (g2 & F g3)) & (!d U g1).  n = 24 gives about 10^7 product
transitions, n = 44 about 10^8.  Each size runs in a fresh subprocess, which
times the whole call synthesize(env, formula, graph=E) with the default solver
(wall clock and process CPU time), its peak resident memory growth per product
transition (ru_maxrss before and after), and, in the same process, the
physical floor: one numpy sweep over the product's transitions (gather the
successor values, add the weights, max per slot, min per state).  Goals: the
whole call within 10x of that sweep, at most 32 bytes per transition, and
10^8 transitions in under 30 s.

    .venv/bin/python benchmarks/bench_synthesis.py            # full table
    .venv/bin/python benchmarks/bench_synthesis.py --quick    # small sizes only
    .venv/bin/python benchmarks/bench_synthesis.py --limit-sides 24,44 --skip-grid

Also times the whole synthesis of the paper's case study (after import).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import networkx as nx
import numpy as np

from quadlab import synthesize
from quadlab.spec.automaton import fsa_from_formula
from quadlab.environment.definition import environment_from_dict
from quadlab.objectives.minmax import solve_exact, value_iteration
from quadlab.product import product
from quadlab.objectives.reference import product_networkx, value_iteration_networkx
from quadlab.abstraction.transition_system import transition_system
from _util import best_of  # noqa: E402


def grid_world(n: int, goals: int, seed: int = 0):
    """An n x n grid of regions and its environment graph (no geometry needed)."""
    rng = np.random.default_rng(seed)
    pool = ["a", "b", "c"]
    regions = []
    goal_cells = set(rng.choice(np.arange(1, n * n), size=goals, replace=False).tolist())
    goal_names = {cell: f"g{k + 1}" for k, cell in enumerate(sorted(goal_cells))}
    for k in range(n * n):
        x, y = k % n, k // n
        if k == 0:
            props = ["base"]
        elif k in goal_names:
            props = [goal_names[k]]
        else:
            props = list(rng.choice(pool, size=int(rng.integers(2, 4)), replace=False))
            if rng.random() < 0.2:  # the hazard d may show up at a fifth of the regions
                props[-1] = "d"
        regions.append({"id": f"c{k}", "polygon": [[x + 0.3, y + 0.3], [x + 0.7, y + 0.3], [x + 0.7, y + 0.7], [x + 0.3, y + 0.7]], "properties": props})
    env = environment_from_dict(
        {"name": f"grid{n}", "boundary": [[0, 0], [n, 0], [n, n], [0, n]], "robot": {"radius": 0.05, "safety_margin": 0.0},
         "initial_region": "c0", "regions": regions},
        source=f"<grid {n}x{n}>",
    )
    E = nx.Graph()
    for k in range(n * n):
        E.add_node(f"c{k}")
    for k in range(n * n):
        x, y = k % n, k // n
        if x + 1 < n:
            E.add_edge(f"c{k}", f"c{k + 1}", weight=1.0)
        if y + 1 < n:
            E.add_edge(f"c{k}", f"c{k + n}", weight=1.0)
    return env, E


def family(name: str, k: int) -> str:
    g = [f"g{i + 1}" for i in range(k)]
    if name == "sequence":
        f = f"F {g[-1]}"
        for p in reversed(g[:-1]):
            f = f"F ({p} & {f})"
        return f
    if name == "conjunction":
        return " & ".join(f"F {p}" for p in g)
    if name == "avoid":
        return " & ".join(f"(!d U {p})" for p in g)
    raise ValueError(name)



def measure(n, fam, k, baseline_limit):
    env, E = grid_world(n, goals=k)
    T = transition_system(env, E)
    formula = family(fam, k)
    t_aut, A = best_of(lambda: fsa_from_formula(formula, props=env.properties))
    reps = 3 if n <= 40 else 1
    t_prod, P = best_of(lambda: product(T, A), reps)
    t_vi, vi = best_of(lambda: value_iteration(P), reps)
    t_ex, ex = best_of(lambda: solve_exact(P), 1)
    fin = np.isfinite(vi.values)
    agree = bool((fin == np.isfinite(ex.values)).all() and np.allclose(vi.values[fin], ex.values[fin], atol=1e-9))
    row = {
        "n": n, "family": fam, "k": k, "A": A.number_of_states, "P_states": P.number_of_states, "P_trans": P.number_of_transitions,
        "t_aut": t_aut, "t_prod": t_prod, "t_vi": t_vi, "t_exact": t_ex, "iters": vi.iterations, "J": vi.worst_case, "agree": agree,
        "t_base": None,
    }
    if P.number_of_transitions <= baseline_limit:
        t0 = time.perf_counter()
        G = product_networkx(T, A)
        V, _, _ = value_iteration_networkx(G)
        row["t_base"] = time.perf_counter() - t0
        init = [P.state(int(q)) for q in P.initial]
        assert abs(max(V[q] for q in init) - vi.worst_case) < 1e-9 or not np.isfinite(vi.worst_case)
    return row


MISSION = "F (g1 & F (g2 & F g3)) & (!d U g1)"


def paper_like(side: int, seed: int = 0):
    """The paper-like instance: ``side**2`` regions, a complete Euclidean E (by hand)."""
    from shapely.geometry import box

    from quadlab.environment.definition import Environment, Region, Robot

    rng = np.random.default_rng(seed)
    n = side * side
    goals = {k: f"g{1 + i % 3}" for i, k in enumerate(rng.choice(np.arange(1, n), size=9, replace=False).tolist())}
    regions = []
    for k in range(n):
        x, y = k % side, k // side
        if k == 0:
            props = ("base",)
        elif k in goals:
            props = (goals[k],)
        else:
            props = tuple(rng.choice(["a", "b", "c", "d", "g1", "g2", "g3"], size=int(rng.integers(2, 4)), replace=False).tolist())
        regions.append(Region(f"c{k}", box(x + 0.3, y + 0.3, x + 0.7, y + 0.7), props, (x + 0.5, y + 0.5)))
    env = Environment(f"paper-like {side}x{side}", box(0, 0, side, side), tuple(regions), (), Robot(0.05, 0.0), "c0")
    xy = np.array([r.center for r in regions])
    iu, ju = np.triu_indices(n, 1)
    dist = np.hypot(xy[iu, 0] - xy[ju, 0], xy[iu, 1] - xy[ju, 1])
    ids = [r.id for r in regions]
    E = nx.Graph()
    E.add_nodes_from(ids)
    E.add_weighted_edges_from(zip(map(ids.__getitem__, iu.tolist()), map(ids.__getitem__, ju.tolist()), dist.tolist()))
    return env, E


def limit_child(side: int) -> dict:
    """One size of the near-the-limit rows, measured in this (fresh) process."""
    import gc

    from quadlab.objectives.minmax import solve_exact

    env, E = paper_like(side)
    synthesize("data/surveillance.yaml")  # lazy imports
    gc.collect()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    c0, t0 = time.process_time(), time.perf_counter()
    s = synthesize(env, MISSION, graph=E)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    P = s.product
    row = {"side": side, "regions": side * side, "P_states": P.number_of_states, "P_slots": P.number_of_slots,
           "P_trans": P.number_of_transitions, "wall": wall, "cpu": cpu, "timings": s.timings,
           "bytes_per_trans": (rss1 - rss0) * 1024 / P.number_of_transitions, "J": s.policy.worst_case,
           "iters": s.policy.iterations}
    # the floor: one sweep over the transitions, arrays expanded per slot (as a plain product stores them)
    succ, succ_ptr, w, slot_ptr = P.succ, P.succ_ptr, P.slot_weight, P.slot_ptr
    V = np.where(P.final, 0.0, np.random.default_rng(0).random(P.number_of_states))
    sweeps = []
    for _ in range(3):
        t = time.perf_counter()
        np.minimum.reduceat(np.maximum.reduceat(V[succ], succ_ptr[:-1]) + w, slot_ptr[:-1])
        sweeps.append(time.perf_counter() - t)
    row["sweep"] = min(sweeps)
    del succ, succ_ptr
    if P.number_of_transitions <= 2e7:  # the exact solver agrees (pure Python: slow on the largest)
        ex = solve_exact(P)
        fin = np.isfinite(ex.values)
        row["agree"] = bool((fin == np.isfinite(s.policy.values)).all() and np.allclose(ex.values[fin], s.policy.values[fin], atol=1e-9))
    return row


def limit_rows(sides):
    print("Near the physical limit: paper-like n x n grid, complete Euclidean E, mission", MISSION)
    print("(each size in a fresh process; sweep = one numpy sweep over the transitions in the same process)")
    hdr = (f"{'grid':>7}{'|Q_P|':>8}{'slots':>11}{'|d_P|':>12}{'T s':>7}{'P s':>7}{'VI s':>7}{'total s':>9}{'cpu s':>7}"
           f"{'sweep s':>9}{'x sweep':>8}{'B/trans':>9}{'J*':>8}{'iters':>6}  exact agrees")
    print(hdr)
    print("-" * len(hdr))
    here = Path(__file__).resolve()
    for side in sides:
        out = subprocess.run([sys.executable, str(here), "--limit-child", str(side)], capture_output=True, text=True,
                             cwd=here.parents[1], env={**os.environ, "PYTHONPATH": str(here.parents[1])})
        if out.returncode:
            print(f"{side:>4}^2  failed: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        tm = r["timings"]
        print(f"{side:>4}^2{r['P_states']:>8}{r['P_slots']:>11}{r['P_trans']:>12}{tm['transition_system']:>7.2f}{tm['product']:>7.2f}"
              f"{tm['value_iteration']:>7.2f}{r['wall']:>9.2f}{r['cpu']:>7.2f}{r['sweep']:>9.3f}{r['wall'] / r['sweep']:>7.1f}x"
              f"{r['bytes_per_trans']:>9.1f}{r['J']:>8.3f}{r['iters']:>6}  {r.get('agree', '-')}")
    print("goals: total within 10x of the sweep; at most 32 B per transition (peak RSS growth); 10^8 transitions under 30 s")
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--baseline-limit", type=float, default=2e5, help="largest product (transitions) the baseline is run on")
    ap.add_argument("--limit-sides", default="24,44", help="grid sides of the near-the-limit rows (24: ~1e7, 44: ~1e8 transitions)")
    ap.add_argument("--skip-grid", action="store_true", help="only the near-the-limit rows")
    ap.add_argument("--limit-child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.limit_child:
        print(json.dumps(limit_child(args.limit_child)))
        return
    print(f"command: {' '.join([os.path.relpath(sys.executable), *sys.argv])}  (machine load: {os.getloadavg()[0]:.1f})")
    sides = [int(x) for x in args.limit_sides.split(",") if x.strip()]
    limit_rows([x for x in sides if x <= 24] if args.quick else sides)
    if args.skip_grid:
        return

    synthesize("data/surveillance.yaml")  # warm up lazy imports
    t, s = best_of(lambda: synthesize("data/surveillance.yaml"), 5)
    print(f"paper case study, whole synthesis after import: {t * 1000:.1f} ms (best of 5); J* = {s.policy.worst_case:.3f} m")
    print()

    # grid sides chosen so the products land near 1e4, 1e5 and 1e6 transitions
    cases = [(8, "sequence", 3), (24, "sequence", 3), (100, "sequence", 3),
             (8, "conjunction", 3), (24, "conjunction", 3), (70, "conjunction", 3),
             (8, "avoid", 3), (26, "avoid", 3), (80, "avoid", 3)]
    if args.quick:
        cases = [c for c in cases if c[0] <= 26]
    hdr = f"{'family':<12}{'grid':>6}{'|A|':>5}{'|Q_P|':>9}{'|d_P|':>10}{'aut ms':>8}{'prod s':>9}{'VI s':>8}{'iters':>6}{'exact s':>9}{'base s':>9}{'ratio':>8}{'J*':>8}  agree"
    print(hdr)
    print("-" * len(hdr))
    for n, fam, k in cases:
        r = measure(n, fam, k, args.baseline_limit)
        fast = r["t_prod"] + r["t_vi"]
        base = f"{r['t_base']:.2f}" if r["t_base"] is not None else "-"
        ratio = f"{r['t_base'] / fast:.0f}x" if r["t_base"] is not None else "-"
        print(f"{fam:<12}{n:>4}^2{r['A']:>5}{r['P_states']:>9}{r['P_trans']:>10}{r['t_aut'] * 1000:>8.1f}{r['t_prod']:>9.3f}{r['t_vi']:>8.3f}"
              f"{r['iters']:>6}{r['t_exact']:>9.3f}{base:>9}{ratio:>8}{r['J']:>8.1f}  {r['agree']}")
    print()
    print("prod = product construction, VI = value iteration (the paper's algorithm), exact = Dijkstra-like solver,")
    print("base = dict-of-networkx product + value iteration (quadlab.objectives.reference); ratio = base / (prod + VI).")


if __name__ == "__main__":
    main()
