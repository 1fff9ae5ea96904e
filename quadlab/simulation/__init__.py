"""The low level in Drake (paper Sec. IV-B): the quadrotor flying a control automaton.

This is the only part of quadlab that imports pydrake.  The configuration
records (:class:`MocapConfig`, :class:`ImuConfig`, :class:`Gust`,
:class:`PidGains`, :class:`LqrWeights`) import without Drake; everything else
loads pydrake on first access.

Examples
--------
>>> from quadlab import load_environment, environment_graph
>>> from quadlab.simulation import simulate
>>> env = load_environment("data/surveillance.yaml")
>>> result = simulate(env, environment_graph(env), ca, observe=["base", "rwd1", "base"])  # doctest: +SKIP
>>> result.regions, result.failures  # doctest: +SKIP
(['r5', 'r1', 'r5'], [])
"""

from __future__ import annotations

import importlib

from .config import CONTROLLERS, Gust, ImuConfig, LqrWeights, MocapConfig, PidGains

_LAZY = {
    "simulate": "mission",
    "dry_run": "mission",
    "SimulationResult": "mission",
    "FlightPlan": "trajectory",
    "TrajectoryGenerator": "trajectory",
    "QuadrotorWithDisturbance": "quadrotor",
    "QuadrotorGeometrySource": "quadrotor",
    "QuadrotorParameters": "quadrotor",
    "ThrustAcceleration": "quadrotor",
    "quadrotor_parameters": "quadrotor",
    "PidController": "control",
    "LqrController": "control",
    "MotionCapture": "sensing",
    "PositionKalmanFilter": "sensing",
    "Imu": "sensing",
    "Projector": "projector",
    "Supervisor": "supervisor",
    "MissionStatus": "supervisor",
    "RegionColorPainter": "visualization",
    "FlightPainter": "visualization",
    "draw_environment": "visualization",
}

__all__ = ["CONTROLLERS", "Gust", "ImuConfig", "LqrWeights", "MocapConfig", "PidGains", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
