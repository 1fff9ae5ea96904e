"""The closed-loop Drake diagram of a flight: :func:`build_closed_loop`.

The diagram (one block, one job)::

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
projector 50 Hz, logs 100 Hz (all in :class:`~quadlab.simulation.LoopConfig`);
the quadrotor is continuous.  Without a gust it is Drake's ``QuadrotorPlant``;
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

import numpy as np

from quadlab.simulation.config import FlightConfigError, LqrWeights, PidGains
from quadlab.simulation.tracking import LqrController, PidController
from quadlab.simulation.flight_config import FlightConfig
from quadlab.simulation.projector import Projector
from quadlab.simulation.sensing import Imu, MotionCapture, PositionKalmanFilter
from quadlab.simulation.supervisor import Supervisor
from quadlab.simulation.trajectory import TrajectoryGenerator, hold_plan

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
    log_state, log_estimate, log_setpoint, log_mocap : VectorLogSink
    meshcat, visualizer, flight_painter : drawing handles (None without drawing)
    record : bool
    """

    diagram: object
    plant: object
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


def build_closed_loop(env, E, C, config: FlightConfig | None = None, *, meshcat=None,
                      meshcat_host: str = "localhost") -> ClosedLoop:
    """Assemble the Drake diagram of a flight (see the module docstring).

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
    from pydrake.examples import QuadrotorPlant
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from quadlab.simulation.quadrotor import QuadrotorWithDisturbance, ThrustAcceleration, quadrotor_parameters

    config = FlightConfig() if config is None else config
    if not isinstance(config, FlightConfig):
        raise FlightConfigError(f"config must be a FlightConfig, got {type(config).__name__}")
    run = C.start()
    rates = config.loop
    max_time = config.max_time
    builder = DiagramBuilder()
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
    state = plant.get_output_port(0)

    add = builder.AddNamedSystem
    pr = config.profile
    mocap_block = add("mocap", MotionCapture(config.mocap, p0, max_time + 1.0, seed=config.seed))
    kf = add("kalman_filter", PositionKalmanFilter(config.mocap, p0))
    imu_block = add("imu", Imu(config.imu, max_time + 1.0, seed=config.seed) if config.imu.noisy else _true_attitude())
    supervisor = add("supervisor", Supervisor(
        env, E, run, start=C.initial_region, altitude=pr.altitude, cruise_speed=pr.cruise_speed,
        max_acceleration=pr.max_acceleration, climb_speed=pr.climb_speed, hover_time=pr.hover_time,
        tolerance=pr.tolerance, rest_speed=pr.rest_speed, land=pr.land, max_time=max_time,
        abort_distance=pr.abort_distance, rate=rates.supervisor_rate))
    projector = add("projector", Projector(env, config.projector, seed=config.seed, run=run,
                                           rate=rates.supervisor_rate))
    trajectory = add("trajectory", TrajectoryGenerator(hold_plan(p0)))
    if config.controller == "pid":
        ctrl = add("controller", PidController(params, config.gains or PidGains(), rate=rates.control_rate))
    else:
        ctrl = add("controller", LqrController(drake_plant, params, config.gains or LqrWeights(),
                                               rate=rates.control_rate))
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

    period = 1.0 / rates.log_rate
    loop = ClosedLoop(
        diagram=None, plant=plant, supervisor=supervisor, run=run, start=p0,
        log_state=LogVectorOutput(state, builder, period),
        log_estimate=LogVectorOutput(kf.get_output_port(), builder, period),
        log_setpoint=LogVectorOutput(trajectory.get_output_port(), builder, period),
        log_mocap=LogVectorOutput(mocap_block.get_output_port(), builder, 1.0 / config.mocap.rate),
        record=config.record,
    )
    for name in ("log_state", "log_estimate", "log_setpoint", "log_mocap"):   # named in the diagram, not by address
        getattr(loop, name).set_name(name)
    if meshcat is not None or config.record:
        if meshcat is None:
            meshcat = start_meshcat(meshcat_host, 0)
        loop.meshcat, loop.visualizer, loop.flight_painter = _add_meshcat(builder, meshcat, env, params, plant,
                                                                          projector, supervisor, config.record)
    loop.diagram = builder.Build()
    loop.diagram.set_name("quadlab_closed_loop")
    return loop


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


def _add_meshcat(builder, meshcat, env, params, plant, projector, supervisor, record):
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, SceneGraph

    from quadlab.simulation.quadrotor import QuadrotorGeometrySource
    from quadlab.simulation.visualization import FlightPainter, RegionColorPainter, draw_environment

    draw_environment(meshcat, env)
    scene_graph = builder.AddSystem(SceneGraph())
    geometry = builder.AddNamedSystem("quadrotor_geometry", QuadrotorGeometrySource(scene_graph, params))
    builder.Connect(plant.get_output_port(0), geometry.get_input_port())
    builder.Connect(geometry.get_output_port(), scene_graph.get_source_pose_port(geometry.source_id))
    vis_params = MeshcatVisualizerParams()
    vis_params.prefix = "vehicle"
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, vis_params)
    colours = builder.AddNamedSystem("region_colors", RegionColorPainter(meshcat, env, recording=record))
    builder.Connect(projector.GetOutputPort("properties"), colours.GetInputPort("properties"))
    builder.Connect(supervisor.GetOutputPort("sensing"), colours.GetInputPort("sensing"))
    builder.Connect(projector.GetOutputPort("acknowledged_visit"), colours.GetInputPort("acknowledged_visit"))
    painter = builder.AddNamedSystem("flight_painter", FlightPainter(meshcat, recording=record))
    builder.Connect(supervisor.GetOutputPort("plan"), painter.GetInputPort("plan"))
    builder.Connect(plant.get_output_port(0), painter.GetInputPort("state"))
    return meshcat, visualizer, painter
