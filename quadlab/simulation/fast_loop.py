"""The fast closed loop (``fidelity: fast``): Drake's C++ systems wherever Drake has one.

Only the supervisor, the projector (and the camera's classifier) stay in
Python, at 10 Hz; everything that runs at the control and sensing rates is a
Drake C++ system::

    RandomSource --+
                   v
    state ---> mocap (AffineSystem: position + noise) ---> Kalman filter (discrete
                                                           AffineSystem, steady-state gain)
                                                             | estimate
    TrajectorySource (pos, vel, acc) ---> controller (AffineSystem) -> Saturation -> ZeroOrderHold -> plant
          ^ UpdateTrajectory                                                   (200 Hz)
    Supervisor (10 Hz) <--- Projector (10 Hz)

* the controller is the exact loop's controller linearised about hover: for
  LQR the same gain with the feed-forward thrust and attitude linearised; for
  PID the cascaded PID with the thrust/attitude mapping linearised (the
  integral is the AffineSystem's discrete state, not clamped);
* the filter is the exact loop's model (``ca`` or ``cv`` per axis, the
  linearised thrust acceleration as known input) with its steady-state gain
  (``DiscreteTimeSteadyStateKalmanFilter``) at 100 Hz;
* motion capture at 100 Hz, Gaussian noise from a ``RandomSource``; no dropout,
  no latency, no IMU noise (asking for them is an error when the
  :class:`~quadlab.simulation.FlightConfig` is made);
* fixed-step RK2 at 5 ms.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from quadlab.simulation.config import LqrWeights, PidGains
from quadlab.simulation.flight_config import FAST_RATES, FlightConfig

__all__ = ["FastTracking", "add_fast_tracking", "build_fast_loop"]


def build_fast_loop(env, E, C, config: FlightConfig, *, meshcat=None, meshcat_host: str = "localhost"):
    """The fast loop's diagram (see the module docstring) as a :class:`~quadlab.simulation.loop.ClosedLoop`."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from quadlab.simulation.loop import ClosedLoop, _add_drawing, _add_mission, _add_vehicle, name_loggers

    builder = DiagramBuilder()
    plant, drake_plant, params, p0 = _add_vehicle(builder, env, C, config)
    state = plant.get_output_port(0)
    mission = _add_mission(builder, env, E, C, config, plant, params, p0, FAST_RATES["supervisor_rate"], yaw=False)
    supervisor, setpoint = mission.supervisor, mission.setpoint

    tracking = add_fast_tracking(builder, config, plant, drake_plant, params, p0, setpoint)
    kf, mocap, period = tracking.kf, tracking.mocap, tracking.period
    builder.Connect(kf.get_output_port(), supervisor.GetInputPort("estimate"))

    log_period = 1.0 / config.loop.log_rate
    loop = ClosedLoop(
        diagram=None, plant=plant, env=env, supervisor=supervisor, run=mission.run, start=p0,
        log_state=LogVectorOutput(state, builder, log_period),
        log_estimate=LogVectorOutput(kf.get_output_port(), builder, log_period),
        log_setpoint=LogVectorOutput(setpoint, builder, log_period),
        log_mocap=LogVectorOutput(mocap.get_output_port(), builder, period),
        record=config.record, fidelity="fast", projector=mission.projector, camera=mission.camera,
        camera_sensor=mission.sensor,
    )
    name_loggers(loop)
    _add_drawing(loop, builder, mission, config, meshcat, meshcat_host)
    loop.diagram = builder.Build()
    loop.diagram.set_name("quadlab_fast_loop")

    def initialise(root, seed=config.seed):
        from pydrake.common import RandomGenerator

        loop.diagram.SetRandomContext(root, RandomGenerator(int(seed) % 2 ** 32))
        tracking.initialise(root)

    loop.initialise = initialise
    return loop


@dataclass
class FastTracking:
    """One vehicle's C++ tracking blocks in the fast loop: its Kalman filter, motion capture and
    their sampling period; ``initialise(root)`` seeds the rotor hold and the filter."""

    kf: Any
    mocap: Any
    period: float
    initialise: Any


