"""Speed of the closed-loop Drake simulation (quadlab.simulation), as ratios to a C++ baseline.

Flies the paper's long run (Run 2: r5 -> r1 -> r2 -> r3 -> r5, the worst case of
the optimal policy) with each fidelity and controller and, in the same run, a
pure-C++ baseline of the same route (issue 18): Drake's QuadrotorPlant, an LQR
``AffineSystem`` about hover, a 200 Hz ``ZeroOrderHold``, a ``TrajectorySource``
of the route flown, RK3 at accuracy 1e-4 with a 5 ms maximum step.  Only
``Simulator.AdvanceTo`` is timed (``SimulationResult.wall_time``).  Each loop's
wall time per simulated second is printed as a ratio to the baseline's (medians
over the repeats, the baseline timed between the flights so that the machine's
load hits both alike).  Goals: fast <= 3.5x the baseline, exact <= 7x.

Usage::

    .venv/bin/python benchmarks/bench_simulation.py [--repeat N] [--extra] [--camera] [--profile] [--floor]

``--extra`` adds rows for a run with a gust (the Python disturbance plant), the
constant-velocity filter and a meshcat recording; ``--camera`` the flights that
sense with the onboard camera, their ``wall_time`` as a ratio to the projector
flight's (same route, same fidelity, the renderer's start-up excluded; goal
<= 1.2) and the cost of one frame (render and classification).  The machine's
load average is printed with the figures.  ``--profile`` prints
where the time of one exact PID flight goes (cProfile, by own time) and the Python
callbacks per simulated second of each block; ``--floor`` times the exact PID loop
with its Python callbacks emptied (the same events and steps: the diagram's own cost).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from quadlab import environment_graph, load_environment
from quadlab.simulation import FlightConfig, Gust, LqrWeights, MocapConfig, Profile, ProjectorConfig, simulate

ROOT = Path(__file__).resolve().parents[1]
RUN2 = ["base", "rwd2", "dmg1", "rwd3", "base"]
ROUTE2 = ["r5", "r1", "r2", "r3", "r5"]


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
    """``repeat`` flights of Run 2 with FlightConfig fields ``kw``: (sim_time, wall_time, build, result)."""
    rows = []
    config = FlightConfig(projector=ProjectorConfig("observe", tuple(RUN2)), **kw)
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = simulate(env, E, ScriptedRoute(ROUTE2), config)
        total = time.perf_counter() - t0
        assert r.regions == ROUTE2, r.failures
        rows.append((r.sim_time, r.wall_time, total - r.wall_time, r))
    return rows


def route_trajectory(env, E, result, profile=Profile()):
    """The setpoints of a flight of Run 2 as one PiecewisePolynomial (the plans at the times the
    supervisor adopted them: take-off, the paths, the landing)."""
    from pydrake.trajectories import PiecewisePolynomial

    from quadlab.abstraction.environment_graph import edge_path
    from quadlab.simulation.trajectory import path_plan, vertical_plan

    p = profile
    x0, y0 = env.region(ROUTE2[0]).center
    plans = [vertical_plan((x0, y0), 0.0, p.altitude, 0.0, p.climb_speed, p.max_acceleration)]
    for t, kind, detail in result.events:
        if kind == "path":
            a, b = detail.split("->")
            plans.append(path_plan(edge_path(E, a, b), p.altitude, t, p.cruise_speed, p.max_acceleration))
        elif kind == "accepted":
            x, y = env.region(detail).center
            plans.append(vertical_plan((x, y), p.altitude, 0.0, t, p.climb_speed, p.max_acceleration))
    breaks, pos, vel = [], [], []
    for plan in plans:
        b, q, v = plan.knots()
        keep = [k for k, t in enumerate(b) if not breaks or t > breaks[-1] + 1e-9]
        breaks += [b[k] for k in keep]
        pos += [q[:, k] for k in keep]
        vel += [v[:, k] for k in keep]
    return PiecewisePolynomial.CubicHermite(breaks, np.array(pos).T, np.array(vel).T)


def baseline(trajectory, sim_time: float) -> tuple[float, float]:
    """Wall and CPU time of ``AdvanceTo`` of the pure-C++ loop flying ``trajectory`` for ``sim_time``."""
    from pydrake.examples import QuadrotorPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import AffineSystem, Multiplexer, TrajectorySource, ZeroOrderHold

    from quadlab.simulation.fast_loop import _reference
    from quadlab.simulation.quadrotor import quadrotor_parameters
    from quadlab.simulation.tracking import lqr_gain

    builder = DiagramBuilder()
    plant = builder.AddSystem(QuadrotorPlant())
    params = quadrotor_parameters(plant)
    K = lqr_gain(QuadrotorPlant(), params, LqrWeights())
    source = builder.AddSystem(TrajectorySource(trajectory, 2, True))
    mux = builder.AddSystem(Multiplexer([12, 9]))
    D = np.hstack([-K, K @ _reference(params)])
    D[:, 12 + 8] += params.m / (4 * params.kF)
    lqr = builder.AddSystem(AffineSystem(np.zeros((0, 0)), np.zeros((0, 21)), np.zeros(0), np.zeros((4, 0)), D,
                                         np.full(4, params.hover_input)))
    zoh = builder.AddSystem(ZeroOrderHold(0.005, 4))
    builder.Connect(plant.get_output_port(0), mux.get_input_port(0))
    builder.Connect(source.get_output_port(), mux.get_input_port(1))
    builder.Connect(mux.get_output_port(), lqr.get_input_port())
    builder.Connect(lqr.get_output_port(), zoh.get_input_port())
    builder.Connect(zoh.get_output_port(), plant.get_input_port(0))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    x0 = trajectory.value(0.0).ravel()
    plant.GetMyMutableContextFromRoot(root).SetContinuousState(np.r_[x0, np.zeros(9)])
    zoh.SetVectorState(zoh.GetMyMutableContextFromRoot(root), np.full(4, params.hover_input))
    integ = simulator.get_mutable_integrator()
    from pydrake.systems.analysis import ResetIntegratorFromFlags

    ResetIntegratorFromFlags(simulator, "runge_kutta3", 0.005)
    integ = simulator.get_mutable_integrator()
    integ.set_target_accuracy(1e-4)
    integ.set_maximum_step_size(0.005)
    simulator.Initialize()
    t0, c0 = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(sim_time, False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    err = np.linalg.norm(plant.GetMyContextFromRoot(root).get_continuous_state_vector().CopyToVector()[:3]
                         - trajectory.value(sim_time).ravel())
    assert err < 0.05, f"the baseline did not follow the route ({err:.3f} m off at the end)"
    return wall, cpu


CASES = [("fast pid", dict(fidelity="fast", controller="pid")), ("fast lqr", dict(fidelity="fast", controller="lqr")),
         ("exact pid", dict(controller="pid")), ("exact lqr", dict(controller="lqr"))]
GOALS = {"fast": 3.5, "exact": 7.0}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--extra", action="store_true", help="also time a gust, the 'cv' filter and recording")
    parser.add_argument("--camera", action="store_true", help="also fly with the onboard camera")
    parser.add_argument("--profile", action="store_true", help="where the time of one exact PID flight goes")
    parser.add_argument("--floor", action="store_true",
                        help="also time the exact PID loop with its Python callbacks emptied (same events)")
    args = parser.parse_args(argv)

    env = load_environment(ROOT / "data" / "surveillance.yaml")
    E = environment_graph(env)
    cases = list(CASES)
    if args.extra:
        cases += [
            ("exact pid + gust", dict(gust=Gust(28.0, 1.0, (0.0, 0.3)))),
            ("fast pid + gust", dict(fidelity="fast", gust=Gust(28.0, 1.0, (0.0, 0.3)))),
            ("exact pid + cv", dict(mocap=MocapConfig(model="cv"))),
            ("exact pid + record", dict(record=True)),
        ]
    if args.camera:  # each camera flight right after its projector flight: their ratio is taken per repeat
        cases = [case for name, kw in cases for case in
                 ([(name, kw), (f"{name} + camera", dict(kw, sensing="camera"))] if name in dict(CASES) else
                  [(name, kw)])]
    first = measure(env, E, 1, fidelity="fast")[0][3]
    trajectory = route_trajectory(env, E, first)
    sim_base = first.sim_time
    baseline(trajectory, sim_base)  # warm
    if args.camera:
        measure(env, E, 1, fidelity="fast", sensing="camera")  # the renderer's one-time start-up in this process
    times: dict = {name: [] for name, _ in cases}
    cpus: dict = {name: [] for name, _ in cases}
    base, base_cpu = [], []
    flights: dict = {}
    for _ in range(args.repeat):
        for name, kw in cases:
            wall, cpu = baseline(trajectory, sim_base)
            base.append(wall / sim_base)
            base_cpu.append(cpu / sim_base)
            (sim, wall, build, r), = measure(env, E, 1, **kw)
            times[name].append(wall / sim)
            cpus[name].append(r.cpu_time / sim)
            flights[name] = r
    b, bc = statistics.median(base), statistics.median(base_cpu)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"Run 2 route {' -> '.join(ROUTE2)}, {args.repeat} repeats (medians); load average {load} "
          f"({os.cpu_count()} CPUs)")
    print(f"baseline (C++ QuadrotorPlant + LQR AffineSystem + 200 Hz ZOH + TrajectorySource, RK3 1e-4, max step 5 ms): "
          f"{1 / b:.0f}x real time, {1000 * b:.2f} ms per simulated s (CPU {1000 * bc:.2f} ms)")
    header = (f"{'case':24s} {'ms/sim s':>9s} {'x real time':>12s} {'x baseline':>11s} {'(CPU)':>6s} {'goal':>6s} "
              f"{'flown/plan':>11s} {'max err cm':>11s}  ok")
    print(header)
    print("-" * len(header))
    for name, _ in cases:
        m, mc = statistics.median(times[name]), statistics.median(cpus[name])
        r = flights[name]
        goal = GOALS.get(name.split()[0]) if name in dict(CASES) else None
        ok = "" if goal is None else ("yes" if m / b <= goal else "NO")
        print(f"{name:24s} {1000 * m:9.2f} {1 / m:12.1f} {m / b:11.2f} {mc / bc:6.2f} "
              f"{'' if goal is None else f'<= {goal:g}':>6s} "
              f"{r.flown_distance / r.planned_distance:11.4f} {100 * r.max_tracking_error:11.2f}  {ok}")
        if getattr(r, "camera_frames", None):
            print(f"{'':24s} camera: {r.camera_frames} frames, {r.misreads} misreads, "
                  f"start-up {r.camera_startup_s:.2f} s (not in wall time)")
    print("x baseline: wall time per simulated s over the baseline's; (CPU): the same with CPU times")
    if args.floor:
        empty = statistics.median(floor(env, E, sim_base) for _ in range(args.repeat))
        print(f"exact PID loop with its Python callbacks emptied (the same events and steps, {sim_base:.1f} s): "
              f"{1000 * empty:.2f} ms per simulated s, {empty / b:.2f} x baseline")
    if args.camera:
        for name, _ in CASES:  # medians of the per-repeat ratios of back-to-back flights
            ratio = statistics.median(cam / proj for cam, proj in zip(times[f"{name} + camera"], times[name]))
            rc = statistics.median(cam / proj for cam, proj in zip(cpus[f"{name} + camera"], cpus[name]))
            print(f"camera / projector flight time, {name}: {ratio:.3f} wall, {rc:.3f} CPU (goal <= 1.2)")
    if args.camera:
        render, classify = frame_cost(env, E)
        print(f"camera frame ({FlightConfig().camera_resolution} px): render {1000 * render:.2f} ms, "
              f"classify {1000 * classify:.2f} ms (medians of 20)")
    print("reproduce: .venv/bin/python benchmarks/bench_simulation.py" + (" --extra" if args.extra else "")
          + (" --camera" if args.camera else "") + (" --floor" if args.floor else "") + f" --repeat {args.repeat}")
    if args.profile:
        profile(env, E)


def floor(env, E, sim_time: float) -> float:
    """Wall time (s) per simulated second of ``AdvanceTo`` on the exact PID loop of Run 2 with
    every Python callback of its blocks emptied (controller, filter update and estimate,
    supervisor, projector): the same events and integrator steps, so what is left is the
    diagram's C++ work and Drake's calls into Python.  The callbacks are restored after."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus

    from quadlab.simulation import projector, sensing, supervisor, tracking
    from quadlab.simulation.flight import configure_simulator
    from quadlab.simulation.loop import build_closed_loop

    config = FlightConfig(projector=ProjectorConfig("observe", tuple(RUN2)))
    patches = [(tracking._RotorController, "_update", lambda self, context, state: None),
               (sensing.PositionKalmanFilter, "_update", lambda self, context, state: None),
               (sensing.PositionKalmanFilter, "_calc_estimate", lambda self, context, output: None),
               (supervisor.Supervisor, "_update", lambda self, context, state: EventStatus.Succeeded()),
               (projector.Projector, "_update", lambda self, context, state: None)]
    saved = [(cls, name, vars(cls)[name]) for cls, name, _ in patches]
    loop: Any  # a ClosedLoop (its Drake handles are untyped)
    try:
        for cls, name, empty in patches:
            setattr(cls, name, empty)
        loop = build_closed_loop(env, E, ScriptedRoute(ROUTE2), config)
    finally:
        for cls, name, original in saved:
            setattr(cls, name, original)
    simulator = Simulator(loop.diagram)
    root = simulator.get_mutable_context()
    loop.initialise(root)
    loop.plant.GetMyMutableContextFromRoot(root).SetContinuousState(np.r_[loop.start, np.zeros(9)])
    configure_simulator(simulator, loop.diagram, config.loop, config.loop.integrator, 1.0 / config.loop.control_rate,
                        None)
    simulator.Initialize()
    t0 = time.perf_counter()
    simulator.AdvanceTo(sim_time, False)
    return (time.perf_counter() - t0) / sim_time


