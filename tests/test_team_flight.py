"""A team flown in Drake (issue 17): one diagram, a plant, tracker and motion capture per
vehicle, one projector and one supervisor running the team control automaton.

One recorded Drake flight of two vehicles on the surveillance map (module fixture) is
checked against the team automaton run on the observations the projector showed, the
adversary's run, E's weights and the logged states; the team of one against today's
single flight; bad team flight options on the command line."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from conftest import SURVEILLANCE

from quadlab import load_environment, synthesize
from quadlab.errors import ObservationError
from quadlab.simulation import Profile

pytestmark = pytest.mark.drake

TEAM = "q1@r5,q2@r3"


@pytest.fixture(scope="module")
def team():
    return synthesize(SURVEILLANCE, team=TEAM)


@pytest.fixture(scope="module")
def meshcat():
    from quadlab.simulation import start_meshcat

    return start_meshcat()


@pytest.fixture(scope="module")
def flight(team):
    from quadlab.simulation import FlightConfig, simulate

    return simulate(team.environment, team.graph, team.control_automaton, FlightConfig())


@pytest.fixture(scope="module")
def fast_flight(team, meshcat):
    """The fast loop's flight of the same team, drawn in a live meshcat."""
    from quadlab.simulation import FlightConfig, simulate

    return simulate(team.environment, team.graph, team.control_automaton, FlightConfig(fidelity="fast", seed=3),
                    meshcat=meshcat)


def test_two_vehicles_fly_their_plan_apart_and_accepted(team, flight):
    env, E, C = team.environment, team.graph, team.control_automaton
    assert flight.accepted and flight.success and flight.failures == []
    assert list(flight.vehicles) == ["q1", "q2"]
    # each vehicle's regions: the team C's run on the observations the projector showed ...
    rounds = [{v: o for v, (_, o) in rnd.items() if o is not None} for rnd in flight.rounds]
    for v, r in flight.vehicles.items():
        assert [rnd[v] for rnd in rounds if v in rnd] == r.observations
    run = C.run(rounds)
    assert run.accepted and run.regions == {v: r.regions for v, r in flight.vehicles.items()}
    # ... which, against the projector's adversary, is the policy's worst case
    assert C.run(adversary=True).regions == run.regions and run.cost == pytest.approx(team.policy.worst_case)
    for v, r in flight.vehicles.items():
        planned = sum(E.edges[a, b]["weight"] for a, b in zip(r.regions, r.regions[1:]))
        assert r.planned_distance == pytest.approx(planned) and planned > 0
        assert abs(r.flown_distance - planned) <= 0.02 * planned, (v, r.flown_distance, planned)
        assert r.max_tracking_error < 0.02, v
    assert sum(r.planned_distance for r in flight.vehicles.values()) == pytest.approx(run.cost)
    # the least distance between the vehicles, brute force on the logged true positions
    radius = env.robot.radius
    pos = [r.position for r in flight.vehicles.values()]
    n = min(len(p) for p in pos)
    brute = min(math.dist(a[k], b[k]) for a, b in itertools.combinations(pos, 2) for k in range(n))
    assert flight.min_vehicle_separation == pytest.approx(brute) and brute >= 2 * radius
    assert 0 < flight.makespan_s <= flight.sim_time
    assert flight.makespan_s == next(t for t, kind, _ in flight.events if kind == "accepted")


def test_a_round_starts_when_every_flying_vehicle_has_sensed_and_holders_hover(flight, team):
    env = team.environment
    starts = sorted({t for t, kind, _ in flight.events if kind == "path"})
    flying = [{d.split(":")[0] for t, kind, d in flight.events if kind == "path" and t == s} for s in starts]
    ends = starts[1:] + [flight.makespan_s + 1e-9]
    assert len(starts) == len(flight.rounds) - 1
    for k, (s, e, movers) in enumerate(zip(starts, ends, flying)):
        sensed = {d.split(":")[0] for t, kind, d in flight.events if kind == "sense" and s < t <= e}
        assert sensed == movers == {v for v, (_, o) in flight.rounds[k + 1].items() if o is not None}, (s, sensed)
        for v, r in flight.vehicles.items():
            if v not in movers:  # a holding vehicle stays over its region centre
                cx, cy = env.region(flight.rounds[k + 1][v][0]).center
                held = r.position[(r.t >= s) & (r.t <= e)]
                assert len(held) and np.max(np.hypot(held[:, 0] - cx, held[:, 1] - cy)) < 0.05, (v, s)
                assert np.min(held[:, 2]) > 0.95 * Profile().altitude, (v, s)