def add_fast_tracking(builder, config: FlightConfig, plant, drake_plant, params, p0, setpoint,
                      suffix: str = "") -> FastTracking:
    """The fast loop's motion capture, controller, rotor hold and steady-state Kalman filter for
    ``plant`` following the 9-vector ``setpoint`` (block names end with ``suffix``: a team's vehicle)."""
    from pydrake.common import RandomDistribution
    from pydrake.systems.primitives import AffineSystem, Multiplexer, RandomSource, Saturation, ZeroOrderHold

    from quadlab.simulation.tracking import lqr_gain

    state = plant.get_output_port(0)
    add, connect = builder.AddNamedSystem, builder.Connect
    # motion capture: position + noise_std * N(0, 1), redrawn at the mocap rate
    period = 1.0 / FAST_RATES["mocap_rate"]
    noise = add(f"mocap_noise{suffix}", RandomSource(RandomDistribution.kGaussian, 3, period))
    mux_m = add(f"mocap_inputs{suffix}", Multiplexer([12, 3]))
    D = np.zeros((3, 15))
    D[:, :3] = np.eye(3)
    D[:, 12:] = config.mocap.noise_std * np.eye(3)
    mocap = add(f"mocap{suffix}", _stateless(AffineSystem, D, np.zeros(3)))
    connect(state, mux_m.get_input_port(0))
    connect(noise.get_output_port(), mux_m.get_input_port(1))
    connect(mux_m.get_output_port(), mocap.get_input_port())

    # controller -> saturation -> zero-order hold at the control rate
    u_max = 2.5 * params.m * params.g / (4 * params.kF)
    mux_c = add(f"controller_inputs{suffix}", Multiplexer([12, 6, 9]))
    if config.controller == "lqr":
        K = lqr_gain(drake_plant, params, config.gains or LqrWeights())
        ctrl = add(f"controller{suffix}", _stateless(AffineSystem, *_lqr_affine(K, params)))
    else:
        ctrl = add(f"controller{suffix}", _pid_affine(AffineSystem, params, config.gains or PidGains(),
                                                      1.0 / FAST_RATES["control_rate"]))
    sat = add(f"saturation{suffix}", Saturation(np.zeros(4), np.full(4, u_max)))
    zoh = add(f"rotor_hold{suffix}", ZeroOrderHold(1.0 / FAST_RATES["control_rate"], 4))
    connect(mux_c.get_output_port(), ctrl.get_input_port())
    connect(ctrl.get_output_port(), sat.get_input_port())
    connect(sat.get_output_port(), zoh.get_input_port())
    connect(zoh.get_output_port(), plant.get_input_port(0))

    # steady-state Kalman filter on (measurement, state's attitude, rotor command)
    mux_f = add(f"filter_inputs{suffix}", Multiplexer([3, 12, 4]))
    kf_system, X0 = _kalman_affine(AffineSystem, config.mocap, params, p0, period)
    kf = add(f"kalman_filter{suffix}", kf_system)
    connect(mocap.get_output_port(), mux_f.get_input_port(0))
    connect(state, mux_f.get_input_port(1))
    connect(zoh.get_output_port(), mux_f.get_input_port(2))
    connect(mux_f.get_output_port(), kf.get_input_port())

    connect(state, mux_c.get_input_port(0))
    connect(kf.get_output_port(), mux_c.get_input_port(1))
    connect(setpoint, mux_c.get_input_port(2))

    def initialise(root, hover=params.hover_input):
        zoh.SetVectorState(zoh.GetMyMutableContextFromRoot(root), np.full(4, hover))
        kf.GetMyMutableContextFromRoot(root).SetDiscreteState(X0)

    return FastTracking(kf, mocap, period, initialise)


def _stateless(AffineSystem, D, y0):
    n_in = D.shape[1]
    return AffineSystem(np.zeros((0, 0)), np.zeros((0, n_in)), np.zeros(0), np.zeros((D.shape[0], 0)), D, y0)


def _reference(params) -> np.ndarray:
    """The linearised reference state (12) from the setpoint (pos, vel, acc): small-angle
    roll and pitch of the feed-forward acceleration (yaw 0)."""
    g = params.g
    R = np.zeros((12, 9))
    R[0:3, 0:3] = np.eye(3)
    R[6:9, 3:6] = np.eye(3)
    R[3, 7] = -1.0 / g  # roll = -a_y / g
    R[4, 6] = 1.0 / g  # pitch = a_x / g
    return R


def _lqr_affine(K, params):
    """``u = u_hover + m a_z / (4 kF) - K (x - x_ref)`` on ``[state (12), estimate (6), setpoint (9)]``:
    position and velocity from the estimate, attitude and rates from the state (the IMU)."""
    S = np.zeros((12, 27))  # the measured state: estimate for p, v; the state for angles and rates
    S[0:3, 12:15] = np.eye(3)
    S[6:9, 15:18] = np.eye(3)
    S[3:6, 3:6] = np.eye(3)
    S[9:12, 9:12] = np.eye(3)
    Ref = np.zeros((12, 27))
    Ref[:, 18:27] = _reference(params)
    D = -K @ (S - Ref)
    D[:, 24 + 2] += params.m / (4 * params.kF)
    return D, np.full(4, params.hover_input)


