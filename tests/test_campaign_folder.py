"""Hostile campaign folders, datasets, addresses and parameters (issue 19's
second round): every case is a one-line error naming the file, the option or
the parameter, before anything is written or flown; no Dask cluster is started
here (a campaign with nothing to fly never connects)."""

from __future__ import annotations

import json
import os
import socket
import threading
import time
from pathlib import Path

import pytest
from conftest import SURVEILLANCE
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadlab.campaign import CampaignError, CampaignSpecError, parse_spec, run_campaign
from quadlab.campaign.cluster import probe_scheduler
from quadlab.campaign.dataset import DatasetError, DatasetWriter, error_row, finished_flights, read_rows
from quadlab.campaign.folder import FolderLock
from quadlab.campaign.report import markdown_text, summary_markdown, write_report
from quadlab.campaign.spec import GENERATOR_LIMITS, MAX_FLIGHTS, MAX_GENERATED_REGIONS
from quadlab.cli import main

PARAMS = {"flight": 0, "environment": "e.yaml", "mission": "F a", "objective": "worst-case", "budget": None,
          "controller": "pid", "projector": "adversary", "noise": 0.0, "dropout": 0.0, "latency": 0.0, "gust": None,
          "seed": 0}


def _spec_file(tmp_path, extra="") -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(f"name: c\nenvironments: [{SURVEILLANCE}]\nfaults: {{noise: [0.001, 0.002]}}\n{extra}")
    return p


def _started(tmp_path) -> tuple[Path, Path]:
    """A campaign folder as a run with ``limit=0`` leaves it (no flight, no cluster)."""
    spec, out = _spec_file(tmp_path), tmp_path / "out"
    run_campaign(spec, out, limit=0, progress=False)
    assert (out / "campaign.json").is_file() and (out / "flights.parquet").is_dir()
    return spec, out


def _with_row(out: Path, flight: int = 0) -> None:
    DatasetWriter(out / "flights.parquet").write([error_row({**PARAMS, "flight": flight}, "boom")])


# --------------------------------------------------------------------------- symlinks planted in the folder


@pytest.mark.parametrize("part", ["flights.parquet", "environments"])
def test_a_symlinked_part_is_refused_and_its_target_untouched(tmp_path, capsys, part):
    spec, out = _started(tmp_path)
    target = tmp_path / "elsewhere"
    target.mkdir()
    if (out / part).exists():
        os.rename(out / part, tmp_path / "moved")
    os.symlink(target, out / part)
    with pytest.raises(CampaignError, match=f"{part}: is a symlink"):
        run_campaign(spec, out, resume=True, progress=False)
    assert main(["campaign", str(spec), "--out", str(out), "--resume"]) == 2
    assert f"{part}: is a symlink" in capsys.readouterr().err
    assert list(target.iterdir()) == []


def test_generated_environments_are_never_written_through_a_symlink(tmp_path):
    spec = tmp_path / "g.yaml"
    spec.write_text("name: g\nenvironments: [{generate: city, regions: 6, obstacles: 4}]\nmissions: ['F p0']\n")
    out = tmp_path / "out"
    run_campaign(spec, out, limit=0, progress=False)
    assert [p.name for p in (out / "environments").iterdir()] == ["city-r6-o4-s0.yaml"]
    target = tmp_path / "target"
    target.mkdir()
    for p in (out / "environments").iterdir():
        p.unlink()
    (out / "environments").rmdir()
    os.symlink(target, out / "environments")
    with pytest.raises(CampaignError, match="environments: is a symlink"):
        run_campaign(spec, out, resume=True, limit=0, progress=False)
    assert list(target.iterdir()) == []


