"""Sensing: motion capture, a Kalman filter for position and velocity, and the IMU.

The paper's ground station gets the quadrotor's position from an Optitrack
system and estimates position and velocity with a linear Kalman filter; the
onboard board measures attitude (Sec. IV).  Here:

* :class:`MotionCapture` samples the true position at its rate, adds Gaussian
  noise, delays samples by a whole number of periods and loses some
  (dropouts).  It outputs the last delivered sample with its time stamp and a
  sequence number.
* :class:`PositionKalmanFilter` fuses those samples per axis (constant velocity
  or constant acceleration model, driven by the setpoint's acceleration as a
  known input, so that it estimates the motion relative to the plan as in the
  paper) and outputs the estimate predicted to the current time.
* :class:`Imu` outputs the true roll/pitch/yaw and their rates, optionally with
  white noise.

Random draws come from tables generated once from a seed and indexed by the
sample number, so runs are deterministic and the Drake context holds all of
the state.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from quadlab.simulation import _kernels
from quadlab.simulation.config import ImuConfig, MocapConfig

__all__ = ["EstimateLog", "Imu", "MotionCapture", "PositionKalmanFilter", "add_motion_capture", "thrust_input"]

#: layout of a motion capture sample: time taken, x, y, z, sequence number
SAMPLE_SIZE = 5
#: independent random streams of one flight seed: ``default_rng([seed, stream])``
#: (the projector uses :data:`PROJECTOR_STREAM` and the visit number)
MOCAP_STREAM, IMU_STREAM, PROJECTOR_STREAM = 1, 2, 3


def _table_length(max_time: float, rate: float) -> int:
    return int(math.ceil(max_time * rate)) + 2


class MotionCapture(LeafSystem):
    """Noisy, delayed, lossy position samples at a fixed rate.

    Parameters
    ----------
    config : MocapConfig
    initial_position : (3,) array
        Seeds the output (the sample "delivered" before the first tick).
    max_time : float
        Longest simulation the noise table covers (it wraps around after).
    seed : int
        The flight's seed (noise and dropouts).

    Input ports
    -----------
    state : 12-vector, the true plant state.

    Output ports
    ------------
    sample : 5-vector ``(t_taken, x, y, z, sequence)``; the sequence number
        increases by one with every delivered sample, so a consumer can tell a
        held (dropped) sample from a new one.
    """

    def __init__(self, config: MocapConfig, initial_position, max_time: float = 300.0, seed: int = 0):
        super().__init__()
        self.config = config
        self._period = 1.0 / config.rate
        self._delay = config.latency_samples
        n = _table_length(max_time, config.rate)
        rng = np.random.default_rng([int(seed), MOCAP_STREAM])
        noise = rng.normal(0.0, 1.0, size=(n, 3)) * config.noise_std
        self._lost = rng.random(n) < config.dropout
        self._noise = noise.tolist()  # plain floats: indexed one sample at a time
        self._valid = np.where(self._lost, 0.0, 1.0).tolist()
        self._n = n
        self._state_port = self.DeclareVectorInputPort("state", 12)
        p0 = np.asarray(initial_position, dtype=float)
        self._delivered = self.DeclareDiscreteState(np.array([0.0, *p0, 0.0]))
        # pending samples, oldest first: (t, x, y, z, valid)
        pending = np.tile([0.0, *p0, 0.0], self._delay) if self._delay else np.zeros(0)
        self._pending = self.DeclareDiscreteState(pending) if self._delay else None
        self.DeclareStateOutputPort("sample", self._delivered)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)

    def _update(self, context, discrete_state):
        t = context.get_time()
        k = int(round(t / self._period)) % self._n
        x, y, z = self._state_port.Eval(context)[:3].tolist()
        n = self._noise[k]
        new = (t, x + n[0], y + n[1], z + n[2], self._valid[k])
        if self._delay:
            buf = discrete_state.get_mutable_value(self._pending)
            out = buf[:SAMPLE_SIZE].tolist()
            buf[:-SAMPLE_SIZE] = buf[SAMPLE_SIZE:]
            buf[-SAMPLE_SIZE:] = new
        else:
            out = new
        if out[4] > 0.5:
            d = discrete_state.get_mutable_value(self._delivered)
            d[:] = (out[0], out[1], out[2], out[3], d[4] + 1.0)


def add_motion_capture(builder, config: MocapConfig, initial_position, state, max_time: float = 300.0,
                       seed: int = 0, name: str = "mocap"):
    """Motion capture of the plant ``state`` port in ``builder``: :class:`MotionCapture`'s samples.

    Without dropouts and latency the samples are made by Drake's C++ systems (no Python
    call per sample): a ``ZeroOrderHold`` at the motion-capture rate of
    ``(t, position + noise, rate t + 1)``, the noise from the same seeded table as
    :class:`MotionCapture`'s, held over each sample time.  The samples are
    :class:`MotionCapture`'s, value for value (its time stamps, noise and sequence
    numbers); with dropouts or latency it is that block.

    Returns ``(sample output port, initialise)``; ``initialise(root context)`` seeds
    the hold with the sample "delivered" before the first tick (None for the Python block).
    """
    if config.dropout > 0 or config.latency_samples > 0:
        block = builder.AddNamedSystem(name, MotionCapture(config, initial_position, max_time, seed=seed))
        builder.Connect(state, block.get_input_port())
        return block.get_output_port(), None
    from pydrake.systems.primitives import AffineSystem, Multiplexer, TrajectorySource, ZeroOrderHold
    from pydrake.trajectories import PiecewisePolynomial

    period = 1.0 / config.rate
    n = _table_length(max_time, config.rate)
    noise = np.random.default_rng([int(seed), MOCAP_STREAM]).normal(0.0, 1.0, size=(n, 3)) * config.noise_std
    # sample k (taken at k * period) reads noise[k]: each value held from half a period before to half after
    breaks = (np.arange(n + 1) - 0.5) * period
    table = PiecewisePolynomial.ZeroOrderHold(breaks, np.vstack([noise, noise[-1:]]).T)
    end = float(breaks[-1])
    clock = PiecewisePolynomial.FirstOrderHold([0.0, end], np.array([[0.0, end]]))
    add, connect = builder.AddNamedSystem, builder.Connect
    mux = add(f"{name}_inputs", Multiplexer([12, 3, 1]))
    connect(state, mux.get_input_port(0))
    connect(add(f"{name}_noise", TrajectorySource(table)).get_output_port(), mux.get_input_port(1))
    connect(add(f"{name}_clock", TrajectorySource(clock)).get_output_port(), mux.get_input_port(2))
    D = np.zeros((SAMPLE_SIZE, 16))
    D[0, 15] = 1.0  # time taken
    D[1:4, 0:3] = np.eye(3)  # position
    D[1:4, 12:15] = np.eye(3)  # + noise
    D[4, 15] = config.rate  # sequence number k + 1
    y0 = np.array([0.0, 0.0, 0.0, 0.0, 1.0])
    sample = add(f"{name}_sample", AffineSystem(np.zeros((0, 0)), np.zeros((0, 16)), np.zeros(0),
                                                np.zeros((SAMPLE_SIZE, 0)), D, y0))
    hold = add(name, ZeroOrderHold(period, SAMPLE_SIZE))
    connect(mux.get_output_port(), sample.get_input_port())
    connect(sample.get_output_port(), hold.get_input_port())
    seed_sample = np.array([0.0, *np.asarray(initial_position, dtype=float), 0.0])

    def initialise(root):
        hold.SetVectorState(hold.GetMyMutableContextFromRoot(root), seed_sample)

    return hold.get_output_port(), initialise


class PositionKalmanFilter(LeafSystem):
    """Linear Kalman filter for position and velocity from motion capture samples.

    Per axis the model is ``p' = v, v' = a_in + a_res`` where ``a_in`` is a
    known input (the thrust acceleration of the rotor command) and ``a_res`` the residual
    acceleration (tracking transients, gusts): white noise for the 'cv' model,
    a state driven by white jerk for the 'ca' model.  Without the input the
    filter would have to explain every planned acceleration as noise and
    either lag or pass the measurement noise on to the velocity.

    The three axes are independent and share the same model, noise and
    measurement times, so they share one covariance matrix ``P`` (n x n, n = 2
    for 'cv', 3 for 'ca') and the state is an n x 3 matrix (one column per
    axis).  The filter runs at the motion capture rate; when a sample with a
    new sequence number is present it predicts to the sample's time stamp and
    updates, otherwise it skips the update.  The output is the estimate
    predicted from its time stamp to the current time.

    An update reads the state (a numpy view of the ``DiscreteValues`` being updated)
    and the two inputs once and calls one numba kernel
    (:func:`~quadlab.simulation._kernels.filter_update`), which predicts, updates and
    writes ``X``, ``P``, the time stamp and the sequence number in place.

    Parameters
    ----------
    config : MocapConfig
    initial_position : (3,) array
    params : QuadrotorParameters, optional
        With them the block computes its known input itself from the rotor
        command and the attitude (QuadrotorPlant's thrust acceleration,
        :func:`~quadlab.simulation.quadrotor.thrust_acceleration`): input
        ``propeller_force_attitude`` instead of ``acceleration`` (one port, so
        one evaluation per use; :func:`thrust_input` feeds it).

    Input ports
    -----------
    sample : 5-vector from :class:`MotionCapture`.
    acceleration : 3-vector, the known acceleration input (held between updates);
        or, with ``params``, propeller_force_attitude: the rotor command (4) and
        the attitude (6, IMU) in one 10-vector.

    Output ports
    ------------
    estimate : 6-vector, position (3) and velocity (3) at the context time.
    filter_state : with ``params`` only, the discrete state ``(X, P, time stamp, sequence)``
        (a state output port: no Python call); a reader predicts the estimate from it
        with :meth:`predict_into` (the exact loop's controller and
        supervisor do, inside their own updates).
    """

    def __init__(self, config: MocapConfig, initial_position, params=None):
        super().__init__()
        self.config = config
        n = 2 if config.model == "cv" else 3
        self._n = self.model_size = n  # states per axis (the kernels' model)
        self._q = config.process_noise
        self._r = max(config.noise_std, 1e-5) ** 2
        X0 = np.zeros((n, 3))
        X0[0] = np.asarray(initial_position, dtype=float)
        P0 = np.diag([self._r, 1e-4, 1e-2][:n])
        # one state vector (fewer Drake calls per update): X (n x 3), P (n x n), time stamp, last sequence
        self._nP = 3 * n + n * n  # X and P: the time stamp and the sequence follow
        self._state = self.DeclareDiscreteState(np.r_[X0.ravel(), P0.ravel(), 0.0, 0.0])
        self._group = int(self._state)  # a plain int: pydrake's accessors take it faster than the index
        self._sample_port = self.DeclareVectorInputPort("sample", 5)
        self._k_thrust, self._g = (0.0, 0.0) if params is None else (params.kF / params.m, params.g)
        self._input_port = (self.DeclareVectorInputPort("acceleration", 3) if params is None else
                            self.DeclareVectorInputPort("propeller_force_attitude", 10))
        inputs = {self._input_port.ticket()}
        self._thrust = params is not None
        self.thrust_inputs = None  # the port feeding propeller_force_attitude (thrust_input sets it)
        self.state_size = self._nP + 2
        self.DeclareVectorOutputPort("estimate", BasicVector(6), self._calc_estimate,
                                     {self.time_ticket(), self.xd_ticket(), *inputs})
        if params is not None:  # the exact loop's filter: its controller predicts the estimate from the state
            self.DeclareStateOutputPort("filter_state", self._state)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / config.rate, 0.0, self._update)

    def _update(self, context, discrete_state):
        # a held sample (dropped or delayed) leaves the state as it is
        _kernels.filter_update(discrete_state.get_mutable_value(self._group), self._sample_port.Eval(context),
                               self._input_port.Eval(context), self._thrust, self._k_thrust, self._g, self._n,
                               self._q, self._r)

    def _calc_estimate(self, context, output):
        self.predict_into(context.get_discrete_state().get_value(self._group), context.get_time(),
                          self._input_port.Eval(context), output.get_mutable_value())

    def predict_into(self, state, t: float, inputs, out) -> None:
        """Write the estimate at ``t`` into ``out`` (6 floats) from the filter's state ``state``
        (the ``filter_state`` values) and its known input's inputs ``inputs`` (the values of
        the port feeding ``acceleration`` or ``propeller_force_attitude``): what ``estimate`` gives."""
        _kernels.filter_estimate(state, t, inputs, self._thrust, self._k_thrust, self._g, self._n, out)

    def predict_rows(self, states, times, inputs) -> np.ndarray:
        """:meth:`predict_into` for each row of ``states`` (m x state size), ``times`` (m) and
        ``inputs`` (m x input size): the estimates, m x 6."""
        out = np.empty((len(times), 6))
        _kernels.filter_estimates(np.ascontiguousarray(states, dtype=float), np.ascontiguousarray(times, dtype=float),
                                  np.ascontiguousarray(inputs, dtype=float), self._thrust, self._k_thrust, self._g,
                                  self._n, out)
        return out


def thrust_input(builder, kalman_filter, propeller_force, attitude, name: str = "thrust_inputs"):
    """Feed a :class:`PositionKalmanFilter` made with ``params`` its known input: the rotor
    command and the attitude through a (C++) ``Multiplexer``, whose output port is returned (and
    kept as the filter's ``thrust_inputs``, which an :class:`EstimateLog` logs)."""
    from pydrake.systems.primitives import Multiplexer

    mux = builder.AddNamedSystem(name, Multiplexer([4, 6]))
    builder.Connect(propeller_force, mux.get_input_port(0))
    builder.Connect(attitude, mux.get_input_port(1))
    builder.Connect(mux.get_output_port(), kalman_filter.GetInputPort("propeller_force_attitude"))
    kalman_filter.thrust_inputs = mux.get_output_port()
    return mux.get_output_port()


class EstimateLog:
    """The log of a :class:`PositionKalmanFilter`'s estimate (one made with ``params``) without a
    Python call per sample: C++ sinks log the filter's ``filter_state`` and its known input's
    inputs ``thrust_inputs`` (the port :func:`thrust_input` returns) every ``period``, and
    :meth:`FindLog` predicts the estimates from them with the filter's own arithmetic
    (:meth:`PositionKalmanFilter.predict_rows`): the values the ``estimate`` port gives at the
    same times.  ``FindLog(context)`` answers as a ``VectorLogSink``'s (``sample_times()``, ``data()``).
    """

    def __init__(self, builder, kalman_filter, thrust_inputs, period: float):
        from pydrake.systems.primitives import LogVectorOutput

        self._kf = kalman_filter
        self.state_log = LogVectorOutput(kalman_filter.GetOutputPort("filter_state"), builder, period)
        self.input_log = LogVectorOutput(thrust_inputs, builder, period)

    def set_name(self, name: str) -> None:
        """Name the sinks in the diagram: ``name`` (the filter's state) and ``name_inputs``."""
        self.state_log.set_name(name)
        self.input_log.set_name(f"{name}_inputs")

    def FindLog(self, context) -> _PredictedLog:  # noqa: N802 - VectorLogSink's name
        states, inputs = self.state_log.FindLog(context), self.input_log.FindLog(context)
        t = states.sample_times()
        return _PredictedLog(t, self._kf.predict_rows(states.data().T, t, inputs.data().T).T)


class _PredictedLog:
    """An :class:`EstimateLog`'s samples, answering as a ``VectorLog``."""

    def __init__(self, times, data):
        self._t, self._data = times, data

    def sample_times(self):
        return self._t

    def data(self):
        return self._data


class Imu(LeafSystem):
    """The onboard attitude sensing: true roll/pitch/yaw and rates plus noise.

    Parameters
    ----------
    config : ImuConfig
    max_time : float
        Longest simulation the noise table covers (it wraps around after).

    Input ports
    -----------
    state : 12-vector, the true plant state.

    Output ports
    ------------
    attitude : 6-vector, roll, pitch, yaw (rad) and their rates (rad/s).

    Without noise the output is the true attitude (no events are declared).
    With noise a fresh draw is held for each period ``1 / config.rate``.
    """

    def __init__(self, config: ImuConfig, max_time: float = 300.0, seed: int = 0):
        super().__init__()
        self.config = config
        self._state_port = self.DeclareVectorInputPort("state", 12)
        self._noisy = config.noisy
        if self._noisy:
            self._period = 1.0 / config.rate
            n = _table_length(max_time, config.rate)
            rng = np.random.default_rng([int(seed), IMU_STREAM])
            scale = np.array([config.angle_noise_std] * 3 + [config.rate_noise_std] * 3)
            self._table = rng.normal(0.0, 1.0, size=(n, 6)) * scale
            self._n = n
            self._noise = self.DeclareDiscreteState(6)
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort("attitude", BasicVector(6), self._calc_attitude,
                                     {self.all_input_ports_ticket(), self.xd_ticket()})

    def _update(self, context, discrete_state):
        k = int(round(context.get_time() / self._period)) % self._n
        discrete_state.get_mutable_vector(self._noise).SetFromVector(self._table[k])

    def _calc_attitude(self, context, output):
        x = self._state_port.Eval(context)
        out = output.get_mutable_value()
        out[:3] = x[3:6]
        out[3:] = x[9:12]
        if self._noisy:
            out += context.get_discrete_state(self._noise).get_value()
