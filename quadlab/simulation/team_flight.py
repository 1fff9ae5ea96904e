"""A team's flight in Drake: :func:`simulate_team` and :class:`TeamSimulationResult`.

:func:`quadlab.simulation.simulate` dispatches here when its control automaton
is a team's (:class:`~quadlab.controller.team_control.TeamControlAutomaton`, two
or more vehicles): the diagram of :mod:`quadlab.simulation.team_loop` is flown
and each vehicle's figures are computed from its logs as a single flight's are
(:func:`quadlab.simulation.flight._figures`); the team adds the least distance
between two vehicles and the makespan.  A persistent team's flight of N cycles
(:class:`~quadlab.controller.persistent_control.CycleLimit` on the team's machine)
is flown the same way: its run (a ``TeamCycleRun``) ends, accepted, once pi has
been shown N times after the start.

Examples
--------
>>> from quadlab import synthesize
>>> from quadlab.simulation import simulate
>>> s = synthesize("data/surveillance.yaml", team="q1@r5,q2@r3")
>>> r = simulate(s.environment, s.graph, s.control_automaton)  # doctest: +SKIP
>>> r.vehicles["q1"].regions, r.vehicles["q2"].regions, r.accepted  # doctest: +SKIP
(['r5', 'r1', 'r5'], ['r3', 'r4', 'r3'], True)
"""

from __future__ import annotations

import itertools
import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from quadlab.simulation.config import FlightConfigError, check_number
from quadlab.simulation.flight import SimulationResult, _figures, configure_simulator, stop_reason
from quadlab.simulation.flight_config import FAST_RATES, FlightConfig
from quadlab.simulation.supervisor import MissionStatus
from quadlab.simulation.team_loop import build_team_loop, check_team_config
from quadlab.simulation.team_supervisor import team_dry_run

__all__ = ["TeamSimulationResult", "is_team_automaton", "simulate_team", "team_dry_run"]


def is_team_automaton(C) -> bool:
    """A team control automaton of two or more vehicles, or a persistent team's flight of N
    cycles (:class:`~quadlab.controller.persistent_control.CycleLimit`); a team of one flies
    today's single loop."""
    from quadlab.controller.persistent_control import CycleLimit
    from quadlab.controller.team_control import TeamControlAutomaton

    team = C.team if isinstance(C, CycleLimit) else C
    return isinstance(team, TeamControlAutomaton) and len(team.vehicles) >= 2


@dataclass
class TeamSimulationResult:
    """Outcome and figures of a team's flight.

    Attributes
    ----------
    vehicles : dict of str to SimulationResult
        Per vehicle, in team order, its figures as a single flight's (regions it
        sensed, the initial first; observations; planned and flown distance,
        flown from its first leg to the acceptance; tracking error; clearances;
        its time series ``t``, ``position``, ``estimate``, ``setpoint``).
    accepted : bool
    min_vehicle_separation : float
        Least 3-D distance between two vehicles' true positions over the whole
        flight, from the logged states (m).
    makespan_s : float
        Simulated time from take-off to the acceptance (a flight of N cycles: to the N-th
        pi-round after the start) (s; nan if not accepted).
    rounds : list of dict
        Per round, ``{vehicle: (region, observation or None)}`` as the flight played them.
    sim_time, wall_time : float
        Simulated time (s) and the wall-clock time of the simulation itself (s).
    failures : list of str
    controller : str
    events : list of (time, kind, detail), the team supervisor's log.
    html : str or None, the meshcat recording (``record=True``).
    fidelity : str
        The loop flown (``exact`` or ``fast``); in the JSON only when ``fast``, as a single flight's.
    """

    vehicles: dict
    accepted: bool
    min_vehicle_separation: float
    makespan_s: float
    rounds: list
    sim_time: float
    wall_time: float
    failures: list
    controller: str
    events: list = field(default_factory=list, repr=False)
    html: str | None = field(default=None, repr=False)
    fidelity: str = "exact"

    #: The per-vehicle keys of the JSON.
    VEHICLE_KEYS = ("regions", "observations", "planned_distance", "flown_distance", "max_tracking_error")

    @property
    def success(self) -> bool:
        """Accepted with no failure."""
        return self.accepted and not self.failures

    @property
    def min_obstacle_clearance(self) -> float:
        return min(r.min_obstacle_clearance for r in self.vehicles.values())

    @property
    def min_boundary_clearance(self) -> float:
        return min(r.min_boundary_clearance for r in self.vehicles.values())

    def to_dict(self) -> dict:
        """The summary (no time series, no html), JSON-compatible (non-finite numbers become None)."""
        out = {
            "team": list(self.vehicles),
            "vehicles": {v: {k: _finite(getattr(r, k)) for k in self.VEHICLE_KEYS} for v, r in self.vehicles.items()},
            "accepted": self.accepted,
            "success": self.success,
            "min_vehicle_separation": _finite(self.min_vehicle_separation),
            "makespan_s": _finite(round(self.makespan_s, 9)),
            "min_obstacle_clearance": _finite(self.min_obstacle_clearance),
            "min_boundary_clearance": _finite(self.min_boundary_clearance),
            "sim_time": self.sim_time,
            "wall_time": self.wall_time,
            "failures": list(self.failures),
            "controller": self.controller,
        }
        if self.fidelity != "exact":
            out["fidelity"] = self.fidelity
        return out

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent)


