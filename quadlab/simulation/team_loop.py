"""The team's closed loop: every vehicle of a team in ONE Drake diagram.

Per vehicle ``v``: a quadrotor (``quadrotor_v``), its trajectory source, motion
capture, Kalman filter, IMU, tracker (PID or LQR, as configured) and thrust
acceleration, wired as :func:`quadlab.simulation.loop.build_closed_loop` wires
the single vehicle's.  Shared: one :class:`~quadlab.simulation.projector.Projector`
(the environment), one :class:`~quadlab.simulation.team_supervisor.TeamSupervisor`
running the team control automaton, one gust source (the same wind on every
vehicle) and, when drawn, one meshcat scene with each vehicle in its colour
(:func:`quadlab.viz.palette.vehicle_colors`).  The exact loop only: the fast loop
and the onboard camera are refused for teams (one line naming the option).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from quadlab.simulation.config import FlightConfigError
from quadlab.simulation.flight_config import FAST_RATES, FlightConfig
from quadlab.simulation.loop import _gust_source, add_exact_tracking, start_meshcat
from quadlab.simulation.projector import Projector, add_projector
from quadlab.simulation.team_supervisor import TeamFlightRun, TeamSupervisor, team_flight_run
from quadlab.simulation.trajectory import add_plan_source, vertical_plan

__all__ = ["TeamLoop", "build_team_loop", "check_team_config", "vehicle_seed"]


@dataclass
class TeamLoop:
    """The built team loop and its handles (per-vehicle entries in team order)."""

    diagram: Any
    vehicles: tuple[str, ...]
    plants: list
    starts: list  # take-off points, (3,) arrays
    supervisor: TeamSupervisor
    run: TeamFlightRun
    projector: Projector
    log_states: list
    log_estimates: list
    log_setpoints: list
    meshcat: Any = None
    visualizer: Any = None
    painters: list = field(default_factory=list)
    record: bool = False
    initialise: Any = None  # callable(root context): seeds what the plants' states do not (fast loop)


def check_team_config(config: FlightConfig) -> None:
    """The flight options a team cannot fly with: one line naming the option."""
    if config.sensing != "projector":
        raise FlightConfigError(f"--sensing {config.sensing}: a team of two or more senses through the projector only "
                                "(--sensing projector)")


def vehicle_seed(seed: int, i: int) -> int:
    """Vehicle ``i``'s seed of its sensor noise: the flight's for the first, independent streams for the others."""
    return int(seed) if i == 0 else int(np.random.SeedSequence([int(seed), i]).generate_state(1)[0])


def build_team_loop(env, E, C, config: FlightConfig, *, meshcat=None, meshcat_host: str = "localhost") -> TeamLoop:
    """Assemble the team's Drake diagram (see the module docstring); ``C`` is a
    :class:`~quadlab.controller.team_control.TeamControlAutomaton` of two or more vehicles, or a
    persistent team's :class:`~quadlab.controller.persistent_control.CycleLimit`."""
    from pydrake.systems.framework import DiagramBuilder

    check_team_config(config)
    builder = DiagramBuilder()
    vehicles = tuple(C.vehicles)
    starts = [C.initial_regions[v] for v in vehicles]
    gust = None if config.gust is None else builder.AddSystem(_gust_source(config.gust))
    parts = [_add_team_vehicle(builder, env, config, v, i, r, gust) for i, (v, r) in enumerate(zip(vehicles, starts))]
    run = team_flight_run(C)
    pr, rate = config.profile, (FAST_RATES["supervisor_rate"] if config.fidelity == "fast" else config.loop.supervisor_rate)
    supervisor = builder.AddNamedSystem("team_supervisor", TeamSupervisor(
        env, E, run, vehicles=vehicles, starts=starts, on_plans=[p.on_plan for p in parts], altitude=pr.altitude,
        cruise_speed=pr.cruise_speed, max_acceleration=pr.max_acceleration, climb_speed=pr.climb_speed,
        hover_time=pr.hover_time, tolerance=pr.tolerance, rest_speed=pr.rest_speed, land=pr.land,
        max_time=config.max_time, abort_distance=pr.abort_distance, rate=rate))
    projector = add_projector(builder, env, config, run, supervisor, rate)
    connect = builder.Connect
    for v, part in zip(vehicles, parts):
        connect(part.estimate, supervisor.GetInputPort(f"estimate_{v}"))
    loop = TeamLoop(diagram=None, vehicles=vehicles, plants=[p.plant for p in parts], starts=[p.p0 for p in parts],
                    supervisor=supervisor, run=run, projector=projector, log_states=[p.log_state for p in parts],
                    log_estimates=[p.log_estimate for p in parts], log_setpoints=[p.log_setpoint for p in parts],
                    record=config.record)
    if meshcat is not None or config.record:
        _add_team_drawing(loop, builder, env, parts, meshcat or start_meshcat(meshcat_host, 0), config.record)
    loop.diagram = builder.Build()
    loop.diagram.set_name("quadlab_team_loop")
    if config.fidelity == "fast":
        def initialise(root, seed=config.seed):
            from pydrake.common import RandomGenerator

            loop.diagram.SetRandomContext(root, RandomGenerator(int(seed) % 2 ** 32))
            for part in parts:
                part.initialise(root)

        loop.initialise = initialise
    elif any(part.initialise is not None for part in parts):  # the exact loop's C++ motion capture
        def initialise_holds(root):
            for part in parts:
                if part.initialise is not None:
                    part.initialise(root)

        loop.initialise = initialise_holds
    return loop


