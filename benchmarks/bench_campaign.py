"""Throughput of campaigns on Dask (quadlab.campaign), cluster start-up excluded.

Runs the same small campaign (the surveillance map, the short mission
``F (rwd1 | rwd2)``, PID and LQR, random projector replicates) on a
LocalCluster of 1 and then of 2 worker processes, each started before the
clock starts, and prints:

* flights per second with 1 and 2 workers, and the scaling (goal >= 1.7x);
* the overhead with 1 worker: the campaign's wall time over the sum of its
  flights' own ``simulate`` calls (goal <= 1.05);
* the time to the first result.

Usage::

    .venv/bin/python benchmarks/bench_campaign.py [--flights N] [--workers 1,2]

The machine has 2 cores: more workers than that cannot scale here.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from quadlab.campaign import run_campaign

ROOT = Path(__file__).resolve().parents[1]
SCALING_GOAL = 1.7
OVERHEAD_GOAL = 1.05


def spec_text(flights: int) -> str:
    per_controller = max(1, flights // 2)
    return (f"name: bench\nenvironments: [{ROOT / 'data' / 'surveillance.yaml'}]\n"
            f"missions: [\"F (rwd1 | rwd2)\"]\ncontrollers: [pid, lqr]\nprojector: [{{random: {per_controller}}}]\n")


def run(n_workers: int, flights: int, folder: Path) -> dict:
    from distributed import Client

    from quadlab.campaign import local_cluster

    spec = folder / "bench.yaml"
    spec.write_text(spec_text(flights), encoding="utf-8")
    with local_cluster(n_workers) as cluster, Client(cluster) as client:
        client.wait_for_workers(n_workers)
        client.run(lambda: __import__("quadlab.simulation.flight"))  # imports done before the clock starts
        t0 = time.perf_counter()
        r = run_campaign(spec, folder / f"out{n_workers}", client=client, progress=False)
        wall = time.perf_counter() - t0
    return {"workers": n_workers, "flights": r.done, "wall": r.wall, "call": wall, "rate": r.done / r.wall,
            "first": r.first_result, "simulate": r.simulate_seconds, "overhead": r.wall / r.simulate_seconds,
            "errors": r.errors + r.failed}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=16)
    parser.add_argument("--workers", default="1,2")
    args = parser.parse_args(argv)
    counts = [int(w) for w in args.workers.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for n in counts:
            rows.append(run(n, args.flights, Path(d)))
    print(f"campaign of {rows[0]['flights']} flights (surveillance, F (rwd1 | rwd2), pid+lqr, random projector); "
          "cluster start-up excluded")
    head = (f"{'workers':>7s} {'flights':>7s} {'wall s':>8s} {'flights/s':>10s} {'first s':>8s} "
            f"{'sum simulate s':>15s} {'wall/simulate':>14s} {'not ok':>6s}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['workers']:7d} {r['flights']:7d} {r['wall']:8.2f} {r['rate']:10.3f} {r['first']:8.2f} "
              f"{r['simulate']:15.2f} {r['overhead']:14.3f} {r['errors']:6d}")
    by = {r["workers"]: r for r in rows}
    if 1 in by:
        o = by[1]["overhead"]
        print(f"overhead with 1 worker: {o:.3f} ({'meets' if o <= OVERHEAD_GOAL else 'misses'} the <= {OVERHEAD_GOAL} goal)")
    if 1 in by and 2 in by:
        s = by[2]["rate"] / by[1]["rate"]
        print(f"scaling 1 -> 2 workers: {s:.2f}x ({'meets' if s >= SCALING_GOAL else 'misses'} the >= {SCALING_GOAL}x goal)")
    print(f"reproduce: .venv/bin/python benchmarks/bench_campaign.py --flights {args.flights} --workers {args.workers}")


if __name__ == "__main__":
    main()