def test_the_json_and_the_meshcat_page_name_every_vehicle(flight, fast_flight, meshcat):
    from quadlab.viz.meshcat_page import annotated_page, team_caption
    from quadlab.viz.palette import vehicle_colors

    d = json.loads(flight.to_json())
    assert d["team"] == ["q1", "q2"] and set(d["vehicles"]["q1"]) >= {"regions", "planned_distance", "flown_distance",
                                                                      "max_tracking_error"}
    assert d["vehicles"]["q2"]["regions"] == flight.vehicles["q2"].regions
    assert {"min_vehicle_separation", "accepted", "makespan_s", "wall_time", "sim_time", "failures"} <= set(d)
    colours = vehicle_colors(["q1", "q2"])
    assert len(set(colours.values())) == 2
    for v in ("q1", "q2"):  # each vehicle's own trail, planned legs and shadow in the scene
        for part in ("trail/0", "plans/0", "shadow"):
            assert meshcat.HasPath(f"/quadlab/vehicles/{v}/{part}"), (v, part)
    assert fast_flight.html is None  # drawn live, not recorded
    page = annotated_page("<html><body></body></html>", load_environment(SURVEILLANCE), team_caption("Team <b>", "pid", flight), vehicles=["q1", "q2"])
    assert "vehicle q1" in page and "vehicle q2" in page and "Team &lt;b&gt;" in page
    assert all(c in page for c in colours.values())


def test_the_fast_loop_flies_the_same_team_plan(team, flight, fast_flight):
    fast = fast_flight
    assert fast.success and fast.to_dict()["fidelity"] == "fast" and "fidelity" not in flight.to_dict()
    assert fast.rounds == flight.rounds  # the same adversary, round by round
    for r in fast.vehicles.values():
        assert abs(r.flown_distance - r.planned_distance) <= 0.02 * r.planned_distance and r.max_tracking_error < 0.02
    assert fast.min_vehicle_separation >= 2 * team.environment.robot.radius


def test_a_team_flight_stopped_by_the_wall_clock_says_so(team):
    from quadlab.errors import FlightConfigError
    from quadlab.simulation import FlightConfig, simulate

    C = team.control_automaton
    with pytest.raises(FlightConfigError, match="wall_timeout"):
        simulate(team.environment, team.graph, C, FlightConfig(fidelity="fast"), wall_timeout=-1.0)
    cut = simulate(team.environment, team.graph, C, FlightConfig(fidelity="fast"), wall_timeout=1e-6)
    assert not cut.accepted and not cut.success and math.isnan(cut.makespan_s)
    assert cut.failures[0].startswith("wall-clock timeout") and "mission not accepted" in cut.failures
    assert json.loads(cut.to_json())["makespan_s"] is None


def test_a_team_of_one_flies_as_today():
    from quadlab.simulation import FlightConfig, ProjectorConfig, simulate

    run1 = FlightConfig(projector=ProjectorConfig("observe", ("base", "rwd1", "base")), fidelity="fast")
    one = synthesize(SURVEILLANCE, team="q1@r5")
    today = synthesize(SURVEILLANCE)
    a = simulate(one.environment, one.graph, one.control_automaton, run1).to_dict()
    b = simulate(today.environment, today.graph, today.control_automaton, run1).to_dict()
    assert a["regions"] == b["regions"] == ["r5", "r1", "r5"]
    assert list(a) == list(b)
    del a["wall_time"], b["wall_time"]
    assert a == b


def test_scripted_team_observations_are_checked_before_flying(team):
    from quadlab.simulation import team_dry_run

    C = team.control_automaton
    visits = ["base", "rwd3", "rwd2", "rwd2", "rwd3", "base"]
    assert team_dry_run(C, visits) == C.run([{"q1": "base", "q2": "rwd3"}, {"q1": "rwd2"}, {"q2": "rwd2"},
                                             {"q2": "rwd3"}, {"q1": "base"}]).regions
    for bad, needle in ((visits[:3], "ran out"), (visits + ["base"], "left over"), (["base", "rwd1"], "rwd1")):
        with pytest.raises(ObservationError, match=needle):
            team_dry_run(C, bad)


@pytest.mark.parametrize("options, needles", [
    (["--sensing", "camera"], ["--sensing camera"]),
    (["--cycles", "2"], ["--cycles"]),
    (["--observe", "base,rwd1"], ["--observe", "VEHICLE=PROPERTY"]),
    (["--observe", "q1=base,q2=rwd3/q1=rwd9"], ["--observe", "round 2", "rwd9"]),
    (["--observe", "q1=base,q2=rwd3/q1=rwd2"], ["--observe", "run out"]),
    (["--formula", "rwd1"], ["no joint policy guarantees the mission", "nothing to fly"]),
])
def test_team_flight_options_that_cannot_work_give_one_line(cli, options, needles):
    res = cli("simulate", SURVEILLANCE, "--team", TEAM, *options)
    assert res.code == 2 and "Traceback" not in res.err, res
    lines = res.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("quadlab: "), res.err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
