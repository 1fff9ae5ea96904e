"""The exact loop's numba kernels (quadlab.simulation._kernels) against plain-numpy formulas of
the same equations, written here with rotation matrices and matrix products, on random inputs:
the controllers' ticks (with the parameter vectors the blocks pack), the filter's predict and
update, and its estimate."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pydrake")

from quadlab.simulation import MocapConfig  # noqa: E402

pytestmark = pytest.mark.drake

TOL = dict(rtol=1e-12, atol=1e-12)


def _rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def _thrust_acceleration(u, att, k: float, g: float) -> np.ndarray:
    return _rotation(*att[:3]) @ np.array([0.0, 0.0, k * np.sum(u)]) - np.array([0.0, 0.0, g])


def _thrust_attitude(acc, yaw: float, m: float, g: float, tan_tilt: float):
    f = m * (np.asarray(acc, dtype=float) + np.array([0.0, 0.0, g]))
    f[2] = max(f[2], 0.1 * m * g)
    horizontal = np.linalg.norm(f[:2])
    if horizontal > f[2] * tan_tilt:
        f[:2] *= f[2] * tan_tilt / horizontal
    fb = _rotation(0.0, 0.0, -yaw) @ f
    return f, np.arctan2(-fb[1], np.hypot(fb[0], fb[2])), np.arctan2(fb[0], fb[2])


def _predict(x, t: float, a, n: int) -> np.ndarray:
    X = x[:3 * n].reshape(n, 3)
    dt = t - x[-2]
    a = np.asarray(a) + (X[2] if n == 3 else 0.0)
    return np.r_[X[0] + dt * X[1] + 0.5 * dt * dt * a, X[1] + dt * a]


def _wrap(angle: float) -> float:
    return float(np.angle(np.exp(1j * angle)))


def _random_filter_state(rng, n: int, t: float) -> np.ndarray:
    A = rng.normal(scale=0.01, size=(n, n))
    P = A @ A.T + 1e-6 * np.eye(n)
    return np.r_[rng.normal(size=3 * n), P.ravel(), t - 0.008 * rng.random(), 7.0]


@pytest.fixture(scope="module")
def blocks():
    from pydrake.examples import QuadrotorPlant

    from quadlab.simulation.config import LqrWeights, PidGains
    from quadlab.simulation.quadrotor import quadrotor_parameters
    from quadlab.simulation.sensing import PositionKalmanFilter
    from quadlab.simulation.tracking import LqrController, PidController

    plant = QuadrotorPlant()
    params = quadrotor_parameters(plant)
    kf = PositionKalmanFilter(MocapConfig(), np.zeros(3), params)
    return (params, PidController(params, PidGains(), estimator=kf),
            LqrController(plant, params, LqrWeights(), estimator=kf), PidController(params, PidGains()))


def _random_inputs(rng, params, n: int):
    t = rng.uniform(1.0, 30.0)
    fs = _random_filter_state(rng, n, t) if n else rng.normal(size=6)
    att = np.r_[rng.uniform(-0.4, 0.4, 3), rng.normal(size=3)]
    sp = np.r_[rng.normal(size=6), rng.normal(scale=rng.choice([0.3, 20.0]), size=3), rng.uniform(-3, 3)]
    u = rng.uniform(0.2, 1.8, 4) * params.hover_input
    return t, fs, att, sp, u


def test_pid_kernel_equals_the_nested_loop_in_numpy(blocks):
    """The PID tick from the filter's state (and from an estimate): integral, unsaturated and
    saturated commands equal the formulas in numpy; the tilt limit and saturation both occur."""
    from quadlab.simulation import _kernels

    params, pid, _, fed = blocks
    g = pid.gains
    kp = np.array([g.kp_xy, g.kp_xy, g.kp_z])
    kd = np.array([g.kd_xy, g.kd_xy, g.kd_z])
    ki = np.array([g.ki_xy, g.ki_xy, g.ki_z])
    mix_inv, k = np.linalg.inv(params.mixer), params.kF / params.m
    tilted = saturated = 0
    rng = np.random.default_rng(18)
    for trial in range(300):
        block, n = (pid, 3) if trial % 2 else (fed, 0)
        t, inp, att, sp, u = _random_inputs(rng, params, n)
        integral = rng.normal(scale=0.2, size=3)
        e = _predict(inp, t, _thrust_acceleration(u, att, k, params.g), n) if n else inp
        i_new = np.clip(integral + (sp[:3] - e[:3]) * pid.period, -g.integral_limit, g.integral_limit)
        acc = sp[6:9] + kp * (sp[:3] - e[:3]) + kd * (sp[3:6] - e[3:6]) + ki * i_new
        f, roll_d, pitch_d = _thrust_attitude(acc, sp[9], params.m, params.g, np.tan(g.max_tilt))
        tilted += np.linalg.norm(f[:2]) < np.linalg.norm(params.m * acc[:2]) - 1e-9
        thrust = max(f @ _rotation(*att[:3])[:, 2], 0.0)
        torque = np.asarray(params.I) @ np.array([g.kp_att * (roll_d - att[0]) - g.kd_att * att[3],
                                                  g.kp_att * (pitch_d - att[1]) - g.kd_att * att[4],
                                                  g.kp_yaw * _wrap(sp[9] - att[2]) - g.kd_yaw * att[5]])
        cmd = mix_inv @ np.r_[thrust, torque]
        u_new, i_got, cmd_got = u.copy(), integral.copy(), np.zeros(4)
        _kernels.pid_update(np.r_[inp, att, sp], t, u_new, i_got, block._p, block._inertia, block._mix_inv, cmd_got)
        np.testing.assert_allclose(i_got, i_new, **TOL)
        np.testing.assert_allclose(cmd_got, cmd, **TOL)
        np.testing.assert_allclose(u_new, np.clip(cmd, 0.0, block._u_max), **TOL)
        saturated += bool(np.any(cmd < 0.0) or np.any(cmd > block._u_max))
    assert tilted > 10 and saturated > 10


def test_lqr_kernel_equals_the_gain_times_the_error_in_numpy(blocks):
    from quadlab.simulation import _kernels
    from quadlab.simulation.tracking import FEEDFORWARD_MAX_TILT

    params, _, lqr, _ = blocks
    k = params.kF / params.m
    rng = np.random.default_rng(19)
    for _ in range(200):
        t, fs, att, sp, u = _random_inputs(rng, params, 3)
        e = _predict(fs, t, _thrust_acceleration(u, att, k, params.g), 3)
        f, roll_d, pitch_d = _thrust_attitude(sp[6:9], sp[9], params.m, params.g, np.tan(FEEDFORWARD_MAX_TILT))
        err = np.r_[e[:3] - sp[:3], att[0] - roll_d, att[1] - pitch_d, _wrap(att[2] - sp[9]), e[3:] - sp[3:6],
                    att[3:6]]
        cmd = np.linalg.norm(f) / (4 * params.kF) - lqr.K @ err
        u_new, cmd_got = u.copy(), np.zeros(4)
        _kernels.lqr_update(np.r_[fs, att, sp], t, u_new, lqr._p, lqr._gain, cmd_got)
        np.testing.assert_allclose(cmd_got, cmd, **TOL)
        np.testing.assert_allclose(u_new, np.clip(cmd, 0.0, lqr._u_max), **TOL)


@pytest.mark.parametrize("model", ["ca", "cv"])
def test_filter_kernels_equal_the_textbook_kalman_filter_in_numpy(model):
    """Predict + update on random states, covariances, gaps, inputs and samples, written
    with ``H``, ``K = P H^T / (H P H^T + r)`` and ``(I - K H) P``; a held sample is skipped;
    the estimate is the prediction to the context time."""
    from quadlab.simulation import _kernels

    n = 3 if model == "ca" else 2
    q, r = 0.7, 2e-6
    k, g = 2.1, 9.81
    rng = np.random.default_rng(20)
    for _ in range(200):
        x = _random_filter_state(rng, n, rng.uniform(0.0, 10.0))
        dt = 1.0 / 120 * int(rng.integers(1, 4))
        z = np.r_[x[-2] + dt, rng.normal(size=3), x[-1] + 1.0]
        w = np.r_[rng.uniform(0.5, 1.5, 4), rng.uniform(-0.3, 0.3, 3), rng.normal(size=3)]
        a = _thrust_acceleration(w[:4], w[4:7], k, g)
        F = np.eye(n) + (np.eye(n, k=1) * dt) + (np.eye(n, k=2) * dt * dt / 2 if n == 3 else 0.0)
        Q = (q * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                           [dt**3 / 6, dt**2 / 2, dt]]) if n == 3 else
             q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]))
        G = np.array([0.5 * dt * dt, dt, 0.0][:n])
        H = np.eye(1, n)
        X = F @ x[:3 * n].reshape(n, 3) + np.outer(G, a)
        P = F @ x[3 * n:3 * n + n * n].reshape(n, n) @ F.T + Q
        K = P @ H.T / (H @ P @ H.T + r)
        X = X + K @ (z[None, 1:4] - H @ X)
        P = (np.eye(n) - K @ H) @ P
        got = x.copy()
        assert _kernels.filter_update(got, z, w, True, k, g, n, q, r)
        np.testing.assert_allclose(got[:3 * n], X.ravel(), **TOL)
        np.testing.assert_allclose(got[3 * n:3 * n + n * n], P.ravel(), rtol=1e-12, atol=1e-18)
        assert (got[-2], got[-1]) == (z[0], z[4])
        held = got.copy()
        assert not _kernels.filter_update(held, z, w, True, k, g, n, q, r)
        np.testing.assert_array_equal(held, got)
        t = z[0] + 0.004 * rng.random()
        out = np.zeros(6)
        _kernels.filter_estimate(got, t, w, True, k, g, n, out)
        np.testing.assert_allclose(out, _predict(got, t, a, n), **TOL)
        _kernels.filter_estimate(got, t, a, False, 0.0, 0.0, n, out)  # the acceleration given directly
        np.testing.assert_allclose(out, _predict(got, t, a, n), **TOL)
