"""Tests of the Drake low level (quadlab.simulation): blocks and closed-loop missions.

The missions fly the control automaton synthesised for the paper's mission
(``quadlab.synthesize``), as ``quadlab mission`` does.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

pydrake = pytest.importorskip("pydrake")

from quadlab import ControlAutomaton, environment_graph, load_environment, synthesize  # noqa: E402
from quadlab.errors import InputError  # noqa: E402
from quadlab.simulation import (  # noqa: E402
    FlightConfig,
    FlightPlan,
    Gust,
    ImuConfig,
    LoopConfig,
    LqrWeights,
    MocapConfig,
    MotionCapture,
    PidGains,
    PositionKalmanFilter,
    Profile,
    ProjectorConfig,
    QuadrotorWithDisturbance,
    build_closed_loop,
    dry_run,
    quadrotor_parameters,
    simulate,
)

pytestmark = pytest.mark.drake

from conftest import DATA, ROOT, SURVEILLANCE  # noqa: E402
RUN1 = ["base", "rwd1", "base"]
RUN2 = ["base", "rwd2", "dmg1", "rwd3", "base"]
ROUTE1 = ["r5", "r1", "r5"]
ROUTE2 = ["r5", "r1", "r2", "r3", "r5"]
#: a gust across the narrowest passage (under obstacle o2, 0.25 m from it), towards it
GUST_TIME = 28.0


def control_automaton(env):
    """A fresh control automaton (Def. III.4) of the paper's mission on ``env``."""
    return ControlAutomaton(_policy(env))


_policies: dict = {}


def _policy(env):
    if env.name not in _policies:
        _policies[env.name] = synthesize(env).policy
    return _policies[env.name]


@pytest.fixture(scope="module")
def env():
    return load_environment(SURVEILLANCE)


@pytest.fixture(scope="module")
def E(env):
    return environment_graph(env)


_cache: dict = {}


def config(observe=None, mode=None, **kw) -> FlightConfig:
    """A FlightConfig: scripted ``observe`` (or another projector ``mode``) and fields of FlightConfig."""
    projector = ProjectorConfig("observe", tuple(observe)) if observe is not None else ProjectorConfig(mode or "adversary")
    return FlightConfig(projector=projector, **kw)


def run(env, E, observe, controller="pid", **kw):
    """simulate() with results cached across tests (keyed by the configuration)."""
    c = config(observe, controller=controller, **kw)
    if c not in _cache:
        _cache[c] = simulate(env, E, control_automaton(env), c)
    return _cache[c]


def assert_clean(result, env, E, route):
    assert result.regions == route
    assert result.accepted
    assert result.failures == []
    assert result.entered_other_regions == []
    assert result.min_obstacle_clearance >= env.robot.radius
    assert result.min_boundary_clearance >= env.robot.radius
    planned = sum(E.edges[a, b]["weight"] for a, b in zip(route[:-1], route[1:]))
    assert result.planned_distance == pytest.approx(planned)
    assert abs(result.flown_distance - planned) <= 0.05 * planned


# --------------------------------------------------------------------------- blocks


