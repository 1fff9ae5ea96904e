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
inputs : with ``stacked`` (and ``estimator``), the one input instead of those three:
    filter_state, attitude and setpoint in one vector (a C++ ``Multiplexer`` gives it:
    one ``Eval`` per update instead of three, see :func:`add_stacked_inputs`); its setpoint
    may be the 9-vector without the yaw (``setpoint_size=9``: yaw 0).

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

from quadlab.simulation import _kernels
from quadlab.simulation.config import LqrWeights, PidGains, check_number
from quadlab.simulation.flight_config import CONTROLLERS
from quadlab.simulation.quadrotor import QuadrotorParameters

__all__ = ["CONTROLLERS", "LqrController", "PidController", "thrust_and_attitude"]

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
    fx, fy, fz, roll, pitch = _kernels.thrust_attitude(float(acc[0]), float(acc[1]), float(acc[2]), float(yaw),
                                                       params.m, params.g, math.tan(max_tilt))
    return np.array([fx, fy, fz]), roll, pitch


class _RotorController(LeafSystem):
    """Common ports, rate and hold of the two controllers.

    An update reads the inputs (one ``Eval`` each, or one of the stacked input) and the time,
    and hands them with numpy views of the ``DiscreteValues`` being updated (pre-set to the
    current state) to one numba kernel of :mod:`~quadlab.simulation._kernels`, which writes
    the new state in place."""

    def __init__(self, params: QuadrotorParameters, rate: float, max_thrust_to_weight: float, estimator=None,
                 stacked: bool = False, setpoint_size: int = 10):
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
        # the kernels' estimator model: 0 = the input is the estimate, else the filter's n
        self._model = 0 if estimator is None else estimator.model_size
        if stacked and estimator is None:
            raise ValueError("a controller with stacked inputs reads a filter's state: give its estimator")
        self._stacked = stacked
        if setpoint_size not in (9, 10) or (setpoint_size == 9 and not stacked):
            raise ValueError("the setpoint has 10 entries, or 9 (no yaw) in a controller's stacked input")
        self._setpoint_size = setpoint_size
        if stacked:
            self._inputs_port = self.DeclareVectorInputPort("inputs", estimator.state_size + 6 + setpoint_size)
        else:
            self._estimate_port = (self.DeclareVectorInputPort("estimate", 6) if estimator is None else
                                   self.DeclareVectorInputPort("filter_state", estimator.state_size))
            self._attitude_port = self.DeclareVectorInputPort("attitude", 6)
            self._setpoint_port = self.DeclareVectorInputPort("setpoint", 10)
        self._u = self.DeclareDiscreteState(np.full(4, self._u_hover))
        self._u_group = int(self._u)  # a plain int: pydrake's accessors take it faster than the index
        self._cmd = np.zeros(4)  # the kernels' unsaturated command
        self.DeclareStateOutputPort("propeller_force", self._u)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)

    def _update(self, context, discrete_state):
        self._tick(context, discrete_state, discrete_state.get_mutable_value(self._u_group))

    def control(self, context, discrete_state) -> np.ndarray:
        """The unsaturated rotor command (4,) at ``context`` (it also writes the controller's
        other discrete state, e.g. the PID's integral, into ``discrete_state``)."""
        for group in range(context.num_discrete_state_groups()):  # the update's own starting point
            if group != self._u_group:
                discrete_state.set_value(group, context.get_discrete_state(group).CopyToVector())
        self._tick(context, discrete_state, context.get_discrete_state(self._u).CopyToVector())
        return self._cmd.copy()

    def _inputs(self, context) -> np.ndarray:
        """The kernels' input vector: estimate or filter state, attitude, setpoint."""
        if self._stacked:
            return self._inputs_port.Eval(context)
        return np.concatenate((self._estimate_port.Eval(context), self._attitude_port.Eval(context),
                               self._setpoint_port.Eval(context)))

    def _tick(self, context, discrete_state, u: np.ndarray) -> None:  # pragma: no cover - abstract
        """Compute the command into ``self._cmd`` and its saturation into ``u`` (the held
        command on entry)."""
        raise NotImplementedError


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
    stacked : bool
        With ``estimator``: one input ``inputs`` (filter state, attitude, setpoint) instead of three.
    setpoint_size : int
        With ``stacked``: 10, or 9 for a setpoint without the yaw (yaw 0).
    """

    def __init__(self, params: QuadrotorParameters, gains: PidGains = PidGains(), rate: float = 200.0,
                 max_thrust_to_weight: float = 2.5, estimator=None, stacked: bool = False, setpoint_size: int = 10):
        super().__init__(params, rate, max_thrust_to_weight, estimator, stacked, setpoint_size)
        self.gains = gains
        self._integral = self.DeclareDiscreteState(3)
        self._integral_group = int(self._integral)
        p = np.zeros(_kernels.PID_SIZE)
        p[_kernels.PID_PERIOD], p[_kernels.PID_LIMIT] = self.period, gains.integral_limit
        p[_kernels.PID_KP:_kernels.PID_KP + 3] = gains.kp_xy, gains.kp_xy, gains.kp_z
        p[_kernels.PID_KD:_kernels.PID_KD + 3] = gains.kd_xy, gains.kd_xy, gains.kd_z
        p[_kernels.PID_KI:_kernels.PID_KI + 3] = gains.ki_xy, gains.ki_xy, gains.ki_z
        p[_kernels.PID_M], p[_kernels.PID_G], p[_kernels.PID_TAN_TILT] = params.m, params.g, math.tan(gains.max_tilt)
        p[_kernels.PID_ATTITUDE:_kernels.PID_ATTITUDE + 4] = gains.kp_att, gains.kd_att, gains.kp_yaw, gains.kd_yaw
        p[_kernels.PID_U_MAX], p[_kernels.PID_K_THRUST] = self._u_max, params.kF / params.m
        p[_kernels.PID_MODEL], p[_kernels.PID_SETPOINT] = self._model, self._setpoint_size
        self._p = p
        self._inertia = np.ascontiguousarray(params.I, dtype=float)
        self._mix_inv = np.ascontiguousarray(np.linalg.inv(params.mixer))

    def _tick(self, context, discrete_state, u):
        _kernels.pid_update(self._inputs(context), context.get_time(), u,
                            discrete_state.get_mutable_value(self._integral_group), self._p, self._inertia,
                            self._mix_inv, self._cmd)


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
    stacked : bool
    setpoint_size : int
        As :class:`PidController`'s.
    """

    def __init__(self, plant: QuadrotorPlant, params: QuadrotorParameters, weights: LqrWeights = LqrWeights(),
                 rate: float = 200.0, max_thrust_to_weight: float = 2.5, estimator=None, stacked: bool = False,
                 setpoint_size: int = 10):
        super().__init__(params, rate, max_thrust_to_weight, estimator, stacked, setpoint_size)
        self.weights = weights
        self.K = lqr_gain(plant, params, weights)
        p = np.zeros(_kernels.LQR_SIZE)
        p[_kernels.LQR_M], p[_kernels.LQR_G] = params.m, params.g
        p[_kernels.LQR_TAN_TILT], p[_kernels.LQR_FOUR_KF] = math.tan(FEEDFORWARD_MAX_TILT), 4 * params.kF
        p[_kernels.LQR_U_MAX], p[_kernels.LQR_K_THRUST], p[_kernels.LQR_MODEL] = (self._u_max, params.kF / params.m,
                                                                                self._model)
        p[_kernels.LQR_SETPOINT] = self._setpoint_size
        self._p = p
        self._gain = np.ascontiguousarray(self.K, dtype=float)

    def _tick(self, context, discrete_state, u):
        _kernels.lqr_update(self._inputs(context), context.get_time(), u, self._p, self._gain, self._cmd)


def add_stacked_inputs(builder, controller, filter_state, attitude, setpoint, name: str = "controller_inputs"):
    """Feed a controller made with ``stacked`` its input from the ports ``filter_state``,
    ``attitude`` and ``setpoint`` through a C++ ``Multiplexer`` (named ``name``)."""
    from pydrake.systems.primitives import Multiplexer

    mux = builder.AddNamedSystem(name, Multiplexer([filter_state.size(), 6, setpoint.size()]))
    for i, port in enumerate((filter_state, attitude, setpoint)):
        builder.Connect(port, mux.get_input_port(i))
    builder.Connect(mux.get_output_port(), controller.GetInputPort("inputs"))
    return mux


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
