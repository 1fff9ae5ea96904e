"""Benchmark of loading and validating environment files (issue 8).

City-like environments from :func:`quadlab.environment.generate.city_dict` with 1,250 to
10,000 regions (and a quarter as many blocks, the obstacles), written as YAML
files the way ``yaml.dump`` writes them (inner lists in flow style).  For each
size it measures, in the same run:

* ``load``: :func:`quadlab.load_environment` on the file, the whole call (best
  of ``--repeat``), and its parts: ``parse`` (the strict reader of
  :mod:`quadlab.io.reading`) and ``validate`` (:func:`environment_from_dict`);
* the baselines ``CSafeLoader`` (PyYAML's libyaml loader, ``yaml.load``) and
  ``SafeLoader`` (PyYAML's pure-Python ``yaml.safe_load``, what quadlab used
  before; run only up to ``--pure-max`` regions, else extrapolated linearly, ~);
* ``pairwise``: the relation checks done as before, every pair of shapes
  (quadratic), on the sizes up to ``--pairwise-max``, else extrapolated as n^2 (~);
* the peak of Python allocations during ``load`` (tracemalloc; GEOS's own
  memory is not counted) per region.

    .venv/bin/python benchmarks/bench_environment.py
    .venv/bin/python benchmarks/bench_environment.py --sizes 1250,2500 --repeat 1

Goal: 10^4 regions loaded from a file in under 2 s, growing as O(n log n)
(before: 14 s from a file, 8.4 s from a dict, and four times as long for twice
the regions).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import yaml  # noqa: E402

from quadlab.environment.definition import environment_from_dict, load_environment  # noqa: E402
from quadlab.environment.generate import city_dict  # noqa: E402
from quadlab.io.reading import parse_yaml  # noqa: E402
from _util import best_of, loglog_slope  # noqa: E402

GOAL_N = 10_000
GOAL_SECONDS = 2.0



def cpu_of(fn, repeat):
    """Least CPU time of the process over ``repeat`` runs (less noisy than the
    wall clock on a shared machine)."""
    best = math.inf
    for _ in range(repeat):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best


def pairwise_relations(env) -> float:
    """The relation checks as they were: every pair of shapes (quadratic)."""

    def overlap(a, b):
        return a.intersects(b) and not a.touches(b)

    t = time.perf_counter()
    regions, obstacles = env.regions, env.obstacles
    for k, o in enumerate(obstacles):
        for m in range(k):
            assert not overlap(o.polygon, obstacles[m].polygon)
    for k, r in enumerate(regions):
        for m in range(k):
            assert not overlap(r.polygon, regions[m].polygon)
        for o in obstacles:
            assert not overlap(r.polygon, o.polygon)
    return time.perf_counter() - t


slope = loglog_slope


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1250,2500,5000,10000", help="region counts (default 1250,2500,5000,10000)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of load_environment, best taken (default 3)")
    ap.add_argument("--pure-max", type=int, default=2500, help="largest size for the pure-Python SafeLoader (default 2500)")
    ap.add_argument("--pairwise-max", type=int, default=1250, help="largest size for the pairwise checks (default 1250)")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"environment loading benchmark: city_dict(n, n_blocks=n // 4); {os.cpu_count()} cores, load {load:.2f}")
    print(f"load: best of {args.repeat} (wall clock, and CPU time of the process); baselines one run each; ~ extrapolated (SafeLoader linearly, pairwise as n^2)")
    print()
    header = (f"{'n':>6} {'shapes':>6} {'MB':>5} {'load (s)':>9} {'CPU (s)':>8} {'parse':>7} {'validate':>8} {'CSafe (s)':>9} "
              f"{'Safe (s)':>9} {'pairwise (s)':>12} {'KB/region':>9}")
    print(header)
    print("-" * len(header))
    rows = []
    base_pure = base_pair = None
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            d = city_dict(n, n_blocks=max(20, n // 4), seed=0)
            text = yaml.dump(d, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False, default_flow_style=None, width=200)
            path = Path(tmp) / f"city{n}.yaml"
            path.write_text(text, encoding="utf-8")
            load_t, env = best_of(lambda: load_environment(path), args.repeat)
            load_cpu = cpu_of(lambda: load_environment(path), args.repeat)
            parse_t, data = best_of(lambda: parse_yaml(text, str(path)), 1)
            validate_t, _ = best_of(lambda: environment_from_dict(data, source=str(path)), 1)
            csafe_t, cdata = best_of(lambda: yaml.load(text, Loader=yaml.CSafeLoader), 1)
            assert cdata == data, "the strict reader and CSafeLoader disagree"
            if n <= args.pure_max:
                pure_t, _ = best_of(lambda: yaml.safe_load(text), 1)
                base_pure = (n, pure_t)
                pure = f"{pure_t:9.2f}"
            else:
                pure_t = base_pure[1] * n / base_pure[0] if base_pure else float("nan")
                pure = f"~{pure_t:8.2f}"
            if n <= args.pairwise_max:
                pair_t = pairwise_relations(env)
                base_pair = (n, pair_t)
                pair = f"{pair_t:12.2f}"
            else:
                pair_t = base_pair[1] * (n / base_pair[0]) ** 2 if base_pair else float("nan")
                pair = f"~{pair_t:11.2f}"
            tracemalloc.start()
            load_environment(path)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            shapes = len(env.regions) + len(env.obstacles)
            rows.append((n, load_t, validate_t, load_cpu))
            print(f"{n:6d} {shapes:6d} {len(text) / 1e6:5.2f} {load_t:9.3f} {load_cpu:8.3f} {parse_t:7.3f} {validate_t:8.3f} {csafe_t:9.3f} "
                  f"{pure} {pair} {peak / n / 1024:9.1f}", flush=True)
    print()
    ns = [r[0] for r in rows]
    print(f"growth (log-log slope against n): load {slope(ns, [r[1] for r in rows]):.2f}, "
          f"validate {slope(ns, [r[2] for r in rows]):.2f}  (1 is linear; the pairwise checks grow as 2)")
    status = 0
    goal = [r for r in rows if r[0] == GOAL_N]
    if goal:
        ok = goal[0][1] < GOAL_SECONDS
        print(f"goal: {GOAL_N} regions from a file in under {GOAL_SECONDS:g} s: {goal[0][1]:.3f} s "
              f"({goal[0][3]:.3f} s of CPU), {'MET' if ok else 'MISSED'}")
        status = 0 if ok else 1
    if hasattr(os, "getloadavg"):
        print(f"load average now {os.getloadavg()[0]:.2f} (times are inflated on a loaded machine)")
    return status


if __name__ == "__main__":
    sys.exit(main())
