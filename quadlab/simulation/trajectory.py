"""Trajectory generation: setpoints along straight segments (paper Sec. IV-B).

A :class:`FlightPlan` is a chain of straight moves flown one after the other,
each with a trapezoidal speed profile (accelerate at ``max_acceleration`` to
the cruise speed, cruise, decelerate to rest), so the quadrotor stops at every
vertex of a path and at every region centre.  After its last move a plan holds
the final point.  :class:`TrajectoryGenerator` is the Drake block that samples
the plan it is given into position/velocity/acceleration setpoints.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from quadlab.simulation.config import MAX_ACCELERATION, MAX_SPEED, check_profile

__all__ = [
    "MAX_ACCELERATION",
    "MAX_SPEED",
    "SETPOINT_SIZE",
    "FlightPlan",
    "TrajectoryGenerator",
    "add_plan_source",
    "check_profile",
    "hold_plan",
    "path_plan",
    "plan_trajectory",
    "vertical_plan",
]

#: setpoint vector layout: position (3), velocity (3), acceleration (3), yaw.
SETPOINT_SIZE = 10


class FlightPlan:
    """Straight moves with trapezoidal speed profiles, flown back to back.

    Parameters
    ----------
    waypoints : sequence of (x, y, z)
        The points the plan visits, stopping at rest at each one.
    t_start : float
        Time the first move starts (s).
    speed, acceleration : float
        Cruise speed (m/s) and acceleration bound (m/s^2) of every move.

    Notes
    -----
    A plan is immutable (copying it returns itself, which keeps Drake's state
    copies cheap).  ``evaluate`` is scalar Python on purpose: it runs at the
    controller rate and small numpy calls would dominate.
    """

    def __init__(self, waypoints: Sequence[Sequence[float]], t_start: float, speed: float, acceleration: float):
        speed, acceleration = check_profile(speed, acceleration)
        pts = [tuple(float(c) for c in p) for p in waypoints]
        if not pts or any(len(p) != 3 for p in pts):
            raise ValueError("a flight plan needs at least one (x, y, z) waypoint")
        self.waypoints = tuple(pts)
        self.t_start = float(t_start)
        self.speed = speed
        self.acceleration = acceleration
        self._starts: list[float] = []
        self._moves: list[tuple] = []
        t = self.t_start
        for p0, p1 in zip(pts[:-1], pts[1:]):
            d = (p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2])
            length = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            if length < 1e-9:
                continue
            u = (d[0] / length, d[1] / length, d[2] / length)
            v_peak = min(speed, math.sqrt(length * acceleration))
            t_acc = v_peak / acceleration
            t_flat = (length - v_peak * t_acc) / v_peak
            duration = 2 * t_acc + t_flat
            self._starts.append(t)
            self._moves.append((p0, u, length, v_peak, t_acc, t_flat, duration))
            t += duration
        self.t_end = t
        self.target = pts[-1]

    def __deepcopy__(self, memo):
        return self

    def __copy__(self):
        return self

    def __repr__(self):
        return f"FlightPlan({len(self.waypoints)} waypoints, t {self.t_start:.2f}..{self.t_end:.2f} s)"

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    def evaluate(self, t: float, out=None):
        """Setpoint at time ``t``: a length-10 array (position, velocity,
        acceleration, yaw = 0); written into ``out`` when given."""
        if out is None:
            out = np.zeros(SETPOINT_SIZE)
        k = bisect.bisect_right(self._starts, t) - 1
        if k < 0:
            p = self.waypoints[0]
            out[:] = (p[0], p[1], p[2], 0, 0, 0, 0, 0, 0, 0)
            return out
        p0, u, length, v_peak, t_acc, t_flat, duration = self._moves[k]
        tau = t - self._starts[k]
        a = self.acceleration
        if tau >= duration:
            s, sd, sdd = length, 0.0, 0.0
        elif tau < t_acc:
            s, sd, sdd = 0.5 * a * tau * tau, a * tau, a
        elif tau < t_acc + t_flat:
            s, sd, sdd = 0.5 * v_peak * t_acc + v_peak * (tau - t_acc), v_peak, 0.0
        else:
            rest = duration - tau
            s, sd, sdd = length - 0.5 * a * rest * rest, a * rest, -a
        out[:] = (p0[0] + s * u[0], p0[1] + s * u[1], p0[2] + s * u[2],
                  sd * u[0], sd * u[1], sd * u[2],
                  sdd * u[0], sdd * u[1], sdd * u[2], 0.0)
        return out


    def knots(self) -> tuple[list[float], np.ndarray, np.ndarray]:
        """Times where the acceleration changes, with the position and velocity
        there: ``(breaks, positions (3, k), velocities (3, k))``.  Between two
        knots the plan is a quadratic, so the cubic Hermite interpolation of
        these knots (``PiecewisePolynomial.CubicHermite``) is the plan itself."""
        times = [self.t_start]
        for start, (_, _, _, _, t_acc, t_flat, duration) in zip(self._starts, self._moves):
            for tau in (t_acc, t_acc + t_flat, duration):
                if start + tau > times[-1] + 1e-9:
                    times.append(start + tau)
        if len(times) == 1:
            times.append(self.t_start + 1.0)
        values = np.array([self.evaluate(t) for t in times]).T
        return times, values[0:3], values[3:6]


def path_plan(path_xy: Sequence[Sequence[float]], altitude: float, t_start: float, speed: float,
              acceleration: float) -> FlightPlan:
    """A plan along a horizontal polyline at a fixed altitude."""
    return FlightPlan([(x, y, altitude) for x, y in path_xy], t_start, speed, acceleration)


def vertical_plan(xy: Sequence[float], z_from: float, z_to: float, t_start: float, speed: float,
                  acceleration: float) -> FlightPlan:
    """A vertical climb or descent over ``xy`` (take-off, landing)."""
    x, y = xy
    return FlightPlan([(x, y, z_from), (x, y, z_to)], t_start, speed, acceleration)


def hold_plan(point: Sequence[float], t_start: float = 0.0) -> FlightPlan:
    """A plan that holds one point."""
    return FlightPlan([point], t_start, 1.0, 1.0)


def plan_trajectory(plan: FlightPlan):
    """The plan's position as a ``PiecewisePolynomial`` (cubic Hermite on its knots:
    exactly the plan, which is piecewise quadratic)."""
    from pydrake.trajectories import PiecewisePolynomial

    breaks, pos, vel = plan.knots()
    return PiecewisePolynomial.CubicHermite(breaks, pos, vel)


def add_plan_source(builder, plan: FlightPlan, name: str = "trajectory", yaw: bool = True):
    """Drake's C++ ``TrajectorySource`` of ``plan`` (position, velocity, acceleration)
    in ``builder``, for a :class:`~quadlab.simulation.supervisor.Supervisor`'s
    ``on_plan`` to update.  Returns ``(source, output port, on_plan)``; with
    ``yaw`` the port is the 10-vector setpoint of :class:`TrajectoryGenerator`
    (a zero yaw appended by a ``MatrixGain``), else the 9-vector."""
    from pydrake.systems.primitives import MatrixGain, TrajectorySource

    source = builder.AddNamedSystem(name, TrajectorySource(plan_trajectory(plan), 2, True))

    def on_plan(new: FlightPlan) -> None:
        source.UpdateTrajectory(plan_trajectory(new))

    if not yaw:
        return source, source.get_output_port(), on_plan
    gain = builder.AddNamedSystem(f"{name}_setpoint", MatrixGain(np.eye(SETPOINT_SIZE, 9)))
    builder.Connect(source.get_output_port(), gain.get_input_port())
    return source, gain.get_output_port(), on_plan


class TrajectoryGenerator(LeafSystem):
    """Samples the current flight plan into setpoints.

    Input ports
    -----------
    plan : abstract FlightPlan
        The plan to follow (from the supervisor).

    Output ports
    ------------
    setpoint : 10-vector
        Desired position (3), velocity (3), acceleration (3) and yaw at the
        context time.
    """

    def __init__(self, initial_plan: FlightPlan):
        super().__init__()
        self._plan_port = self.DeclareAbstractInputPort("plan", AbstractValue.Make(initial_plan))
        self.DeclareVectorOutputPort("setpoint", BasicVector(SETPOINT_SIZE), self._calc_setpoint,
                                     {self.time_ticket(), self._plan_port.ticket()})

    def _calc_setpoint(self, context, output):
        plan = self._plan_port.Eval(context)
        plan.evaluate(context.get_time(), output.get_mutable_value())
