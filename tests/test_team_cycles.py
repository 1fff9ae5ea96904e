"""A persistent mission for a team, flown for N cycles (issue 17's leftover).

:class:`~quadlab.controller.persistent_control.CycleLimit` on a team's persistent machine
presents the team flight's run interface (:class:`TeamCycleRun`).  It is checked without
Drake against the machine's own run played round by round and cut where the optimising
proposition has been shown N times after the start (counted here on the observations).
One Drake flight of two vehicles on the surveillance map (module fixture) is checked
against that run, E's weights and the logged positions; the command line's JSON against
the library's flight, a team of one against the single persistent flight, and bad input.
"""

from __future__ import annotations

import itertools
import json
import math

import pytest
from conftest import SURVEILLANCE
from test_team_cli import one_line_error

from quadlab import synthesize
from quadlab.controller.persistent_control import CycleLimit, TeamCycleRun
from quadlab.errors import InputError, ObservationError

TEAM = "q1@r5,q2@r3"
MISSION = "G F base & G F rwd3 & G (dmg1 -> F base)"
CYCLES = 2


@pytest.fixture(scope="module")
def pair():
    s = synthesize(SURVEILLANCE, MISSION, team=TEAM)
    assert s.optimise == "base"
    return s


def _reference(C, cycles: int) -> list[dict]:
    """The machine's adversary run, round by round, cut at the round where ``base`` (some
    vehicle observed it) has been shown ``cycles`` times after the first round."""
    rounds = C.run(adversary=True, visits=50).to_dict()["rounds"]
    shown = 0
    for k, rnd in enumerate(rounds[1:], start=2):
        shown += any(e["observe"] == "base" for e in rnd.values())
        if shown == cycles:
            return rounds[:k]
    raise AssertionError("base is not shown often enough in 50 rounds")


def _regions(rounds: list[dict], v: str) -> list[str]:
    return [rnd[v]["region"] for rnd in rounds if rnd[v]["observe"] is not None]


def _play(limit: CycleLimit) -> TeamCycleRun:
    """The limit's run against its adversary, as the team flight plays it (projector, then step)."""
    run = limit.start()
    while True:
        obs = {v: run.worst_observation(run.where[v]) for v in run.arriving}
        if run.step(obs) is None:
            return run


@pytest.mark.parametrize("cycles", [1, 2, 3])
def test_a_teams_cycle_run_is_the_machines_run_cut_after_n_visits(pair, cycles):
    C = pair.control_automaton
    limit = CycleLimit(C, cycles)
    assert limit.vehicles == ("q1", "q2") and limit.initial_regions == {"q1": "r5", "q2": "r3"}
    run = _play(limit)
    ref = _reference(C, cycles)
    assert isinstance(run, TeamCycleRun) and run.accepted and limit.last_run is run
    assert [{v: {"region": r, "observe": o} for v, (r, o) in rnd.items()} for rnd in run.rounds] == ref
    assert sum("base" in dict((v, o) for v, (_, o) in rnd.items()).values() for rnd in run.rounds[1:]) == cycles
    assert run.gaps == C.run(adversary=True, visits=len(ref)).gaps and len(run.gaps) == cycles + 1  # r5 shows base
    with pytest.raises(ObservationError, match="ended"):
        run.step({"q1": "base"})


def test_scripted_rounds_are_checked_against_the_cycles(pair):
    limit = CycleLimit(pair.control_automaton, CYCLES)
    ref = _reference(pair.control_automaton, CYCLES)
    rounds = [{v: e["observe"] for v, e in rnd.items() if e["observe"] is not None} for rnd in ref]
    assert [rnd == {v: (e["region"], e["observe"]) for v, e in r.items()}
            for rnd, r in zip(limit.run(rounds).rounds, ref)] == [True] * len(ref)
    with pytest.raises(ObservationError, match=f"the {len(ref) - 1} rounds ran out before pi was shown 2 times"):
        limit.run(rounds[:-1])
    with pytest.raises(ObservationError, match=f"the 2 cycles were flown after {len(ref)} rounds; 1 left over"):
        limit.run(rounds + [{"q1": "base"}])
    with pytest.raises(InputError, match="round 2: the vehicles that arrive are q1"):
        limit.run([rounds[0], {"q2": "rwd3"}])


def test_cycles_need_a_positive_count(pair):
    for bad in (0, -1, True, 1.5):
        with pytest.raises(InputError, match="cycles: expected a positive whole number"):
            CycleLimit(pair.control_automaton, bad)  # type: ignore[arg-type]


# ---------------------------------------------------------------- in Drake


@pytest.fixture(scope="module")
def flight(pair):
    from quadlab.simulation import FlightConfig, simulate

    limit = CycleLimit(pair.control_automaton, CYCLES)
    return limit, simulate(pair.environment, pair.graph, limit, FlightConfig(controller="pid"))


