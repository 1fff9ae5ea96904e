"""The fast closed loop (``fidelity: fast``, quadlab.simulation.fast_loop): its
C++ blocks against the exact loop's Python ones, its flight quality on Run 2,
and what it refuses to model."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pydrake")

from conftest import SURVEILLANCE  # noqa: E402

from quadlab import ControlAutomaton, load_environment, synthesize  # noqa: E402
from quadlab.simulation import (FlightConfig, FlightConfigError, LoopConfig, MocapConfig, ImuConfig,  # noqa: E402
                                ProjectorConfig, simulate)

pytestmark = pytest.mark.drake

RUN2 = ("base", "rwd2", "dmg1", "rwd3", "base")
ROUTE2 = ["r5", "r1", "r2", "r3", "r5"]


@pytest.fixture(scope="module")
def case():
    s = synthesize(load_environment(SURVEILLANCE))
    return s.environment, s.graph, s.policy


def _fly(case, **kw):
    env, E, policy = case
    c = FlightConfig(projector=ProjectorConfig("observe", RUN2), fidelity="fast", **kw)
    return simulate(env, E, ControlAutomaton(policy), c)


@pytest.mark.parametrize("controller", ["pid", "lqr"])
def test_fast_loop_flies_run2_as_planned(case, controller):
    env, E, _ = case
    r = _fly(case, controller=controller)
    assert r.regions == ROUTE2 and r.accepted and r.failures == []
    assert r.entered_other_regions == [] and r.min_obstacle_clearance >= env.robot.radius
    assert abs(r.flown_distance / r.planned_distance - 1) < 0.02
    assert r.max_tracking_error < 0.02
    # the filter reads 100 Hz motion capture whose noise has the configured spread
    assert np.allclose(np.diff(r.measurement_t), 0.01)
    true = np.array([np.interp(r.measurement_t, r.t, r.position[:, k]) for k in range(3)]).T
    noise = r.measurement - true
    still = r.measurement_t > r.measurement_t[-1] - 1.0  # landed: the interpolation is exact
    assert 0.0003 < noise[still].std() < 0.0008


def test_fast_loop_is_seeded(case):
    a, b, c = (_fly(case, seed=s, max_time=3.0) for s in (1, 1, 2))
    assert np.array_equal(a.measurement, b.measurement)
    assert not np.array_equal(a.measurement, c.measurement)


def test_plan_knots_reproduce_the_flight_plan():
    """The TrajectorySource both loops use is the FlightPlan itself (position,
    velocity, acceleration) at any time, before, inside and after the plan."""
    from quadlab.simulation.trajectory import FlightPlan, plan_trajectory

    plan = FlightPlan([(0, 0, 1), (1.0, 0.5, 1), (1.0, 0.52, 1), (-0.3, 2, 1)], 2.0, 0.5, 0.5)
    pp = plan_trajectory(plan)
    for t in np.linspace(0.0, plan.t_end + 2.0, 400):
        tt = min(max(t, pp.start_time()), pp.end_time())
        expected = plan.evaluate(t)
        got = np.r_[pp.value(tt).ravel(), pp.EvalDerivative(tt, 1).ravel(), pp.EvalDerivative(tt, 2).ravel()]
        if not pp.start_time() <= t <= pp.end_time():
            got[3:] = 0.0  # zero_derivatives_beyond_limits
        np.testing.assert_allclose(got, expected[:9], atol=1e-9)


def test_steady_state_gain_is_the_limit_of_the_exact_filter():
    """Drake's steady-state gain (fast) equals the exact filter's time-varying gain
    after many updates (the same model, a direct Riccati iteration)."""
    from quadlab.simulation.fast_loop import _kalman_affine
    from quadlab.simulation.quadrotor import quadrotor_parameters
    from quadlab.simulation._kernels import ca_model
    from pydrake.examples import QuadrotorPlant

    mocap = MocapConfig(noise_std=0.001)
    T = 0.01
    F, Q = ca_model(T, mocap.process_noise)
    r = mocap.noise_std ** 2
    P = np.diag([r, 1e-4, 1e-2])
    for _ in range(5000):
        P = F @ P @ F.T + Q
        K = P[:, 0] / (P[0, 0] + r)
        P = P - np.outer(K, P[0])
    kf, _ = _kalman_affine(__import__("pydrake.systems.primitives", fromlist=["AffineSystem"]).AffineSystem, mocap,
                           quadrotor_parameters(QuadrotorPlant()), np.zeros(3), T)
    # the filter's measurement column of axis x is the gain
    np.testing.assert_allclose(kf.B()[0:3, 0], K, rtol=1e-6)


def _near_hover_inputs(rng):
    state = np.zeros(12)
    state[:3] = [1.0, 2.0, 1.0]
    state[3:6] = rng.normal(0, 1e-3, 3)
    state[9:12] = rng.normal(0, 1e-3, 3)
    est = np.r_[state[:3] + rng.normal(0, 1e-3, 3), rng.normal(0, 1e-3, 3)]
    sp = np.r_[[1.0, 2.0, 1.0] + rng.normal(0, 1e-3, 3), rng.normal(0, 1e-3, 3), rng.normal(0, 1e-3, 3)]
    return state, est, sp


@pytest.mark.parametrize("controller", ["pid", "lqr"])
def test_fast_controllers_are_the_exact_ones_linearised(controller):
    """Near hover, the C++ AffineSystem controller gives the exact Python
    controller's rotor command to first order (the difference is second order)."""
    from pydrake.examples import QuadrotorPlant
    from pydrake.systems.primitives import AffineSystem

    from quadlab.simulation.config import LqrWeights, PidGains
    from quadlab.simulation.fast_loop import _lqr_affine, _pid_affine, _stateless
    from quadlab.simulation.quadrotor import quadrotor_parameters
    from quadlab.simulation.tracking import LqrController, PidController, lqr_gain

    plant = QuadrotorPlant()
    params = quadrotor_parameters(plant)
    if controller == "pid":
        exact = PidController(params, PidGains())
        fast = _pid_affine(AffineSystem, params, PidGains(), exact.period)
    else:
        exact = LqrController(plant, params, LqrWeights())
        fast = _stateless(AffineSystem, *_lqr_affine(lqr_gain(plant, params, LqrWeights()), params))
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(20):
        state, est, sp = _near_hover_inputs(rng)
        ce = exact.CreateDefaultContext()
        exact.GetInputPort("estimate").FixValue(ce, est)
        exact.GetInputPort("attitude").FixValue(ce, np.r_[state[3:6], state[9:12]])
        exact.GetInputPort("setpoint").FixValue(ce, np.r_[sp, 0.0])
        u_exact = exact.control(ce, ce.get_mutable_discrete_state())
        cf = fast.CreateDefaultContext()
        fast.get_input_port().FixValue(cf, np.r_[state, est, sp])
        u_fast = fast.get_output_port().Eval(cf)
        deviation = np.abs(u_exact - params.hover_input).max()
        assert deviation > 1e-4  # the inputs do move the command
        worst = max(worst, np.abs(u_fast - u_exact).max() / deviation)
    assert worst < 0.02


