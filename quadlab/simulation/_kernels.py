"""The exact loop's per-tick arithmetic, compiled with numba (one implementation, no fallback).

The exact loop's Python blocks (:mod:`~quadlab.simulation.tracking`'s controllers at 200 Hz,
:mod:`~quadlab.simulation.sensing`'s Kalman filter at 120 Hz) read their ports and state
once, call one kernel here and let it write their state in place (a numpy view of the
``DiscreteValues`` the update handler is given).  The kernels take float64 arrays and scalars
only; their parameters are packed into arrays whose layout is given by the ``PID_*``,
``LQR_*`` index constants below.

Every kernel has an explicit signature, so it is compiled when this module is imported
(never inside ``Simulator.AdvanceTo``), and is cached on disk by numba (``cache=True``):
the first import on a machine compiles, later ones load the cache.  Where no cache
directory is writable, the kernels are compiled without caching (each process pays the
compile, nothing else changes).

The filter's model matrices (:func:`cv_model`, :func:`ca_model`), the thrust and attitude
of a desired acceleration (:func:`thrust_attitude`), the plant's thrust acceleration
(:func:`thrust_acceleration`) and the filter's estimates (:func:`filter_estimate`,
:func:`filter_estimates`) are kernels too, called from Python by the blocks' public helpers,
so that each formula exists once.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit, types

from quadlab._compiled import compiled

__all__ = ["COMPILE_SECONDS", "ca_model", "cv_model", "filter_estimate", "filter_estimates", "filter_update", "lqr_update",
           "pid_update", "thrust_acceleration", "thrust_attitude"]

#: The least upward thrust a command may ask for, as a fraction of the weight.
MIN_THRUST_FRACTION = 0.1

# layout of the PID parameter vector
PID_PERIOD, PID_LIMIT, PID_KP, PID_KD, PID_KI = 0, 1, 2, 5, 8  # kp, kd, ki: x, y, z
PID_M, PID_G, PID_TAN_TILT, PID_ATTITUDE, PID_U_MAX, PID_K_THRUST, PID_MODEL = 11, 12, 13, 14, 18, 19, 20
PID_SETPOINT, PID_SIZE = 21, 22  # PID_ATTITUDE: kp_att, kd_att, kp_yaw, kd_yaw; PID_SETPOINT: its size
# layout of the LQR parameter vector
LQR_M, LQR_G, LQR_TAN_TILT, LQR_FOUR_KF, LQR_U_MAX, LQR_K_THRUST, LQR_MODEL = 0, 1, 2, 3, 4, 5, 6
LQR_SETPOINT, LQR_SIZE = 7, 8  # LQR_SETPOINT: the setpoint's size

_started = time.perf_counter()

# the kernels' argument types: C-contiguous float64 arrays, read-only (``IN``, e.g. what
# ``Eval`` or a context's state gives) or written in place (``OUT``, a view of the state)
f8, i8, b1 = types.float64, types.int64, types.boolean
IN, OUT = types.Array(f8, 1, "C", readonly=True), types.Array(f8, 1, "C")
MATRIX, ROWS = types.Array(f8, 2, "C", readonly=True), types.Array(f8, 2, "C")


@compiled(types.Tuple((ROWS, ROWS))(f8, f8))
def cv_model(dt, q):
    """Constant-velocity model of one axis over ``dt``: ``(F, Q)`` (2 x 2) for white
    acceleration of intensity ``q``."""
    F = np.array([[1.0, dt], [0.0, 1.0]])
    Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    return F, Q


@compiled(types.Tuple((ROWS, ROWS))(f8, f8))
def ca_model(dt, q):
    """Constant-acceleration model of one axis over ``dt``: ``(F, Q)`` (3 x 3) for white
    jerk of intensity ``q``."""
    F = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    Q = q * np.array([
        [dt**5 / 20, dt**4 / 8, dt**3 / 6],
        [dt**4 / 8, dt**3 / 3, dt**2 / 2],
        [dt**3 / 6, dt**2 / 2, dt],
    ])
    return F, Q


@compiled(types.UniTuple(f8, 3)(f8, f8, f8, f8, f8, f8, f8, f8, f8))
def thrust_acceleration(u0, u1, u2, u3, roll, pitch, yaw, k, g):
    """``R(roll, pitch, yaw) [0, 0, k sum(u)] - g e_z``: QuadrotorPlant's translational
    acceleration under rotor command ``u`` (``k = kF / m``)."""
    a = k * (u0 + u1 + u2 + u3)
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return a * (cy * sp * cr + sy * sr), a * (sy * sp * cr - cy * sr), a * cp * cr - g


@compiled(types.UniTuple(f8, 5)(f8, f8, f8, f8, f8, f8, f8))
def thrust_attitude(ax, ay, az, yaw, m, g, tan_tilt):
    """Thrust vector and roll, pitch giving world acceleration ``a`` at ``yaw``:
    ``(fx, fy, fz, roll, pitch)`` (see :func:`~quadlab.simulation.tracking.thrust_and_attitude`)."""
    fx, fy = m * ax, m * ay
    fz = max(m * (az + g), MIN_THRUST_FRACTION * m * g)
    horizontal = math.hypot(fx, fy)
    limit = fz * tan_tilt
    if horizontal > limit:
        fx, fy = fx * limit / horizontal, fy * limit / horizontal
    cy, sy = math.cos(yaw), math.sin(yaw)
    fxb, fyb = cy * fx + sy * fy, -sy * fx + cy * fy
    return fx, fy, fz, math.atan2(-fyb, math.hypot(fxb, fz)), math.atan2(fxb, fz)


@njit(cache=False)
def _wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


@njit(cache=False)
def _predict(x, t, a0, a1, a2, n):
    dt = t - x[x.size - 2]
    if n == 3:
        a0, a1, a2 = a0 + x[6], a1 + x[7], a2 + x[8]
    h = 0.5 * dt * dt
    return (x[0] + dt * x[3] + h * a0, x[1] + dt * x[4] + h * a1, x[2] + dt * x[5] + h * a2,
            x[3] + dt * a0, x[4] + dt * a1, x[5] + dt * a2)


@njit(cache=False)
def _known_input(w, thrust, k, g):
    """The filter's known acceleration: from the rotor command and attitude ``w`` (10) when
    ``thrust``, else ``w`` is the acceleration (3)."""
    if thrust:
        return thrust_acceleration(w[0], w[1], w[2], w[3], w[4], w[5], w[6], k, g)
    return w[0], w[1], w[2]


@compiled(types.void(IN, f8, IN, b1, f8, f8, i8, OUT))
def filter_estimate(x, t, w, thrust, k, g, n, out):
    """Write the filter's estimate at ``t`` into ``out`` (6)."""
    a0, a1, a2 = _known_input(w, thrust, k, g)
    e = _predict(x, t, a0, a1, a2, n)
    for i in range(6):
        out[i] = e[i]