@pytest.mark.drake
def test_two_vehicles_fly_the_persistent_run_for_n_cycles(pair, flight):
    limit, res = flight
    env, E = pair.environment, pair.graph
    assert res.accepted and res.success and res.failures == [] and list(res.vehicles) == ["q1", "q2"]
    ref = _reference(pair.control_automaton, CYCLES)
    for v, r in res.vehicles.items():
        assert r.regions == _regions(ref, v), v
        assert r.observations == [rnd[v]["observe"] for rnd in ref if rnd[v]["observe"] is not None], v
        planned = sum(E.edges[a, b]["weight"] for a, b in zip(r.regions, r.regions[1:]))
        assert r.planned_distance == pytest.approx(planned) and planned > 0
        assert abs(r.flown_distance - planned) <= 0.02 * planned, (v, r.flown_distance, planned)
    # pi (base) shown N times after the start, counted on the observations the projector showed
    assert sum(any(o == "base" for _, o in rnd.values()) for rnd in res.rounds[1:]) == CYCLES
    assert limit.last_run.gaps == pytest.approx(pair.control_automaton.run(adversary=True, visits=len(ref)).gaps)
    # the least distance between the vehicles, brute force on the logged true positions
    pos = [r.position for r in res.vehicles.values()]
    n = min(len(p) for p in pos)
    brute = min(math.dist(a[k], b[k]) for a, b in itertools.combinations(pos, 2) for k in range(n))
    assert res.min_vehicle_separation == pytest.approx(brute) and brute >= 2 * env.robot.radius
    assert 0 < res.makespan_s <= res.sim_time


@pytest.mark.drake
def test_the_command_flies_it_with_the_team_json_and_the_gaps(cli, pair, flight):
    limit, res = flight
    out = json.loads(cli("simulate", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--cycles", str(CYCLES),
                         "--json").out)
    expected = {**res.to_dict(), "gaps": [round(g, 9) for g in limit.last_run.gaps]}
    assert list(out) == list(expected)
    del out["wall_time"], expected["wall_time"]
    assert out == json.loads(json.dumps(expected))


@pytest.mark.drake
def test_scripted_rounds_fly_in_the_fast_loop(cli, pair):
    """Other rounds than the adversary's (q1 sees rwd2 on its second visit of r1), given as --observe."""
    ref = _reference(pair.control_automaton, CYCLES)
    rounds = [{v: e["observe"] for v, e in rnd.items() if e["observe"] is not None} for rnd in ref]
    changed = next(k for k, rnd in enumerate(rounds) if k > 1 and rnd.get("q1") == "rwd1")
    rounds[changed]["q1"] = "rwd2"
    text = "/".join(",".join(f"{v}={p}" for v, p in rnd.items()) for rnd in rounds)
    out = json.loads(cli("simulate", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--cycles", str(CYCLES),
                         "--fidelity", "fast", "--observe", text, "--json").out)
    played = CycleLimit(pair.control_automaton, CYCLES).run(rounds)
    assert out["success"] and out["fidelity"] == "fast"
    for v in ("q1", "q2"):
        assert out["vehicles"][v]["observations"] == [rnd[v] for rnd in rounds if v in rnd]
        assert out["vehicles"][v]["regions"] == [r for r, o in (rnd[v] for rnd in played.rounds) if o is not None]
    assert out["gaps"] == [round(g, 9) for g in played.gaps]


@pytest.mark.drake
def test_a_team_of_one_flies_as_the_single_persistent_flight(cli):
    args = ("simulate", SURVEILLANCE, "--formula", MISSION, "--cycles", "1", "--json")
    one = json.loads(cli(*args, "--team", "q1@r5").out)
    alone = json.loads(cli(*args).out)
    assert list(one) == list(alone) and "gaps" in alone and "team" not in alone
    del one["wall_time"], alone["wall_time"]
    assert one == alone


def test_zero_cycles_is_a_usage_error(cli):
    """argparse's refusal: one line, ending with the pointer to --help."""
    res = cli("simulate", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--cycles", "0")
    assert res.code == 2 and "Traceback" not in res.err and res.out == ""
    assert res.err.strip().splitlines() == [
        "quadlab: simulate: argument --cycles: expected a positive whole number, got '0' (see 'quadlab simulate --help')"]


@pytest.mark.parametrize("options, needles", [
    ([], ["--cycles", "give --cycles N", "base"]),
    (["--cycles", "2", "--observe", "q1=base,q2=rwd3/q1=rwd1"], ["--observe", "ran out"]),
    (["--cycles", "2", "--observe", "q1=base,q2=rwd3/q2=rwd2"], ["--observe", "round 2", "arrive are q1"]),
])
def test_bad_team_cycles_options_are_one_line(cli, options, needles):
    pytest.importorskip("pydrake")  # the team flight's option checks live with the team loop
    one_line_error(cli("simulate", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, *options), *needles)


def test_a_mission_without_recurrence_is_one_line(cli):
    one_line_error(cli("simulate", SURVEILLANCE, "--formula", "G (dmg1 -> F base) & G !dmg2", "--team", TEAM,
                       "--cycles", "2"), "recurrence conjunct G F g")