@pytest.mark.parametrize("changes, field", [
    (dict(mocap=MocapConfig(dropout=0.1)), "mocap.dropout: fidelity fast cannot model motion-capture dropouts"),
    (dict(mocap=MocapConfig(latency=0.01)), "mocap.latency: fidelity fast cannot model motion-capture latency"),
    (dict(mocap=MocapConfig(rate=200.0)), "mocap.rate: fidelity fast runs at its own rates"),
    (dict(imu=ImuConfig(angle_noise_std=0.01)), "imu: fidelity fast cannot model IMU noise"),
    (dict(loop=LoopConfig(control_rate=100.0)), "loop.control_rate: fidelity fast runs at its own rates"),
    (dict(loop=LoopConfig(integrator="runge_kutta2")), "loop.integrator: fidelity fast runs at its own rates"),
])
def test_fast_refuses_what_it_cannot_model(changes, field):
    with pytest.raises(FlightConfigError) as info:
        FlightConfig(fidelity="fast", **changes)
    assert str(info.value).startswith(field) and "\n" not in str(info.value)
    FlightConfig(**changes)  # the exact loop models it


def test_fidelity_round_trips_and_stays_out_of_default_dicts():
    c = FlightConfig(fidelity="fast", controller="lqr", seed=4)
    assert FlightConfig.from_dict(c.to_dict()) == c and c.to_dict()["fidelity"] == "fast"
    assert "fidelity" not in FlightConfig().to_dict() and "fidelity" not in FlightConfig().parameters()
    assert FlightConfig.from_parameters(**c.parameters()) == c
    with pytest.raises(FlightConfigError, match="fidelity must be one of exact, fast"):
        FlightConfig(fidelity="quick")


