"""The exact loop's blocks against independent computations: the memoised Kalman
filter against a textbook filter, the C++ motion capture against the Python
block, the thrust acceleration against QuadrotorPlant's own dynamics, and the
camera classifier's colour counting against a per-pixel vote."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pydrake")

from quadlab.simulation import MocapConfig  # noqa: E402

pytestmark = pytest.mark.drake


def _textbook_step(X, P, dt, q, r, a, z, model):
    """One predict + update of the per-axis filter written out directly (n x 3 state, shared P)."""
    from quadlab.simulation._kernels import ca_model, cv_model

    F, Q = (ca_model if model == "ca" else cv_model)(dt, q)
    n = F.shape[0]
    G = np.array([0.5 * dt * dt, dt, 0.0][:n])
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    X = F @ X + np.outer(G, a)
    P = F @ P @ F.T + Q
    K = P @ H.T / (H @ P @ H.T + r)
    X = X + K @ (z[None, :] - H @ X)
    P = (np.eye(n) - K @ H) @ P
    return X, P


@pytest.mark.parametrize("model", ["ca", "cv"])
def test_memoised_filter_equals_a_textbook_kalman_filter(model):
    """Samples with gaps of one to three periods (dropouts): every update, and the
    estimate predicted between samples, agree with a direct implementation."""
    from quadlab.simulation.sensing import PositionKalmanFilter

    config = MocapConfig(model=model, noise_std=0.002)
    p0 = np.array([1.0, 2.0, 0.5])
    kf = PositionKalmanFilter(config, p0)
    context = kf.CreateDefaultContext()
    n = 3 if model == "ca" else 2
    r = max(config.noise_std, 1e-5) ** 2
    X = np.zeros((n, 3))
    X[0] = p0
    P = np.diag([r, 1e-4, 1e-2][:n])
    rng = np.random.default_rng(4)
    t_taken, seq, period = 0.0, 0.0, 1.0 / config.rate
    for _ in range(400):
        t_taken += period * int(rng.integers(1, 4))
        seq += 1
        z = p0 + 0.3 * np.sin(t_taken + np.arange(3)) + rng.normal(0.0, config.noise_std, 3)
        a = rng.normal(0.0, 0.5, 3)
        kf.GetInputPort("sample").FixValue(context, np.r_[t_taken, z, seq])
        kf.GetInputPort("acceleration").FixValue(context, a)
        dt = t_taken - context.get_discrete_state().get_value(0)[-2]
        X, P = _textbook_step(X, P, dt, config.process_noise, r, a, z, model)
        context.SetDiscreteState(0, kf.EvalUniquePeriodicDiscreteUpdate(context).get_value(0))
        v = context.get_discrete_state().get_value(0)
        np.testing.assert_allclose(v[:3 * n].reshape(n, 3), X, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(v[3 * n:3 * n + n * n].reshape(n, n), P, rtol=1e-9, atol=1e-15)
        assert (v[-2], v[-1]) == (t_taken, seq)
    # a held sample (same sequence number) is skipped
    again = kf.EvalUniquePeriodicDiscreteUpdate(context).get_value(0)
    np.testing.assert_array_equal(again, context.get_discrete_state().get_value(0))
    # the estimate: predicted from the last sample's time to the context's
    context.SetTime(t_taken + 0.004)
    est = kf.get_output_port().Eval(context)
    a_all = a + (X[2] if n == 3 else 0.0)
    np.testing.assert_allclose(est[:3], X[0] + 0.004 * X[1] + 0.5 * 0.004 ** 2 * a_all, rtol=1e-12)
    np.testing.assert_allclose(est[3:], X[1] + 0.004 * a_all, rtol=1e-12)


def test_thrust_acceleration_is_the_plants_and_feeds_the_filter_alike():
    """``thrust_acceleration`` equals QuadrotorPlant's own translational acceleration,
    and a filter made with ``params`` (rotor command and attitude in) updates exactly as
    one given that acceleration."""
    from pydrake.examples import QuadrotorPlant

    from quadlab.simulation.quadrotor import quadrotor_parameters, thrust_acceleration
    from quadlab.simulation.sensing import PositionKalmanFilter

    plant = QuadrotorPlant()
    params = quadrotor_parameters(plant)
    pc = plant.CreateDefaultContext()
    rng = np.random.default_rng(2)
    config = MocapConfig()
    with_params = PositionKalmanFilter(config, np.zeros(3), params)
    plain = PositionKalmanFilter(config, np.zeros(3))
    cw, cp = with_params.CreateDefaultContext(), plain.CreateDefaultContext()
    for _ in range(20):
        x = np.r_[rng.normal(size=3), rng.uniform(-0.5, 0.5, 3), np.zeros(6)]
        u = rng.uniform(0.0, 2.0 * params.hover_input, 4)
        pc.SetContinuousState(x)
        plant.get_input_port(0).FixValue(pc, u)
        expected = plant.EvalTimeDerivatives(pc).CopyToVector()[6:9]
        a = thrust_acceleration(u, x[3:6], params.kF / params.m, params.g)
        np.testing.assert_allclose(a, expected, rtol=1e-12, atol=1e-12)
        sample = np.r_[1.0 / 120, rng.normal(size=3), 1.0]
        with_params.GetInputPort("sample").FixValue(cw, sample)
        with_params.GetInputPort("propeller_force_attitude").FixValue(cw, np.r_[u, x[3:6], np.zeros(3)])
        plain.GetInputPort("sample").FixValue(cp, sample)
        plain.GetInputPort("acceleration").FixValue(cp, np.array(a))
        np.testing.assert_allclose(with_params.EvalUniquePeriodicDiscreteUpdate(cw).get_value(0),
                                   plain.EvalUniquePeriodicDiscreteUpdate(cp).get_value(0), rtol=1e-13, atol=1e-15)


def test_cxx_motion_capture_gives_the_python_blocks_samples():
    """Without faults the C++ motion capture delivers MotionCapture's samples: the
    same time stamps, noisy positions and sequence numbers, sample for sample."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from quadlab.simulation.sensing import MotionCapture, add_motion_capture

    config = MocapConfig(noise_std=0.003)
    times = np.linspace(0.0, 3.0, 31)
    state = np.zeros((12, len(times)))
    state[:3] = np.array([np.cos(times), np.sin(2 * times), 1.0 + 0.1 * times])
    p0 = state[:3, 0]
    b = DiagramBuilder()
    truth = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, state)))
    python = b.AddSystem(MotionCapture(config, p0, max_time=4.0, seed=11))
    b.Connect(truth.get_output_port(), python.get_input_port())
    cxx, initialise = add_motion_capture(b, config, p0, truth.get_output_port(), max_time=4.0, seed=11)
    logs = [LogVectorOutput(port, b, 1.0 / config.rate) for port in (python.get_output_port(), cxx)]
    d = b.Build()
    sim = Simulator(d)
    initialise(sim.get_mutable_context())
    sim.AdvanceTo(3.0)
    a, c = (log.FindLog(sim.get_context()).data() for log in logs)
    assert a.shape == c.shape and a.shape[1] > 300
    np.testing.assert_allclose(c[[0, 1, 2, 3]], a[[0, 1, 2, 3]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(c[4], a[4], rtol=1e-12)
    assert len(np.unique(a[4])) == a.shape[1]  # a new sample at every tick
    # with dropouts the builder gives the Python block
    b = DiagramBuilder()
    truth = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, state)))
    _, none = add_motion_capture(b, MocapConfig(dropout=0.1), p0, truth.get_output_port())
    assert none is None and isinstance(b.GetSubsystemByName("mocap"), MotionCapture)


