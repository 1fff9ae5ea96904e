"""Benchmark of the environment graph construction (paper, Sec. III-A).

City-like environments from :func:`quadlab.environment.generate.city` (blocks as obstacles,
square regions in the streets) with 10 to 200 regions and 20 to 100 obstacles.
For each one it times

* ``environment_graph``, the fast all-pairs build (best of ``--repeat`` runs, and
  its CPU time): one Dijkstra per region, two regions' trees joined per pair;
* ``environment_graph(search="pairs")``, one Dijkstra per pair on one masked
  sparse matrix, on all pairs, its weights checked equal to the fast build's; and
* ``environment_graph_reference``, the straightforward build that constructs
  ``C_ij`` and the full visibility graph ``V_ij`` with shapely for every pair,
  measured in the same run.  It is too slow for all pairs at large n: it is run
  once on a deterministic random sample of ``--baseline-pairs`` pairs and its
  time scaled to all pairs (marked ``~``); at n = 10 it runs on all pairs.

and checks that the fast weights equal the baseline on the pairs it ran.

    .venv/bin/python benchmarks/bench_environment_graph.py
    .venv/bin/python benchmarks/bench_environment_graph.py --sizes 10,25,50 --baseline-pairs 10
    .venv/bin/python benchmarks/bench_environment_graph.py --sizes 200 --large-baseline-pairs 0

Goals (from the issues): 50 regions with 20 obstacles in under 2 s on a 2-core
machine, at least 10x faster than the straightforward build; and (issue 8)
200 regions with 100 blocks in under 5 s (26 s before one search per region
replaced one sparse matrix and one search per pair).
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quadlab.abstraction.environment_graph import environment_graph, environment_graph_reference  # noqa: E402
from quadlab.environment.generate import city  # noqa: E402
from _util import best_of, loglog_slope  # noqa: E402

#: (regions, obstacles) per size; the key figure is 50 regions with 20 obstacles.
CONFIGS = {10: [20], 25: [30], 50: [20, 40], 100: [60, 100], 200: [100]}
KEY = (50, 20)
GOAL_SECONDS = 2.0
GOAL_RATIO = 10.0
#: (regions, blocks) -> seconds for the fast build
GOALS = {KEY: GOAL_SECONDS, (200, 100): 5.0}



def run(n, n_obstacles, k_pairs, repeat, seed):
    env = city(n, n_blocks=n_obstacles, seed=seed)
    assert len(env.obstacles) == n_obstacles
    fast_t, E = best_of(lambda: environment_graph(env), repeat)
    cpu = time.process_time()
    environment_graph(env)
    fast_cpu = time.process_time() - cpu  # less noisy than the wall clock on a shared machine
    # one Dijkstra per pair (what the fast build did before issue 8), on all pairs
    t = time.perf_counter()
    Q = environment_graph(env, search="pairs")
    pairs_t = time.perf_counter() - t
    if {frozenset(e) for e in E.edges} != {frozenset(e) for e in Q.edges}:
        raise AssertionError(f"{env.name}: the two searches disagree on the edges")
    worst_pairs = max([abs(E.edges[e]["weight"] - Q.edges[e]["weight"]) for e in Q.edges] + [0.0])
    if worst_pairs > 1e-9:
        raise AssertionError(f"{env.name}: the two searches' weights differ by {worst_pairs:.3g}")
    pairs = list(itertools.combinations(env.region_ids, 2))
    full = n <= 10 or k_pairs >= len(pairs)
    k_pairs = max(0, k_pairs)
    sample = pairs if full else random.Random(f"{seed}-{n}-{n_obstacles}").sample(pairs, k_pairs)
    t = time.perf_counter()
    R = environment_graph_reference(env, pairs=sample)
    ref_sample_t = time.perf_counter() - t
    ref_t = ref_sample_t * len(pairs) / len(sample) if sample else float("nan")
    worst = 0.0
    for a, b in sample:
        if E.has_edge(a, b) != R.has_edge(a, b):
            raise AssertionError(f"{env.name}: fast and baseline disagree on whether ({a}, {b}) is an edge")
        if R.has_edge(a, b):
            worst = max(worst, abs(E[a][b]["weight"] - R[a][b]["weight"]))
    if worst > 1e-9:
        raise AssertionError(f"{env.name}: fast and baseline weights differ by {worst:.3g}")
    return {
        "n": n,
        "obstacles": n_obstacles,
        "pairs": len(pairs),
        "edges": E.number_of_edges(),
        "fast": fast_t,
        "fast_cpu": fast_cpu,
        "per_pair": pairs_t,
        "worst_pairs": worst_pairs,
        "ref": ref_t,
        "ref_measured": full,
        "sample": len(sample),
        "ref_sample": ref_sample_t,
        "worst": worst,
    }


def exponent(rows, key, obstacles=None):
    """Least-squares slope of log(time) against log(n)."""
    sel = [r for r in rows if obstacles is None or r["obstacles"] == obstacles]
    return loglog_slope([r["n"] for r in sel], [r[key] for r in sel])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="10,25,50,100,200", help=f"region counts, from {sorted(CONFIGS)} (default all)")
    ap.add_argument("--baseline-pairs", type=int, default=5, metavar="K", help="pairs the baseline runs on for 10 < n < 100 (default 5)")
    ap.add_argument("--large-baseline-pairs", type=int, default=1, metavar="K",
                    help="pairs the baseline runs on for n >= 100 (default 1: one pair takes 10 to 30 s there)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of the fast build, best taken (default 3)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    for n in sizes:
        if n not in CONFIGS:
            ap.error(f"--sizes: no configuration for {n} regions (have {', '.join(map(str, sorted(CONFIGS)))})")

    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"environment graph benchmark: city(n, n_blocks, seed={args.seed}); {os.cpu_count()} cores, load {load[0]:.2f}")
    print(f"fast: best of {args.repeat} (one run at n = 200), one Dijkstra per region joined for clean pairs;")
    print("per pair: one Dijkstra per pair on one masked matrix, all pairs, weights checked equal to fast;")
    print(f"baseline: the straightforward build, one run, on all pairs at n = 10, else on {args.baseline_pairs} "
          f"(n >= 100: {args.large_baseline_pairs}) sampled pairs scaled to all (~)")
    print()
    header = (f"{'n':>4} {'obst':>4} {'pairs':>6} {'edges':>6} {'fast (s)':>9} {'per pair (s)':>12} {'ratio':>6} "
              f"{'baseline (s)':>13} {'ratio':>8} {'exp fast':>8} {'exp base':>8}  check")
    print(header)
    print("-" * len(header))
    warm = city(4, n_blocks=(1, 2), seed=args.seed)  # imports (scipy, ...) and caches out of the timings
    environment_graph(warm)
    environment_graph_reference(warm)
    rows = []
    prev = None
    for n in sizes:
        for m in CONFIGS[n]:
            r = run(n, m, args.baseline_pairs if n < 100 else args.large_baseline_pairs, args.repeat if n < 200 else 1, args.seed)
            rows.append(r)
            # local growth exponent against the previous size (the first config of it)
            if prev is not None and prev["n"] != n:
                ef = math.log(r["fast"] / prev["fast"]) / math.log(n / prev["n"])
                eb = math.log(r["ref"] / prev["ref"]) / math.log(n / prev["n"])
                exps = f"{ef:8.2f} {eb:8.2f}"
            else:
                exps = f"{'':>8} {'':>8}"
            if prev is None or prev["n"] != n:
                prev = r
            mark = " " if r["ref_measured"] else "~"
            check = f"{r['sample']} pairs, max |dw| {r['worst']:.1e}; per pair: all, max |dw| {r['worst_pairs']:.1e}"
            print(
                f"{r['n']:4d} {r['obstacles']:4d} {r['pairs']:6d} {r['edges']:6d} {r['fast']:9.3f} {r['per_pair']:12.3f}"
                f" {r['per_pair'] / r['fast']:5.1f}x {mark}{r['ref']:12.2f}"
                f" {r['ref'] / r['fast']:7.0f}x {exps}  {check}",
                flush=True,
            )
    print()
    if len({r["n"] for r in rows}) >= 2:
        print(
            f"growth with n (least-squares log-log slope over all rows): fast {exponent(rows, 'fast'):.2f}, "
            f"baseline {exponent(rows, 'ref'):.2f}  (number of pairs grows as n^2)"
        )
    print("exp fast / exp base: local slope of log(time) against log(n) from the previous size")
    print("~ baseline extrapolated: measured time on the sampled pairs x pairs / sample")
    status = 0
    for r in rows:
        goal = GOALS.get((r["n"], r["obstacles"]))
        if goal is None:
            continue
        ok = r["fast"] < goal and ((r["n"], r["obstacles"]) != KEY or r["ref"] / r["fast"] >= GOAL_RATIO)
        ratio = f", {r['ref'] / r['fast']:.0f}x the baseline (>= {GOAL_RATIO:g}x)" if (r["n"], r["obstacles"]) == KEY else ""
        print(f"goal {r['n']} regions / {r['obstacles']} obstacles: fast {r['fast']:.3f} s (< {goal:g} s; "
              f"{r['fast_cpu']:.3f} s of CPU){ratio}: {'MET' if ok else 'MISSED'}")
        status |= 0 if ok else 1
    print(f"load average now {os.getloadavg()[0]:.2f} (times are inflated on a loaded machine)" if hasattr(os, "getloadavg") else "")
    return status

if __name__ == "__main__":
    sys.exit(main())