def frame_cost(env, E, frames: int = 20) -> tuple[float, float]:
    """Median time (s) of rendering one camera frame (a fresh pose each time, so nothing is
    cached) and of classifying it, on the loop of a camera flight after its renderer's start-up."""
    from quadlab.simulation.loop import build_closed_loop

    config = FlightConfig(projector=ProjectorConfig("observe", tuple(RUN2)), sensing="camera")
    loop = build_closed_loop(env, E, ScriptedRoute(ROUTE2), config)
    root = loop.diagram.CreateDefaultContext()
    plant = loop.plant.GetMyMutableContextFromRoot(root)
    sensor = loop.camera_sensor.GetMyContextFromRoot(root)
    port = loop.camera_sensor.color_image_output_port()
    port.Eval(sensor)  # the renderer's start-up
    render, classify = [], []
    for k in range(frames):
        plant.SetContinuousState(np.r_[loop.start[:2], 1.0 + 1e-4 * k, np.zeros(9)])
        t0 = time.perf_counter()
        image = port.Eval(sensor)
        t1 = time.perf_counter()
        loop.camera.read(0.0, ROUTE2[0], image, 1, k, "base")
        render.append(t1 - t0)
        classify.append(time.perf_counter() - t1)
    return statistics.median(render), statistics.median(classify)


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
    print("\nPython callbacks of the loop's blocks per simulated second (the same flight):")
    print(f"{'per s':>7s} {'calls':>8s}  block callback")
    for label, calls in callback_counts(stats):
        print(f"{calls / sim:7.1f} {calls:8d}  {label}")


def callback_counts(stats) -> list[tuple[str, int]]:
    """``(Class.method, calls)`` of every update or output callback of the simulation's Python
    blocks in cProfile ``stats`` (the calls Drake makes into Python), most called first."""
    import importlib
    import inspect

    rows = []
    for module in ("camera", "projector", "quadrotor", "sensing", "supervisor", "team_supervisor", "tracking",
                   "trajectory"):
        mod = importlib.import_module(f"quadlab.simulation.{module}")
        for cls_name, cls in inspect.getmembers(mod, inspect.isclass):
            if cls.__module__ != mod.__name__:
                continue
            for name, fn in vars(cls).items():
                if inspect.isfunction(fn) and (name.startswith("_update") or name.startswith("_calc")):
                    code = fn.__code__
                    hit = stats.get((code.co_filename, code.co_firstlineno, code.co_name))
                    if hit:
                        rows.append((f"{cls_name}.{name}", hit[1]))
    return sorted(rows, key=lambda row: -row[1])


if __name__ == "__main__":
    main()
