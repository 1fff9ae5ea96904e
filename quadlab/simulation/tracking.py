"""Low-level controllers (paper Sec. IV-B-2), discrete at a fixed rate.

Both controllers have the same ports and hold their rotor command between
updates (a zero-order hold built into the block, seeded with the hover input):

Input ports
-----------
estimate : 6-vector, estimated position and velocity (Kalman filter); or, for a
    controller made with ``estimator`` (a :class:`~quadlab.simulation.sensing.PositionKalmanFilter`
    with ``params``), filter_state: that filter's state, from which the controller
    predicts the same estimate itself inside its update (one Python call, not two).
attitude : 6-vector, roll, pitch, yaw and their rates (IMU).
setpoint : 10-vector, desired position, velocity, acceleration and yaw.

Output ports
------------
propeller_force : 4-vector, the rotor inputs of QuadrotorPlant.

* :class:`PidController` is the paper's nested loop: a PID on position with
  feed-forward acceleration gives a desired acceleration, the quadrotor model
  turns it into desired roll, pitch and total thrust, and an attitude PD loop
  gives body torques that are mixed into the four rotor forces.
* :class:`LqrController` is an LQR about hover (Drake's
  ``LinearQuadraticRegulator`` on the linearised ``QuadrotorPlant``) that
  regulates the error to a reference state built from the setpoint, with the
  thrust and attitude of the feed-forward acceleration as the reference input
  and attitude.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.examples import QuadrotorPlant
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import Linearize

from quadlab.simulation.config import LqrWeights, PidGains, check_number
from quadlab.simulation.drake_values import set_state, state_values
from quadlab.simulation.flight_config import CONTROLLERS
from quadlab.simulation.quadrotor import QuadrotorParameters

__all__ = ["CONTROLLERS", "LqrController", "PidController", "thrust_and_attitude"]

#: The least upward thrust a command may ask for, as a fraction of the weight.
MIN_THRUST_FRACTION = 0.1
#: Tilt limit of the LQR's feed-forward attitude (rad).
FEEDFORWARD_MAX_TILT = 0.6


def thrust_and_attitude(acc, yaw: float, params: QuadrotorParameters, max_tilt: float):
    """Total thrust and roll/pitch that give world acceleration ``acc`` at ``yaw``.

    From ``m a = R e_z T - m g e_z`` with ``R = Rz(yaw) Ry(pitch) Rx(roll)``: the
    thrust vector is ``f = m (a + g e_z)``; in the yawed frame its direction
    gives ``pitch = atan2(f_x, f_z)`` and ``roll = atan2(-f_y, hypot(f_x, f_z))``.
    The vertical part is kept above a small positive floor and the tilt is
    limited to ``max_tilt``.

    Returns
    -------
    f : (3,) ndarray, desired thrust vector (N, world frame).
    roll, pitch : float (rad).
    """
    fx, fy, fz, roll, pitch = _thrust_attitude(float(acc[0]), float(acc[1]), float(acc[2]), float(yaw), params.m,
                                               params.g, math.tan(max_tilt))
    return np.array([fx, fy, fz]), roll, pitch


def _thrust_attitude(ax: float, ay: float, az: float, yaw: float, m: float, g: float, tan_tilt: float):
    """:func:`thrust_and_attitude` in plain floats: ``(fx, fy, fz, roll, pitch)``."""
    fx, fy = m * ax, m * ay
    fz = max(m * (az + g), MIN_THRUST_FRACTION * m * g)
    horizontal = math.hypot(fx, fy)
    limit = fz * tan_tilt
    if horizontal > limit:
        fx, fy = fx * limit / horizontal, fy * limit / horizontal
    cy, sy = math.cos(yaw), math.sin(yaw)
    fxb, fyb = cy * fx + sy * fy, -sy * fx + cy * fy
    return fx, fy, fz, math.atan2(-fyb, math.hypot(fxb, fz)), math.atan2(fxb, fz)


def _body_z(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Third column of ``R = Rz(yaw) Ry(pitch) Rx(roll)``: the thrust direction."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return (cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class _RotorController(LeafSystem):
    """Common ports, rate and hold of the two controllers."""

    def __init__(self, params: QuadrotorParameters, rate: float, max_thrust_to_weight: float, estimator=None):
        super().__init__()
        check_number("controller rate", rate, minimum=10.0, maximum=10000.0)
        check_number("max_thrust_to_weight", max_thrust_to_weight, minimum=1.1, maximum=10.0)
        self.params = params
        self.period = 1.0 / rate
        self._u_hover = params.hover_input
        self._u_max = max_thrust_to_weight * params.m * params.g / (4 * params.kF)
        if estimator is not None and not estimator.HasOutputPort("filter_state"):
            raise ValueError("the controller's estimator must be a PositionKalmanFilter made with params")
        self._estimator = estimator
        self._estimate_port = (self.DeclareVectorInputPort("estimate", 6) if estimator is None else
                               self.DeclareVectorInputPort("filter_state", estimator.state_size))
        self._attitude_port = self.DeclareVectorInputPort("attitude", 6)
        self._setpoint_port = self.DeclareVectorInputPort("setpoint", 10)
        self._u = self.DeclareDiscreteState(np.full(4, self._u_hover))
        self.DeclareStateOutputPort("propeller_force", self._u)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)

    def _update(self, context, discrete_state):
        u_max = self._u_max
        set_state(discrete_state, self._u, [min(max(x, 0.0), u_max) for x in self._control(context, discrete_state)])

    def control(self, context, discrete_state) -> np.ndarray:
        """The unsaturated rotor command (4,) at ``context`` (it also writes the controller's
        other discrete state, e.g. the PID's integral, into ``discrete_state``)."""
        return np.array(self._control(context, discrete_state))

    def _control(self, context, discrete_state) -> list:  # pragma: no cover - abstract
        raise NotImplementedError

    def _inputs(self, context) -> tuple[list, list, list]:
        """``(estimate, attitude, setpoint)`` as float lists; with an estimator the estimate is
        predicted from the filter's state with the held command as the filter's known input."""
        att = self._attitude_port.Eval(context).tolist()
        sp = self._setpoint_port.Eval(context).tolist()
        if self._estimator is None:
            return self._estimate_port.Eval(context).tolist(), att, sp
        f = self._estimator
        u = state_values(context, self._u)
        est = f.estimate_at(self._estimate_port.Eval(context).tolist(), context.get_time(),
                            f.known_acceleration(u, att))
        return est, att, sp


class PidController(_RotorController):
    """Nested position PID / attitude PD controller (the paper's low level).

    Parameters
    ----------
    params : QuadrotorParameters
    gains : PidGains
    rate : float
        Update rate (Hz), 200 by default.
    max_thrust_to_weight : float
        Rotor saturation: the largest total thrust as a multiple of the weight.
    estimator : PositionKalmanFilter, optional
        Read that filter's state (input ``filter_state``) instead of an estimate.
    """

    def __init__(self, params: QuadrotorParameters, gains: PidGains = PidGains(), rate: float = 200.0,
                 max_thrust_to_weight: float = 2.5, estimator=None):
        super().__init__(params, rate, max_thrust_to_weight, estimator)
        self.gains = gains
        self._integral = self.DeclareDiscreteState(3)
        self._kp = np.array([gains.kp_xy, gains.kp_xy, gains.kp_z])
        self._kd = np.array([gains.kd_xy, gains.kd_xy, gains.kd_z])
        self._ki = np.array([gains.ki_xy, gains.ki_xy, gains.ki_z])
        self._gains3 = tuple(zip(self._kp.tolist(), self._kd.tolist(), self._ki.tolist()))
        self._mix_inv_rows = tuple(tuple(row) for row in np.linalg.inv(params.mixer).tolist())
        self._I_rows = tuple(tuple(row) for row in np.array(params.I, dtype=float).tolist())
        self._attitude_gains = (gains.kp_att, gains.kd_att, gains.kp_yaw, gains.kd_yaw)
        self._integral_limit, self._tan_tilt = gains.integral_limit, math.tan(gains.max_tilt)
        self._m, self._g = params.m, params.g

    def _control(self, context, discrete_state):
        # scalar arithmetic on purpose: numpy calls on 3-vectors cost more than the
        # arithmetic itself, and this runs at every controller tick
        est, att, sp = self._inputs(context)
        previous = state_values(context, self._integral)
        (kp_x, kd_x, ki_x), (kp_y, kd_y, ki_y), (kp_z, kd_z, ki_z) = self._gains3
        dt, lim = self.period, self._integral_limit
        ex, ey, ez = sp[0] - est[0], sp[1] - est[1], sp[2] - est[2]
        ix = min(max(previous[0] + ex * dt, -lim), lim)
        iy = min(max(previous[1] + ey * dt, -lim), lim)
        iz = min(max(previous[2] + ez * dt, -lim), lim)
        set_state(discrete_state, self._integral, (ix, iy, iz))
        # outer loop -> desired thrust vector and attitude through the model
        fx, fy, fz, roll_d, pitch_d = _thrust_attitude(
            sp[6] + kp_x * ex + kd_x * (sp[3] - est[3]) + ki_x * ix,
            sp[7] + kp_y * ey + kd_y * (sp[4] - est[4]) + ki_y * iy,
            sp[8] + kp_z * ez + kd_z * (sp[5] - est[5]) + ki_z * iz, sp[9], self._m, self._g, self._tan_tilt)
        roll, pitch, yaw = att[0], att[1], att[2]
        bx, by, bz = _body_z(roll, pitch, yaw)
        thrust = max(fx * bx + fy * by + fz * bz, 0.0)  # the part of f the rotors can give now
        # inner loop -> body torques
        kp_att, kd_att, kp_yaw, kd_yaw = self._attitude_gains
        a0 = kp_att * (roll_d - roll) - kd_att * att[3]
        a1 = kp_att * (pitch_d - pitch) - kd_att * att[4]
        a2 = kp_yaw * _wrap(sp[9] - yaw) - kd_yaw * att[5]
        (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = self._I_rows
        w1, w2, w3 = i00 * a0 + i01 * a1 + i02 * a2, i10 * a0 + i11 * a1 + i12 * a2, i20 * a0 + i21 * a1 + i22 * a2
        return [r0 * thrust + r1 * w1 + r2 * w2 + r3 * w3 for r0, r1, r2, r3 in self._mix_inv_rows]


class LqrController(_RotorController):
    """LQR about hover, tracking a reference state built from the setpoint.

    The gain ``K`` comes from Drake's ``LinearQuadraticRegulator`` on
    ``Linearize(QuadrotorPlant, hover)`` with diagonal weights
    (:class:`LqrWeights`).  The reference state is the setpoint's position and
    velocity with the roll and pitch that produce its acceleration (from
    :func:`thrust_and_attitude`); the reference input is that thrust shared by
    the rotors.  Then ``u = u_ref - K (x - x_ref)``.

    Parameters
    ----------
    plant : QuadrotorPlant
        The plant to linearise (its constants are used).
    params : QuadrotorParameters
    weights : LqrWeights
    rate : float
    max_thrust_to_weight : float
    estimator : PositionKalmanFilter, optional
        As :class:`PidController`'s.
    """

    def __init__(self, plant: QuadrotorPlant, params: QuadrotorParameters, weights: LqrWeights = LqrWeights(),
                 rate: float = 200.0, max_thrust_to_weight: float = 2.5, estimator=None):
        super().__init__(params, rate, max_thrust_to_weight, estimator)
        self.weights = weights
        self.K = lqr_gain(plant, params, weights)
        self._m, self._g, self._tan_tilt = params.m, params.g, math.tan(FEEDFORWARD_MAX_TILT)
        self._four_kf = 4 * params.kF

    def _control(self, context, discrete_state):
        est, att, sp = self._inputs(context)
        fx, fy, fz, roll_d, pitch_d = _thrust_attitude(sp[6], sp[7], sp[8], sp[9], self._m, self._g, self._tan_tilt)
        thrust = math.sqrt(fx * fx + fy * fy + fz * fz)
        err = (est[0] - sp[0], est[1] - sp[1], est[2] - sp[2], att[0] - roll_d, att[1] - pitch_d,
               _wrap(att[2] - sp[9]), est[3] - sp[3], est[4] - sp[4], est[5] - sp[5], att[3], att[4], att[5])
        u_ref = thrust / self._four_kf
        return [u_ref - x for x in (self.K @ np.array(err)).tolist()]


def lqr_gain(plant: QuadrotorPlant, params: QuadrotorParameters, weights: LqrWeights) -> np.ndarray:
    """LQR gain (4 x 12) of the plant linearised about hover at the origin."""
    context = plant.CreateDefaultContext()
    context.SetContinuousState(np.zeros(12))
    plant.get_input_port(0).FixValue(context, np.full(4, params.hover_input))
    linear = Linearize(plant, context)
    w = weights
    Q = np.diag([w.position] * 3 + [w.attitude] * 3 + [w.velocity] * 3 + [w.rate] * 3)
    R = w.input * np.eye(4)
    K, _ = LinearQuadraticRegulator(linear.A(), linear.B(), Q, R)
    return np.asarray(K)