def test_campaign_fidelity_axis_and_refusals(tmp_path):
    from quadlab.campaign.spec import CampaignSpecError, parse_spec

    base = {"name": "f", "environments": [str(SURVEILLANCE)], "controllers": ["pid", "lqr"]}
    spec = parse_spec({**base, "fidelity": ["exact", "fast"]}, "f.yaml", ".")
    rows = spec.flights()
    assert spec.count() == len(rows) == 4
    assert [(r["controller"], r["fidelity"]) for r in rows] == [("pid", "exact"), ("pid", "fast"), ("lqr", "exact"),
                                                                ("lqr", "fast")]
    assert "fidelity" not in parse_spec(base, "f.yaml", ".").flights()[0]
    with pytest.raises(CampaignSpecError) as info:
        parse_spec({**base, "fidelity": ["exact", "fast"], "faults": {"dropout": [0.0, 0.1]}}, "f.yaml", ".")
    message = str(info.value)
    assert message.startswith("f.yaml: fidelity[1]: fast with faults.dropout[1] = 0.1") and "\n" not in message
    with pytest.raises(CampaignSpecError, match="f.yaml: fidelity: fast with faults.latency"):
        parse_spec({**base, "fidelity": "fast", "faults": {"latency": [0.01]}}, "f.yaml", ".")
    with pytest.raises(CampaignSpecError, match=r"fidelity\[0\]: unknown fidelity 'quick'"):
        parse_spec({**base, "fidelity": ["quick"]}, "f.yaml", ".")


def test_simulate_command_fidelity(cli):
    code, out, err = cli("simulate", SURVEILLANCE, "--fidelity", "fast", "--dropout", "0.1")
    assert code == 2 and err.startswith("quadlab: --dropout: fidelity fast cannot model motion-capture dropouts")
    assert len(err.strip().splitlines()) == 1
    code, out, err = cli("simulate", SURVEILLANCE, "--fidelity", "fast", "--observe", ",".join(RUN2), "--json")
    import json

    data = json.loads(out)
    assert code == 0, err
    assert data["regions"] == ROUTE2 and data["fidelity"] == "fast"
    assert not math.isnan(data["flown_distance"])


def test_fast_loop_survives_the_gust_with_the_disturbance_plant(case):
    """A gust is modelled in the fast loop too (the Python disturbance plant, the
    rest in C++): the exact loop's gust test, the same margins."""
    from quadlab.simulation import Gust

    env, E, _ = case
    r = _fly(case, gust=Gust(28.0, 1.0, (0.0, 0.3)))
    assert r.regions == ROUTE2 and r.failures == []
    assert r.min_obstacle_clearance >= env.robot.radius and r.max_tracking_error < 0.05


def test_dataset_keeps_optional_columns_only_where_used(tmp_path):
    """Rows of a campaign with a fidelity axis and camera figures keep them; a part
    file without them reads back as nulls; a campaign without them has none."""
    from quadlab.campaign.dataset import COLUMNS, DatasetWriter, error_row, read_rows

    base = {name: None for name, _ in COLUMNS}
    plain = DatasetWriter(tmp_path / "plain")
    plain.write([dict(base, flight=0, status="success")])
    assert list(read_rows(tmp_path / "plain").columns) == [name for name, _ in COLUMNS]
    mixed = DatasetWriter(tmp_path / "mixed")
    mixed.write([dict(base, flight=0, fidelity="fast", sensing="camera", camera_frames=5, misreads=1,
                      camera_startup_s=0.3)])
    mixed.write([error_row({"flight": 1, "controller": "pid", "fidelity": "exact"}, "boom")])
    mixed.write([dict(base, flight=2)])
    df = read_rows(tmp_path / "mixed")
    assert list(df["flight"]) == [0, 1, 2]
    assert list(df["fidelity"][:2]) == ["fast", "exact"] and df["fidelity"].isna()[2]
    assert int(df["camera_frames"][0]) == 5 and df["camera_frames"].isna()[1]
