"""Benchmark of team synthesis (issue 17): 1, 2 and 3 quadrotors on generated cities.

Cities of growing size (``quadlab.environment.generate.city``, seed 1) with
``graph: {neighbours: 3}`` (each region keeps its 3 nearest by path length, made
symmetric: 47 edges at 26 regions, 93 at 50).  The mission asks for three regions
far apart, each as the disjunction of the properties it may show (so the
environment cannot refuse it):

    F (props of r_n) & F (props of r_{n/2}) & F (props of r_{n/3})

The vehicles start on r1, r_{1+n/k}, ...; the default separation and the
total-distance cost.  Each case runs in a fresh subprocess that times the whole
call ``synthesize(env, formula, team=...)`` (E included) and reports its
stages, the joint positions and states of the team structure, the product's
states and transitions, J*, and the process's peak resident memory.

Goals (issue 17): 3 vehicles on 26 regions, the whole synthesis under 5 s; 3
vehicles on 50 regions under 60 s and 4 GB.  For scale, LOMAP's 3-robot team
transition system alone took 17.0 s and 452 MB on a 26-node, 40-edge road map
(/work/shared/notes/anchors-persistent-teams.md).

    .venv/bin/python benchmarks/bench_team.py            # 10, 26, 50 regions
    .venv/bin/python benchmarks/bench_team.py --sizes 26 --vehicles 3
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CASE = r"""
import dataclasses, json, resource, sys, time
from quadlab.environment.generate import city
from quadlab import synthesize
n, k = int(sys.argv[1]), int(sys.argv[2])
env = dataclasses.replace(city(n, seed=1), graph_neighbours=3)
ids = env.region_ids
def reg(r):
    return "(" + " | ".join(env.region(r).properties) + ")"
formula = f"F {reg(ids[-1])} & F {reg(ids[n // 2])} & F {reg(ids[n // 3])}"
team = ",".join(f"q{i + 1}@{ids[i * (n // k)]}" for i in range(k))
t = time.perf_counter()
s = synthesize(env, formula, team=team)
total = time.perf_counter() - t
z = s.summary()["sizes"]
team_sizes = z["team"] if "team" in z else {"states": z["ts"]["states"], "positions": n}
print(json.dumps({"regions": n, "vehicles": k, "edges": s.graph.number_of_edges(), "positions": team_sizes["positions"],
                  "team_states": team_sizes["states"], "product_states": z["product"]["states"],
                  "product_transitions": z["product"]["transitions"], "J": s.policy.worst_case, "seconds": total,
                  "stages": s.timings, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def run_case(n: int, k: int) -> dict:
    out = subprocess.run([sys.executable, "-c", CASE, str(n), str(k)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10,26,50", help="numbers of regions, comma-separated")
    ap.add_argument("--vehicles", default="1,2,3", help="team sizes, comma-separated")
    args = ap.parse_args(argv)
    rows = [run_case(n, k) for n in map(int, args.sizes.split(",")) for k in map(int, args.vehicles.split(","))]
    head = f"{'regions':>7} {'edges':>5} {'vehicles':>8} {'positions':>9} {'team states':>11} {'P states':>9} " \
           f"{'P transitions':>13} {'J* (m)':>8} {'E (s)':>6} {'team (s)':>8} {'P (s)':>6} {'VI (s)':>6} {'total (s)':>9} {'peak MB':>8}"
    print(head)
    for r in rows:
        st = r["stages"]
        print(f"{r['regions']:>7} {r['edges']:>5} {r['vehicles']:>8} {r['positions']:>9} {r['team_states']:>11} "
              f"{r['product_states']:>9} {r['product_transitions']:>13} {r['J']:>8.3f} {st['environment_graph']:>6.2f} "
              f"{st.get('team_structure', st.get('transition_system', 0.0)):>8.2f} {st['product']:>6.2f} "
              f"{st['value_iteration']:>6.2f} {r['seconds']:>9.2f} {r['peak_mb']:>8.0f}")
    for r in rows:
        if r["vehicles"] == 3 and r["regions"] in (26, 50):
            goal, mb = (5.0, None) if r["regions"] == 26 else (60.0, 4096)
            ok = r["seconds"] < goal and (mb is None or r["peak_mb"] < mb)
            print(f"goal: 3 vehicles on {r['regions']} regions under {goal:g} s"
                  f"{'' if mb is None else ' and 4 GB'}: {'met' if ok else 'NOT met'} ({r['seconds']:.2f} s, {r['peak_mb']:.0f} MB)")


if __name__ == "__main__":
    main()
