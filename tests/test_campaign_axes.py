"""The campaign axes ``team`` (issue 17) and ``cycles`` (issue 16), without a
cluster: validation (one line naming the file, the field and the entry, status 2
through the command, before anything is written), the expansion, the synthesis
key, the rows' columns and the report's tables."""

from __future__ import annotations

import itertools
import math

import pandas as pd
import pytest

from quadlab.campaign import CampaignSpecError, parse_spec, run_campaign
from quadlab.campaign.dataset import COLUMNS, DatasetWriter, error_row, read_rows
from quadlab.campaign.engine import prepare
from quadlab.campaign.report import summary_markdown
from quadlab.cli import main

from conftest import ROOT, SURVEILLANCE  # noqa: E402

SURVEILLANCE = str(SURVEILLANCE)
PERSISTENT = "G F rwd3 & G F base"


def spec_of(**fields):
    data = {"name": "t", "environments": [SURVEILLANCE], **fields}
    return parse_spec(data, source="t.yaml", base=ROOT)


def write_spec(tmp_path, text: str):
    p = tmp_path / "spec.yaml"
    p.write_text(text, encoding="utf-8")
    return p


# ---------------------------------------------------------------- expansion


def test_the_team_axis_expands_after_the_controllers_and_rows_carry_team_and_vehicles():
    teams = ["q1@r5", "q1@r5,q2@r3", "q1@r5,q2@r3,q3@r9"]
    spec = spec_of(missions=["F rwd1", "F rwd2"], controllers=["pid", "lqr"], team=teams,
                   projector=["adversary", {"random": 2}], faults={"noise": [0.001, 0.002]})
    rows = spec.flights()
    assert spec.count() == len(rows) == 2 * 2 * 3 * 3 * 2
    projectors = [("adversary", 0), ("random", 0), ("random", 1)]
    expected = [(m, c, t, p, s, n) for m, c, t, (p, s), n in itertools.product(
        ["F rwd1", "F rwd2"], ["pid", "lqr"], teams, projectors, [0.001, 0.002])]
    assert [(r["mission"], r["controller"], r["team"], r["projector"], r["seed"], r["noise"]) for r in rows] == expected
    assert {r["team"]: r["vehicles"] for r in rows} == {"q1@r5": 1, "q1@r5,q2@r3": 2, "q1@r5,q2@r3,q3@r9": 3}
    assert list(rows[0])[-2:] == ["team", "vehicles"]


def test_the_cycles_axis_expands_and_rows_carry_cycles():
    spec = spec_of(missions=[PERSISTENT], cycles=[1, 2, 5], team=["q1@r5"])
    rows = spec.flights()
    assert spec.count() == len(rows) == 3
    assert [(r["team"], r["cycles"]) for r in rows] == [("q1@r5", 1), ("q1@r5", 2), ("q1@r5", 5)]
    assert spec_of(missions=[PERSISTENT], cycles=4).flights()[0]["cycles"] == 4  # one value: an axis of one


def test_without_the_axes_the_rows_are_todays():
    (row,) = spec_of(missions=["F rwd1"]).flights()
    assert "team" not in row and "vehicles" not in row and "cycles" not in row
    out = error_row(row, "boom", "w")
    assert set(out) == {name for name, _ in COLUMNS}


def test_team_strings_are_written_the_same_way_in_the_rows():
    spec = spec_of(team=["q1@r5 , q2@r3"])
    assert spec.flights()[0]["team"] == "q1@r5,q2@r3"


# ---------------------------------------------------------------- errors


@pytest.mark.parametrize("fields, message", [
    ({"team": ["q1@r5", "q1r5"]}, "t.yaml: team[1]: expected NAME@REGION, got 'q1r5'"),
    ({"team": ["q1@r5", ""]}, "t.yaml: team[1]: expected vehicles as NAME@REGION"),
    ({"team": ["q1@r5", 3]}, "t.yaml: team[1]: expected vehicles as NAME@REGION"),
    ({"team": "q1@r5,q2@@r3"}, "t.yaml: team: expected NAME@REGION, got 'q2@@r3'"),
    ({"team": ["q1@r5", "q1@r5"]}, "t.yaml: team[1]: team 'q1@r5' is already team[0]"),
    ({"team": []}, "t.yaml: team: expected a non-empty list"),
    ({"cycles": [1, 0]}, "t.yaml: cycles[1]: must be between 1 and 1000, got 0"),
    ({"cycles": ["two"]}, "t.yaml: cycles[0]: expected an integer"),
    ({"cycles": [True]}, "t.yaml: cycles[0]: expected an integer"),
    ({"cycles": [2, 2]}, "t.yaml: cycles: a value is repeated"),
    ({"environments": [{"generate": "city", "regions": 5, "graph": {"neighbors": 3}}]},
     "t.yaml: environments[0].graph.neighbors: unknown key"),
    ({"environments": [{"generate": "city", "regions": 5, "graph": {"neighbours": 0}}]},
     "t.yaml: environments[0].graph.neighbours: must be between 1"),
])
def test_bad_axes_are_one_line_naming_the_field(fields, message):
    with pytest.raises(CampaignSpecError) as info:
        spec_of(**fields)
    assert str(info.value).startswith(message), str(info.value)
    assert "\n" not in str(info.value)


