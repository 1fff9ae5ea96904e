"""Benchmark of a team's Drake flight (issue 17): one and two quadrotors on the surveillance map.

Each case flies the paper's mission against the projector's adversary (PID,
default profile) in a fresh subprocess and reports the wall-clock time of the
simulation itself (``wall_time``, the diagram's build excluded), the simulated time and the peak resident memory.  The baseline is the
single quadrotor's exact flight measured in the same run: the ratios say what a
second vehicle costs in the one diagram, and what the fast loop saves.

    .venv/bin/python benchmarks/bench_team_flight.py
    .venv/bin/python benchmarks/bench_team_flight.py --repeat 3
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CASE = r"""
import json, resource, sys
from quadlab import synthesize
from quadlab.simulation import FlightConfig, simulate
team, fidelity = sys.argv[1], sys.argv[2]
s = synthesize("data/surveillance.yaml", team=team) if "," in team else synthesize("data/surveillance.yaml")
r = simulate(s.environment, s.graph, s.control_automaton, FlightConfig(fidelity=fidelity))
print(json.dumps({"wall_time": r.wall_time, "sim_time": r.sim_time, "success": r.success,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

CASES = (("q1@r5", "exact"), ("q1@r5,q2@r3", "exact"), ("q1@r5,q2@r3", "fast"))


def run_case(team: str, fidelity: str) -> dict:
    out = subprocess.run([sys.executable, "-c", CASE, team, fidelity], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="flights per case; the best wall time is kept")
    args = ap.parse_args(argv)
    rows = []
    for team, fidelity in CASES:
        best = min((run_case(team, fidelity) for _ in range(max(1, args.repeat))), key=lambda d: d["wall_time"])
        rows.append((team, fidelity, best))
    base = rows[0][2]["wall_time"]
    print(f"{'team':<14} {'fidelity':<8} {'wall (s)':>9} {'sim (s)':>8} {'x single':>9} {'peak MB':>8} ok")
    for team, fidelity, d in rows:
        print(f"{team:<14} {fidelity:<8} {d['wall_time']:9.2f} {d['sim_time']:8.1f} "
              f"{d['wall_time'] / base:9.2f} {d['peak_mb']:8.0f} {d['success']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