def test_a_file_symlink_in_the_folder_is_replaced_not_followed(tmp_path):
    spec, out = _started(tmp_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    os.symlink(victim, out / "summary.md")
    write_report(out)
    assert victim.read_text() == "keep me" and not (out / "summary.md").is_symlink()


@pytest.mark.parametrize("kind", ["dangling", "proc", "sys"])
def test_output_folders_that_cannot_be_one(tmp_path, capsys, kind):
    spec = _spec_file(tmp_path)
    out = {"dangling": tmp_path / "dangling", "proc": Path("/proc/quadlab-x"), "sys": Path("/sys/kernel/quadlab-x")}[kind]
    if kind == "dangling":
        os.symlink(tmp_path / "nothing", out)
    assert main(["campaign", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"quadlab: {out}") and "Traceback" not in err and len(err.splitlines()) == 1


# --------------------------------------------------------------------------- tampered datasets


def _tamper(out: Path, kind: str) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = out / "flights.parquet"
    name = parts / "part-00000007-0123abcd.parquet"
    if kind == "not parquet":
        name.write_text("PAR1 no")
    elif kind == "fifo":
        os.mkfifo(name)
    elif kind == "dangling dataset":
        os.rename(parts, out / "moved")
        os.symlink(out / "nothing", parts)
    elif kind == "no flight column":
        pq.write_table(pa.table({"x": [1]}), name)
    elif kind == "flight as text":
        table = pa.Table.from_pylist([error_row({**PARAMS, "flight": 7}, "x")]).set_column(
            0, "flight", pa.array(["7"]))
        pq.write_table(table, name)
    elif kind == "foreign name":
        _with_row(out, 3)
        first = next(p for p in parts.iterdir() if p.name.startswith("part-"))
        os.rename(first, parts / "foreign.parquet")
    elif kind == "campaign.json list":
        (out / "campaign.json").write_text("[1, 2]")


TAMPERED = ["not parquet", "fifo", "dangling dataset", "no flight column", "flight as text", "foreign name"]


@pytest.mark.parametrize("kind", TAMPERED + ["campaign.json list"])
def test_tampered_folders_are_one_line_errors_on_resume(tmp_path, capsys, kind):
    spec, out = _started(tmp_path)
    _tamper(out, kind)
    capsys.readouterr()
    assert main(["campaign", str(spec), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"quadlab: {out}") and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("kind", TAMPERED)
def test_tampered_datasets_are_one_line_errors_in_the_report(tmp_path, capsys, kind):
    _, out = _started(tmp_path)
    _with_row(out)
    _tamper(out, kind)
    capsys.readouterr()
    assert main(["campaign-report", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"quadlab: {out}") and len(err.splitlines()) == 1, err
    with pytest.raises((DatasetError, CampaignError)):
        finished_flights(out / "flights.parquet") if kind != "dangling dataset" else DatasetWriter(out / "flights.parquet")


def test_a_foreign_part_is_never_counted_as_a_flight(tmp_path):
    _, out = _started(tmp_path)
    _with_row(out, 0)
    assert len(read_rows(out / "flights.parquet")) == 1
    _tamper(out, "foreign name")
    with pytest.raises(DatasetError, match="not a part file quadlab writes"):
        read_rows(out / "flights.parquet")


def test_campaign_json_holding_a_list_in_the_report_falls_back_to_the_folder_name(tmp_path):
    _, out = _started(tmp_path)
    _tamper(out, "campaign.json list")
    assert write_report(out)["summary"].startswith("# Campaign out")


# --------------------------------------------------------------------------- one run at a time


def test_a_second_run_on_a_locked_folder_is_refused_before_it_flies(tmp_path, capsys):
    spec, out = _started(tmp_path)
    with FolderLock(out):
        with pytest.raises(CampaignError, match="another run of the campaign is using this folder"):
            run_campaign(spec, out, resume=True, workers=1, progress=False)
        assert main(["campaign", str(spec), "--out", str(out), "--resume", "--workers", "1"]) == 2
        assert "another run" in capsys.readouterr().err
    with FolderLock(out):  # released by the refused runs and by the first holder
        pass
    assert finished_flights(out / "flights.parquet") == set()


def test_the_lock_is_not_taken_through_a_symlink(tmp_path):
    _, out = _started(tmp_path)
    (out / ".campaign.lock").unlink()
    os.symlink(tmp_path / "elsewhere", out / ".campaign.lock")
    with pytest.raises(CampaignError, match="cannot lock"):
        FolderLock(out).__enter__()
    assert not (tmp_path / "elsewhere").exists()


# --------------------------------------------------------------------------- the library's parameters


@pytest.mark.parametrize("kw, message", [
    ({"workers": -1}, "workers must be between 1 and 1024"), ({"workers": 0}, "workers must be between 1 and 1024"),
    ({"workers": "2"}, "workers must be between 1 and 1024"), ({"workers": True}, "workers must be between"),
    ({"client": "x"}, "client must be a distributed.Client"), ({"limit": -1}, "limit must be a whole number"),
    ({"scheduler": 8786}, "scheduler must be an address"),
    ({"scheduler": "tcp://127.0.0.1:99999"}, "port 99999 is not a port"),
    ({"scheduler": "tls://127.0.0.1:8786"}, "only tcp://"), ({"scheduler": "ucx://127.0.0.1:8786"}, "only tcp://"),
])
def test_bad_parameters_are_refused_at_once_and_write_nothing(tmp_path, kw, message):
    spec, out = _spec_file(tmp_path), tmp_path / "out"
    t0 = time.perf_counter()
    with pytest.raises(CampaignError, match=message):
        run_campaign(spec, out, progress=False, **kw)
    assert time.perf_counter() - t0 < 5 and not out.exists()


def test_api_errors_name_parameters_and_the_command_its_options(tmp_path, capsys):
    spec, out = _started(tmp_path)
    with pytest.raises(CampaignError) as exc:
        run_campaign(spec, out, progress=False)
    assert "resume=True" in str(exc.value) and "--resume" not in str(exc.value)
    from quadlab.cli._common import message_of

    assert "--resume" in message_of(exc.value) and "resume=True" not in message_of(exc.value)
    assert main(["campaign", str(spec), "--out", str(out)]) == 2
    assert "give --resume" in capsys.readouterr().err


def _server(reply: bytes | None):
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()

    def serve():
        try:
            conn, _ = srv.accept()
        except OSError:
            return
        with conn:
            if reply is not None:
                conn.sendall(reply)
            time.sleep(3)

    threading.Thread(target=serve, daemon=True).start()
    return srv, f"tcp://127.0.0.1:{srv.getsockname()[1]}"


@pytest.mark.parametrize("reply, message", [(b"SSH-2.0-OpenSSH_9.6\r\n", "does not speak Dask"),
                                            (None, "did not greet like a Dask scheduler"),
                                            (b"\x00" * 8, "does not speak Dask")])
def test_a_server_that_is_not_dask_is_refused_naming_the_address(reply, message):
    srv, address = _server(reply)
    with srv, pytest.raises(CampaignError, match=message) as exc:
        probe_scheduler(address, timeout=1.0)
    assert address in str(exc.value)


def test_a_dead_scheduler_fails_at_once_and_leaves_nothing(tmp_path, capsys):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    spec, out = _spec_file(tmp_path), tmp_path / "out"
    t0 = time.perf_counter()
    assert main(["campaign", str(spec), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    assert time.perf_counter() - t0 < 8
    assert f"127.0.0.1:{port}" in capsys.readouterr().err
    assert not out.exists()


# --------------------------------------------------------------------------- limits before the work


def test_the_flight_limit_is_reachable_and_the_dry_run_streams(tmp_path, capsys):
    seeds = MAX_FLIGHTS // 4
    data = {"name": "big", "environments": [str(SURVEILLANCE)], "controllers": ["pid", "lqr"],
            "projector": [{"random": seeds}], "faults": {"noise": [0.001, 0.002]}}
    spec = parse_spec(data, "big.yaml", ".")
    assert spec.count() == MAX_FLIGHTS
    rows = spec.iter_flights()
    assert next(rows)["flight"] == 0 and not isinstance(rows, list)
    p = tmp_path / "big.yaml"
    p.write_text(json.dumps(data))
    t0 = time.perf_counter()
    assert main(["campaign", str(p), "--out", str(tmp_path / "out"), "--dry-run", "--limit", "3"]) == 0
    assert time.perf_counter() - t0 < 30
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 4 and out[-1] == f"big: {MAX_FLIGHTS} flights, 3 with --limit 3"
    with pytest.raises(CampaignSpecError, match="more than the limit"):
        parse_spec({**data, "projector": [{"random": seeds + 1}]}, "big.yaml", ".")


def test_generated_environments_are_bounded_before_they_are_generated(tmp_path):
    for kind, (regions, obstacles) in GENERATOR_LIMITS.items():
        for key, value in (("regions", regions + 1), ("obstacles", obstacles + 1)):
            with pytest.raises(CampaignSpecError, match=f"{key}: must be between"):
                parse_spec({"name": "g", "environments": [{"generate": kind, key: value}], "missions": ["F p0"]},
                           "g.yaml", ".")
    seeds = MAX_GENERATED_REGIONS // GENERATOR_LIMITS["city"][0] + 1
    t0 = time.perf_counter()
    with pytest.raises(CampaignSpecError, match="regions in all"):
        parse_spec({"name": "g", "missions": ["F p0"], "environments": [
            {"generate": "city", "regions": GENERATOR_LIMITS["city"][0], "obstacles": 100,
             "seeds": list(range(seeds))}]}, "g.yaml", ".")
    assert time.perf_counter() - t0 < 1


def test_a_generated_city_at_the_limit_dry_runs_in_seconds(tmp_path, capsys):
    regions, obstacles = GENERATOR_LIMITS["city"]
    spec = tmp_path / "g.yaml"
    spec.write_text(f"name: g\nenvironments: [{{generate: city, regions: {regions}, obstacles: {obstacles}}}]\n"
                    "missions: ['F p0']\n")
    t0 = time.perf_counter()
    assert main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    assert time.perf_counter() - t0 < 60
    assert capsys.readouterr().out.splitlines()[-1] == "g: 1 flights"


@pytest.mark.parametrize("faults", [{"noise": [0.001, 0.001]}, {"gust": ["none", None]}, {"dropout": [0, 0.0]},
                                    {"gust": [[1, 1, 0, 0.3], [1.0, 1, 0, 0.3]]}])
def test_a_repeated_fault_value_is_refused_like_a_repeated_mission(faults):
    with pytest.raises(CampaignSpecError, match="a value is repeated"):
        parse_spec({"name": "x", "environments": [str(SURVEILLANCE)], "faults": faults}, "x.yaml", ".")


@pytest.mark.parametrize("data", [{"projector": ["adversary", "adversary"]},
                                  {"projector": [{"random": 2}, {"random": 3}]},
                                  {"objective": "budget", "budget": [8, 8.0]}])
def test_repeated_projectors_and_budgets_are_refused(data):
    with pytest.raises(CampaignSpecError, match="already given|a value is repeated"):
        parse_spec({"name": "x", "environments": [str(SURVEILLANCE)], **data}, "x.yaml", ".")


# --------------------------------------------------------------------------- Markdown


HOSTILE_MARKDOWN = ["<img src=x onerror=alert(1)>", "[c](javascript:alert(1))", "![i](http://x/y.png)",
                    "a | b", "`code`", "**b** _i_ ~~s~~", "<script>x</script>", "&lt;", "line\nbreak", "\\[x]"]


def _inert(md: str) -> None:
    """No tag, no link, image, code span or emphasis can start in ``md``."""
    assert "<" not in md and ">" not in md
    for i, c in enumerate(md):
        if c in "[]`*_~|!":
            assert i > 0 and md[i - 1] == "\\" and (i < 2 or md[i - 2] != "\\"), (md, i)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(text=st.text(max_size=40) | st.sampled_from(HOSTILE_MARKDOWN))
def test_markdown_text_is_inert(text):
    md = markdown_text(text)
    assert "\n" not in md
    # every special character is escaped, and an escaping backslash is itself escaped
    stripped = md.replace("\\\\", "")
    _inert(stripped)


@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(HOSTILE_MARKDOWN), mission=st.sampled_from(HOSTILE_MARKDOWN),
       env=st.sampled_from(HOSTILE_MARKDOWN))
def test_the_summary_carries_no_markup_from_the_input(name, mission, env):
    import pandas as pd

    rows = [error_row({**PARAMS, "flight": k, "mission": m, "environment": e}, "x")
            for k, (m, e) in enumerate([(mission, env), ("F a", "e.yaml")])]
    md = summary_markdown(pd.DataFrame(rows), name)
    for text in (name, mission, env):
        assert markdown_text(text) in md
        if any(c in text for c in "<[`"):
            assert text not in md


def test_campaign_report_escapes_a_tampered_name(tmp_path):
    _, out = _started(tmp_path)
    meta = json.loads((out / "campaign.json").read_text())
    meta["name"] = "<img src=x onerror=alert(1)>[c](javascript:alert(1))"
    (out / "campaign.json").write_text(json.dumps(meta))
    text = write_report(out)["summary"]
    assert text.splitlines()[0] == "# Campaign &lt;img src=x onerror=alert(1)&gt;\\[c\\](javascript:alert(1))"
