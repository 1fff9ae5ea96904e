"""Campaigns with a ``team`` axis and a ``cycles`` axis, flown in Drake on a
LocalCluster of 2 workers: a team of one against a team of two on the paper's
mission, a persistent mission flown for 1 and 2 cycles, and a persistent mission
flown by a team of two for 2 cycles.

Each row is checked against an independent path: the team of one against
today's single-vehicle synthesis and flight (called here, not through the
campaign), the team of two against its synthesis' J* and its own per-vehicle
figures, and the cycles' gaps (one vehicle's and the team's) against
``quadlab simulate --cycles``.
"""

from __future__ import annotations

import json

import pytest

pytest.importorskip("pydrake")
pytest.importorskip("distributed")

from quadlab.campaign import read_rows, run_campaign  # noqa: E402
from quadlab.campaign.report import write_report  # noqa: E402
from quadlab.cli import main  # noqa: E402

pytestmark = [pytest.mark.drake, pytest.mark.cluster]

from conftest import SURVEILLANCE  # noqa: E402

TEAMS = f"""\
name: teams
environments: [{SURVEILLANCE}]
team: ["q1@r5", "q1@r5,q2@r3"]
timeout_s: 120
"""
PERSISTENT = "G F (rwd1 | rwd2) & G F base"
CYCLES = f"""\
name: cycles
environments: [{SURVEILLANCE}]
missions: ["{PERSISTENT}"]
cycles: [1, 2]
timeout_s: 120
"""

TEAM_CYCLES = f"""\
name: team-cycles
environments: [{SURVEILLANCE}]
missions: ["G F base & G F rwd3 & G (dmg1 -> F base)"]
team: ["q1@r5,q2@r3"]
cycles: [2]
timeout_s: 120
"""


@pytest.fixture(scope="module")
def client():
    from distributed import Client

    from quadlab.campaign import local_cluster

    cluster = local_cluster(2)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _run(client, tmp_path_factory, name, text):
    d = tmp_path_factory.mktemp(name)
    (d / "spec.yaml").write_text(text, encoding="utf-8")
    result = run_campaign(d / "spec.yaml", d / "out", client=client, progress=False)
    return d / "out", result


@pytest.fixture(scope="module")
def teams(client, tmp_path_factory):
    return _run(client, tmp_path_factory, "teams", TEAMS)


@pytest.fixture(scope="module")
def cycles(client, tmp_path_factory):
    return _run(client, tmp_path_factory, "cycles", CYCLES)


def test_a_team_axis_flies_a_team_of_one_and_a_team_of_two(teams):
    from quadlab import load_environment, synthesize
    from quadlab.simulation import simulate

    out, result = teams
    assert result.done == result.total == 2 and result.syntheses == 2  # the team is part of the synthesis key
    df = read_rows(out / "flights.parquet")
    assert (df["status"] == "success").all(), df["error"].tolist()
    one, two = df.iloc[0], df.iloc[1]
    assert (one["team"], one["vehicles"], two["team"], two["vehicles"]) == ("q1@r5", 1, "q1@r5,q2@r3", 2)
    # a team of one is today's flight: the single-vehicle synthesis and simulate, called here
    env = load_environment(SURVEILLANCE)
    alone = synthesize(env)
    flown = simulate(env, alone.graph, alone.control_automaton).to_dict()
    for key in ("regions", "observations", "planned_distance", "flown_distance", "max_tracking_error",
                "min_obstacle_clearance", "sim_time"):
        assert (list(one[key]) if key in ("regions", "observations") else one[key]) == flown[key], key
    assert one["worst_case_distance"] == pytest.approx(alone.policy.worst_case)
    assert list(one["vehicle_flown_distance"]) == [one["flown_distance"]] and one["makespan_s"] <= one["sim_time"]
    # the team of two: its synthesis' J* (6.709 m against one quadrotor's 9.631 m), the totals of its vehicles
    assert two["worst_case_distance"] == pytest.approx(synthesize(env, team="q1@r5,q2@r3").minmax_policy.worst_case)
    assert two["worst_case_distance"] < one["worst_case_distance"]
    assert two["flown_distance"] == pytest.approx(sum(two["vehicle_flown_distance"]))
    assert two["planned_distance"] == pytest.approx(two["worst_case_distance"])  # the adversary plays the worst case
    assert two["min_vehicle_separation"] >= 2 * env.robot.radius and 0 < two["makespan_s"] <= two["sim_time"]
    assert two["regions"] is None and len(two["vehicle_regions"]) == 2
    assert [r.split(",")[0] for r in two["vehicle_regions"]] == ["r5", "r3"]


def test_the_report_shows_the_team_axis(teams):
    out, _ = teams
    report = write_report(out)
    md = report["summary"]
    assert "## By team" in md and "## Teams" in md and "| q1@r5,q2@r3 | 2 | 1 | 1 |" in md
    assert {p.name for p in report["files"]} >= {"summary.md", "by_team.png"}


def test_a_cycles_axis_flies_the_persistent_mission_and_rows_carry_the_gaps(cycles, capsys):
    out, result = cycles
    assert result.done == 2 and result.syntheses == 1  # cycles do not change the synthesis
    df = read_rows(out / "flights.parquet")
    assert (df["status"] == "success").all(), df["error"].tolist()
    assert df["cycles"].tolist() == [1, 2] and [len(g) for g in df["gaps"]] == [1, 2]
    assert df["worst_case_distance"].isna().all()  # a persistent mission's figure is its gap
    from quadlab import synthesize

    assert df["worst_case_gap"].tolist() == [pytest.approx(synthesize(SURVEILLANCE, PERSISTENT).worst_case_gap)] * 2
    assert (df["gaps"].map(max) <= df["worst_case_gap"] + 1e-9).all()
    # the row of 2 cycles is quadlab simulate --cycles 2
    assert main(["simulate", str(SURVEILLANCE), "--formula", PERSISTENT, "--cycles", "2", "--json"]) == 0
    alone = json.loads(capsys.readouterr().out)
    row = df.iloc[1]
    assert list(row["gaps"]) == alone["gaps"] and list(row["regions"]) == alone["regions"]
    assert row["flown_distance"] == alone["flown_distance"]
    assert "## Gaps" in write_report(out)["summary"]


def test_a_team_and_cycles_axis_flies_the_persistent_team_as_simulate_does(client, tmp_path_factory, capsys):
    out, result = _run(client, tmp_path_factory, "team_cycles", TEAM_CYCLES)
    assert result.done == result.total == 1
    row = read_rows(out / "flights.parquet").iloc[0]
    assert row["status"] == "success", row["error"]
    assert (row["team"], row["vehicles"], row["cycles"]) == ("q1@r5,q2@r3", 2, 2)
    # the row is quadlab simulate --team --cycles 2, flown here
    assert main(["simulate", str(SURVEILLANCE), "--formula", "G F base & G F rwd3 & G (dmg1 -> F base)",
                 "--team", "q1@r5,q2@r3", "--cycles", "2", "--json"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert list(row["gaps"]) == alone["gaps"] and len(alone["gaps"]) == 3  # the start's base, then 2 cycles
    assert [r.split(",") for r in row["vehicle_regions"]] == [alone["vehicles"][v]["regions"] for v in ("q1", "q2")]
    assert list(row["vehicle_flown_distance"]) == [alone["vehicles"][v]["flown_distance"] for v in ("q1", "q2")]
    assert row["min_vehicle_separation"] == alone["min_vehicle_separation"] and row["makespan_s"] == alone["makespan_s"]
    assert max(row["gaps"]) <= row["worst_case_gap"] + 1e-9
