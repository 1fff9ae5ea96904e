"""Campaigns on real Dask clusters: a LocalCluster of 2 workers, and a ``dask
scheduler`` with two ``dask worker`` processes one of which is killed while
flights are in flight; an interrupted campaign resumed to the same dataset.

The flights are tiny (the surveillance map, ``F (rwd1 | rwd2)``: one 1.5 m
path) so that the whole file takes about two minutes.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("pydrake")
pytest.importorskip("distributed")

from quadlab.campaign import COLUMNS, read_rows, run_campaign  # noqa: E402
from quadlab.cli import main  # noqa: E402

pytestmark = [pytest.mark.drake, pytest.mark.cluster]

from conftest import ROOT, SURVEILLANCE  # noqa: E402
BIN = Path(sys.executable).parent
#: 12 flights: the short mission and an unrealizable one (error rows), 2 controllers, adversary + 2 random seeds
SPEC = f"""\
name: tiny
environments:
  - {SURVEILLANCE}
missions: ["F (rwd1 | rwd2)", "F rwd1"]
controllers: [pid, lqr]
projector: [adversary, {{random: 2}}]
faults:
  noise: [0.0005]
  gust: [none]
timeout_s: 120
"""
#: the columns that depend on where and how fast a flight ran
VOLATILE = ["wall_time", "worker"]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("spec") / "tiny.yaml"
    p.write_text(SPEC, encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def uninterrupted(spec_file, tmp_path_factory):
    """The campaign run to the end on a LocalCluster of 2 workers."""
    out = tmp_path_factory.mktemp("campaign") / "full"
    seen = []
    result = run_campaign(spec_file, out, workers=2, progress=False, on_row=seen.append)
    return out, result, seen


def _comparable(df):
    df = df.drop(columns=VOLATILE).copy()
    for c in ("regions", "observations", "entered_other_regions", "failures"):
        df[c] = df[c].map(lambda v: None if v is None else tuple(v))
    return df


def test_local_cluster_campaign(uninterrupted, spec_file):
    out, result, seen = uninterrupted
    assert result.total == result.done == 12 and result.workers == 2
    assert result.syntheses == 2  # one per distinct (environment, mission, objective, budget), not per flight
    df = read_rows(out / "flights.parquet")
    assert list(df.columns) == [name for name, _ in COLUMNS]
    assert df["flight"].tolist() == list(range(12)) and sorted(r["flight"] for r in seen) == list(range(12))
    assert df["worker"].nunique() == 2  # both workers flew
    short, unrealizable = df[df["mission"] == "F (rwd1 | rwd2)"], df[df["mission"] == "F rwd1"]
    assert (short["status"] == "success").all()
    assert [list(r) for r in short["regions"]] == [["r5", "r1"]] * 6
    assert (short["worst_case_distance"] == short["planned_distance"]).all()
    # the adversary and the random replicates: seed k for the k-th replicate, 0 for the adversary
    assert short["projector"].tolist() == ["adversary", "random", "random"] * 2
    assert short["seed"].tolist() == [0, 0, 1] * 2
    assert (unrealizable["status"] == "error").all() and unrealizable["error"].str.contains("J\\* = infinity").all()
    assert unrealizable["flown_distance"].isna().all()
    # the files of the campaign folder
    assert json.loads((out / "campaign.json").read_text())["flights"] == 12
    assert (out / "spec.yaml").read_text() == SPEC


def test_a_row_flown_alone_with_quadlab_simulate_gives_the_same_numbers(uninterrupted, capsys):
    out, _, _ = uninterrupted
    df = read_rows(out / "flights.parquet")
    row = df[(df["projector"] == "random") & (df["controller"] == "lqr") & (df["status"] == "success")].iloc[-1]
    argv = ["simulate", row["environment"], "--formula", row["mission"], "--controller", row["controller"],
            "--random", "--seed", str(row["seed"]), "--noise", str(row["noise"]), "--dropout", str(row["dropout"]),
            "--latency", str(row["latency"]), "--json"]
    assert main(argv) == 0
    alone = json.loads(capsys.readouterr().out)
    for key in ("regions", "observations", "accepted", "planned_distance", "flown_distance", "max_tracking_error",
                "min_obstacle_clearance", "min_boundary_clearance", "sim_time"):
        assert (list(row[key]) if key in ("regions", "observations") else row[key]) == alone[key], key


def test_campaign_report_redraws_from_the_dataset_alone(uninterrupted, capsys, tmp_path):
    out, _, _ = uninterrupted
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "flights.parquet").mkdir()
    for part in (out / "flights.parquet").iterdir():
        (copy / "flights.parquet" / part.name).write_bytes(part.read_bytes())
    assert main(["campaign-report", str(copy)]) == 0
    printed = capsys.readouterr().out
    assert "## By mission" in printed and "## By controller" in printed and "## By projector" in printed
    assert {p.name for p in copy.iterdir()} == {"flights.parquet", "summary.md", "flown_vs_planned.png",
                                                 "tracking_error_vs_noise.png"}
    assert main(["campaign-report", str(tmp_path / "nothing")]) == 2


def test_interrupted_then_resumed_equals_uninterrupted(uninterrupted, spec_file, tmp_path, capsys):
    out_full, _, _ = uninterrupted
    out = tmp_path / "interrupted"
    proc = subprocess.Popen([str(BIN / "quadlab"), "campaign", str(spec_file), "--out", str(out), "--workers", "2",
                             "--no-progress"], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # Ctrl-C once some rows are saved
            parts = list((out / "flights.parquet").glob("part-*.parquet")) if (out / "flights.parquet").is_dir() else []
            if len(parts) >= 2 or proc.poll() is not None:
                break
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "interrupted after" in err and "--resume" in err
    saved = read_rows(out / "flights.parquet")
    assert 2 <= len(saved) < 12 and saved["flight"].is_unique
    # the command: status 0 although 6 rows are errors (the summary says so)
    assert main(["campaign", str(spec_file), "--out", str(out), "--resume", "--workers", "2", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert f"{12 - len(saved)} flown now" in printed and f"{len(saved)} from before" in printed
    assert "12 flights: 6 successful, 0 failed, 6 errors." in printed
    resumed = _comparable(read_rows(out / "flights.parquet"))
    full = _comparable(read_rows(out_full / "flights.parquet"))
    import pandas.testing

    pandas.testing.assert_frame_equal(resumed, full)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_scheduler_and_workers_survive_a_killed_worker(spec_file, tmp_path, uninterrupted):
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []

    def start(*argv):
        p = subprocess.Popen([str(BIN / "dask"), *argv], env=_env(), stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True)
        procs.append(p)
        return p

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
        workers = [start("worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                         "--no-dashboard", "--name", f"w{k}") for k in range(2)]
        with Client(address, timeout="60s") as c:
            c.wait_for_workers(2, timeout=90)
        killed = []

        def kill_one(row):
            if not killed:  # the first row is in: kill a worker while the others fly
                os.killpg(workers[0].pid, signal.SIGKILL)
                killed.append(row["flight"])

        out = tmp_path / "remote"
        result = run_campaign(spec_file, out, scheduler=address, progress=False, on_row=kill_one)
        assert killed and result.done == 12
        df = read_rows(out / "flights.parquet")
        assert df["flight"].tolist() == list(range(12))  # every row exactly once
        import pyarrow.dataset as ds

        raw = ds.dataset(out / "flights.parquet").to_table(columns=["flight"]).column("flight").to_pylist()
        assert sorted(raw) == list(range(12))  # not even a duplicate in the part files
        full = _comparable(read_rows(uninterrupted[0] / "flights.parquet"))
        import pandas.testing

        pandas.testing.assert_frame_equal(_comparable(df), full)
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


def test_the_local_cluster_listens_on_localhost_only():
    from quadlab.campaign import local_cluster

    with local_cluster(1) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert all(w.startswith("tcp://127.0.0.1:") for w in cluster.scheduler_info["workers"])
        http = [s.getsockname() for s in cluster.scheduler.http_server._sockets.values()]
        assert http and all(host == "127.0.0.1" and port != 8787 for host, port, *_ in http)


def _report_rows():
    """36 flights as a campaign stores them: 3 gusts x 2 controllers x 3 noises x 2, with one
    failed flight that aborted before its first path (planned 0 m), one failed that flew, one error."""
    import pandas as pd

    rows = []
    for i in range(36):
        gust = [None, "6,0.5,0,2.5", "6,0.5,0,3.5"][i % 3]
        row = {name: None for name, _ in COLUMNS}
        row.update(flight=i, environment="e.yaml", mission="F r1", objective="worst-case", controller=["pid", "lqr"][i % 2],
                   projector="random", noise=[0.0005, 0.002, 0.005][(i // 6) % 3], dropout=0.1, latency=0.0,
                   gust=gust, status="success", planned_distance=9.631, flown_distance=9.7,
                   max_tracking_error=0.06 if gust else 0.01)
        rows.append(row)
    rows[5].update(status="failed", planned_distance=0.0, flown_distance=0.4)
    rows[7].update(status="failed")
    rows[8].update(status="error", planned_distance=None, flown_distance=None, max_tracking_error=None)
    return pd.DataFrame(rows)


def test_report_figures_count_failed_and_errored_flights():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from quadlab.campaign.report import plot_flown_vs_planned

    fig = plot_flown_vs_planned(_report_rows())
    scatter = fig.axes[0]
    labels = scatter.get_legend_handles_labels()[1]
    assert "failed (2)" in labels and "success (33)" in labels and "error (0 of 1)" in labels
    drawn = {lab: len(c.get_offsets()) for c, lab in zip(scatter.collections, labels)}
    assert drawn["failed (2)"] == 2                           # the aborted flight (planned 0 m) is drawn too
    note = " ".join(t.get_text() for t in fig.texts)
    assert "1 error flight without a flown or planned distance" in note and "1 flight planned 0 m" in note
    assert sum(p.get_height() for p in fig.axes[1].patches) == 34   # the ratio: flights with planned > 0
    plt.close(fig)


def test_report_gust_figures_read_as_text_and_keep_gusts_apart():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from quadlab.campaign.report import plot_success_by, plot_tracking_error_vs_noise

    df = _report_rows()
    fig = plot_success_by(df, "gust")
    ticks = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert ticks == ["no gust", "(0, 2.5) N, 6-6.5 s", "(0, 3.5) N, 6-6.5 s"]
    plt.close(fig)
    fig = plot_tracking_error_vs_noise(df)
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert sorted(labels) == sorted(f"{c}, {g}" for c in ("lqr", "pid") for g in ticks)   # not pooled
    assert any("1 flight without a tracking error" in t.get_text() for t in fig.axes[0].texts)
    plt.close(fig)
