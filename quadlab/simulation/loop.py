"""The closed-loop Drake diagram of a flight: :func:`build_closed_loop`.

The diagram (one block, one job)::

                  plan                  setpoint            u
    Supervisor ---------> Trajectory ------------> Controller ----+---> Quadrotor --+ state
      |    ^ ^            Source (C++)               ^    ^       |                 |
      |    | | filter state, u, attitude filter state |    | attitude                |
      |    | +------------------------ PositionKalman-+    +------ Imu <-------------+
      |    |                           Filter <-- MotionCapture <-------------------+
      |    | properties                  ^ u, attitude (its known input: the thrust acceleration)
      v    |
    Projector (sensing request / acknowledged visit)

The controller and the supervisor read the filter's state (a state output port)
and its known input's inputs, and predict the estimate themselves inside their
updates; the estimate log records the same (C++ sinks) and predicts after the
flight.  The controller's and filter's arithmetic is numba kernels
(:mod:`~quadlab.simulation._kernels`), so their Python updates only read and write.

Rates: controller 200 Hz, motion capture and filter 120 Hz, supervisor 50 Hz,
projector 6.25 Hz (every 8th supervisor tick) with the default 1 s hover (:func:`~quadlab.simulation.projector.answer_rate`:
it answers within the hover, before each sensing), logs 100 Hz (:class:`~quadlab.simulation.LoopConfig`);
the quadrotor is continuous.  The supervisor hands each new plan to Drake's
``TrajectorySource`` (``UpdateTrajectory``), which gives the setpoints.  Motion
capture is Drake's C++ systems when it has no dropouts and no latency (the same
samples, :func:`~quadlab.simulation.sensing.add_motion_capture`), else the Python
:class:`~quadlab.simulation.sensing.MotionCapture`.  With ``sensing: camera`` an
:class:`~quadlab.simulation.camera.OnboardCamera` block renders the supervisor's
frames from a scene of its own.  Without a gust the quadrotor is Drake's ``QuadrotorPlant``;
with one it is :class:`~quadlab.simulation.quadrotor.QuadrotorWithDisturbance`
(the same equations plus an external force) fed by a piecewise-constant force
source.

A notebook draws the diagram as Drake's tutorials do:

>>> loop = build_closed_loop(env, E, C, FlightConfig())  # doctest: +SKIP
>>> loop.diagram.GetGraphvizString(max_depth=1)  # doctest: +SKIP
'digraph _...'
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from quadlab.simulation.config import FlightConfigError, LqrWeights, PidGains
from quadlab.simulation.tracking import LqrController, PidController, add_stacked_inputs
from quadlab.simulation.flight_config import FlightConfig
from quadlab.simulation.projector import Projector, add_projector
from quadlab.simulation.sensing import EstimateLog, Imu, PositionKalmanFilter, add_motion_capture, thrust_input
from quadlab.simulation.supervisor import Supervisor
from quadlab.simulation.trajectory import add_plan_source, vertical_plan

__all__ = ["ClosedLoop", "build_closed_loop", "start_meshcat"]


def start_meshcat(host: str = "localhost", port: int | None = None):
    """A meshcat server listening on ``host`` (localhost by default, where
    Drake's own default is every interface) on ``port`` (None: the first free
    one from 7000).

    To watch from another machine, either pass ``host="0.0.0.0"`` (every
    interface: anyone who can reach the port sees the page) or keep localhost
    and forward the port over ssh (``ssh -L 7000:localhost:7000 HOST``).
    """
    from pydrake.geometry import Meshcat, MeshcatParams

    if not isinstance(host, str) or not host or any(c.isspace() for c in host):
        raise FlightConfigError(f"meshcat host must be a host name or address, got {host!r}")
    params = MeshcatParams()
    params.host = host
    if port is not None:
        params.port = int(port)
    try:
        return Meshcat(params)
    except RuntimeError as exc:
        raise FlightConfigError(f"meshcat cannot listen on {host}:{port or 'auto'}: {str(exc).splitlines()[0]}") from None


@dataclass
class ClosedLoop:
    """The built closed loop and its handles.

    Attributes
    ----------
    diagram : pydrake Diagram
        The whole loop; ``diagram.GetGraphvizString()`` draws it.
    plant : the quadrotor block (its context holds the 12-vector state).
    supervisor : Supervisor
    run : the control automaton's run this diagram flies (one flight per build).
    start : (3,) array, the take-off point.
    log_state, log_setpoint, log_mocap : VectorLogSink
    log_estimate : EstimateLog (the exact loop: the filter's state logged, the estimates predicted
        from it; ``FindLog`` answers as a VectorLogSink's) or VectorLogSink (the fast loop)
    meshcat, visualizer, flight_painter : drawing handles (None without drawing)
    record : bool
    """

    diagram: object
    plant: object
    env: object
    supervisor: Supervisor
    run: object
    start: np.ndarray
    log_state: object
    log_estimate: object
    log_setpoint: object
    log_mocap: object
    meshcat: object = None
    visualizer: object = None
    flight_painter: object = None
    record: bool = False
    fidelity: str = "exact"
    projector: object = None
    initialise: object = None  # callable(root context): seeds what the plant's state does not
    camera: object = None  # CameraReader (sensing camera)
    camera_sensor: object = None  # its OnboardCamera block (color_image_output_port() renders)


def build_closed_loop(env, E, C, config: FlightConfig | None = None, *, meshcat=None,
                      meshcat_host: str = "localhost") -> ClosedLoop:
    """Assemble the Drake diagram of a flight (see the module docstring; with
    ``config.fidelity == 'fast'`` the loop of :mod:`quadlab.simulation.fast_loop`).

    Parameters
    ----------
    env : Environment
    E : networkx.Graph, the environment graph of ``env``.
    C : ControlAutomaton; the diagram flies a fresh run of it (``C.start()``),
        shared by the supervisor (which steps it) and the projector (whose
        adversary reads it).
    config : FlightConfig
    meshcat : pydrake.geometry.Meshcat, optional
        Draw into this meshcat.  Without it the flight is drawn only when
        ``config.record`` is set, into a meshcat started on ``meshcat_host``.

    Returns
    -------
    ClosedLoop
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    config = FlightConfig() if config is None else config
    if not isinstance(config, FlightConfig):
        raise FlightConfigError(f"config must be a FlightConfig, got {type(config).__name__}")
    if config.fidelity == "fast":
        from quadlab.simulation.fast_loop import build_fast_loop

        return build_fast_loop(env, E, C, config, meshcat=meshcat, meshcat_host=meshcat_host)
    rates = config.loop
    builder = DiagramBuilder()
    plant, drake_plant, params, p0 = _add_vehicle(builder, env, C, config)
    state = plant.get_output_port(0)
    kf = PositionKalmanFilter(config.mocap, p0, params)  # known input: u, attitude
    # the 9-vector setpoint (yaw 0): no C++ block appending the yaw, evaluated at every integrator stage
    mission = _add_mission(builder, env, E, C, config, plant, params, p0, rates.supervisor_rate, yaw=False,
                           estimator=kf)
    run, supervisor, projector, setpoint = mission.run, mission.supervisor, mission.projector, mission.setpoint
    mocap, kf, initialise = add_exact_tracking(builder, config, plant, drake_plant, params, p0, setpoint, config.seed,
                                               kalman_filter=kf)
    # the supervisor predicts the estimate from the filter's state and inputs (no Python call for it)
    builder.Connect(kf.GetOutputPort("filter_state"), supervisor.GetInputPort("filter_state"))
    builder.Connect(kf.thrust_inputs, supervisor.GetInputPort("propeller_force_attitude"))

    period = 1.0 / rates.log_rate
    loop = ClosedLoop(
        diagram=None, plant=plant, env=env, supervisor=supervisor, run=run, start=p0,
        log_state=LogVectorOutput(state, builder, period),
        log_estimate=EstimateLog(builder, kf, kf.thrust_inputs, period),
        log_setpoint=LogVectorOutput(setpoint, builder, period),
        log_mocap=LogVectorOutput(mocap, builder, 1.0 / config.mocap.rate),
        record=config.record, projector=projector, camera=mission.camera, camera_sensor=mission.sensor,
        initialise=initialise,
    )
    name_loggers(loop)
    _add_drawing(loop, builder, mission, config, meshcat, meshcat_host)
    loop.diagram = builder.Build()
    loop.diagram.set_name("quadlab_closed_loop")
    return loop


def add_exact_tracking(builder, config: FlightConfig, plant, drake_plant, params, p0, setpoint, seed: int,
                       suffix: str = "", kalman_filter: PositionKalmanFilter | None = None):
    """The exact loop's sensing and tracking of one vehicle, its blocks named ``mocap``,
    ``kalman_filter``, ``imu`` and ``controller`` (plus ``suffix``): motion capture of the
    plant's state, the Kalman filter (its known input from the controller's command and
    the IMU's attitude), the IMU and the PID or LQR tracker following ``setpoint``, which
    drives the plant (the filter ``kalman_filter`` when given: a PositionKalmanFilter made with
    ``params``, not yet in ``builder``).  Returns ``(mocap port, filter, initialise)``;
    ``initialise`` (or None) sets the motion capture's first sample in a fresh context."""
    rates, max_time, add, connect = config.loop, config.max_time, builder.AddNamedSystem, builder.Connect
    state = plant.get_output_port(0)
    mocap, initialise = add_motion_capture(builder, config.mocap, p0, state, max_time + 1.0, seed=seed,
                                           name=f"mocap{suffix}")
    kf = add(f"kalman_filter{suffix}", kalman_filter or PositionKalmanFilter(config.mocap, p0, params))
    imu = add(f"imu{suffix}", Imu(config.imu, max_time + 1.0, seed=seed) if config.imu.noisy else _true_attitude())
    sp = dict(estimator=kf, stacked=True, setpoint_size=setpoint.size())  # 9 (no yaw) or 10
    if config.controller == "pid":
        ctrl = add(f"controller{suffix}", PidController(params, config.gains or PidGains(), rate=rates.control_rate,
                                                        **sp))
    else:
        ctrl = add(f"controller{suffix}", LqrController(drake_plant, params, config.gains or LqrWeights(),
                                                        rate=rates.control_rate, **sp))
    connect(state, imu.get_input_port())
    connect(mocap, kf.GetInputPort("sample"))
    thrust_input(builder, kf, ctrl.get_output_port(), imu.get_output_port(), name=f"thrust_inputs{suffix}")
    # the controller predicts the estimate from the filter's state; its inputs in one Eval
    add_stacked_inputs(builder, ctrl, kf.GetOutputPort("filter_state"), imu.get_output_port(), setpoint,
                       name=f"controller_inputs{suffix}")
    connect(ctrl.get_output_port(), plant.get_input_port(0))
    return mocap, kf, initialise


@dataclass
class _Mission:
    """The blocks both loops share: the trajectory source, supervisor, projector and camera."""

    run: Any
    supervisor: Supervisor
    projector: Projector
    setpoint: Any  # the trajectory source's output port
    camera: Any = None
    sensor: Any = None
    scene: tuple | None = None  # (SceneGraph, QuadrotorGeometrySource) when meshcat needs them
    plant: Any = None
    params: Any = None


def _add_vehicle(builder, env, C, config: FlightConfig):
    """The quadrotor (Drake's plant, or the disturbance plant fed by the gust):
    ``(plant, QuadrotorPlant, parameters, take-off point)``."""
    from pydrake.examples import QuadrotorPlant

    from quadlab.simulation.quadrotor import QuadrotorWithDisturbance, quadrotor_parameters

    drake_plant = QuadrotorPlant()
    params = quadrotor_parameters(drake_plant)
    cx, cy = env.region(C.initial_region).center
    p0 = np.array([cx, cy, 0.0])  # on the ground at the initial region
    if config.gust is None:
        plant = builder.AddSystem(drake_plant)
    else:
        plant = builder.AddSystem(QuadrotorWithDisturbance(params))
        builder.Connect(builder.AddSystem(_gust_source(config.gust)).get_output_port(),
                        plant.GetInputPort("external_force"))
    plant.set_name("quadrotor")
    return plant, drake_plant, params, p0


def _add_mission(builder, env, E, C, config: FlightConfig, plant, params, p0, rate: float, yaw: bool,
                 estimator: PositionKalmanFilter | None = None) -> _Mission:
    """Trajectory source, supervisor and projector connected (and the camera with
    ``sensing: camera``); the supervisor's estimate inputs (``estimate``, or with
    ``estimator`` that filter's state and inputs) are left to the loop."""
    pr = config.profile
    run = C.start()
    _, setpoint, on_plan = add_plan_source(builder, vertical_plan(p0[:2], 0.0, pr.altitude, 0.0, pr.climb_speed,
                                                                  pr.max_acceleration), yaw=yaw)
    camera = None
    if config.sensing == "camera":
        from quadlab.simulation.camera import CameraReader

        camera = CameraReader(env, config.camera_noise, seed=config.seed)
    supervisor = builder.AddNamedSystem("supervisor", Supervisor(
        env, E, run, start=C.initial_region, altitude=pr.altitude, cruise_speed=pr.cruise_speed,
        max_acceleration=pr.max_acceleration, climb_speed=pr.climb_speed, hover_time=pr.hover_time,
        tolerance=pr.tolerance, rest_speed=pr.rest_speed, land=pr.land, max_time=config.max_time,
        abort_distance=pr.abort_distance, rate=rate, on_plan=on_plan, camera=camera, estimator=estimator))
    projector = add_projector(builder, env, config, run, supervisor, rate, hover_time=pr.hover_time)
    connect = builder.Connect
    mission = _Mission(run, supervisor, projector, setpoint, camera=camera, plant=plant, params=params)
    if camera is not None:  # its scene is a diagram of its own, rendered only when the supervisor senses
        from quadlab.simulation.camera import OnboardCamera

        mission.sensor = builder.AddNamedSystem("camera", OnboardCamera(env, params, pr.altitude,
                                                                        config.camera_resolution))
        connect(plant.get_output_port(0), mission.sensor.GetInputPort("state"))
        connect(projector.GetOutputPort("properties"), mission.sensor.GetInputPort("properties"))
        connect(mission.sensor.color_image_output_port(), supervisor.GetInputPort("frame"))
    return mission


def _scene(builder, mission: _Mission):
    """The SceneGraph with the quadrotor's geometry (made once, for meshcat)."""
    if mission.scene is None:
        from pydrake.geometry import SceneGraph

        from quadlab.simulation.quadrotor import QuadrotorGeometrySource

        scene_graph = builder.AddSystem(SceneGraph())
        geometry = builder.AddNamedSystem("quadrotor_geometry", QuadrotorGeometrySource(scene_graph, mission.params))
        builder.Connect(mission.plant.get_output_port(0), geometry.get_input_port())
        builder.Connect(geometry.get_output_port(), scene_graph.get_source_pose_port(geometry.source_id))
        mission.scene = (scene_graph, geometry)
    return mission.scene


def name_loggers(loop: ClosedLoop) -> None:
    """Name the loop's loggers in the diagram (its drawing shows names, not memory addresses)."""
    for name in ("log_state", "log_estimate", "log_setpoint", "log_mocap"):
        getattr(loop, name).set_name(name)


def _add_drawing(loop: ClosedLoop, builder, mission: _Mission, config: FlightConfig, meshcat, meshcat_host: str):
    """Meshcat drawing when a meshcat is given or the flight is recorded."""
    if meshcat is None and not config.record:
        return
    if meshcat is None:
        meshcat = start_meshcat(meshcat_host, 0)
    loop.meshcat, loop.visualizer, loop.flight_painter = _add_meshcat(builder, meshcat, config.record, mission,
                                                                      loop.env)


def _true_attitude():
    """The noise-free IMU as Drake's own (C++) ``MatrixGain``: roll, pitch, yaw and
    their rates picked from the state, with no Python call per evaluation."""
    from pydrake.systems.primitives import MatrixGain

    D = np.zeros((6, 12))
    D[[0, 1, 2, 3, 4, 5], [3, 4, 5, 9, 10, 11]] = 1.0
    return MatrixGain(D)


def _gust_source(gust):
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    f = np.asarray(gust.force, dtype=float)
    breaks = [0.0, gust.start, gust.end, gust.end + 1.0] if gust.start > 0 else [0.0, gust.end, gust.end + 1.0]
    values = [np.zeros(3), f, np.zeros(3), np.zeros(3)] if gust.start > 0 else [f, np.zeros(3), np.zeros(3)]
    traj = PiecewisePolynomial.ZeroOrderHold(breaks, np.array(values).T)
    source = TrajectorySource(traj, 0, True)
    source.set_name("gust")
    return source


def _add_meshcat(builder, meshcat, record, mission: _Mission, env):
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

    from quadlab.simulation.visualization import FlightPainter, RegionColorPainter, draw_environment

    draw_environment(meshcat, env)
    scene_graph, _ = _scene(builder, mission)
    vis_params = MeshcatVisualizerParams()
    vis_params.prefix = "vehicle"
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, vis_params)
    colours = builder.AddNamedSystem("region_colors", RegionColorPainter(meshcat, env, recording=record))
    builder.Connect(mission.projector.GetOutputPort("properties"), colours.GetInputPort("properties"))
    builder.Connect(mission.supervisor.GetOutputPort("sensing"), colours.GetInputPort("sensing"))
    builder.Connect(mission.projector.GetOutputPort("acknowledged_visit"), colours.GetInputPort("acknowledged_visit"))
    painter = builder.AddNamedSystem("flight_painter", FlightPainter(meshcat, recording=record))
    builder.Connect(mission.supervisor.GetOutputPort("plan"), painter.GetInputPort("plan"))
    builder.Connect(mission.plant.get_output_port(0), painter.GetInputPort("state"))
    return meshcat, visualizer, painter
