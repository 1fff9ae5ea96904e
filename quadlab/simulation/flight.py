"""Closed-loop simulation of a mission: :func:`simulate` and :class:`SimulationResult`.

:func:`simulate` builds the Drake diagram of :mod:`quadlab.simulation.loop`
for one :class:`~quadlab.simulation.FlightConfig`, flies it, and computes the
figures of the flight from its logs.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from collections.abc import Sequence

import numpy as np
from shapely.geometry import LineString, Point

from quadlab.abstraction.environment_graph import path_length
from quadlab.errors import ObservationError
from quadlab.simulation.config import FlightConfigError, check_number
from quadlab.simulation.flight_config import FAST_RATES, FlightConfig
from quadlab.simulation.loop import build_closed_loop

__all__ = ["SimulationResult", "dry_run", "simulate"]


@dataclass
class SimulationResult:
    """Outcome and figures of one simulated mission.

    Attributes
    ----------
    regions : list of str
        Regions sensed, in order, the initial first.
    observations : list of str
        Property observed at each of them.
    accepted : bool
        The control automaton accepted the word (the mission is satisfied).
    planned_distance : float
        Sum of the environment-graph weights along ``regions`` (m).
    flown_distance : float
        Horizontal path length of the true centre of mass (m): the sum of the
        horizontal distances between consecutive samples of the true position
        (logged at ``log_rate``) from the start of the first path (after the
        take-off climb and the first sensing) to the acceptance (before
        landing); nan if no path was flown.
    max_tracking_error : float
        Largest 3-D distance between the true position and the setpoint over
        the same window (m).
    min_obstacle_clearance : float
        Shapely distance from the flown horizontal path (the whole flight) to
        the original (not inflated) obstacle polygons (m); inf without obstacles.
    min_boundary_clearance : float
        Distance from the flown horizontal path to the outside of the boundary (m).
    entered_other_regions : list of str
        Regions not in ``regions`` whose area the flown horizontal path crossed.
    sim_time : float
        Simulated time (s).
    wall_time : float
        Wall-clock time of the closed-loop simulation itself (s; building the
        diagram and computing the figures excluded).
    failures : list of str
        What went wrong; empty for a clean run.
    controller : str
    events : list of (time, kind, detail)
        The supervisor's log (take-off, paths, arrivals, sensing, acceptance).
    t, position, estimate, setpoint, velocity_estimate : ndarray
        Time series at ``log_rate``: times (n,), true position (n, 3), estimated
        position (n, 3), setpoint position (n, 3), estimated velocity (n, 3).
    measurement_t, measurement : ndarray
        The motion-capture samples the filter received: the times they were
        taken (k,) and the measured positions (k, 3); lost samples are absent.
    html : str or None
        Self-contained meshcat page of the recording (``record_html=True``).
    fidelity : str
        The loop flown (``exact`` or ``fast``); in the JSON only when ``fast``.
    sensing : str
        ``projector`` or ``camera``; the camera's figures below are in the JSON
        only with ``camera``.
    camera_frames, misreads : int
        Frames the camera took (refused ones included); readings passed on that
        differ from what the projector showed.
    camera_startup_s : float
        The renderer's start-up before the flight (s; not part of ``wall_time``).
    readings : list of dict
        Per visit: ``region``, ``shown``, ``reading``, ``confidence``, ``frames``.
    camera_images : list of (time, region, image (h, w, 3) uint8, Reading, shown)
        Every frame, as classified (noise included); not in the JSON.
    cpu_time : float
        The process's CPU time over the same span as ``wall_time`` (s; not in
        the JSON): what a loaded machine inflates less.
    """

    regions: list
    observations: list
    accepted: bool
    planned_distance: float
    flown_distance: float
    max_tracking_error: float
    min_obstacle_clearance: float
    min_boundary_clearance: float
    entered_other_regions: list
    sim_time: float
    wall_time: float
    failures: list
    controller: str
    events: list = field(default_factory=list, repr=False)
    t: np.ndarray = field(default=None, repr=False)
    position: np.ndarray = field(default=None, repr=False)
    estimate: np.ndarray = field(default=None, repr=False)
    setpoint: np.ndarray = field(default=None, repr=False)
    velocity_estimate: np.ndarray = field(default=None, repr=False)
    measurement_t: np.ndarray = field(default=None, repr=False)
    measurement: np.ndarray = field(default=None, repr=False)
    html: str | None = field(default=None, repr=False)
    fidelity: str = "exact"
    sensing: str = "projector"
    camera_frames: int = 0
    misreads: int = 0
    camera_startup_s: float = 0.0
    readings: list = field(default_factory=list, repr=False)
    camera_images: list = field(default_factory=list, repr=False)
    cpu_time: float = float("nan")

    #: The JSON's keys (``fidelity`` and the camera's keys are added when used).
    SUMMARY_KEYS = ("regions", "observations", "accepted", "success", "planned_distance", "flown_distance",
                    "max_tracking_error", "min_obstacle_clearance", "min_boundary_clearance",
                    "entered_other_regions", "sim_time", "wall_time", "failures", "controller")

    @property
    def success(self) -> bool:
        """Accepted with no failure."""
        return self.accepted and not self.failures

    def to_dict(self) -> dict:
        """The summary figures (no time series, no html), JSON-compatible
        (non-finite numbers become None)."""
        out = {}
        for k in self.SUMMARY_KEYS:
            v = getattr(self, k)
            if isinstance(v, float) and not math.isfinite(v):
                v = None
            elif isinstance(v, (list, tuple)):
                v = list(v)
            out[k] = v
        if self.fidelity != "exact":  # new keys only when their feature is used
            out["fidelity"] = self.fidelity
        if self.sensing == "camera":
            out.update(sensing=self.sensing, camera_frames=self.camera_frames, misreads=self.misreads,
                       camera_startup_s=self.camera_startup_s, readings=[dict(r) for r in self.readings])
        return out

    def to_json(self, indent: int | None = None) -> str:
        """:meth:`to_dict` as a JSON string."""
        return json.dumps(self.to_dict(), indent=indent)


# --------------------------------------------------------------------------- input checks



def _check_route_step(env, E, region: str, nxt) -> None:
    if nxt is None:
        return
    if nxt not in env.region_ids:
        raise ObservationError(f"the control automaton asked for unknown region {nxt!r}")
    if not E.has_edge(region, nxt):
        raise ObservationError(f"the control automaton asked for {region} -> {nxt}, which is not an edge of E")


def dry_run(env, E, C, observations: Sequence[str]) -> list[str]:
    """Run the control automaton on scripted observations without flying.

    Returns the regions sensed (the initial first): ``C.run(observations)``,
    whose ObservationError (an :class:`~quadlab.errors.InputError`) says in one
    line if an observation is one its region cannot show, the observations run
    out before acceptance or some are left over after it; a move that is not an
    edge of ``E`` is an :class:`ObservationError`.
    """
    run = C.run(list(observations))
    for region, nxt in zip(run.regions, run.regions[1:]):
        _check_route_step(env, E, region, nxt)
    return list(run.regions)


# --------------------------------------------------------------------------- simulate


def simulate(env, E, C, config: FlightConfig | None = None, *, meshcat=None,
             meshcat_host: str = "localhost", wall_timeout: float | None = None) -> SimulationResult:
    """Fly a mission in Drake: the control automaton in the loop with the quadrotor.

    Parameters
    ----------
    env : Environment
    E : networkx.Graph
        Environment graph of ``env`` (``quadlab.abstraction.environment_graph``).
    C : control automaton
        Flown from its initial state on a fresh run (``C`` itself is not
        changed); its ``worst_observation`` plays the adversary.  A team's
        (two or more vehicles) is flown by :func:`~quadlab.simulation.team_flight.simulate_team`,
        which returns a :class:`~quadlab.simulation.team_flight.TeamSimulationResult`.
    config : FlightConfig, optional
        The flight: controller, profile, motion capture, IMU, gust, projector,
        rates, recording, time limit and seed (default: ``FlightConfig()``, the
        adversary with the PID controller).  Scripted observations are checked
        beforehand with :func:`dry_run`.
    meshcat : pydrake.geometry.Meshcat, optional
        Draw into this (live) meshcat; with ``config.record`` also recorded.
        Without it and without ``record`` nothing is drawn (fastest).
    meshcat_host : str
        Where the meshcat server a recording starts listens (localhost).
    wall_timeout : float, optional
        Stop the flight after this many wall-clock seconds (a "wall-clock
        timeout" failure); it does not change the flight otherwise.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Observations a region cannot show (or too few / too many), an unknown
        integrator, a start region missing from ``env``.

    Examples
    --------
    >>> from quadlab import load_environment, synthesize
    >>> from quadlab.simulation import FlightConfig, ProjectorConfig, simulate
    >>> s = synthesize(load_environment("data/surveillance.yaml"))
    >>> run1 = FlightConfig(projector=ProjectorConfig("observe", ("base", "rwd1", "base")))
    >>> r = simulate(s.environment, s.graph, s.control_automaton, run1)  # doctest: +SKIP
    >>> r.regions, r.success  # doctest: +SKIP
    (['r5', 'r1', 'r5'], True)
    """
    from pydrake.systems.analysis import Simulator

    from quadlab.simulation.team_flight import is_team_automaton, simulate_team

    if is_team_automaton(C):  # a team of two or more: one diagram, every vehicle (team_flight.py)
        return simulate_team(env, E, C, config, meshcat=meshcat, meshcat_host=meshcat_host,  # type: ignore[return-value]
                             wall_timeout=wall_timeout)
    config = FlightConfig() if config is None else config
    if not isinstance(config, FlightConfig):
        raise FlightConfigError(f"config must be a FlightConfig, got {type(config).__name__}")
    start = C.initial_region
    if start not in env.region_ids:
        raise ObservationError(f"the control automaton starts at unknown region {start!r}")
    if config.projector.mode == "observe":
        dry_run(env, E, C, config.projector.observations)

    if wall_timeout is not None:
        wall_timeout = check_number("wall_timeout", wall_timeout, minimum=0.0, strict=True)
    loop = build_closed_loop(env, E, C, config, meshcat=meshcat, meshcat_host=meshcat_host)
    rates = config.loop
    simulator = Simulator(loop.diagram)
    root = simulator.get_mutable_context()
    if loop.initialise is not None:
        loop.initialise(root)
    loop.plant.GetMyMutableContextFromRoot(root).SetContinuousState(np.r_[loop.start, np.zeros(9)])
    fast = config.fidelity == "fast"
    integrator, step = (FAST_RATES["integrator"], FAST_RATES["step"]) if fast else (rates.integrator,
                                                                                   1.0 / rates.control_rate)
    timed_out = configure_simulator(simulator, loop.diagram, rates, integrator, step, wall_timeout)

    # ---------------------------------------------------------------- run
    failures: list[str] = []
    if loop.record:
        loop.meshcat.DeleteRecording()
        loop.visualizer.StartRecording(False)
    simulator.Initialize()
    startup = 0.0
    if loop.camera_sensor is not None:  # the renderer's one-time start-up, outside wall_time
        t0 = time.perf_counter()
        loop.camera_sensor.color_image_output_port().Eval(loop.camera_sensor.GetMyContextFromRoot(root))
        startup = time.perf_counter() - t0
    wall0, cpu0 = time.perf_counter(), time.process_time()
    try:
        supervisor_rate = FAST_RATES["supervisor_rate"] if fast else rates.supervisor_rate
        simulator.AdvanceTo(config.max_time + 2.0 / supervisor_rate, False)  # the supervisor ends it earlier
    except RuntimeError as exc:  # integrator failure on a runaway state
        failures.append(f"simulation failed: {str(exc).splitlines()[0]}")
    wall_time, cpu_time = time.perf_counter() - wall0, time.process_time() - cpu0
    sim_time = root.get_time()
    html = None
    if loop.visualizer is not None:
        loop.flight_painter.flush(sim_time)
        if loop.record:
            loop.visualizer.StopRecording()
            loop.visualizer.PublishRecording()
            html = loop.meshcat.StaticHtml()

    status = loop.supervisor.status(loop.supervisor.GetMyContextFromRoot(root))
    failures += stop_reason(status, failures, timed_out, wall_timeout, sim_time)

    def series(logger):
        log = logger.FindLog(root)
        return log.sample_times(), log.data().T

    t, X = series(loop.log_state)
    _, est = series(loop.log_estimate)
    _, sp = series(loop.log_setpoint)
    result = _figures(env, E, status, t, X, est, sp, failures)
    t_mocap, samples = series(loop.log_mocap)
    if fast:  # the measurement the filter reads at each of its ticks
        measurement_t, measurement = t_mocap[1:], samples[1:, :3]
    else:  # (t_taken, x, y, z, sequence), held between samples
        fresh = np.r_[True, np.diff(samples[:, 4]) > 0] & (samples[:, 4] > 0) if len(samples) else np.zeros(0, bool)
        measurement_t, measurement = samples[fresh, 0], samples[fresh, 1:4]
    if loop.camera is not None:
        readings = [{"region": r, "shown": shown, "reading": read, "confidence": round(float(c), 4), "frames": n}
                    for r, shown, read, c, n in status.readings]
        result.update(sensing="camera", camera_frames=len(loop.camera.frames), camera_startup_s=startup,
                      misreads=sum(r["reading"] != r["shown"] for r in readings), readings=readings,
                      camera_images=list(loop.camera.frames))
    result.update(sim_time=sim_time, wall_time=wall_time, cpu_time=cpu_time, controller=config.controller, html=html,
                  fidelity=config.fidelity,
                  velocity_estimate=est[:, 3:6], measurement_t=measurement_t, measurement=measurement)
    return SimulationResult(**result)


def stop_reason(status, failures: list, timed_out: list, wall_timeout: float | None, sim_time: float) -> list[str]:
    """Why a flight stopped, if not at its end: the wall-clock timeout, the supervisor's
    failure, or a stop in another phase (none when ``failures`` already says why)."""
    if timed_out:
        return [f"wall-clock timeout: stopped after {wall_timeout:g} s at t = {sim_time:.1f} s"]
    if status.failure:
        return [status.failure]
    if status.phase != "end" and not failures:
        return [f"simulation stopped at t = {sim_time:.1f} s in phase {status.phase}"]
    return []


def configure_simulator(simulator, diagram, rates, integrator: str, step: float, wall_timeout: float | None) -> list:
    """Set ``simulator``'s integrator (``integrator``, maximum ``step``), its accuracy and
    real-time rate from ``rates`` (a LoopConfig), and a monitor that stops ``diagram``
    after ``wall_timeout`` wall-clock seconds; returns the list the monitor appends the
    simulated time it stopped at to."""
    from pydrake.systems.analysis import ResetIntegratorFromFlags
    from pydrake.systems.framework import EventStatus

    try:
        ResetIntegratorFromFlags(simulator, integrator, step)
    except RuntimeError:
        raise FlightConfigError(f"loop.integrator: unknown integrator {rates.integrator!r} "
                                "(e.g. runge_kutta2, runge_kutta3)") from None
    integ = simulator.get_mutable_integrator()
    if not integ.get_fixed_step_mode():
        integ.set_target_accuracy(rates.accuracy)
    if rates.realtime_rate:
        simulator.set_target_realtime_rate(rates.realtime_rate)
    timed_out: list[float] = []
    if wall_timeout is not None:
        deadline = time.perf_counter() + wall_timeout

        def monitor(context):
            if time.perf_counter() > deadline:
                timed_out.append(context.get_time())
                return EventStatus.ReachedTermination(diagram, "wall-clock timeout")
            return EventStatus.DidNothing()

        simulator.set_monitor(monitor)
    return timed_out


# --------------------------------------------------------------------------- figures


def _figures(env, E, status, t, X, est, sp, failures) -> dict:
    regions = list(status.regions)
    planned = float(sum(E.edges[a, b]["weight"] for a, b in zip(regions[:-1], regions[1:])))
    pos = X[:, :3]
    path_starts = status.times("path")
    accepted_at = status.times("accepted")
    t_end = accepted_at[0] if accepted_at else (t[-1] if len(t) else 0.0)
    if path_starts:
        window = (t >= path_starts[0]) & (t <= t_end)
        flown = path_length(pos[window, :2])
        tracking = float(np.max(np.linalg.norm(pos[window] - sp[window, :3], axis=1))) if window.any() else math.nan
    else:
        flown, tracking = math.nan, math.nan

    xy = pos[:, :2]
    track = LineString(xy) if len(xy) > 1 else Point(xy[0])
    distances = {o.id: float(track.distance(o.polygon)) for o in env.obstacles}
    nearest = min(distances, key=distances.get) if distances else None
    clearance = distances[nearest] if distances else math.inf
    boundary_clearance = float(track.distance(env.boundary.exterior)) if env.boundary.covers(track) else 0.0
    visited = set(regions) if status.accepted else set(regions) | {status.target}
    entered = [r.id for r in env.regions if r.id not in visited and track.intersects(r.polygon)]

    failures = list(failures)
    radius = env.robot.radius
    if not status.accepted and not any(f.startswith(("timeout", "aborted")) for f in failures):
        failures.append("mission not accepted")
    if clearance < radius:
        failures.append(f"clearance violated: {clearance:.3f} m < radius {radius:.2f} m (obstacle {nearest})")
    if boundary_clearance < radius:
        failures.append(f"boundary clearance violated: {boundary_clearance:.3f} m < radius {radius:.2f} m")
    if entered:
        failures.append(f"entered other regions: {', '.join(entered)}")
    if np.any(~np.isfinite(X)):
        failures.append("state diverged (non-finite values)")
    return dict(
        regions=regions, observations=list(status.observations), accepted=bool(status.accepted),
        planned_distance=planned, flown_distance=flown, max_tracking_error=tracking,
        min_obstacle_clearance=clearance, min_boundary_clearance=boundary_clearance,
        entered_other_regions=entered, failures=failures, events=list(status.events),
        t=t, position=pos, estimate=est[:, :3], setpoint=sp[:, :3],
    )
