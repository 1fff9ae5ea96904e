"""Closed-loop simulation of a mission: :func:`simulate` and :class:`SimulationResult`.

The Drake diagram (one block, one job)::

                  plan                  setpoint            u
    Supervisor ---------> Trajectory ------------> Controller ----+---> Quadrotor --+ state
      |    ^ ^            Generator                  ^    ^       |                 |
      |    | | estimate                     estimate |    | attitude                |
      |    | +------------------------ PositionKalman-+    +------ Imu <-------------+
      |    |                           Filter <-- MotionCapture <-------------------+
      |    | properties                  ^ acceleration
      v    |                             +--- ThrustAcceleration <-- u, attitude
    Projector (sensing request / acknowledged visit)

Rates: controller 200 Hz, motion capture and filter 120 Hz, supervisor and
projector 50 Hz, logs 100 Hz (all configurable); the quadrotor is continuous.
Without a gust it is Drake's ``QuadrotorPlant``; with one it is
:class:`~quadlab.simulation.quadrotor.QuadrotorWithDisturbance` (the same
equations plus an external force) fed by a piecewise-constant force source.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from shapely.geometry import LineString, Point

from .config import Gust, ImuConfig, LqrWeights, MocapConfig, PidGains, check_number
from .control import CONTROLLERS, LqrController, PidController
from .projector import Projector
from .sensing import Imu, MotionCapture, PositionKalmanFilter
from .supervisor import Supervisor
from .trajectory import TrajectoryGenerator, check_profile, hold_plan

__all__ = ["SimulationResult", "dry_run", "simulate"]

#: Highest flight altitude accepted (m).
MAX_ALTITUDE = 20.0
#: Default take-off and landing speed (m/s).
CLIMB_SPEED = 0.3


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

    SUMMARY_KEYS = ("regions", "observations", "accepted", "success", "planned_distance", "flown_distance",
                    "max_tracking_error", "min_obstacle_clearance", "min_boundary_clearance",
                    "entered_other_regions", "sim_time", "wall_time", "failures", "controller")

    @property
    def success(self) -> bool:
        """Accepted with no failure."""
        return self.accepted and not self.failures

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf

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
        return out

    def to_json(self, indent: int | None = None) -> str:
        """:meth:`to_dict` as a JSON string."""
        return json.dumps(self.to_dict(), indent=indent)


# --------------------------------------------------------------------------- input checks


def _check_route_step(env, E, region: str, nxt) -> None:
    if nxt is None:
        return
    if nxt not in env.region_ids:
        raise ValueError(f"the control automaton asked for unknown region {nxt!r}")
    if not E.has_edge(region, nxt):
        raise ValueError(f"the control automaton asked for {region} -> {nxt}, which is not an edge of E")


def dry_run(env, E, ca, observations: Sequence[str]) -> list[str]:
    """Run the control automaton on scripted observations without flying.

    Returns the regions sensed (the initial first): ``ca.run(observations)``,
    whose ObservationError (a ValueError) says in one line if an observation is
    one its region cannot show, the observations run out before acceptance or
    some are left over after it; a move that is not an edge of ``E`` is a
    ValueError too.
    """
    run = ca.run(list(observations))
    for region, nxt in zip(run.regions, run.regions[1:]):
        _check_route_step(env, E, region, nxt)
    return list(run.regions)


def _resolve_mode(observe, adversary, random_seed) -> tuple[str, int]:
    given = sum([observe is not None, bool(adversary), random_seed is not None])
    if given > 1:
        raise ValueError("give only one of observe=[...], adversary=True and random_seed=...")
    if observe is not None:
        if isinstance(observe, str) or not all(isinstance(o, str) for o in observe):
            raise ValueError("observe must be a list of property names")
        return "scripted", 0
    if adversary:
        return "adversarial", 0
    if random_seed is not None and not isinstance(random_seed, (int, np.integer)):
        raise ValueError(f"random_seed must be an int, got {random_seed!r}")
    return "random", int(random_seed or 0)


# --------------------------------------------------------------------------- simulate


def simulate(env, E, ca, *, observe: Sequence[str] | None = None, adversary: bool = False,
             random_seed: int | None = None, controller: str = "pid", mocap: MocapConfig = MocapConfig(),
             imu: ImuConfig = ImuConfig(), gust: Gust | None = None, cruise_speed: float = 0.5,
             max_acceleration: float = 0.5, climb_speed: float = CLIMB_SPEED, altitude: float = 1.0,
             hover_time: float = 1.0, tolerance: float = 0.05, rest_speed: float = 0.05, land: bool = True,
             max_time: float = 300.0, abort_distance: float = 0.5, gains: PidGains | LqrWeights | None = None,
             control_rate: float = 200.0, supervisor_rate: float = 50.0, log_rate: float = 100.0,
             integrator: str = "runge_kutta3", accuracy: float = 1e-4, record_html: bool = False,
             meshcat=None, realtime_rate: float = 0.0) -> SimulationResult:
    """Fly a mission in Drake: the control automaton in the loop with the quadrotor.

    Parameters
    ----------
    env : Environment
    E : networkx.Graph
        Environment graph of ``env`` (``quadlab.environment_graph``).
    ca : ControlAutomaton
        ``initial_region``, ``run(observations)`` and ``start()``, whose Run
        (``region``, ``step(region, observation)``, ``accepted``,
        ``worst_observation(region)``) the supervisor and the projector share.
    observe : list of str, optional
        Scripted observations in visit order, the initial region first (the
        paper's runs); checked beforehand with :func:`dry_run`.
    adversary : bool
        The projector shows ``ca.worst_observation(run, region)`` at every region.
    random_seed : int, optional
        The projector chooses uniformly at random (the default, seed 0, when
        no mode is given).
    controller : {'pid', 'lqr'}
    mocap : MocapConfig
        Motion capture rate, noise, latency, dropouts and the filter model.
    imu : ImuConfig
    gust : Gust, optional
        External force pulse on the quadrotor.
    cruise_speed, max_acceleration : float
        Horizontal speed profile (m/s, m/s^2).
    climb_speed : float
        Take-off and landing speed (m/s).
    altitude : float
        Flight altitude (m).
    hover_time : float
        Hover over a region centre before sensing (s).
    tolerance, rest_speed : float
        Arrival test on the estimate (m, m/s).
    land : bool
        Land after acceptance (else hover).
    max_time : float
        Simulation time limit (s); reaching it is a 'timeout' failure.
    abort_distance : float
        Abort when the estimate is farther than this from the setpoint (m).
    gains : PidGains or LqrWeights, optional
        Controller tuning (defaults of the chosen controller).
    control_rate, supervisor_rate, log_rate : float
        Rates (Hz) of the controller, the supervisor/projector, the logs.
    integrator : str
        Drake integrator scheme (``ResetIntegratorFromFlags``).
    accuracy : float
        Integrator accuracy (error-controlled schemes).
    record_html : bool
        Record the flight in meshcat and return ``StaticHtml()`` in ``html``.
    meshcat : pydrake.geometry.Meshcat, optional
        Draw into this meshcat (live; with ``record_html`` also recorded).
        Without it and without ``record_html`` nothing is drawn (fastest).
    realtime_rate : float
        Pace the simulation at this multiple of real time (0: as fast as
        possible), e.g. 1.0 to watch a live meshcat.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError
        Unknown controller, bad speeds or altitude, observations a region
        cannot show (or too few / too many), a mode given twice.
    """
    from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

    # ---------------------------------------------------------------- checks
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; choose one of {', '.join(CONTROLLERS)}")
    check_profile(cruise_speed, max_acceleration)
    check_profile(climb_speed, max_acceleration, "climb")
    altitude = check_number("altitude", altitude, minimum=0.0, maximum=MAX_ALTITUDE, strict=True)
    hover_time = check_number("hover_time", hover_time, minimum=0.0, maximum=60.0)
    check_number("tolerance", tolerance, minimum=0.0, strict=True)
    check_number("rest_speed", rest_speed, minimum=0.0, strict=True)
    max_time = check_number("max_time", max_time, minimum=0.0, maximum=36000.0, strict=True)
    check_number("abort_distance", abort_distance, minimum=0.0, strict=True)
    check_number("log_rate", log_rate, minimum=1.0, maximum=10000.0)
    check_number("supervisor_rate", supervisor_rate, minimum=1.0, maximum=1000.0)
    check_number("realtime_rate", realtime_rate, minimum=0.0, maximum=1000.0)
    if not isinstance(mocap, MocapConfig):
        raise ValueError("mocap must be a MocapConfig")
    if not isinstance(imu, ImuConfig):
        raise ValueError("imu must be an ImuConfig")
    if gust is not None and not isinstance(gust, Gust):
        raise ValueError("gust must be a Gust or None")
    if controller == "pid" and gains is not None and not isinstance(gains, PidGains):
        raise ValueError("gains for the 'pid' controller must be PidGains")
    if controller == "lqr" and gains is not None and not isinstance(gains, LqrWeights):
        raise ValueError("gains for the 'lqr' controller must be LqrWeights")
    mode, seed = _resolve_mode(observe, adversary, random_seed)
    start = ca.initial_region
    if start not in env.region_ids:
        raise ValueError(f"the control automaton starts at unknown region {start!r}")
    if mode == "scripted":
        dry_run(env, E, ca, observe)

    loop = _build_loop(env, E, ca, mode=mode, seed=seed, observe=observe, controller=controller, mocap=mocap,
                       imu=imu, gust=gust, gains=gains, control_rate=control_rate, supervisor_rate=supervisor_rate,
                       log_rate=log_rate, max_time=max_time, draw=meshcat is not None or record_html,
                       meshcat=meshcat, record=record_html,
                       supervisor_options=dict(altitude=altitude, cruise_speed=cruise_speed,
                                               max_acceleration=max_acceleration, climb_speed=climb_speed,
                                               hover_time=hover_time, tolerance=tolerance, rest_speed=rest_speed,
                                               land=land, max_time=max_time, abort_distance=abort_distance,
                                               rate=supervisor_rate))

    simulator = Simulator(loop.diagram)
    root = simulator.get_mutable_context()
    loop.plant.GetMyMutableContextFromRoot(root).SetContinuousState(np.r_[loop.start, np.zeros(9)])
    try:
        ResetIntegratorFromFlags(simulator, integrator, 1.0 / control_rate)
    except RuntimeError:
        raise ValueError(f"unknown integrator {integrator!r} (e.g. runge_kutta2, runge_kutta3)") from None
    integ = simulator.get_mutable_integrator()
    if not integ.get_fixed_step_mode():
        integ.set_target_accuracy(accuracy)
    if realtime_rate:
        simulator.set_target_realtime_rate(realtime_rate)

    # ---------------------------------------------------------------- run
    failures: list[str] = []
    if loop.record:
        loop.meshcat.DeleteRecording()
        loop.visualizer.StartRecording(False)
    simulator.Initialize()
    wall0 = time.perf_counter()
    try:
        simulator.AdvanceTo(max_time + 2.0 / supervisor_rate)  # the supervisor ends it earlier
    except RuntimeError as exc:  # integrator failure on a runaway state
        failures.append(f"simulation failed: {str(exc).splitlines()[0]}")
    wall_time = time.perf_counter() - wall0
    sim_time = root.get_time()
    html = None
    if loop.visualizer is not None:
        loop.flight_painter.flush(sim_time)
        if loop.record:
            loop.visualizer.StopRecording()
            loop.visualizer.PublishRecording()
            html = loop.meshcat.StaticHtml()

    status = loop.supervisor.status(loop.supervisor.GetMyContextFromRoot(root))
    if status.failure:
        failures.append(status.failure)
    elif status.phase != "end" and not failures:
        failures.append(f"simulation stopped at t = {sim_time:.1f} s in phase {status.phase}")

    def series(logger):
        log = logger.FindLog(root)
        return log.sample_times(), log.data().T

    t, X = series(loop.log_state)
    _, est = series(loop.log_estimate)
    _, sp = series(loop.log_setpoint)
    result = _figures(env, E, status, t, X, est, sp, failures)
    _, samples = series(loop.log_mocap)  # (t_taken, x, y, z, sequence), held between samples
    fresh = np.r_[True, np.diff(samples[:, 4]) > 0] & (samples[:, 4] > 0) if len(samples) else np.zeros(0, bool)
    result.update(sim_time=sim_time, wall_time=wall_time, controller=controller, html=html,
                  velocity_estimate=est[:, 3:6], measurement_t=samples[fresh, 0], measurement=samples[fresh, 1:4])
    return SimulationResult(**result)


@dataclass
class _Loop:
    """The built closed loop and the handles :func:`simulate` needs."""

    diagram: object
    plant: object
    supervisor: Supervisor
    start: np.ndarray
    log_state: object
    log_estimate: object
    log_setpoint: object
    log_mocap: object
    meshcat: object = None
    visualizer: object = None
    flight_painter: object = None
    record: bool = False


def _build_loop(env, E, ca, *, mode, seed, observe, controller, mocap, imu, gust, gains, control_rate,
                supervisor_rate, log_rate, max_time, draw, meshcat, record, supervisor_options) -> _Loop:
    """Assemble the Drake diagram of the closed loop (see the module docstring)."""
    from pydrake.examples import QuadrotorPlant
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from .quadrotor import QuadrotorWithDisturbance, ThrustAcceleration, quadrotor_parameters

    builder = DiagramBuilder()
    drake_plant = QuadrotorPlant()
    params = quadrotor_parameters(drake_plant)
    cx, cy = env.region(ca.initial_region).center
    p0 = np.array([cx, cy, 0.0])  # on the ground at the initial region
    if gust is None:
        plant = builder.AddSystem(drake_plant)
    else:
        plant = builder.AddSystem(QuadrotorWithDisturbance(params))
        builder.Connect(builder.AddSystem(_gust_source(gust)).get_output_port(), plant.GetInputPort("external_force"))
    plant.set_name("quadrotor")
    state = plant.get_output_port(0)

    add = builder.AddNamedSystem
    mocap_block = add("mocap", MotionCapture(mocap, p0, max_time + 1.0))
    kf = add("kalman_filter", PositionKalmanFilter(mocap, p0))
    imu_block = add("imu", Imu(imu, max_time + 1.0))
    run = ca.start()  # this flight's run of the control automaton
    supervisor = add("supervisor", Supervisor(env, E, run, **supervisor_options))
    projector = add("projector", Projector(env, mode, observations=observe or (), seed=seed, ca=run,
                                           rate=supervisor_rate))
    trajectory = add("trajectory", TrajectoryGenerator(hold_plan(p0)))
    if controller == "pid":
        ctrl = add("controller", PidController(params, gains or PidGains(), rate=control_rate))
    else:
        ctrl = add("controller", LqrController(drake_plant, params, gains or LqrWeights(), rate=control_rate))
    thrust_acc = add("thrust_acceleration", ThrustAcceleration(params))

    connect = builder.Connect
    # sensing
    connect(state, mocap_block.get_input_port())
    connect(state, imu_block.get_input_port())
    connect(mocap_block.get_output_port(), kf.GetInputPort("sample"))
    connect(ctrl.get_output_port(), thrust_acc.GetInputPort("propeller_force"))
    connect(imu_block.get_output_port(), thrust_acc.GetInputPort("attitude"))
    connect(thrust_acc.get_output_port(), kf.GetInputPort("acceleration"))
    # control
    connect(kf.get_output_port(), ctrl.GetInputPort("estimate"))
    connect(imu_block.get_output_port(), ctrl.GetInputPort("attitude"))
    connect(trajectory.get_output_port(), ctrl.GetInputPort("setpoint"))
    connect(ctrl.get_output_port(), plant.get_input_port(0))
    # mission
    connect(supervisor.GetOutputPort("plan"), trajectory.get_input_port())
    connect(kf.get_output_port(), supervisor.GetInputPort("estimate"))
    connect(projector.GetOutputPort("properties"), supervisor.GetInputPort("properties"))
    connect(projector.GetOutputPort("acknowledged_visit"), supervisor.GetInputPort("acknowledged_visit"))
    connect(supervisor.GetOutputPort("sensing"), projector.get_input_port())

    period = 1.0 / log_rate
    loop = _Loop(
        diagram=None, plant=plant, supervisor=supervisor, start=p0,
        log_state=LogVectorOutput(state, builder, period),
        log_estimate=LogVectorOutput(kf.get_output_port(), builder, period),
        log_setpoint=LogVectorOutput(trajectory.get_output_port(), builder, period),
        log_mocap=LogVectorOutput(mocap_block.get_output_port(), builder, 1.0 / mocap.rate),
        record=record,
    )
    if draw:
        loop.meshcat, loop.visualizer, loop.flight_painter = _add_meshcat(builder, meshcat, env, params, plant,
                                                                          projector, supervisor, record)
    loop.diagram = builder.Build()
    return loop


def _gust_source(gust: Gust):
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    f = np.asarray(gust.force, dtype=float)
    breaks = [0.0, gust.start, gust.end, gust.end + 1.0] if gust.start > 0 else [0.0, gust.end, gust.end + 1.0]
    values = [np.zeros(3), f, np.zeros(3), np.zeros(3)] if gust.start > 0 else [f, np.zeros(3), np.zeros(3)]
    traj = PiecewisePolynomial.ZeroOrderHold(breaks, np.array(values).T)
    source = TrajectorySource(traj, 0, True)
    source.set_name("gust")
    return source


def _add_meshcat(builder, meshcat, env, params, plant, projector, supervisor, record):
    from pydrake.geometry import MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams, Meshcat, SceneGraph

    from .quadrotor import QuadrotorGeometrySource
    from .visualization import FlightPainter, RegionColorPainter, draw_environment

    if meshcat is None:
        mp = MeshcatParams()
        mp.host, mp.port = "localhost", 0
        meshcat = Meshcat(mp)
    draw_environment(meshcat, env)
    scene_graph = builder.AddSystem(SceneGraph())
    geometry = builder.AddNamedSystem("quadrotor_geometry", QuadrotorGeometrySource(scene_graph, params))
    builder.Connect(plant.get_output_port(0), geometry.get_input_port())
    builder.Connect(geometry.get_output_port(), scene_graph.get_source_pose_port(geometry.source_id))
    vis_params = MeshcatVisualizerParams()
    vis_params.prefix = "vehicle"
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, vis_params)
    colours = builder.AddNamedSystem("region_colors", RegionColorPainter(meshcat, env, recording=record))
    builder.Connect(projector.GetOutputPort("properties"), colours.get_input_port())
    painter = builder.AddNamedSystem("flight_painter", FlightPainter(meshcat, recording=record))
    builder.Connect(supervisor.GetOutputPort("plan"), painter.GetInputPort("plan"))
    builder.Connect(plant.get_output_port(0), painter.GetInputPort("state"))
    return meshcat, visualizer, painter


# --------------------------------------------------------------------------- figures


def _path_length(xy: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0


def _figures(env, E, status, t, X, est, sp, failures) -> dict:
    regions = list(status.regions)
    planned = float(sum(E.edges[a, b]["weight"] for a, b in zip(regions[:-1], regions[1:])))
    pos = X[:, :3]
    path_starts = status.times("path")
    accepted_at = status.times("accepted")
    t_end = accepted_at[0] if accepted_at else (t[-1] if len(t) else 0.0)
    if path_starts:
        window = (t >= path_starts[0]) & (t <= t_end)
        flown = _path_length(pos[window, :2])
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