@compiled(types.void(MATRIX, IN, MATRIX, b1, f8, f8, i8, ROWS))
def filter_estimates(states, times, inputs, thrust, k, g, n, out):
    """:func:`filter_estimate` for each row: the estimate at ``times[j]`` from the state
    ``states[j]`` and the inputs ``inputs[j]`` into ``out[j]`` (a logged flight)."""
    for j in range(times.size):
        a0, a1, a2 = _known_input(inputs[j], thrust, k, g)
        e = _predict(states[j], times[j], a0, a1, a2, n)
        for i in range(6):
            out[j, i] = e[i]


@compiled(b1(OUT, IN, IN, b1, f8, f8, i8, f8, f8))
def filter_update(x, z, w, thrust, k, g, n, q, r):
    """One Kalman predict and update of the filter's state ``x`` in place, for the motion
    capture sample ``z`` (time taken, x, y, z, sequence); False (nothing written) when ``z``
    is not new.  Per axis ``X' = M [X; a; z]`` with ``M = [(I - K H) F, (I - K H) G, K]``,
    ``P' = F P F^T + Q - K (F P F^T + Q)[0]``, the three axes sharing ``P``."""
    size = x.size
    if z[4] <= x[size - 1]:
        return False
    dt = max(z[0] - x[size - 2], 0.0)
    a = _known_input(w, thrust, k, g)
    F, Q = ca_model(dt, q) if n == 3 else cv_model(dt, q)
    G = (0.5 * dt * dt, dt, 0.0)
    P = np.empty((n, n))  # F P F^T + Q
    FP = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            s = 0.0
            for m in range(n):
                s += F[i, m] * x[3 * n + m * n + j]
            FP[i, j] = s
    for i in range(n):
        for j in range(n):
            s = 0.0
            for m in range(n):
                s += FP[i, m] * F[j, m]
            P[i, j] = s + Q[i, j]
    K = np.empty(n)
    for i in range(n):
        K[i] = P[i, 0] / (P[0, 0] + r)
    X = x[:3 * n].copy()
    for i in range(n):  # rows of M: (I - K H) F, (I - K H) G, K
        mg = G[i] - K[i] * G[0]
        for ax in range(3):
            s = 0.0
            for j in range(n):
                s += (F[i, j] - K[i] * F[0, j]) * X[3 * j + ax]
            x[3 * i + ax] = s + mg * a[ax] + K[i] * z[1 + ax]
    for i in range(n):
        for j in range(n):
            x[3 * n + i * n + j] = P[i, j] - K[i] * P[0, j]
    x[size - 2], x[size - 1] = z[0], z[4]
    return True


@njit(cache=False)
def _estimate(inp, t, u, att, k, g, n):
    """The controller's estimate: ``inp`` itself (n = 0) or predicted from the filter state
    ``inp`` with the held command ``u`` as the filter's known input."""
    if n == 0:
        return inp[0], inp[1], inp[2], inp[3], inp[4], inp[5]
    a0, a1, a2 = thrust_acceleration(u[0], u[1], u[2], u[3], att[0], att[1], att[2], k, g)
    return _predict(inp, t, a0, a1, a2, n)


