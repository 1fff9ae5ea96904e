"""Start-up benchmark: the whole ``quadlab synthesize data/surveillance.yaml --json``
process against the floor, a Python process that only imports the libraries any
implementation on this stack needs (numpy, networkx, shapely, yaml).

Goal (issue 8): the command takes under 0.15 s more than the floor.  Both are
run alternately ``--runs`` times (after one warm-up run each, so that the
byte-code caches exist, as they do for the installed libraries of the floor:
``PYTHONDONTWRITEBYTECODE`` is dropped from the children's environment, since
compiling quadlab's sources afresh in every process is not start-up); the table
gives the median and the spread of each and the difference of the medians.  ``--importtime`` also prints the modules that
the command imports beyond the floor, by cumulative import time (from
``python -X importtime``), which is where to look when the goal is missed.

    .venv/bin/python benchmarks/bench_startup.py
    .venv/bin/python benchmarks/bench_startup.py --runs 21 --importtime
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLOOR = [sys.executable, "-c", "import numpy, networkx, shapely, yaml"]
# the console script as a user runs it (with this tree first on the path), or its equivalent
_SCRIPT = Path(sys.executable).with_name("quadlab")
_ENTRY = [str(_SCRIPT)] if _SCRIPT.exists() else ["-c", "import sys; from quadlab.cli import main; sys.argv[0] = 'quadlab'; sys.exit(main())"]
COMMAND = [sys.executable, *_ENTRY, "synthesize", "data/surveillance.yaml", "--json"]
GOAL = 0.15


ENV = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}, "PYTHONPATH": str(ROOT)}


def run(cmd) -> float:
    t = time.perf_counter()
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=ENV)
    dt = time.perf_counter() - t
    if out.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed with status {out.returncode}:\n{out.stderr}")
    return dt


def imports(cmd) -> dict[str, tuple[int, int]]:
    """Module -> (self, cumulative) import time in microseconds, from ``-X importtime``."""
    out = subprocess.run([cmd[0], "-X", "importtime", *cmd[1:]], cwd=ROOT, capture_output=True, text=True, env=ENV)
    table = {}
    for line in out.stderr.splitlines():
        if line.startswith("import time:") and "|" in line and "self [us]" not in line:
            own, cum, name = line[len("import time:"):].split("|")
            table[name.strip()] = (int(own), int(cum))
    return table


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=11)
    ap.add_argument("--importtime", action="store_true", help="list the imports beyond the floor")
    args = ap.parse_args()
    print(f"command: {os.path.relpath(sys.executable)} {' '.join(sys.argv)}  (machine load: {os.getloadavg()[0]:.1f})")
    run(FLOOR), run(COMMAND)  # warm-up: byte-code caches
    floor, command = [], []
    for _ in range(args.runs):
        floor.append(run(FLOOR))
        command.append(run(COMMAND))
    rows = [("floor: import numpy, networkx, shapely, yaml", floor), ("quadlab synthesize data/surveillance.yaml --json", command)]
    print(f"{'process':<52}{'median s':>10}{'min s':>8}{'max s':>8}")
    for name, xs in rows:
        print(f"{name:<52}{statistics.median(xs):>10.3f}{min(xs):>8.3f}{max(xs):>8.3f}")
    extra = statistics.median(command) - statistics.median(floor)
    print(f"quadlab adds {extra:.3f} s (median difference over {args.runs} runs); goal: under {GOAL:.2f} s -> "
          f"{'met' if extra < GOAL else 'NOT met'}")
    if args.importtime:
        base = imports(FLOOR)
        mine = imports(COMMAND)
        extra_mods = {m: t for m, t in mine.items() if m not in base}
        top = {m: t for m, t in extra_mods.items() if "." not in m or m.startswith("quadlab")}
        print("\nimports beyond the floor (top-level packages and quadlab modules), by cumulative time:")
        for m, (own, cum) in sorted(top.items(), key=lambda kv: -kv[1][1])[:25]:
            print(f"  {cum / 1000:8.1f} ms cumulative {own / 1000:7.1f} ms self  {m}")


if __name__ == "__main__":
    main()
