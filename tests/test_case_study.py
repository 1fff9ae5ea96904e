"""The main job (``quadlab mission``) and a real browser check of its meshcat
animations in headless Chromium."""

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.drake

from quadlab.cli import main  # noqa: E402


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    out = tmp_path_factory.mktemp("mission")
    code = main(["mission", "--out", str(out), "--controllers", "pid"])
    return code, out, json.loads((out / "summary.json").read_text())


def test_mission_writes_every_output(mission):
    code, out, summary = mission
    assert code == 0
    for name in ["fig1_environment.png", "fig2_environment_graph.png", "fig4_trajectories.png", "configuration_space.png",
                 "value_iteration.png", "run1.html", "run2.html", "adversary.html", "quadlab_policy.m", "policy.json", "policy.py"]:
        assert (out / name).stat().st_size > 1000, name
    assert round(summary["synthesis"]["worst_case_distance"], 3) == 9.631
    assert summary["verification"]["all_accepted"]
    runs = {r["run"]: r for r in summary["runs"]}
    assert runs["run1"]["regions"] == ["r5", "r1", "r5"]
    assert runs["run2"]["regions"] == ["r5", "r1", "r2", "r3", "r5"]
    assert runs["adversary"]["planned_distance"] == pytest.approx(summary["synthesis"]["worst_case_distance"])
    for r in runs.values():
        assert r["accepted"] and not r["failures"]
        assert abs(r["flown_distance"] - r["planned_distance"]) <= 0.05 * r["planned_distance"]


def _chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _screenshot(browser, html: Path, budget_ms: int, png: Path):
    profile = tempfile.mkdtemp(prefix="quadlab-chromium-")
    try:
        subprocess.run(
            [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={profile}", f"--screenshot={png}", "--window-size=1000,700",
             f"--virtual-time-budget={budget_ms}", html.as_uri()],
            capture_output=True, timeout=180, check=False,
        )
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def _colour_pixels(img, rgb, tol=40):
    return int((np.abs(img - np.array(rgb)).max(axis=2) < tol).sum())


def test_meshcat_animation_renders_and_shows_the_projector(mission, tmp_path):
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI") == "true":
            pytest.fail("Chromium is missing in CI (.ci/run installs Debian's chromium)")
        pytest.skip("headless Chromium is not installed (apt-get install chromium)")
    _, out, summary = mission
    run2 = next(r for r in summary["runs"] if r["run"] == "run2")
    # the projector shows rwd1 (green) at r1 until the quadrotor senses rwd2 (cyan) there
    t_sense = next(t for t, kind, detail in run2["events"] if kind == "sense" and detail == "r1:rwd2")
    before = _screenshot(browser, out / "run2.html", int((t_sense - 4.0) * 1000), tmp_path / "before.png")
    after = _screenshot(browser, out / "run2.html", int((t_sense + 6.0) * 1000), tmp_path / "after.png")
    for img in (before, after):
        assert img.shape == (700, 1000, 3)
        # a rendered scene, not a blank or single-colour page
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
        assert img.std() > 10
    green = (0, 200, 0)
    assert _colour_pixels(before, green) > 100
    assert _colour_pixels(after, green) < _colour_pixels(before, green) / 10
    assert np.abs(before - after).max(axis=2).astype(bool).sum() > 500  # the quadrotor moved


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_command_json(capsys, tmp_path):
    html = tmp_path / "run1.html"
    code, out, err = _cli(capsys, "simulate", "data/surveillance.yaml", "--observe", "base,rwd1,base", "--controller", "lqr",
                          "--html", str(html), "--json")
    assert code == 0, err
    data = json.loads(out)
    for key in ["regions", "observations", "accepted", "planned_distance", "flown_distance", "max_tracking_error",
                "min_obstacle_clearance", "entered_other_regions", "sim_time", "wall_time"]:
        assert key in data
    assert data["regions"] == ["r5", "r1", "r5"] and data["accepted"]
    assert data["planned_distance"] == pytest.approx(3.0)
    assert data["max_tracking_error"] < 0.05
    assert html.stat().st_size > 100_000


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--observe", "base,dmg1"], "cannot be shown at region r1"),
        (["--observe", "base,rwd2"], "ran out"),
        (["--observe", "base,rwd1,base", "--speed", "-1"], "speed"),
        (["--observe", "base,rwd1,base", "--speed", "50"], "speed"),
        (["--observe", "base,rwd1,base", "--gust", "1,2,3"], "--gust"),
        (["--observe", "base,rwd1,base", "--dropout", "1.5"], "dropout"),
    ],
)
def test_simulate_bad_input_is_status_2(capsys, argv, message):
    code, out, err = _cli(capsys, "simulate", "data/surveillance.yaml", *argv)
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_simulate_unknown_controller(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "data/surveillance.yaml", "--observe", "base,rwd1,base", "--controller", "mpc"])
    assert exc.value.code == 2
    assert "invalid choice: 'mpc'" in capsys.readouterr().err