@njit(cache=False)
def split_inputs(x, setpoint_size):
    """A controller's inputs, stacked: the estimate (6) or the filter's state, the attitude (6)
    and the setpoint (``setpoint_size``: 10 with the yaw, 9 without: yaw 0), as three views
    and the setpoint's yaw."""
    n = x.size - 6 - setpoint_size
    sp = x[n + 6:]
    return x[:n], x[n:n + 6], sp, (sp[9] if setpoint_size == 10 else 0.0)


@njit(cache=False)
def _saturate(cmd, u, u_max):
    for i in range(4):
        u[i] = min(max(cmd[i], 0.0), u_max)


@compiled(types.void(IN, f8, OUT, OUT, IN, MATRIX, MATRIX, OUT))
def pid_update(x, t, u, integral, p, inertia, mix_inv, cmd):
    """The nested PID's tick: reads the held command ``u`` and ``integral``, writes the
    new ``integral``, the unsaturated command ``cmd`` and the saturated one into ``u``
    (``p``: the ``PID_*`` layout; ``x``: the inputs, see :func:`split_inputs`)."""
    inp, att, sp, yaw_sp = split_inputs(x, int(p[PID_SETPOINT]))
    e = _estimate(inp, t, u, att, p[PID_K_THRUST], p[PID_G], int(p[PID_MODEL]))
    dt, lim = p[PID_PERIOD], p[PID_LIMIT]
    acc = np.empty(3)
    for i in range(3):
        err = sp[i] - e[i]
        integral[i] = min(max(integral[i] + err * dt, -lim), lim)
        acc[i] = sp[6 + i] + p[PID_KP + i] * err + p[PID_KD + i] * (sp[3 + i] - e[3 + i]) + p[PID_KI + i] * integral[i]
    # outer loop -> desired thrust vector and attitude through the model
    fx, fy, fz, roll_d, pitch_d = thrust_attitude(acc[0], acc[1], acc[2], yaw_sp, p[PID_M], p[PID_G],
                                                  p[PID_TAN_TILT])
    roll, pitch, yaw = att[0], att[1], att[2]
    cr, sr, cp, sn = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    bx, by, bz = cy * sn * cr + sy * sr, sy * sn * cr - cy * sr, cp * cr  # the thrust direction
    thrust = max(fx * bx + fy * by + fz * bz, 0.0)  # the part of f the rotors can give now
    # inner loop -> body torques
    kp_att, kd_att, kp_yaw, kd_yaw = p[PID_ATTITUDE], p[PID_ATTITUDE + 1], p[PID_ATTITUDE + 2], p[PID_ATTITUDE + 3]
    a0 = kp_att * (roll_d - roll) - kd_att * att[3]
    a1 = kp_att * (pitch_d - pitch) - kd_att * att[4]
    a2 = kp_yaw * _wrap(yaw_sp - yaw) - kd_yaw * att[5]
    w = np.empty(3)
    for i in range(3):
        w[i] = inertia[i, 0] * a0 + inertia[i, 1] * a1 + inertia[i, 2] * a2
    for i in range(4):
        cmd[i] = mix_inv[i, 0] * thrust + mix_inv[i, 1] * w[0] + mix_inv[i, 2] * w[1] + mix_inv[i, 3] * w[2]
    _saturate(cmd, u, p[PID_U_MAX])


@compiled(types.void(IN, f8, OUT, IN, MATRIX, OUT))
def lqr_update(x, t, u, p, gain, cmd):
    """The LQR's tick: ``cmd = u_ref - K (x - x_ref)`` (unsaturated), saturated into ``u``
    (``p``: the ``LQR_*`` layout; ``x``: the inputs, see :func:`split_inputs`)."""
    inp, att, sp, yaw_sp = split_inputs(x, int(p[LQR_SETPOINT]))
    e = _estimate(inp, t, u, att, p[LQR_K_THRUST], p[LQR_G], int(p[LQR_MODEL]))
    fx, fy, fz, roll_d, pitch_d = thrust_attitude(sp[6], sp[7], sp[8], yaw_sp, p[LQR_M], p[LQR_G], p[LQR_TAN_TILT])
    u_ref = math.sqrt(fx * fx + fy * fy + fz * fz) / p[LQR_FOUR_KF]
    err = np.array([e[0] - sp[0], e[1] - sp[1], e[2] - sp[2], att[0] - roll_d, att[1] - pitch_d,
                    _wrap(att[2] - yaw_sp), e[3] - sp[3], e[4] - sp[4], e[5] - sp[5], att[3], att[4], att[5]])
    for i in range(4):
        s = 0.0
        for j in range(12):
            s += gain[i, j] * err[j]
        cmd[i] = u_ref - s
    _saturate(cmd, u, p[LQR_U_MAX])


#: Seconds this module took to import: compiling its kernels (a first import on the machine)
#: or loading them from numba's cache.
COMPILE_SECONDS = time.perf_counter() - _started