def _pid_affine(AffineSystem, params, g: PidGains, dt: float):
    """The cascaded PID linearised about hover, its integral as discrete state (period ``dt``)."""
    grav, m = params.g, params.m
    kp = np.diag([g.kp_xy, g.kp_xy, g.kp_z])
    kd = np.diag([g.kd_xy, g.kd_xy, g.kd_z])
    ki = np.diag([g.ki_xy, g.ki_xy, g.ki_z])
    # position error e_p = sp_p - est_p, velocity error, on the 27-input
    Ep = np.zeros((3, 27))
    Ep[:, 18:21], Ep[:, 12:15] = np.eye(3), -np.eye(3)
    Ev = np.zeros((3, 27))
    Ev[:, 21:24], Ev[:, 15:18] = np.eye(3), -np.eye(3)
    Aff = np.zeros((3, 27))
    Aff[:, 24:27] = np.eye(3)
    # desired acceleration = a_ff + kp e_p + kd e_v + ki (I + dt e_p)
    acc_D = Aff + kp @ Ep + kd @ Ev + ki @ (dt * Ep)
    acc_C = ki
    # wrench [thrust, alpha (3)] = W_acc acc + W_x x
    W_acc = np.zeros((4, 3))
    W_acc[0, 2] = m
    W_acc[1, 1] = -g.kp_att / grav
    W_acc[2, 0] = g.kp_att / grav
    W_x = np.zeros((4, 27))
    W_x[1, 3], W_x[1, 9] = -g.kp_att, -g.kd_att
    W_x[2, 4], W_x[2, 10] = -g.kp_att, -g.kd_att
    W_x[3, 5], W_x[3, 11] = -g.kp_yaw, -g.kd_yaw
    w0 = np.array([m * grav, 0.0, 0.0, 0.0])
    T = np.eye(4)
    T[1:, 1:] = np.asarray(params.I, dtype=float)  # torques = I alpha
    M = np.linalg.inv(params.mixer) @ T
    C = M @ W_acc @ acc_C
    D = M @ (W_acc @ acc_D + W_x)
    y0 = M @ w0
    return AffineSystem(np.eye(3), dt * Ep, np.zeros(3), C, D, y0, dt)


def _kalman_affine(AffineSystem, mocap, params, p0, T: float):
    """The per-axis filter of the exact loop with its steady-state gain, as a discrete AffineSystem.

    Input ``[z (3), state (12), u (4)]``; known acceleration input linearised about
    hover: ``a = (g pitch, -g roll, kF sum(u) / m - g)``.  Output the estimate (6)."""
    from pydrake.systems.estimators import DiscreteTimeSteadyStateKalmanFilter

    from quadlab.simulation._kernels import ca_model, cv_model

    n = 2 if mocap.model == "cv" else 3
    F, Q = (cv_model if n == 2 else ca_model)(T, mocap.process_noise)
    G = np.array([0.5 * T * T, T, 0.0][:n])
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    r = max(mocap.noise_std, 1e-5) ** 2
    # Drake's gain is the predictor's (x[n+1|n] = F x[n|n-1] + L (z - H x)); the update's is F^-1 L
    L = np.linalg.solve(F, np.asarray(DiscreteTimeSteadyStateKalmanFilter(F, H, Q, np.array([[r]]))).reshape(n))
    IL = np.eye(n) - np.outer(L, H)
    # the acceleration input (3) from the 19-input
    Acc = np.zeros((3, 19))
    Acc[0, 3 + 4] = params.g
    Acc[1, 3 + 3] = -params.g
    Acc[2, 15:19] = params.kF / params.m
    acc0 = np.array([0.0, 0.0, -params.g])
    A = np.zeros((3 * n, 3 * n))
    B = np.zeros((3 * n, 19))
    f0 = np.zeros(3 * n)
    Cout = np.zeros((6, 3 * n))
    for k in range(3):
        s = slice(n * k, n * (k + 1))
        A[s, s] = IL @ F
        B[s] = np.outer(IL @ G, Acc[k])
        B[s, k] += L
        f0[s] = IL @ G * acc0[k]
        Cout[k, n * k] = 1.0
        Cout[3 + k, n * k + 1] = 1.0
    X0 = np.zeros(3 * n)
    X0[0::n] = p0
    return AffineSystem(A, B, f0, Cout, np.zeros((6, 19)), np.zeros(6), T), X0