def test_classifier_counts_each_colour_as_its_pixels_would():
    """An 8-bit frame (every value k / 255) is voted on by distinct colour: the same
    shares as a pixel-by-pixel vote, written out here."""
    from quadlab import load_environment
    from quadlab.simulation.camera import ColorClassifier, palette, srgb_to_lab

    from conftest import SURVEILLANCE

    env = load_environment(SURVEILLANCE)
    colors = palette(env)
    clf = ColorClassifier(colors)
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, size=(32, 32, 3)) // 64 * 64 / 255.0  # few distinct colours
    frame[:8] = np.round(colors["rwd1"] * 255) / 255.0
    lab = srgb_to_lab(np.array([colors[p] for p in clf.props]))
    counts = np.zeros(len(clf.props))
    for pixel in frame.reshape(-1, 3):
        counts[int(np.argmin(((srgb_to_lab(pixel) - lab) ** 2).sum(axis=1)))] += 1
    np.testing.assert_allclose(clf.votes(frame), counts / counts.sum(), rtol=0, atol=1e-15)
    noisy = np.clip(frame + rng.normal(0, 0.05, frame.shape), 0, 1)  # not 8-bit: voted pixel by pixel
    counts[:] = 0
    for pixel in noisy.reshape(-1, 3):
        counts[int(np.argmin(((srgb_to_lab(pixel) - lab) ** 2).sum(axis=1)))] += 1
    np.testing.assert_allclose(clf.votes(noisy), counts / counts.sum(), rtol=0, atol=1e-15)
    assert math.isclose(clf.votes(frame).sum(), 1.0)