def _finite(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return list(v) if isinstance(v, (list, tuple)) else v


def simulate_team(env, E, C, config: FlightConfig | None = None, *, meshcat=None, meshcat_host: str = "localhost",
                  wall_timeout: float | None = None) -> TeamSimulationResult:
    """Fly a team's control automaton in one Drake diagram (parameters as
    :func:`quadlab.simulation.simulate`'s).  Scripted observations
    (``ProjectorConfig('observe', ...)``) are in visit order: round after round,
    a round's arriving vehicles in team order (round 1: every vehicle); they are
    checked beforehand with :func:`team_dry_run`."""
    config = FlightConfig() if config is None else config
    if not isinstance(config, FlightConfig):
        raise FlightConfigError(f"config must be a FlightConfig, got {type(config).__name__}")
    check_team_config(config)
    if wall_timeout is not None:
        wall_timeout = check_number("wall_timeout", wall_timeout, minimum=0.0, strict=True)
    if config.projector.mode == "observe":
        team_dry_run(C, config.projector.observations)
    loop = build_team_loop(env, E, C, config, meshcat=meshcat, meshcat_host=meshcat_host)
    simulator, root, timed_out = _simulator(loop, config, wall_timeout)
    failures: list[str] = []
    if loop.record:
        loop.meshcat.DeleteRecording()
        loop.visualizer.StartRecording(False)
    simulator.Initialize()
    wall0 = time.perf_counter()
    try:
        rate = FAST_RATES["supervisor_rate"] if config.fidelity == "fast" else config.loop.supervisor_rate
        simulator.AdvanceTo(config.max_time + 2.0 / rate, False)  # the supervisor ends it earlier
    except RuntimeError as exc:  # integrator failure on a runaway state
        failures.append(f"simulation failed: {str(exc).splitlines()[0]}")
    wall_time = time.perf_counter() - wall0
    sim_time = root.get_time()
    html = _finish_drawing(loop, sim_time)
    status = loop.supervisor.status(loop.supervisor.GetMyContextFromRoot(root))
    failures += stop_reason(status, failures, timed_out, wall_timeout, sim_time)
    if not status.accepted and not any(f.startswith(("timeout", "aborted")) for f in failures):
        failures.append("mission not accepted")
    vehicles = {}
    for i, v in enumerate(loop.vehicles):
        vehicles[v] = _vehicle_result(env, E, loop, root, status, i, config, sim_time, wall_time)
        failures += [f"{v}: {f}" for f in vehicles[v].failures if f != "mission not accepted"]
    separation = _min_separation([r.position for r in vehicles.values()])
    limit = 2.0 * env.robot.radius
    if separation < limit:
        failures.append(f"vehicles closer than twice the radius: {separation:.3f} m < {limit:.2f} m")
    accepted_at = [t for t, kind, _ in status.events if kind == "accepted"]
    return TeamSimulationResult(vehicles=vehicles, accepted=bool(status.accepted), min_vehicle_separation=separation,
                                makespan_s=accepted_at[0] if accepted_at else math.nan, rounds=list(loop.run.rounds),
                                sim_time=sim_time, wall_time=wall_time, failures=failures, controller=config.controller,
                                events=list(status.events), html=html, fidelity=config.fidelity)


def _simulator(loop, config: FlightConfig, wall_timeout):
    """Drake's simulator of the team loop: every plant on the ground at its start, the
    configured integrator and rates, and the wall-clock monitor (:func:`configure_simulator`)."""
    from pydrake.systems.analysis import Simulator

    rates = config.loop
    simulator = Simulator(loop.diagram)
    root = simulator.get_mutable_context()
    if loop.initialise is not None:
        loop.initialise(root)
    for plant, p0 in zip(loop.plants, loop.starts):
        plant.GetMyMutableContextFromRoot(root).SetContinuousState(np.r_[p0, np.zeros(9)])
    integrator, step = ((FAST_RATES["integrator"], FAST_RATES["step"]) if config.fidelity == "fast" else
                        (rates.integrator, 1.0 / rates.control_rate))
    timed_out = configure_simulator(simulator, loop.diagram, rates, integrator, step, wall_timeout)
    return simulator, root, timed_out


def _finish_drawing(loop, sim_time: float) -> str | None:
    if loop.visualizer is None:
        return None
    for painter in loop.painters:
        painter.flush(sim_time)
    if not loop.record:
        return None
    loop.visualizer.StopRecording()
    loop.visualizer.PublishRecording()
    return loop.meshcat.StaticHtml()


def _vehicle_status(status, i: int, v: str) -> MissionStatus:
    """Vehicle ``v``'s part of the team's status, as a single supervisor's (for :func:`_figures`)."""
    mine = tuple((t, kind, d.split(":", 1)[1]) for t, kind, d in status.events if d.startswith(f"{v}:"))
    team = tuple(e for e in status.events if e[1] in ("accepted", "end", "failure"))
    return MissionStatus(phase=status.phase, target=status.targets[i], plan=status.plans[i],
                         regions=status.regions[i], observations=status.observations[i],
                         events=tuple(sorted(mine + team, key=lambda e: e[0])), accepted=status.accepted)


def _vehicle_result(env, E, loop, root, status, i: int, config: FlightConfig, sim_time: float,
                    wall_time: float) -> SimulationResult:
    def series(logger):
        log = logger.FindLog(root)
        return log.sample_times(), log.data().T

    t, X = series(loop.log_states[i])
    _, est = series(loop.log_estimates[i])
    _, sp = series(loop.log_setpoints[i])
    figures = _figures(env, E, _vehicle_status(status, i, loop.vehicles[i]), t, X, est, sp, [])
    return SimulationResult(**figures, sim_time=sim_time, wall_time=wall_time, controller=config.controller,
                            velocity_estimate=est[:, 3:6])


def _min_separation(positions) -> float:
    """Least distance between two vehicles at a common logged time (m)."""
    n = min(len(p) for p in positions)
    return min((float(np.min(np.linalg.norm(a[:n] - b[:n], axis=1))) for a, b in itertools.combinations(positions, 2)),
               default=math.inf)