def test_import_quadlab_does_not_import_drake():
    code = ("import sys, quadlab, quadlab.simulation; from quadlab.simulation import MocapConfig, Gust; "
            "print('pydrake' in sys.modules, 'numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "False False"


def test_disturbance_plant_matches_quadrotor_plant():
    from pydrake.examples import QuadrotorPlant

    plant = QuadrotorPlant()
    mine = QuadrotorWithDisturbance(quadrotor_parameters(plant))
    ctx, mctx = plant.CreateDefaultContext(), mine.CreateDefaultContext()
    rng = np.random.default_rng(7)
    for _ in range(50):
        x = rng.normal(size=12)
        x[3:6] = rng.uniform(-1.3, 1.3, 3)
        u = rng.uniform(0.0, 4.0, 4)
        ctx.SetContinuousState(x)
        plant.get_input_port(0).FixValue(ctx, u)
        mctx.SetContinuousState(x)
        mine.GetInputPort("propeller_force").FixValue(mctx, u)
        mine.GetInputPort("external_force").FixValue(mctx, np.zeros(3))
        expected = plant.EvalTimeDerivatives(ctx).CopyToVector()
        np.testing.assert_allclose(mine.EvalTimeDerivatives(mctx).CopyToVector(), expected, rtol=1e-10, atol=1e-10)
    # an external force adds f/m to the linear acceleration and nothing else
    f = np.array([0.3, -0.2, 0.1])
    mine.GetInputPort("external_force").FixValue(mctx, f)
    d = mine.EvalTimeDerivatives(mctx).CopyToVector()
    np.testing.assert_allclose(d[6:9] - expected[6:9], f / plant.m(), atol=1e-12)
    np.testing.assert_allclose(d[9:], expected[9:], atol=1e-12)


def test_lqr_gain_comes_from_drake():
    """With Drake's own weights the gain is that of StabilizingLQRController."""
    from pydrake.examples import QuadrotorPlant, StabilizingLQRController

    from quadlab.simulation import LqrWeights
    from quadlab.simulation.tracking import lqr_gain

    plant = QuadrotorPlant()
    K = lqr_gain(plant, quadrotor_parameters(plant), LqrWeights(position=10, attitude=10, velocity=1, rate=1, input=1))
    np.testing.assert_allclose(K, -StabilizingLQRController(plant, np.zeros(3)).D(), atol=1e-6)


def test_flight_plan_is_a_trapezoid_stopping_at_vertices():
    pts = [(0, 0, 1), (2, 0, 1), (2, 0.1, 1)]  # a long and a short (triangular) move
    plan = FlightPlan(pts, t_start=1.0, speed=0.5, acceleration=0.5)
    t = np.arange(0.0, plan.t_end + 1.0, 0.002)
    S = np.array([plan.evaluate(tk) for tk in t])
    speed = np.linalg.norm(S[:, 3:6], axis=1)
    acc = np.linalg.norm(S[:, 6:9], axis=1)
    assert speed.max() <= 0.5 + 1e-12 and speed.max() > 0.49
    assert acc.max() <= 0.5 + 1e-12
    np.testing.assert_allclose(S[0, :3], pts[0])
    np.testing.assert_allclose(S[-1, :3], pts[-1])
    assert speed[-1] == 0 and acc[-1] == 0
    # at rest at the middle vertex; first move: 1 s ramp, 3 s cruise, 1 s ramp
    np.testing.assert_allclose(plan.evaluate(6.0)[:6], [2, 0, 1, 0, 0, 0], atol=1e-12)
    assert plan.t_end == pytest.approx(6.0 + 2 * math.sqrt(0.1 / 0.5))
    # integrating velocity gives the position
    np.testing.assert_allclose(np.cumsum(S[:-1, 3:6], axis=0)[-1] * 0.002, np.subtract(pts[-1], pts[0]), atol=2e-3)


@pytest.mark.parametrize("speed, accel", [(0, 0.5), (-1, 0.5), (math.inf, 0.5), (50, 0.5), (0.5, 0), (0.5, 100),
                                          (float("nan"), 0.5)])
def test_bad_speed_profiles_are_rejected(env, E, speed, accel):
    with pytest.raises(InputError, match=r"profile\.cruise_speed|max_acceleration"):
        Profile(cruise_speed=speed, max_acceleration=accel)


def test_bad_inputs_give_one_line_input_errors(env, E):
    ca = control_automaton(env)
    flights = [
        (["base", "dmg2", "base"], "cannot be shown at region r1"),
        (["base", "rwd1"], "ran out"),
        (RUN1 + ["base"], "accepted after 3"),
    ]
    for observe, message in flights:
        with pytest.raises(InputError, match=message) as info:
            simulate(env, E, ca, config(observe))
        assert "\n" not in str(info.value)
    with pytest.raises(InputError, match="loop.integrator: unknown integrator"):
        simulate(env, E, ca, config(RUN1, loop=LoopConfig(integrator="leapfrog")))
    records = [
        (lambda: FlightConfig(controller="mpc"), "^controller must be one of pid, lqr"),
        (lambda: FlightConfig(controller="lqr", gains=PidGains()), "^gains of the 'lqr' controller"),
        (lambda: Profile(altitude=-1.0), r"^profile\.altitude must be > 0"),
        (lambda: ProjectorConfig("observe"), r"^projector\.observations: the 'observe' mode needs"),
        (lambda: ProjectorConfig("random", ("a",)), r"^projector\.observations are only for"),
        (lambda: ProjectorConfig("oracle"), r"^projector\.mode must be one of adversary, random, sample, observe"),
        (lambda: ProjectorConfig("observe", "base"), "not one string"),
        (lambda: MocapConfig(dropout=1.5), r"^mocap\.dropout must be <= 0.99"),
        (lambda: MocapConfig(model="ukf"), r"^mocap\.model"),
        (lambda: MocapConfig(noise_std="lots"), r"^mocap\.noise_std must be a number"),
        (lambda: Gust(1.0, -1.0, (1, 0)), r"^gust\.duration"),
        (lambda: Gust(1.0, 1.0, (1,)), r"^gust\.force must have 2 or 3"),
        (lambda: Gust.parse("1,2,3"), "^--gust|^gust: expected START,DURATION,FX,FY"),
        (lambda: ImuConfig(rate=0), r"^imu\.rate"),
        (lambda: FlightConfig(seed=-1), "^seed must be >= 0"),
        (lambda: FlightConfig(seed=1.5), "^seed must be an integer"),
        (lambda: FlightConfig(max_time=math.inf), "^max_time must be finite"),
        (lambda: FlightConfig(record="yes"), "^record must be true or false"),
        (lambda: LoopConfig(control_rate=1), r"^loop\.control_rate"),
        (lambda: FlightConfig.from_dict({"speed": 1}), "^flight config: unknown field 'speed'"),
        (lambda: FlightConfig.from_dict({"profile": {"cruise": 1}}), "^flight config: unknown field 'profile.cruise'"),
        (lambda: FlightConfig.from_dict({"gust": {"start": 1}}), "^flight config: gust: "),
        (lambda: FlightConfig.from_dict({"mocap": 3}), "^flight config: mocap must be a mapping"),
    ]
    for make, message in records:
        with pytest.raises(InputError, match=message) as info:
            make()
        assert "\n" not in str(info.value)


def _configs():
    yield FlightConfig()
    yield config(RUN2, controller="lqr", gains=LqrWeights(position=50.0), seed=7, record=True, max_time=60)
    yield FlightConfig(controller="pid", gains=PidGains(kp_xy=10), profile=Profile(cruise_speed=0.8, land=False),
                       mocap=MocapConfig(noise_std=0.002, dropout=0.1, latency=0.01, model="cv"),
                       imu=ImuConfig(angle_noise_std=0.01), gust=Gust(3, 1, (0.1, 0.2)),
                       projector=ProjectorConfig("sample"), loop=LoopConfig(integrator="runge_kutta2"))
    yield FlightConfig.from_parameters(projector="random", noise=0.0, gust="28,1,0,0.3", seed=19)


@pytest.mark.parametrize("c", list(_configs()), ids=["default", "scripted-lqr", "everything", "row"])
def test_flight_config_round_trips_through_plain_dicts(c):
    d = c.to_dict()
    assert json.loads(json.dumps(d)) == d  # plain, JSON-compatible
    back = FlightConfig.from_dict(json.loads(json.dumps(d)))
    assert back == c and back.to_dict() == d
    assert hash(back) == hash(c)  # frozen all the way down
    assert FlightConfig.from_parameters(**c.parameters(), observations=c.projector.observations,
                                        **{k: getattr(c, k) for k in ("gains", "profile", "imu", "loop", "record",
                                                                      "max_time")},
                                        mocap=c.mocap) == c
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.seed = 3  # frozen


def test_from_dict_fills_defaults_and_checks_types():
    c = FlightConfig.from_dict({"controller": "lqr", "gains": {"position": 20}, "mocap": {"noise_std": 0.001}})
    assert c.gains == LqrWeights(position=20.0) and c.mocap == MocapConfig(noise_std=0.001)
    assert c.profile == Profile() and c.projector == ProjectorConfig("adversary")
    assert FlightConfig.from_dict({}) == FlightConfig()


def test_the_closed_loop_diagram_is_public_and_drawable(env, E):
    ca = control_automaton(env)
    loop = build_closed_loop(env, E, ca, config(RUN1))
    dot = loop.diagram.GetGraphvizString(max_depth=1)
    for block in ("supervisor", "projector", "controller", "kalman_filter", "mocap", "quadrotor", "trajectory"):
        assert block in dot
    names = {loop.diagram.GetSystems()[k].get_name() for k in range(len(loop.diagram.GetSystems()))}
    assert {"supervisor", "projector", "controller"} <= names


def test_simulate_flies_its_own_run(env, E):
    ca = control_automaton(env)
    mine = ca.start()
    mine.step("r5", "base")  # the caller's run is in progress
    r = run(env, E, RUN1)
    again = simulate(env, E, ca, config(RUN1))
    assert again.regions == r.regions == ROUTE1
    assert mine.observations == ["base"] and mine.regions == ["r5", "r1"]
    assert dry_run(env, E, ca, RUN1) == ROUTE1


def test_dry_run_predicts_the_route(env, E):
    assert dry_run(env, E, control_automaton(env), RUN2) == ROUTE2


def test_kalman_filter_tracks_noisy_samples():
    """Mocap + filter alone on a known motion: the estimate is sub-millimetre
    at rest and the velocity is right while moving at constant acceleration."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    mocap_config = MocapConfig(noise_std=0.0005, dropout=0.1)
    a = np.array([0.2, -0.1, 0.0])
    times = np.linspace(0.0, 4.0, 81)
    pos = np.array([0.5 * a * t * t + [1.0, 2.0, 1.0] for t in times]).T
    vel = np.array([a * t for t in times]).T
    state = np.zeros((12, len(times)))
    state[:3], state[6:9] = pos, vel
    b = DiagramBuilder()
    truth = b.AddSystem(TrajectorySource(PiecewisePolynomial.CubicHermite(times, state, np.r_[vel, np.zeros((9, len(times)))])))
    mocap = b.AddSystem(MotionCapture(mocap_config, pos[:, 0], max_time=5.0, seed=3))
    kf = b.AddSystem(PositionKalmanFilter(mocap_config, pos[:, 0]))
    acc = b.AddSystem(ConstantVectorSource(a))
    b.Connect(truth.get_output_port(), mocap.get_input_port())
    b.Connect(mocap.get_output_port(), kf.GetInputPort("sample"))
    b.Connect(acc.get_output_port(), kf.GetInputPort("acceleration"))
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(4.0)
    est = kf.get_output_port().Eval(kf.GetMyContextFromRoot(sim.get_context()))
    np.testing.assert_allclose(est[:3], pos[:, -1], atol=2e-3)
    np.testing.assert_allclose(est[3:], vel[:, -1], atol=2e-2)


# --------------------------------------------------------------------------- missions


@pytest.mark.parametrize("controller", ["pid", "lqr"])
@pytest.mark.parametrize("observe, route", [(RUN1, ROUTE1), (RUN2, ROUTE2)], ids=["run1", "run2"])
def test_paper_runs(env, E, controller, observe, route):
    r = run(env, E, observe, controller)
    assert_clean(r, env, E, route)
    assert r.observations == observe
    assert r.max_tracking_error < 0.05
    if route == ROUTE2:  # issue 18's flight quality on Run 2 (the fast loop's is in test_fast_loop.py)
        assert abs(r.flown_distance / r.planned_distance - 1) < 0.02 and r.max_tracking_error < 0.02
    assert r.controller == controller
    assert len(r.t) == len(r.position) == len(r.estimate) == len(r.setpoint) > 100
    kinds = [k for _, k, _ in r.events]
    assert kinds[0] == "takeoff" and "accepted" in kinds and kinds[-1] == "end"


def test_result_json_has_the_summary_keys(env, E):
    r = run(env, E, RUN1)
    d = json.loads(r.to_json())
    for key in ("regions", "observations", "accepted", "planned_distance", "flown_distance", "max_tracking_error",
                "min_obstacle_clearance", "entered_other_regions", "sim_time", "wall_time", "failures"):
        assert key in d
    assert "t" not in d and "position" not in d and "html" not in d
    assert d["regions"] == ROUTE1 and d["success"] is True


def test_runs_are_deterministic(env, E):
    a = run(env, E, RUN1, mocap=MocapConfig(noise_std=0.002, dropout=0.1), seed=5)
    b = simulate(env, E, control_automaton(env), config(RUN1, mocap=MocapConfig(noise_std=0.002, dropout=0.1), seed=5))
    np.testing.assert_array_equal(a.position, b.position)
    c = run(env, E, RUN1, mocap=MocapConfig(noise_std=0.002, dropout=0.1), seed=6)
    assert not np.array_equal(a.measurement, c.measurement)  # the seed drives the sensor noise


@pytest.mark.parametrize("controller", ["pid", "lqr"])
@pytest.mark.parametrize("fault", ["dropout", "noise", "latency", "gust"])
def test_faults_are_survived_and_reported(env, E, controller, fault):
    kw = {
        "dropout": dict(mocap=MocapConfig(dropout=0.1)),
        "noise": dict(mocap=MocapConfig(noise_std=0.002)),
        "latency": dict(mocap=MocapConfig(latency=0.02)),
        "gust": dict(gust=Gust(GUST_TIME, 1.0, (0.0, 0.3))),
    }[fault]
    r = run(env, E, RUN2, controller, **kw)
    assert_clean(r, env, E, ROUTE2)
    assert math.isfinite(r.max_tracking_error) and r.max_tracking_error < 0.05
    if fault == "gust":  # the gust visibly pushes the quadrotor towards o2
        clean = run(env, E, RUN2, controller)
        assert r.max_tracking_error > 2 * clean.max_tracking_error
        assert r.min_obstacle_clearance < clean.min_obstacle_clearance - 0.01


@pytest.mark.parametrize("controller", ["pid", "lqr"])
def test_imu_noise_is_tolerated(env, E, controller):
    r = run(env, E, RUN1, controller, imu=ImuConfig(angle_noise_std=0.005, rate_noise_std=0.05))
    assert_clean(r, env, E, ROUTE1)
    assert r.max_tracking_error < 0.05


def test_a_huge_gust_is_reported_as_a_failure(env, E):
    r = run(env, E, RUN2, gust=Gust(GUST_TIME, 1.0, (0.0, 4.0)))
    assert not r.success
    assert any(f.startswith("clearance violated") and "o2" in f for f in r.failures)
    assert r.min_obstacle_clearance < env.robot.radius


def test_a_gust_that_throws_it_off_course_aborts(env, E):
    r = run(env, E, RUN2, gust=Gust(12.0, 1.0, (0.0, 8.0)))
    assert not r.accepted and not r.success
    assert any(f.startswith("aborted") for f in r.failures)
    assert r.regions == ["r5", "r1"]


def test_timeout_is_a_failure(env, E):
    r = simulate(env, E, control_automaton(env), config(RUN2, max_time=12.0))
    assert not r.accepted
    assert any(f.startswith("timeout") for f in r.failures)
    assert r.sim_time == pytest.approx(12.0, abs=0.05)


def test_adversarial_projector_gives_the_worst_case_run(env, E):
    r = simulate(env, E, control_automaton(env), config(mode="adversary", controller="lqr"))
    # at r2 rwd2 and dmg1 are equally bad for the policy; the adversary takes the first
    assert r.regions == ROUTE2 and r.observations == ["base", "rwd2", "rwd2", "rwd3", "base"] and r.success
    assert r.planned_distance == pytest.approx(_policy(env).worst_case, abs=1e-9)


@pytest.mark.parametrize("mode", ["adversary", "random"])
def test_a_projector_answering_within_the_hover_flies_as_one_ticking_with_the_supervisor(env, E, mode, monkeypatch):
    """The single vehicle's projector ticks every 8th supervisor tick (answer_rate); a flight
    with the projector at the supervisor's own rate senses the same properties at the same
    times, and flies the same path to rounding."""
    from quadlab.simulation import projector

    assert projector.answer_rate(50.0, 1.0) == 50.0 / 8 and projector.answer_rate(50.0, 0.0) == 50.0
    c = config(mode=mode, seed=2)
    slow = simulate(env, E, control_automaton(env), c)
    monkeypatch.setattr(projector, "answer_rate", lambda rate, hover_time: rate)
    ticking = simulate(env, E, control_automaton(env), c)
    assert slow.success and slow.events == ticking.events and slow.observations == ticking.observations
    np.testing.assert_allclose(slow.position, ticking.position, rtol=0, atol=1e-9)


def test_random_projector_is_seeded(env, E):
    routes = set()
    for seed in (0, 2):
        r = simulate(env, E, control_automaton(env), config(mode="random", seed=seed, profile=Profile(land=False)))
        assert r.success
        for region, prop in zip(r.regions, r.observations):
            assert prop in env.region(region).properties
        routes.add(tuple(r.regions))
    assert len(routes) == 2  # these two seeds draw different properties at r2


def test_live_meshcat(env, E):
    from pydrake.geometry import Meshcat, MeshcatParams

    params = MeshcatParams()
    params.host, params.port = "localhost", 0
    meshcat = Meshcat(params)
    r = simulate(env, E, control_automaton(env), config(RUN1), meshcat=meshcat)
    assert r.success and r.html is None
    assert meshcat.HasPath("/quadlab/regions/r1/rwd1") and meshcat.HasPath("/quadlab/trail/0")


def test_meshcat_recording(env, E):
    r = simulate(env, E, control_automaton(env), config(RUN1, record=True))
    assert r.success
    assert r.html is not None and "<html" in r.html[:1000].lower()
    assert len(r.html) > 100_000
    assert r.flown_distance == pytest.approx(run(env, E, RUN1).flown_distance, abs=1e-6)


@pytest.mark.parametrize("controller", ["pid", "lqr"])
def test_hover_survives_centimetre_noise(env, E, controller):
    # the hover is not restarted by estimate noise (hysteresis on the distance)
    r = simulate(env, E, control_automaton(env), config(RUN1, controller=controller,
                                                        mocap=MocapConfig(noise_std=0.01, dropout=0.2), seed=3))
    assert r.success, r.failures
    assert r.sim_time < 25.0  # the noise-free run takes 19.9 s


def test_result_carries_the_motion_capture_samples(env, E):
    cfg = MocapConfig(noise_std=0.005, dropout=0.1)
    r = run(env, E, RUN1, mocap=cfg, seed=7)
    received = len(r.measurement) / (r.sim_time * cfg.rate)
    assert 0.85 < received < 0.95  # 10% of the samples are lost
    assert np.all(np.diff(r.measurement_t) > 0)
    truth = np.column_stack([np.interp(r.measurement_t, r.t, r.position[:, k]) for k in range(3)])
    per_axis = (r.measurement - truth).std(axis=0)
    assert np.allclose(per_axis, cfg.noise_std, rtol=0.15)
    # the filter is better than the raw samples
    assert np.sqrt(((r.estimate - r.position) ** 2).sum(1).mean()) < np.sqrt(((r.measurement - truth) ** 2).sum(1).mean())
    assert r.velocity_estimate.shape == r.estimate.shape


# --------------------------------------------------------------------------- the configuration records, the command


def test_simulate_command_seed_and_latency_match_the_library(env, E, cli):
    """``quadlab simulate`` with --seed, --noise, --dropout and --latency flies the
    FlightConfig of those parameters: the same numbers as the library."""
    code, out, err = cli("simulate", SURVEILLANCE, "--random", "--seed", 3,
                          "--noise", 0.002, "--dropout", 0.1, "--latency", 0.01, "--json")
    assert code == 0, err
    data = json.loads(out)
    c = FlightConfig.from_parameters(projector="random", noise=0.002, dropout=0.1, latency=0.01, seed=3)
    r = simulate(env, E, control_automaton(env), c)
    expected = json.loads(r.to_json())
    for key in ("regions", "observations", "planned_distance", "flown_distance", "max_tracking_error",
                "min_obstacle_clearance", "sim_time"):
        assert data[key] == expected[key], key
    # --random SEED is the same as --random --seed SEED; two different seeds conflict
    code2, out2, _ = cli("simulate", SURVEILLANCE, "--random", 3, "--noise", 0.002,
                          "--dropout", 0.1, "--latency", 0.01, "--json")
    assert code2 == 0 and json.loads(out2)["flown_distance"] == data["flown_distance"]
    code3, _, err3 = cli("simulate", SURVEILLANCE, "--random", 3, "--seed", 4)
    assert code3 == 2 and "give the seed once" in err3


@pytest.mark.parametrize("argv, message", [
    (["--latency", "-0.1"], "--latency: mocap.latency must be >= 0"),
    (["--seed", "-2"], "--seed: seed must be >= 0"),
    (["--gust", "1,2"], "--gust: expected START,DURATION,FX,FY"),
    (["--max-time", "0"], "--max-time: max_time must be > 0"),
])
def test_simulate_command_names_the_bad_option(cli, argv, message):
    code, out, err = cli("simulate", SURVEILLANCE, *argv)
    assert code == 2
    assert err.startswith(f"quadlab: {message}") and len(err.strip().splitlines()) == 1


def test_simulate_html_is_checked_before_the_flight(cli, tmp_path):
    code, out, err = cli("simulate", SURVEILLANCE, "--html", tmp_path)
    assert code == 2 and "is a directory" in err
    code, out, err = cli("simulate", SURVEILLANCE, "--html", tmp_path / "no" / "x.html")
    assert code == 2 and "does not exist" in err


def test_meshcat_listens_on_localhost_unless_asked():
    from quadlab.simulation import start_meshcat

    meshcat = start_meshcat()
    assert meshcat.web_url().startswith("http://localhost:")
    with pytest.raises(InputError, match="meshcat host"):
        start_meshcat("two words")


def test_sample_projector_draws_from_the_region_probabilities():
    """``sample``: a probabilistic region shows each property with its probability
    (checked by counting many draws), an adversarial one is the adversary's."""
    from fractions import Fraction

    from quadlab.simulation.projector import Projector

    penv = load_environment(DATA / "surveillance_probabilistic.yaml")
    C = synthesize(penv).control_automaton
    run_ = C.start()
    n = 4000
    draws = [Projector(penv, ProjectorConfig("sample"), seed=s, run=run_).choose("r1", 2) for s in range(n // 4)]
    proj = Projector(penv, ProjectorConfig("sample"), seed=11, run=run_)
    draws += [proj.choose("r1", visit) for visit in range(1, 3 * n // 4 + 1)]
    p = float(penv.region("r1").probability("rwd1"))
    assert penv.region("r1").probabilities == (Fraction(7, 10), Fraction(3, 10))
    k = draws.count("rwd1")
    assert abs(k / n - p) < 4 * math.sqrt(p * (1 - p) / n)  # four standard deviations
    assert set(draws) == {"rwd1", "rwd2"}
    # the same seed and visit give the same draw; r5 lists its properties: the adversary plays it
    assert proj.choose("r1", 5) == Projector(penv, ProjectorConfig("sample"), seed=11, run=run_).choose("r1", 5)
    assert proj.choose("r5", 1) == run_.worst_observation("r5")


def test_a_sampled_flight_on_the_probabilistic_map(cli):
    code, out, err = cli("simulate", DATA / "surveillance_probabilistic.yaml", "--sample", 3,
                          "--json")
    assert code in (0, 1), err
    data = json.loads(out)
    penv = load_environment(DATA / "surveillance_probabilistic.yaml")
    for region, prop in zip(data["regions"], data["observations"]):
        assert prop in penv.region(region).properties
    assert data["accepted"]


def test_wall_clock_timeout_stops_a_flight(env, E):
    r = simulate(env, E, control_automaton(env), config(RUN2), wall_timeout=0.05)
    assert not r.accepted and r.sim_time < 39.0
    assert r.failures[0].startswith("wall-clock timeout: stopped after 0.05 s")


class _RecordingMeshcat:
    """Stands in for a Meshcat: records what the painters set."""

    def __init__(self):
        self.visible: dict[str, bool] = {}
        self.meshes: dict[str, tuple] = {}

    def SetProperty(self, path, prop, value, time_in_recording=None):
        if prop == "visible":
            self.visible[path] = value

    def SetTriangleMesh(self, path, V, F, rgba, *args, **kwargs):
        self.meshes[path] = (rgba.r(), rgba.g(), rgba.b())

    def __getattr__(self, name):  # Delete, SetLine, SetCameraPose, SetObject, SetTransform: not looked at here
        return lambda *args, **kwargs: None


def test_region_painter_shows_not_yet_sensed_until_the_projector_answers(env):
    from quadlab.simulation.visualization import UNSENSED, RegionColorPainter, region_path

    mc = _RecordingMeshcat()
    painter = RegionColorPainter(mc, env)
    ctx = painter.CreateDefaultContext()
    shown = [env.properties.index(r.properties[0]) for r in env.regions]
    painter.GetInputPort("properties").FixValue(ctx, np.array(shown, dtype=float))
    painter.GetInputPort("sensing").FixValue(ctx, np.array([-1.0, 0.0]))
    painter.GetInputPort("acknowledged_visit").FixValue(ctx, np.array([0.0]))
    painter.ForcedPublish(ctx)
    r1, r3 = env.region("r1"), env.region("r3")           # r1 may show rwd1 or rwd2; r3 only rwd3
    assert mc.visible[region_path("r1", UNSENSED)] and not mc.visible[region_path("r1", r1.properties[0])]
    assert mc.visible[region_path("r3", "rwd3")] and region_path("r3", UNSENSED) not in mc.visible
    # the vehicle hovers over r1 (visit 1), the projector shows rwd2 there but has not answered yet
    i = env.region_ids.index("r1")
    shown[i] = env.properties.index("rwd2")
    painter.GetInputPort("properties").FixValue(ctx, np.array(shown, dtype=float))
    painter.GetInputPort("sensing").FixValue(ctx, np.array([float(i), 1.0]))
    painter.ForcedPublish(ctx)
    assert mc.visible[region_path("r1", UNSENSED)]
    painter.GetInputPort("acknowledged_visit").FixValue(ctx, np.array([1.0]))
    painter.ForcedPublish(ctx)
    assert mc.visible[region_path("r1", "rwd2")] and not mc.visible[region_path("r1", UNSENSED)]
    assert not mc.visible[region_path("r1", "rwd1")]
    # and it stays sensed when the vehicle flies on
    painter.GetInputPort("sensing").FixValue(ctx, np.array([-1.0, 1.0]))
    painter.ForcedPublish(ctx)
    assert mc.visible[region_path("r1", "rwd2")] and not mc.visible[region_path("r1", UNSENSED)]
    assert r3.properties == ("rwd3",)


def test_meshcat_paints_with_the_figures_palette(env):
    from matplotlib.colors import to_rgb

    from quadlab.simulation import visualization
    from quadlab.viz import meshcat_page, palette, plotting

    # one palette: the figures, the meshcat scene and the legends all read the same function
    assert plotting.property_colors is palette.property_colors is meshcat_page.property_colors
    mc = _RecordingMeshcat()
    visualization.draw_environment(mc, env)
    colours = palette.property_colors(env)
    for r in env.regions:
        for p in r.properties:
            assert mc.meshes[visualization.region_path(r.id, p)] == pytest.approx(to_rgb(colours[p])), (r.id, p)
        if len(r.properties) > 1:
            assert mc.meshes[visualization.region_path(r.id, visualization.UNSENSED)] == pytest.approx(
                to_rgb(palette.NOT_SENSED))
    assert palette.NOT_SENSED not in colours.values()
    assert meshcat_page.meshcat_legend(env) == {**colours, "not yet sensed": palette.NOT_SENSED}


def test_live_meshcat_draws_the_ground_track_and_the_shadow(env, E):
    from pydrake.geometry import Meshcat, MeshcatParams

    params = MeshcatParams()
    params.host, params.port = "localhost", 0
    meshcat = Meshcat(params)
    r = simulate(env, E, control_automaton(env), config(RUN1), meshcat=meshcat)
    assert r.success
    for path in ("/quadlab/shadow", "/quadlab/track/0", "/quadlab/regions/r1/_not_sensed", "/quadlab/outlines/r4"):
        assert meshcat.HasPath(path), path


def test_diagram_loggers_have_names(env, E):
    from quadlab.simulation import build_closed_loop
    from quadlab.viz.diagram import readable_diagram

    loop = build_closed_loop(env, E, control_automaton(env), config(RUN1))
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert {"log_state", "log_estimate", "log_setpoint", "log_mocap"} <= names
    assert not any("@" in n or "0x" in n for n in names)
    dot = readable_diagram(loop.diagram.GetGraphvizString(max_depth=1))
    assert "rankdir=TB" in dot and "quadlab.simulation." not in dot and "<B>Supervisor</B>" in dot