@pytest.mark.parametrize("controller", ["pid", "lqr"])
def test_controller_reading_the_filter_state_commands_as_one_fed_the_estimate(controller):
    """A controller made with ``estimator`` (input ``filter_state``) predicts the filter's
    estimate itself, with its own held command as the filter's known input: its update
    equals, bit for bit, that of a controller fed the filter's ``estimate`` output
    (the filter's known input wired from the same command and attitude), and so does the
    exact loop's, reading the filter's state, attitude and setpoint stacked in one input (and,
    with a setpoint of yaw 0, one reading the 9-vector setpoint without the yaw)."""
    from pydrake.examples import QuadrotorPlant

    from quadlab.simulation.config import LqrWeights, PidGains
    from quadlab.simulation.quadrotor import quadrotor_parameters
    from quadlab.simulation.sensing import PositionKalmanFilter
    from quadlab.simulation.tracking import LqrController, PidController

    plant = QuadrotorPlant()
    params = quadrotor_parameters(plant)
    kf = PositionKalmanFilter(MocapConfig(), np.zeros(3), params)
    ck = kf.CreateDefaultContext()

    def make(estimator, stacked=False, setpoint_size=10):
        if controller == "pid":
            return PidController(params, PidGains(), estimator=estimator, stacked=stacked, setpoint_size=setpoint_size)
        return LqrController(plant, params, LqrWeights(), estimator=estimator, stacked=stacked,
                             setpoint_size=setpoint_size)

    reading, fed, stacked, no_yaw = make(kf), make(None), make(kf, stacked=True), make(kf, True, 9)
    cs, cn = stacked.CreateDefaultContext(), no_yaw.CreateDefaultContext()
    assert reading.GetInputPort("filter_state").size() == kf.GetOutputPort("filter_state").size()
    cr, cf = reading.CreateDefaultContext(), fed.CreateDefaultContext()
    rng = np.random.default_rng(8)
    for k in range(25):
        t = 0.005 * (k + 1)
        state = np.r_[rng.normal(size=9), np.diag([2e-7, 1e-4, 1e-2]).ravel(), t - 0.004 * rng.random(), k]
        u = rng.uniform(0.5, 1.5, 4) * params.hover_input
        att = np.r_[rng.uniform(-0.3, 0.3, 3), rng.normal(size=3)]
        sp = np.r_[rng.normal(size=9), rng.normal() if k % 2 else 0.0]  # every other one without yaw
        integral = rng.normal(scale=0.05, size=3)
        for c in (ck, cr, cf, cs, cn):
            c.SetTime(t)
        ck.SetDiscreteState(0, state)
        kf.GetInputPort("propeller_force_attitude").FixValue(ck, np.r_[u, att])
        for system, c in ((reading, cr), (fed, cf), (stacked, cs), (no_yaw, cn)):
            c.SetDiscreteState(0, u)
            if controller == "pid":
                c.SetDiscreteState(1, integral)
            if system is not stacked and system is not no_yaw:
                system.GetInputPort("attitude").FixValue(c, att)
                system.GetInputPort("setpoint").FixValue(c, sp)
        stacked.GetInputPort("inputs").FixValue(cs, np.r_[kf.GetOutputPort("filter_state").Eval(ck), att, sp])
        no_yaw.GetInputPort("inputs").FixValue(cn, np.r_[kf.GetOutputPort("filter_state").Eval(ck), att, sp[:9]])
        reading.GetInputPort("filter_state").FixValue(cr, kf.GetOutputPort("filter_state").Eval(ck))
        fed.GetInputPort("estimate").FixValue(cf, kf.GetOutputPort("estimate").Eval(ck))
        got, want = reading.EvalUniquePeriodicDiscreteUpdate(cr), fed.EvalUniquePeriodicDiscreteUpdate(cf)
        also, without = stacked.EvalUniquePeriodicDiscreteUpdate(cs), no_yaw.EvalUniquePeriodicDiscreteUpdate(cn)
        for group in range(want.num_groups()):
            np.testing.assert_array_equal(got.get_value(group), want.get_value(group))
            np.testing.assert_array_equal(also.get_value(group), want.get_value(group))
            if sp[9] == 0.0:
                np.testing.assert_array_equal(without.get_value(group), want.get_value(group))
        assert not np.array_equal(want.get_value(0), u)  # the update did change the command


