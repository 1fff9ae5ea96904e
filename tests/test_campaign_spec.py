"""The campaign file: validation, expansion, the output folder rules, the dataset
and the report, without a cluster (fast)."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import pytest

from quadlab.campaign import COLUMNS, CampaignError, CampaignSpecError, load_spec, parse_spec, read_rows, run_campaign
from quadlab.campaign.dataset import DatasetWriter, error_row, finished_flights
from quadlab.campaign.report import summarize, summary_markdown, wilson_interval, write_report
from quadlab.cli import main

from conftest import ROOT, SURVEILLANCE  # noqa: E402
SURVEILLANCE = str(SURVEILLANCE)


def spec_of(**fields):
    data = {"name": "t", "environments": [SURVEILLANCE], **fields}
    return parse_spec(data, source="t.yaml", base=ROOT)


def write_spec(tmp_path, text: str) -> Path:
    p = tmp_path / "spec.yaml"
    p.write_text(text, encoding="utf-8")
    return p


def test_expansion_order_and_count_match_a_direct_product():
    spec = spec_of(missions=["F rwd1", "F rwd3"], controllers=["pid", "lqr"],
                   projector=["adversary", {"random": 3}, {"sample": 2}],
                   faults={"dropout": [0.0, 0.1], "noise": [0.001, 0.002, 0.003], "gust": ["none", [28, 1, 0, 0.3]]})
    rows = spec.flights()
    assert spec.count() == len(rows) == 2 * 2 * (1 + 3 + 2) * 2 * 3 * 2
    assert [r["flight"] for r in rows] == list(range(len(rows)))
    # an independent enumeration: the axes nested in the documented order, faults as written
    projectors = [("adversary", 0)] + [("random", k) for k in range(3)] + [("sample", k) for k in range(2)]
    expected = [(m, c, p, s, d, n, g) for m, c, (p, s), d, n, g in itertools.product(
        ["F rwd1", "F rwd3"], ["pid", "lqr"], projectors, [0.0, 0.1], [0.001, 0.002, 0.003], [None, "28,1,0,0.3"])]
    got = [(r["mission"], r["controller"], r["projector"], r["seed"], r["dropout"], r["noise"], r["gust"]) for r in rows]
    assert got == expected
    assert {r["latency"] for r in rows} == {0.0} and {r["objective"] for r in rows} == {"worst-case"}
    assert {r["budget"] for r in rows} == {None}
    assert list(rows[0]) == ["flight", "environment", "mission", "objective", "budget", "controller", "projector",
                             "noise", "dropout", "latency", "gust", "seed"]


def test_defaults_are_those_of_quadlab_simulate():
    (row,) = spec_of().flights()
    assert row == {"flight": 0, "environment": SURVEILLANCE, "mission": "file", "objective": "worst-case",
                   "budget": None, "controller": "pid", "projector": "adversary", "noise": 0.0005, "dropout": 0.0,
                   "latency": 0.0, "gust": None, "seed": 0}


def test_generated_environments_expand_by_seed():
    spec = spec_of(environments=[SURVEILLANCE, {"generate": "city", "regions": 5, "obstacles": 2, "seeds": [0, 1]}],
                   missions=["F p1"])
    names = [e.name for e in spec.environments]
    assert names == ["surveillance", "city-r5-o2-s0", "city-r5-o2-s1"]
    assert spec.count() == 3


@pytest.mark.parametrize("fields, message", [
    ({"speed": 1}, "t.yaml: speed: unknown key"),
    ({"controllers": ["pid", "mpc"]}, "t.yaml: controllers[1]: unknown controller 'mpc'"),
    ({"controllers": []}, "t.yaml: controllers: expected a non-empty list"),
    ({"controllers": ["pid", "pid"]}, "t.yaml: controllers: a value is repeated"),
    ({"projector": ["adversary", {"random": 0}]}, "t.yaml: projector[1].random: must be between 1"),
    ({"projector": ["oracle"]}, "t.yaml: projector[0]: expected adversary, {random: N} or {sample: N}"),
    ({"faults": {"noise": [0.001, -1]}}, "t.yaml: faults.noise[1]: must be >= 0"),
    ({"faults": {"dropout": [1.5]}}, "t.yaml: faults.dropout[0]: must be <= 0.99"),
    ({"faults": {"noise": ["lots"]}}, "t.yaml: faults.noise[0]: expected a number"),
    ({"faults": {"gust": [[28, 1, 0]]}}, "t.yaml: faults.gust[0]: expected none or [start, duration, fx, fy]"),
    ({"faults": {"gust": [[28, -1, 0, 0]]}}, "t.yaml: faults.gust[0]: gust.duration must be > 0"),
    ({"faults": {"wind": [1]}}, "t.yaml: faults.wind: unknown key"),
    ({"faults": [1]}, "t.yaml: faults: expected a mapping"),
    ({"objective": "fastest"}, "t.yaml: objective: unknown objective 'fastest'"),
    ({"budget": [8.0]}, "t.yaml: budget: is only used with objective: budget"),
    ({"timeout_s": 0}, "t.yaml: timeout_s: must be > 0"),
    ({"missions": [""]}, "t.yaml: missions[0]: expected a non-empty string"),
    ({"environments": ["nowhere.yaml"]}, "t.yaml: environments[0]: no such environment file 'nowhere.yaml'"),
    ({"environments": [{"generate": "maze"}]}, "t.yaml: environments[0].generate: expected one of city, random"),
    ({"environments": [{"generate": "city", "regions": "many"}]}, "t.yaml: environments[0].regions: expected an integer"),
    ({"environments": [{"generate": "city", "size": 3}]}, "t.yaml: environments[0].size: unknown key"),
    ({"environments": [SURVEILLANCE, SURVEILLANCE]}, "t.yaml: environments[1]: environment 'surveillance' is already"),
    ({"environments": []}, "t.yaml: environments: expected a non-empty list"),
    ({"name": "a b"}, "t.yaml: name: expected a name"),
])
def test_bad_fields_are_one_line_naming_the_field(fields, message):
    with pytest.raises(CampaignSpecError) as info:
        spec_of(**fields)
    assert str(info.value).startswith(message), str(info.value)
    assert "\n" not in str(info.value)


def test_duplicate_keys_are_errors(tmp_path):
    pytest.importorskip("quadlab.io.reading")  # the strict YAML reader (issue 8)
    with pytest.raises(CampaignSpecError, match="spec.yaml: line 2, column 1: invalid YAML: duplicate key 'name'"):
        load_spec(write_spec(tmp_path, f"name: a\nname: b\nenvironments: [{SURVEILLANCE}]\n"))


def test_bad_files(tmp_path):
    with pytest.raises(CampaignSpecError, match="expected a mapping"):
        load_spec(write_spec(tmp_path, "- 1\n"))
    with pytest.raises(CampaignSpecError, match="no such file"):
        load_spec(tmp_path / "missing.yaml")
    with pytest.raises(CampaignSpecError, match="environments: missing"):
        load_spec(write_spec(tmp_path, "name: a\n"))


def test_file_mission_on_a_generated_city_is_an_error_naming_the_field(tmp_path):
    spec = load_spec(write_spec(tmp_path, "name: c\nenvironments:\n  - {generate: city, regions: 5, obstacles: 2}\n"))
    with pytest.raises(CampaignSpecError, match=r"spec.yaml: missions\[0\]: 'file', but environment city-r5-o2-s0 "
                                                "has no mission"):
        run_campaign(spec, tmp_path / "out")
    assert not (tmp_path / "out").exists()  # nothing written


def test_dry_run_prints_the_expansion_and_the_count(tmp_path, capsys):
    p = write_spec(tmp_path, f"name: d\nenvironments: [{SURVEILLANCE}]\ncontrollers: [pid, lqr]\n"
                             "projector: [adversary, {random: 2}]\n")
    assert main(["campaign", str(p), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[-1] == "d: 6 flights"
    assert out[0].startswith("flight=0 environment=") and "controller=pid projector=adversary" in out[0]
    assert "flight=5" in out[5] and "controller=lqr projector=random" in out[5] and "seed=1" in out[5]
    assert not (tmp_path / "o").exists()
    assert main(["campaign", str(p), "--out", str(tmp_path / "o"), "--dry-run", "--limit", "2"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "d: 6 flights, 2 with --limit 2"


def test_output_folder_rules(tmp_path, capsys):
    p = write_spec(tmp_path, f"name: r\nenvironments: [{SURVEILLANCE}]\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "something").write_text("x")
    assert main(["campaign", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"quadlab: {out}: the output folder is not empty") and len(err.strip().splitlines()) == 1
    assert main(["campaign", str(p), "--out", str(out), "--resume"]) == 2
    assert "no campaign to resume there" in capsys.readouterr().err
    # --limit 0 writes the campaign's metadata and flies nothing (no cluster either)
    fresh = tmp_path / "fresh"
    r = run_campaign(p, fresh, limit=0)
    assert r.total == 0 and r.done == 0
    meta = json.loads((fresh / "campaign.json").read_text())
    assert meta["name"] == "r" and len(meta["digest"]) == 64 and meta["flights"] == 1
    assert (fresh / "spec.yaml").read_text() == p.read_text()
    assert run_campaign(p, fresh, limit=0, resume=True).total == 0  # same spec: fine
    p.write_text(p.read_text() + "controllers: [lqr]\n")
    with pytest.raises(CampaignError, match="changed since the campaign started"):
        run_campaign(p, fresh, resume=True)
    assert main(["campaign", str(p), "--out", str(tmp_path / "x"), "--workers", "0"]) == 2
    assert "--workers must be between 1" in capsys.readouterr().err


# --------------------------------------------------------------------------- dataset and report


def _row(n, **kw):
    params = {"flight": n, "environment": "e.yaml", "mission": "F a", "objective": "worst-case", "budget": None,
              "controller": "pid", "projector": "random", "noise": 0.001, "dropout": 0.0, "latency": 0.0,
              "gust": None, "seed": n}
    row = {name: None for name, _ in COLUMNS}
    row.update(params)
    row.update(regions=["r1", "r2"], observations=["a", "b"], accepted=True, success=True, planned_distance=2.0,
               flown_distance=2.02, max_tracking_error=0.01, min_obstacle_clearance=0.5, min_boundary_clearance=0.4,
               entered_other_regions=[], sim_time=10.0, wall_time=0.5, failures=[], worst_case_distance=2.0,
               status="success", error=None, worker="w")
    row.update(kw)
    return row


def test_dataset_keeps_each_flight_once_and_reads_with_pandas_and_duckdb(tmp_path):
    path = tmp_path / "flights.parquet"
    w = DatasetWriter(path)
    assert w.write([_row(0), _row(1), _row(1)]) == 2
    assert w.write([_row(1), _row(2, status="failed", success=False, min_obstacle_clearance=math.inf)]) == 1
    assert DatasetWriter(path).write([_row(0), _row(2)]) == 0  # a new writer knows what is there
    assert finished_flights(path) == {0, 1, 2}
    parts = sorted(p.name for p in path.iterdir())
    assert len(parts) == 2 and all(p.startswith("part-") and p.endswith(".parquet") for p in parts)
    df = read_rows(path)
    assert list(df.columns) == [name for name, _ in COLUMNS]
    assert df["flight"].tolist() == [0, 1, 2] and df["status"].tolist() == ["success", "success", "failed"]
    assert df["min_obstacle_clearance"].isna().tolist() == [False, False, True]  # inf is null, as in --json
    assert list(df["regions"][0]) == ["r1", "r2"]
    import duckdb

    got = duckdb.sql(f"select status, count(*) from read_parquet('{path}/*.parquet') group by status order by status")
    assert got.fetchall() == [("failed", 1), ("success", 2)]


def test_wilson_interval_matches_scipy():
    from scipy.stats import binomtest

    for k, n in [(0, 5), (3, 10), (10, 10), (47, 60), (1, 1000)]:
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)


def test_summary_groups_by_each_varying_axis_and_figures_come_from_the_dataset(tmp_path):
    rows = [_row(n, controller=c, noise=z, status=s, success=s == "success")
            for n, (c, z, s) in enumerate(itertools.product(["pid", "lqr"], [0.001, 0.004], ["success", "failed"]))]
    rows.append(error_row(dict(_row(8, controller="lqr", noise=0.004)), "boom", "w"))
    out = tmp_path / "camp"
    DatasetWriter(out / "flights.parquet").write(rows)
    s = summarize(read_rows(out / "flights.parquet"))
    assert set(s) == {"all", "controller", "noise"}
    assert s["all"]["flights"] == 9 and s["all"]["success"] == 4 and s["all"]["errors"] == 1
    assert s["controller"]["lqr"]["flights"] == 5 and s["controller"]["lqr"]["success"] == 2
    assert (s["noise"]["0.004"]["low"], s["noise"]["0.004"]["high"]) == pytest.approx(wilson_interval(2, 5))
    md = summary_markdown(read_rows(out / "flights.parquet"), "camp")
    assert "## By controller" in md and "## By noise" in md and "## By dropout" not in md
    report = write_report(out)
    names = sorted(p.name for p in report["files"])
    assert names == ["flown_vs_planned.png", "success_by_noise.png", "summary.md", "tracking_error_vs_noise.png"]
    assert (out / "summary.md").read_text().startswith("# Campaign camp")
    for n in names:
        assert (out / n).stat().st_size > 1000


def test_generated_environments_are_written_and_named_in_the_rows(tmp_path):
    from quadlab import load_environment
    from quadlab.campaign.engine import prepare

    p = write_spec(tmp_path, "name: g\nenvironments:\n  - {generate: city, regions: 5, obstacles: 2, seeds: [0, 3]}\n"
                             "missions: [F p1]\n")
    out = tmp_path / "out"
    rows = prepare(load_spec(p), out).rows
    assert [r["environment"] for r in rows] == [str(out / "environments" / f"city-r5-o2-s{s}.yaml") for s in (0, 3)]
    run_campaign(p, out, limit=0)
    for r in rows:
        env = load_environment(r["environment"])
        assert len(env.regions) == 5 and env.mission is None


def test_a_flight_that_raises_is_an_error_row_not_a_crash():
    from quadlab import load_environment
    from quadlab.campaign.engine import _Synthesis, fly

    env = load_environment(SURVEILLANCE)
    (params,) = spec_of().flights()
    row, seconds = fly(_Synthesis(environment=env, graph=None, control_automaton=None, worst_case=9.6), params, None)
    assert row["status"] == "error" and row["error"].startswith("AttributeError: ")
    assert row["worst_case_distance"] == 9.6 and row["flight"] == 0 and row["regions"] is None
    bad = dict(params, noise=-1.0)
    row, _ = fly(_Synthesis(environment=env, graph=None, control_automaton=None), bad, None)
    assert row["status"] == "error" and "mocap.noise_std must be >= 0" in row["error"]


def test_objective_and_budget_axes():
    spec = spec_of(objective=["worst-case", "budget", "expected-distance"], budget=[8.0, 10.0])
    rows = spec.flights()
    assert [(r["objective"], r["budget"]) for r in rows] == [("worst-case", None), ("budget", 8.0), ("budget", 10.0),
                                                            ("expected-distance", None)]
    with pytest.raises(CampaignSpecError, match="t.yaml: budget: missing: objective 'budget' needs a budget"):
        spec_of(objective="budget")


def test_a_flight_with_another_objective_is_synthesised_with_it():
    from quadlab import load_environment
    from quadlab.campaign.engine import synthesize_once

    env = load_environment(ROOT / "data" / "surveillance_probabilistic.yaml")
    s = synthesize_once(env, env.mission, "budget", 12.0)
    assert s.error is None and s.worst_case == pytest.approx(9.630867236509015)
    bad = synthesize_once(env, env.mission, "budget", None)
    assert bad.error is not None and bad.control_automaton is None
