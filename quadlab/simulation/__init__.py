"""The low level in Drake (paper Sec. IV-B): the quadrotor flying a control automaton.

This is the only part of quadlab that imports pydrake.  A flight's whole
configuration is one :class:`FlightConfig` (controller, :class:`Profile`,
:class:`MocapConfig`, :class:`ImuConfig`, :class:`Gust`, :class:`ProjectorConfig`,
:class:`LoopConfig`, recording, time limit and seed, the ``fidelity`` of the loop
(``exact`` or ``fast``, :mod:`~quadlab.simulation.fast_loop`) and its ``sensing``
(``projector`` or an onboard ``camera``, :mod:`~quadlab.simulation.camera`)); these records import
without Drake, everything else loads pydrake on first access.
:func:`build_closed_loop` gives the Drake diagram itself (``GetGraphvizString``).

Examples
--------
>>> from quadlab import load_environment, synthesize
>>> from quadlab.simulation import FlightConfig, ProjectorConfig, simulate
>>> s = synthesize(load_environment("data/surveillance.yaml"))
>>> run1 = FlightConfig(projector=ProjectorConfig("observe", ("base", "rwd1", "base")))
>>> result = simulate(s.environment, s.graph, s.control_automaton, run1)  # doctest: +SKIP
>>> result.regions, result.failures  # doctest: +SKIP
(['r5', 'r1', 'r5'], [])
"""

from __future__ import annotations

import importlib

from quadlab.simulation.config import FlightConfigError, Gust, ImuConfig, LqrWeights, MocapConfig, PidGains
from quadlab.simulation.flight_config import (CONTROLLERS, FAST_RATES, FIDELITIES, PROJECTOR_MODES, SENSING, FlightConfig,
                                              LoopConfig, Profile, ProjectorConfig)

_LAZY = {
    "simulate": "flight",
    "dry_run": "flight",
    "SimulationResult": "flight",
    "ObservationError": "flight",
    "build_closed_loop": "loop",
    "build_fast_loop": "fast_loop",
    "CameraReader": "camera",
    "ColorClassifier": "camera",
    "ClosedLoop": "loop",
    "start_meshcat": "loop",
    "FlightPlan": "trajectory",
    "TrajectoryGenerator": "trajectory",
    "QuadrotorWithDisturbance": "quadrotor",
    "QuadrotorGeometrySource": "quadrotor",
    "QuadrotorParameters": "quadrotor",
    "ThrustAcceleration": "quadrotor",
    "quadrotor_parameters": "quadrotor",
    "PidController": "tracking",
    "LqrController": "tracking",
    "MotionCapture": "sensing",
    "PositionKalmanFilter": "sensing",
    "Imu": "sensing",
    "Projector": "projector",
    "Supervisor": "supervisor",
    "MissionStatus": "supervisor",
    "simulate_team": "team_flight",
    "TeamSimulationResult": "team_flight",
    "team_dry_run": "team_flight",
    "build_team_loop": "team_loop",
    "TeamSupervisor": "team_supervisor",
    "RegionColorPainter": "visualization",
    "FlightPainter": "visualization",
    "draw_environment": "visualization",
}

__all__ = ["CONTROLLERS", "FAST_RATES", "FIDELITIES", "PROJECTOR_MODES", "SENSING", "FlightConfig", "FlightConfigError", "Gust", "ImuConfig", "LoopConfig",
           "LqrWeights", "MocapConfig", "PidGains", "Profile", "ProjectorConfig", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