def test_estimate_log_gives_the_estimate_ports_values():
    """An EstimateLog (the filter's state and known-input inputs logged in C++, the
    estimates predicted afterwards) equals a sink logging the filter's Python ``estimate``
    port in the same simulation, sample for sample, with a rotor command and attitude
    that change between the filter's ticks."""
    from pydrake.examples import QuadrotorPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from quadlab.simulation.quadrotor import quadrotor_parameters
    from quadlab.simulation.sensing import EstimateLog, PositionKalmanFilter, add_motion_capture, thrust_input

    params = quadrotor_parameters(QuadrotorPlant())
    config = MocapConfig(noise_std=0.002)
    times = np.linspace(0.0, 2.0, 21)
    state = np.zeros((12, len(times)))
    state[:3] = np.array([np.cos(times), np.sin(2 * times), 1.0 + 0.1 * times])
    state[3:6] = 0.2 * np.array([np.sin(3 * times), np.cos(times), times])
    u = params.hover_input * (1.0 + 0.2 * np.array([np.sin(5 * times + k) for k in range(4)]))
    b = DiagramBuilder()
    truth = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, state)))
    command = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, u)))
    attitude = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, state[3:9])))
    mocap, initialise = add_motion_capture(b, config, state[:3, 0], truth.get_output_port(), max_time=3.0, seed=3)
    kf = b.AddSystem(PositionKalmanFilter(config, state[:3, 0], params))
    b.Connect(mocap, kf.GetInputPort("sample"))
    thrust_input(b, kf, command.get_output_port(), attitude.get_output_port())
    predicted = EstimateLog(b, kf, kf.thrust_inputs, 0.01)
    direct = LogVectorOutput(kf.GetOutputPort("estimate"), b, 0.01)
    sim = Simulator(b.Build())
    initialise(sim.get_mutable_context())
    sim.AdvanceTo(2.0)
    got, want = predicted.FindLog(sim.get_context()), direct.FindLog(sim.get_context())
    assert want.data().shape == (6, 201)
    np.testing.assert_array_equal(got.sample_times(), want.sample_times())
    np.testing.assert_array_equal(got.data(), want.data())
    assert np.ptp(want.data()[3]) > 0.1  # the estimate moved


def test_controller_refuses_a_filter_without_its_state_port():
    """Only a filter made with ``params`` (its known input from the rotor command) exposes
    ``filter_state``; a controller given another one refuses it when built."""
    from pydrake.examples import QuadrotorPlant

    from quadlab.simulation.config import PidGains
    from quadlab.simulation.quadrotor import quadrotor_parameters
    from quadlab.simulation.sensing import PositionKalmanFilter
    from quadlab.simulation.tracking import PidController

    params = quadrotor_parameters(QuadrotorPlant())
    with pytest.raises(ValueError, match="made with params"):
        PidController(params, PidGains(), estimator=PositionKalmanFilter(MocapConfig(), np.zeros(3)))