def _add_team_vehicle(builder, env, config: FlightConfig, v: str, i: int, region: str, gust):
    """One vehicle's plant, trajectory source, sensing and tracker, named ``..._v``."""
    from pydrake.examples import QuadrotorPlant
    from pydrake.systems.primitives import LogVectorOutput

    from quadlab.simulation.quadrotor import QuadrotorWithDisturbance, quadrotor_parameters

    rates, pr, seed = config.loop, config.profile, vehicle_seed(config.seed, i)

    drake_plant = QuadrotorPlant()
    params = quadrotor_parameters(drake_plant)
    p0 = np.array([*env.region(region).center, 0.0])  # on the ground at the initial region
    plant = builder.AddNamedSystem(f"quadrotor_{v}", drake_plant if gust is None else QuadrotorWithDisturbance(params))
    if gust is not None:
        builder.Connect(gust.get_output_port(), plant.GetInputPort("external_force"))
    fast = config.fidelity == "fast"
    _, setpoint, on_plan = add_plan_source(builder, vertical_plan(p0[:2], 0.0, pr.altitude, 0.0, pr.climb_speed,
                                                                  pr.max_acceleration), name=f"trajectory_{v}", yaw=not fast)
    if fast:
        from quadlab.simulation.fast_loop import add_fast_tracking

        tracking = add_fast_tracking(builder, config, plant, drake_plant, params, p0, setpoint, suffix=f"_{v}")
        estimate, initialise = tracking.kf.get_output_port(), tracking.initialise
    else:
        _, kf, initialise = add_exact_tracking(builder, config, plant, drake_plant, params, p0, setpoint, seed,
                                               suffix=f"_{v}")
        estimate = kf.GetOutputPort("estimate")
    state = plant.get_output_port(0)
    period = 1.0 / rates.log_rate
    logs = {name: LogVectorOutput(port, builder, period) for name, port in
            (("log_state", state), ("log_setpoint", setpoint))}
    if fast:
        logs["log_estimate"] = LogVectorOutput(estimate, builder, period)
    else:  # the filter's state logged, no Python call per sample
        from quadlab.simulation.sensing import EstimateLog

        logs["log_estimate"] = EstimateLog(builder, kf, kf.thrust_inputs, period)
    for name, logger in logs.items():
        logger.set_name(f"{name}_{v}")
    return SimpleNamespace(plant=plant, params=params, p0=p0, on_plan=on_plan, estimate=estimate, initialise=initialise,
                           **logs)


def _add_team_drawing(loop: TeamLoop, builder, env, parts, meshcat, record: bool) -> None:
    """Meshcat: the map, each vehicle's body, plans and trail in its colour, the region colours."""
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, SceneGraph

    from quadlab.simulation.quadrotor import QuadrotorGeometrySource
    from quadlab.simulation.visualization import PREFIX, FlightPainter, RegionColorPainter, _rgba, draw_environment
    from quadlab.viz.palette import vehicle_colors

    draw_environment(meshcat, env)
    scene_graph = builder.AddSystem(SceneGraph())
    colours = vehicle_colors(loop.vehicles)
    for v, part in zip(loop.vehicles, parts):
        rgba = _rgba(colours[v])
        geometry = builder.AddNamedSystem(f"quadrotor_geometry_{v}", QuadrotorGeometrySource(
            scene_graph, part.params, name=f"quadrotor_{v}", body_rgba=(rgba.r(), rgba.g(), rgba.b(), 1.0)))
        builder.Connect(part.plant.get_output_port(0), geometry.get_input_port())
        builder.Connect(geometry.get_output_port(), scene_graph.get_source_pose_port(geometry.source_id))
        painter = builder.AddNamedSystem(f"flight_painter_{v}", FlightPainter(
            meshcat, recording=record, prefix=f"{PREFIX}/vehicles/{v}", plan_rgba=_rgba(colours[v], 0.45),
            trail_rgba=rgba))
        builder.Connect(loop.supervisor.GetOutputPort(f"plan_{v}"), painter.GetInputPort("plan"))
        builder.Connect(part.plant.get_output_port(0), painter.GetInputPort("state"))
        loop.painters.append(painter)
    vis_params = MeshcatVisualizerParams()
    vis_params.prefix = "vehicle"
    loop.visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, vis_params)
    painter = builder.AddNamedSystem("region_colors", RegionColorPainter(meshcat, env, recording=record))
    builder.Connect(loop.projector.GetOutputPort("properties"), painter.GetInputPort("properties"))
    builder.Connect(loop.supervisor.GetOutputPort("sensing"), painter.GetInputPort("sensing"))
    builder.Connect(loop.projector.GetOutputPort("acknowledged_visit"), painter.GetInputPort("acknowledged_visit"))
    loop.meshcat = meshcat
