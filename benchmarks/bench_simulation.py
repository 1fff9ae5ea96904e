"""Speed of the closed-loop Drake simulation (quadlab.simulation).

Flies the paper's long run (Run 2: r5 -> r1 -> r2 -> r3 -> r5, the worst case of
the optimal policy) with each controller and prints simulated seconds per
wall-clock second of the closed loop (``SimulationResult.wall_time`` covers
``Simulator.AdvanceTo`` only; building the diagram is listed separately).
Goal (issue 10): 100x faster than real time with PID and without recording.

Usage::

    .venv/bin/python benchmarks/bench_simulation.py [--repeat N] [--extra] [--profile]

``--extra`` adds rows for a run with a gust (the Python disturbance plant), the
constant-velocity filter and a meshcat recording.  ``--profile`` prints where
the time of one PID flight goes (cProfile, by own time): what limits the speed.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from quadlab import environment_graph, load_environment
from quadlab.simulation import FlightConfig, Gust, MocapConfig, ProjectorConfig, simulate

ROOT = Path(__file__).resolve().parents[1]
RUN2 = ["base", "rwd2", "dmg1", "rwd3", "base"]
ROUTE2 = ["r5", "r1", "r2", "r3", "r5"]
GOAL = 100.0


class ScriptedRoute:
    """A control automaton stand-in that flies a fixed route and accepts at its end."""

    def __init__(self, route):
        self.route = list(route)
        self.initial_region = self.route[0]

    def start(self):
        return _RouteRun(self.route)

    def run(self, observations):
        run = self.start()
        for obs in observations:
            run.step(run.region, obs)
        return run


class _RouteRun:
    def __init__(self, route):
        self.route, self.k, self.accepted = route, 0, False
        self.regions = route[:1]

    @property
    def region(self):
        return None if self.accepted else self.route[self.k]

    def step(self, region, observation):
        self.k += 1
        if self.k == len(self.route):
            self.accepted = True
            return None
        self.regions.append(self.route[self.k])
        return self.route[self.k]

    def worst_observation(self, region):  # not used with scripted observations
        raise NotImplementedError


def measure(env, E, repeat: int, **kw):
    rows = []
    config = FlightConfig(projector=ProjectorConfig("observe", tuple(RUN2)), **kw)
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        r = simulate(env, E, ScriptedRoute(ROUTE2), config)
        total, cpu = time.perf_counter() - t0, time.process_time() - c0
        assert r.regions == ROUTE2, r.failures
        r.cpu_time = cpu  # the whole call's CPU time: what a loaded machine does not inflate
        rows.append((r.sim_time, r.wall_time, total - r.wall_time, r))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--extra", action="store_true", help="also time a gust, the 'cv' filter and recording")
    parser.add_argument("--profile", action="store_true", help="where the time of one PID flight goes")
    args = parser.parse_args(argv)

    env = load_environment(ROOT / "data" / "surveillance.yaml")
    E = environment_graph(env)
    cases = [("pid", {}), ("lqr", {})]
    if args.extra:
        cases += [
            ("pid + gust", dict(gust=Gust(28.0, 1.0, (0.0, 0.3)))),
            ("lqr + gust", dict(controller="lqr", gust=Gust(28.0, 1.0, (0.0, 0.3)))),
            ("pid + cv filter", dict(mocap=MocapConfig(model="cv"))),
            ("pid + recording", dict(record=True)),
        ]
    print(f"Run 2 route {' -> '.join(ROUTE2)}, {args.repeat} repeats, goal >= {GOAL:.0f}x real time")
    header = (f"{'case':18s} {'sim [s]':>8s} {'wall best':>10s} {'wall median':>12s} {'x real time':>12s} "
              f"{'x (CPU)':>8s} {'build [s]':>10s}  ok")
    print(header)
    print("-" * len(header))
    worst = float("inf")
    for name, kw in cases:
        kw = dict(kw)
        kw.setdefault("controller", name.split()[0])
        rows = measure(env, E, args.repeat, **kw)
        sim = rows[0][0]
        walls = [w for _, w, _, _ in rows]
        build = statistics.median(b for _, _, b, _ in rows)
        best = min(walls)
        factor = sim / best
        if name in ("pid", "lqr"):
            worst = min(worst, factor)
        ok = "yes" if factor >= GOAL else "NO"
        cpu = min(r.cpu_time for _, _, _, r in rows)
        print(f"{name:18s} {sim:8.2f} {best:10.3f} {statistics.median(walls):12.3f} {factor:12.1f} {sim / cpu:8.1f} "
              f"{build:10.3f}  {ok}")
    print("x (CPU): simulated seconds per CPU second of the whole simulate call (build and figures included)")
    print(f"\nslowest controller: {worst:.1f}x real time ({'meets' if worst >= GOAL else 'misses'} the {GOAL:.0f}x goal)")
    print("reproduce: .venv/bin/python benchmarks/bench_simulation.py" + (" --extra" if args.extra else "")
          + f" --repeat {args.repeat}")
    if args.profile:
        profile(env, E)


def profile(env, E, top: int = 15):
    """The own time of the functions of one PID flight of Run 2, largest first."""
    import cProfile
    import pstats

    measure(env, E, 1)  # warm
    pr = cProfile.Profile()
    pr.enable()
    (sim, wall, _, _), = measure(env, E, 1)
    pr.disable()
    stats = pstats.Stats(pr).stats
    total = sum(v[2] for v in stats.values())
    print(f"\nprofile of one PID flight ({sim:.1f} s simulated, {wall:.2f} s under the profiler), by own time:")
    print(f"{'own s':>7s} {'share':>6s} {'calls':>8s}  function")
    for (file, line, name), (_, ncalls, own, _, _) in sorted(stats.items(), key=lambda kv: -kv[1][2])[:top]:
        where = f"{Path(file).name}:{line}({name})" if file != "~" else name
        print(f"{own:7.3f} {own / total:6.1%} {ncalls:8d}  {where}")


if __name__ == "__main__":
    main()
