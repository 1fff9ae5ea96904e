"""Benchmark of persistent-mission synthesis (worst-case gap) on growing generated cities.

The instances are bench_synthesis.py's paper-like grids (side x side regions
showing 2 or 3 properties each, a complete Euclidean E given by hand), with a
persistent mission of two recurrence conjuncts, a response and a safety
invariant:

    G F g1 & G F g2 & G (d -> F base) & G !(d & X d)

Each size runs in a fresh process, which times the whole call
``synthesize(env, MISSION, graph=E)`` (wall clock), its peak resident memory
growth, the product's transitions, the solver's threshold rounds and Bellman
sweeps, and, in the same process, one numpy sweep over the same transitions
(gather the successor values, max per slot, add the weights, min per state).
Goals: 10^6 product transitions in under 10 s, 10^7 in under 60 s.

    .venv/bin/python benchmarks/bench_persistent.py                 # sides 6, 10, 14, 20
    .venv/bin/python benchmarks/bench_persistent.py --sides 6,10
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

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_synthesis import paper_like  # noqa: E402

from quadlab import synthesize  # noqa: E402

MISSION = "G F g1 & G F g2 & G (d -> F base) & G !(d & X d)"


def child(side: int) -> dict:
    import gc

    env, E = paper_like(side)
    synthesize("data/surveillance.yaml", "G F rwd3")  # lazy imports
    gc.collect()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    s = synthesize(env, MISSION, graph=E)
    wall = time.perf_counter() - t0
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    P = s.product
    V = np.random.default_rng(0).random(P.number_of_states)
    sweeps = []
    for _ in range(3):
        t = time.perf_counter()
        np.minimum.reduceat(np.maximum.reduceat(V[P.succ], P.succ_ptr[:-1]) + P.slot_weight, P.slot_ptr[:-1])
        sweeps.append(time.perf_counter() - t)
    sol = s.solution
    return {"side": side, "P_states": P.number_of_states, "P_trans": P.number_of_transitions, "wall": wall,
            "timings": s.timings, "rss_mb": (rss1 - rss0) / 1024, "rounds": sol.rounds, "sweeps": sol.sweeps,
            "gap": s.worst_case_gap, "C_states": s.control_automaton.number_of_states if s.control_automaton else 0,
            "sweep": min(sweeps)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sides", default="6,10,14,20")
    ap.add_argument("--child", type=int)
    a = ap.parse_args()
    if a.child is not None:
        print(json.dumps(child(a.child)))
        return
    print("Persistent synthesis (worst-case gap), paper-like grids, mission", MISSION)
    hdr = f"{'grid':>7}{'|Q_P|':>9}{'|d_P|':>12}{'total s':>9}{'solver s':>9}{'rounds':>7}{'sweeps':>7}{'sweep s':>9}{'x sweep':>9}{'MB':>8}{'gap':>8}{'|C|':>7}"
    print(hdr)
    print("-" * len(hdr))
    here = Path(__file__).resolve()
    for side in [int(x) for x in a.sides.split(",")]:
        out = subprocess.run([sys.executable, str(here), "--child", str(side)], capture_output=True, text=True,
                             cwd=here.parents[1], env={**os.environ, "PYTHONPATH": str(here.parents[1])})
        if out.returncode:
            print(f"{side:>4}^2  failed: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"{side:>4}^2{r['P_states']:>9}{r['P_trans']:>12}{r['wall']:>9.2f}{r['timings']['solver']:>9.2f}{r['rounds']:>7}"
              f"{r['sweeps']:>7}{r['sweep']:>9.3f}{r['wall'] / r['sweep']:>8.0f}x{r['rss_mb']:>8.0f}{r['gap']:>8.3f}{r['C_states']:>7}")
    print("goals: 10^6 product transitions under 10 s, 10^7 under 60 s")


if __name__ == "__main__":
    main()