CITY = "{generate: city, regions: 8, obstacles: 2}"


@pytest.mark.parametrize("body, message", [
    # a region missing from one environment of the campaign (the city has r1..r8, the map r1..r5)
    (f"environments: [{CITY}, {SURVEILLANCE}]\n" 'missions: ["F rwd1"]\nteam: ["q1@r1", "q1@r1,q2@r7"]\n',
     "spec.yaml: team[1]: q2@r7: unknown region 'r7' (in environment surveillance)"),
    (f'environments: [{SURVEILLANCE}]\nteam: "q1@r5,q2@r5"\n',
     "spec.yaml: team: q2@r5: vehicles q1 and q2 both start on region 'r5' (in environment surveillance)"),
    (f'environments: [{SURVEILLANCE}]\nteam: ["q1@r5", "rwd1@r3"]\n',
     "spec.yaml: team[1]: rwd1@r3: vehicle 'rwd1' has the name of a property (in environment surveillance)"),
    (f'environments: [{SURVEILLANCE}]\nteam: ["Q1@r3"]\n',
     "spec.yaml: team[0]: Q1@r3: vehicle names are [a-z][a-z0-9_]*"),
    (f'environments: [{SURVEILLANCE}]\nteam: ["q1@r3,q1@r4"]\n',
     "spec.yaml: team[0]: q1@r4: vehicle 'q1' named twice"),
    # what a team of two or more cannot fly, as quadlab simulate refuses it (a team of one flies every fidelity)
    (f'environments: [{SURVEILLANCE}]\nteam: ["q1@r5", "q1@r5,q2@r3"]\nsensing: [projector, camera]\n',
     "spec.yaml: team[1]: q1@r5,q2@r3 with sensing camera: --sensing camera: a team of two or more senses through "
     "the projector only"),
    # cycles with a co-safe mission names both; a persistent mission needs cycles
    (f'environments: [{SURVEILLANCE}]\nmissions: ["{PERSISTENT}", "F rwd1"]\ncycles: [1]\n',
     "spec.yaml: cycles: missions[1] 'F rwd1' is co-safe (its flights end when it is accepted); cycles applies to "
     "persistent missions only"),
    (f'environments: [{SURVEILLANCE}]\ncycles: [1, 2]\n',
     "spec.yaml: cycles: missions (file: environment surveillance's mission 'base & X("),
    (f'environments: [{SURVEILLANCE}]\nmissions: ["F rwd1", "G F rwd3"]\n',
     "spec.yaml: missions[1] 'G F rwd3' is persistent (its flights never end): give cycles"),
])
def test_teams_and_cycles_are_checked_against_every_environment_before_anything_runs(tmp_path, capsys, body, message):
    if "sensing" in body:
        pytest.importorskip("pydrake")  # the team flight's rule lives with the team loop
    p = write_spec(tmp_path, "name: c\n" + body)
    out = tmp_path / "out"
    assert main(["campaign", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("quadlab: " + str(p.parent) + "/" + message), err
    assert "\n" not in err and not out.exists()  # one line, nothing written
    assert main(["campaign", str(p), "--out", str(out), "--dry-run"]) == 2  # the dry run checks them too
    with pytest.raises(CampaignSpecError):
        run_campaign(p, out)
    assert not out.exists()


def test_a_persistent_mission_flies_for_a_team_of_two_with_its_cycles(tmp_path):
    spec = spec_of(missions=[PERSISTENT], cycles=[1, 2], team=["q1@r5", "q1@r5,q2@r3"])
    rows = prepare(spec, tmp_path / "o").rows
    assert sorted((r["team"], r["cycles"]) for r in rows) == [("q1@r5", 1), ("q1@r5", 2), ("q1@r5,q2@r3", 1),
                                                              ("q1@r5,q2@r3", 2)]


def test_a_formula_in_neither_class_is_left_to_its_rows_as_without_the_axes(tmp_path):
    spec = spec_of(missions=["G (rwd1 U rwd2)", "F rwd1"], team=["q1@r5"])
    assert len(prepare(spec, tmp_path / "o").rows) == 2  # its rows are synthesis errors, as today


def test_a_generator_writes_its_graph_neighbours_into_the_environment(tmp_path):
    spec = spec_of(environments=[{"generate": "city", "regions": 8, "obstacles": 2, "graph": {"neighbours": 3},
                                  "seeds": [1]}], missions=["F p1"], team=["q1@r1,q2@r5"])
    (axis,) = spec.environments
    assert axis.name == "city-r8-o2-s1-n3" and axis.environment_dict()["graph"] == {"neighbours": 3}
    prepared = prepare(spec, tmp_path / "o")
    assert prepared.environments[axis.name].graph_neighbours == 3
    assert "graph" not in spec_of(environments=[{"generate": "city", "regions": 8}]).environments[0].environment_dict()


# ---------------------------------------------------------------- the dataset and the report


def _row(flight, team, status, flown, per, makespan, separation, worst_case=6.0, mission="F a"):
    params = {"flight": flight, "environment": "e.yaml", "mission": mission, "objective": "worst-case",
              "budget": None, "controller": "pid", "projector": "adversary", "noise": 0.0005, "dropout": 0.0,
              "latency": 0.0, "gust": None, "seed": flight, "team": team, "vehicles": team.count(",") + 1}
    row = error_row(params, "x", "w", worst_case)
    row.update(status=status, error=None, flown_distance=flown, planned_distance=flown, max_tracking_error=0.01,
               min_obstacle_clearance=0.3, vehicle_flown_distance=per, makespan_s=makespan,
               min_vehicle_separation=separation)
    return row


def test_team_rows_round_trip_through_the_dataset_and_the_report_groups_by_team(tmp_path):
    rows = [_row(0, "q1@r5", "success", 9.0, [9.0], 30.0, None),
            _row(1, "q1@r5", "failed", 11.0, [11.0], 34.0, None),
            _row(2, "q1@r5,q2@r3", "success", 6.0, [4.0, 2.0], 20.0, 1.25),
            _row(3, "q1@r5,q2@r3", "success", 7.0, [4.5, 2.5], 22.0, 0.75)]
    DatasetWriter(tmp_path / "flights.parquet").write(rows)
    df = read_rows(tmp_path / "flights.parquet")
    assert df["team"].tolist() == ["q1@r5", "q1@r5", "q1@r5,q2@r3", "q1@r5,q2@r3"]
    assert df["vehicles"].tolist() == [1, 1, 2, 2]
    assert [list(v) for v in df["vehicle_flown_distance"]] == [[9.0], [11.0], [4.0, 2.0], [4.5, 2.5]]
    assert math.isnan(df["min_vehicle_separation"][0]) and df["min_vehicle_separation"][3] == 0.75
    md = summary_markdown(df, "teams")
    assert "## By team" in md and "| q1@r5,q2@r3 | 2 | 2 | 100.0% [34%, 100%] |" in md
    # the teams table: medians and the least separation, computed here from the rows
    assert "| q1@r5 | 1 | 2 | 1 | 10.000 | 6.000 | 32.00 | - |" in md
    assert "| q1@r5,q2@r3 | 2 | 2 | 2 | 6.500 | 6.000 | 21.00 | 0.750 |" in md


def test_gap_rows_and_the_gaps_table_escape_the_mission(tmp_path):
    hostile = "G F <b>rwd3</b> | [x](javascript:1)"
    base = {"environment": "e.yaml", "mission": hostile, "objective": "worst-case", "budget": None,
            "controller": "pid", "projector": "adversary", "noise": 0.0005, "dropout": 0.0, "latency": 0.0,
            "gust": None, "seed": 0}
    rows = []
    for flight, (cycles, gaps) in enumerate([(1, [4.0]), (2, [4.0, 8.5]), (2, [4.0, 7.5])]):
        row = error_row({**base, "flight": flight, "cycles": cycles}, "x", "w", None, worst_case_gap=8.5)
        row.update(status="success", error=None, gaps=gaps)
        rows.append(row)
    DatasetWriter(tmp_path / "flights.parquet").write(rows)
    df = read_rows(tmp_path / "flights.parquet")
    assert [list(g) for g in df["gaps"]] == [[4.0], [4.0, 8.5], [4.0, 7.5]] and df["cycles"].tolist() == [1, 2, 2]
    md = summary_markdown(df, "gaps")
    assert "<b>" not in md and "](" not in md.replace("\\](", "")
    assert "| 1 | 1 | 1 | 4.000 | 4.000 | 8.500 |" in md and "| 2 | 2 | 2 | 8.000 | 8.500 | 8.500 |" in md
    assert "## By cycles" in md


def test_reports_without_the_axes_have_no_team_or_gap_tables():
    rows = [error_row({"flight": 0, "environment": "e.yaml", "mission": "F a", "objective": "worst-case",
                       "budget": None, "controller": "pid", "projector": "adversary", "noise": 0.0, "dropout": 0.0,
                       "latency": 0.0, "gust": None, "seed": 0}, "boom")]
    md = summary_markdown(pd.DataFrame(rows), "plain")
    assert "## Teams" not in md and "## Gaps" not in md and "By team" not in md


def test_a_team_flight_gives_the_team_totals_and_each_vehicle_in_team_order():
    pytest.importorskip("pydrake")
    from types import SimpleNamespace

    from quadlab.campaign.rows import flight_columns
    from quadlab.simulation.team_flight import TeamSimulationResult

    def vehicle(regions, planned, flown, error, clearance, entered=()):
        return SimpleNamespace(regions=regions, observations=["x"] * len(regions), planned_distance=planned,
                               flown_distance=flown, max_tracking_error=error, min_obstacle_clearance=clearance,
                               min_boundary_clearance=clearance + 1, entered_other_regions=list(entered))

    result = TeamSimulationResult(
        vehicles={"q1": vehicle(["r5", "r1", "r5"], 3.0, 3.1, 0.02, 0.4, ["r2"]),
                  "q2": vehicle(["r3"], 0.0, math.nan, math.nan, 0.9),
                  "q3": vehicle(["r4", "r2"], 2.0, 2.05, 0.03, 0.6)},
        accepted=True, min_vehicle_separation=1.5, makespan_s=12.5, rounds=[], sim_time=14.0, wall_time=2.0,
        failures=[], controller="pid")
    cols = flight_columns(result, team=True)
    assert cols["planned_distance"] == 5.0 and cols["flown_distance"] == pytest.approx(5.15)
    assert cols["max_tracking_error"] == 0.03 and cols["min_obstacle_clearance"] == 0.4
    assert cols["vehicle_flown_distance"] == [3.1, None, 2.05]  # q2 held: no flown distance
    assert cols["vehicle_regions"] == ["r5,r1,r5", "r3", "r4,r2"] and cols["entered_other_regions"] == ["q1:r2"]
    assert (cols["min_vehicle_separation"], cols["makespan_s"], cols["regions"]) == (1.5, 12.5, None)
    assert "team" not in cols  # the axis' own string stays in the row
    # a file's team (no axis): the rows name it as the axis would
    assert {k: flight_columns(result, team=False)[k] for k in ("team", "vehicles")} == \
        {"team": "q1@r5,q2@r3,q3@r4", "vehicles": 3}


def test_the_synthesis_of_a_team_row_gives_its_cost_and_a_persistent_row_its_gap():
    import dataclasses

    from quadlab import load_environment, synthesize
    from quadlab.campaign.engine import synthesize_once

    env = load_environment(SURVEILLANCE)
    makespan = dataclasses.replace(env, cost="makespan")
    s = synthesize_once(makespan, env.mission, "worst-case", None, team="q1@r5,q2@r3")
    direct = synthesize(env, team="q1@r5,q2@r3", cost="makespan").summary()["worst_case_makespan"]
    assert s.error is None and s.figures() == {"worst_case_distance": None, "worst_case_makespan": pytest.approx(direct)}
    s = synthesize_once(env, env.mission, "worst-case", None, team="q1@r5,q2@r3")
    assert s.figures() == {"worst_case_distance": pytest.approx(synthesize(env, team="q1@r5,q2@r3").minmax_policy.worst_case)}
    s = synthesize_once(env, PERSISTENT, "worst-case", None)
    assert s.persistent and s.figures() == {"worst_case_distance": None,
                                            "worst_case_gap": pytest.approx(synthesize(env, PERSISTENT).worst_case_gap)}
    s = synthesize_once(env, "G F rwd1", "worst-case", None)  # the adversary shows rwd2 at r1 for ever
    assert s.error.startswith("no policy guarantees the mission 'G F rwd1'") and s.figures()["worst_case_gap"] is None
