"""The main job (``quadlab mission``): the computation, the files and the
printing kept apart; unusual environments; and a real browser check of its
meshcat animations in headless Chromium."""

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import SURVEILLANCE

from quadlab.case_study import compute_case_study, write_case_study
from quadlab.errors import UnrealizableError
from quadlab.cli import main

pytestmark = pytest.mark.drake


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
            capture_output=True, timeout=600, check=False,   # a loaded machine renders slowly
        )
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def test_meshcat_animation_renders_and_shows_the_projector(mission, tmp_path):
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI") == "true":
            pytest.fail("Chromium is missing in CI (.ci/run installs Debian's chromium)")
        pytest.skip("headless Chromium is not installed (apt-get install chromium)")
    _, out, summary = mission
    run2 = next(r for r in summary["runs"] if r["run"] == "run2")
    # the projector shows rwd2 (cyan) at r1 when the quadrotor senses it there
    t_sense = next(t for t, kind, detail in run2["events"] if kind == "sense" and detail == "r1:rwd2")
    before = _screenshot(browser, out / "run2.html", int((t_sense - 4.0) * 1000), tmp_path / "before.png")
    after = _screenshot(browser, out / "run2.html", int((t_sense + 6.0) * 1000), tmp_path / "after.png")
    for img in (before, after):
        assert img.shape == (700, 1000, 3)
        # a rendered scene, not a blank or single-colour page
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
        assert img.std() > 10
    # r1 is "not yet sensed" (neutral grey, not its first property's green) until it is sensed as rwd2:
    # then it is cyan, however meshcat's lights brighten it; before, only the legend's swatches have those hues
    def hue_pixels(img, hue):
        r, g, b = img[..., 0], img[..., 1], img[..., 2]
        mask = ((g - r > 30) & (b - r > 30) & (np.abs(g - b) < 25)) if hue == "cyan" else ((g - r > 60) & (g - b > 60))
        return int(mask.sum())

    swatch = 20 * 20                                       # at most one legend swatch of each colour
    assert hue_pixels(before, "green") <= swatch and hue_pixels(after, "green") <= swatch
    assert hue_pixels(before, "cyan") <= swatch < hue_pixels(after, "cyan") - 1000
    assert np.abs(before - after).max(axis=2).astype(bool).sum() > 500  # the quadrotor moved


def test_meshcat_pages_carry_a_caption_and_the_colour_legend(mission):
    from quadlab import load_environment
    from quadlab.viz.palette import NOT_SENSED, property_colors

    _, out, summary = mission
    env = load_environment(SURVEILLANCE)
    for row in summary["runs"]:
        page = (out / f"{row['run']}.html").read_text(encoding="utf-8")
        caption = page.split('class="quadlab-caption"', 1)[1].split("</div>", 1)[0]
        # which run, which controller, what was observed
        assert "flown by pid" in caption and " ".join(row["observations"]) in caption, caption
        legend = page.split('class="quadlab-legend"', 1)[1].split("</span></div></div>", 1)[0]
        for prop, colour in property_colors(env).items():
            assert prop in legend and colour in legend, prop
        assert "not yet sensed" in legend and NOT_SENSED in legend and "ground track" in legend


def test_simulate_command_json(cli, tmp_path):
    html = tmp_path / "run1.html"
    code, out, err = cli("simulate", SURVEILLANCE, "--observe", "base,rwd1,base", "--controller", "lqr",
                         "--html", html, "--json")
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
        (["--observe", "base,rwd1,base", "--controller", "mpc"], "invalid choice: 'mpc'"),
    ],
)
def test_simulate_bad_input_is_status_2(cli, argv, message):
    code, out, err = cli("simulate", SURVEILLANCE, *argv)
    assert code == 2
    assert err.startswith("quadlab: ") and message in err.splitlines()[0]
    assert "Traceback" not in err


# ==========================================================================
# Computing, writing and printing are three steps
# ==========================================================================
def _env(tmp_path, name, mission, obstacles=True, goal_props="[goal]"):
    text = (f"name: {name}\nboundary: [[0,0],[4,0],[4,3],[0,3]]\nrobot: {{radius: 0.2, safety_margin: 0.05}}\n"
            f"initial_region: a1\nmission: {json.dumps(mission)}\nregions:\n"
            "  - {id: a1, polygon: [[0.4,0.4],[1.0,0.4],[1.0,1.0],[0.4,1.0]], properties: [base]}\n"
            "  - {id: a2, polygon: [[2.8,1.8],[3.4,1.8],[3.4,2.4],[2.8,2.4]], properties: " + goal_props + "}\n")
    if obstacles:
        text += "obstacles:\n  - {id: o1, polygon: [[1.8,0.0],[2.2,0.0],[2.2,1.2],[1.8,1.2]], height: 0.5}\n"
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def test_compute_prints_nothing_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    seen = []
    cs = compute_case_study(_env(tmp_path, "idle", "true"), on_progress=lambda cs, f: seen.append(f))
    assert capsys.readouterr() == ("", "")
    assert sorted(os.listdir(tmp_path)) == ["idle.yaml"]
    # the mission true: J* = 0, accepted at the start, nothing to fly
    assert cs.nothing_to_fly and cs.synthesis.policy.worst_case == 0 and cs.flights == []
    assert set(cs.skipped) == {"run1", "run2", "adversary"} and seen == [None]
    written = write_case_study(cs, tmp_path / "out")
    names = sorted(p.name for p in written)
    assert sorted(os.listdir(tmp_path / "out")) == names  # no temporary file left behind
    assert "fig4_trajectories.png" not in names and "summary.json" in names and "policy.json" in names
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["runs"] == []
    assert capsys.readouterr() == ("", "")


def test_unrealizable_mission_is_refused_with_the_counter_strategy(cli, tmp_path):
    env = _env(tmp_path, "hopeless", "F goal", goal_props="[goal, base]")  # a2 may always show base
    with pytest.raises(UnrealizableError) as exc:
        compute_case_study(env)
    assert "no policy guarantees" in str(exc.value) and "\n" not in str(exc.value)
    res = cli("mission", "--env", env, "--out", tmp_path / "out")
    assert res.code == 2 and res.err.startswith("quadlab: ") and "counter-strategy" in res.err.splitlines()[0]
    assert "if a1 shows base at the start" in res.err and "go to a2: the environment shows base there" in res.err
    assert not (tmp_path / "out").exists()


def test_mission_on_a_map_without_obstacles(cli, tmp_path):
    """No obstacle: the clearance is missing (None in JSON, '-' in the table), not a crash."""
    env = _env(tmp_path, "open", "F goal", obstacles=False)
    res = cli("mission", "--env", env, "--out", tmp_path / "out", "--controllers", "pid")
    assert res.code == 0, res.err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    (row,) = summary["runs"]
    assert row["run"] == "adversary" and row["regions"] == ["a1", "a2"] and row["accepted"]
    assert row["min_obstacle_clearance"] is None
    assert set(summary["skipped_runs"]) == {"run1", "run2"}
    table_line = next(line for line in res.out.splitlines() if line.startswith("adversary pid"))
    assert table_line.split()[-5] == "-"  # the clearance column
    assert (tmp_path / "out" / "adversary.html").stat().st_size > 1000
