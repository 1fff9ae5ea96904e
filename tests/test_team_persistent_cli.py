"""Persistent team missions on the command line and in the exports (issue 17 with issue 16's missions)."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys

import pytest
from conftest import SURVEILLANCE
from test_team_cli import check_hostile_exports, one_line_error

from quadlab import synthesize
from quadlab.controller.team_control import round_key
from quadlab.controller.team_exports import TEAM_FORMAT, export_team_json, export_team_matlab, export_team_python

TEAM = "q1@r5,q2@r3"
MISSION = "G F rwd3 & G F base"


def test_synthesize_prints_the_team_and_its_gap(cli):
    d = json.loads(cli("synthesize", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--json").out)
    s = synthesize(SURVEILLANCE, MISSION, team=TEAM)
    assert d == json.loads(json.dumps(s.summary()))
    assert d["team"] == ["q1", "q2"] and d["cost"] == "total-distance" and d["mission_class"] == "persistent"
    assert d["worst_case_gap"] == round(s.worst_case_gap, 9) and set(d["first_action"]) == {"q1", "q2"}
    assert d["sizes"]["team"]["positions"] == s.structure.number_of_classes
    one = json.loads(cli("synthesize", SURVEILLANCE, "--formula", MISSION, "--json").out)
    assert d["worst_case_gap"] < one["worst_case_gap"]
    alone = json.loads(cli("synthesize", SURVEILLANCE, "--formula", MISSION, "--team", "q1@r5", "--json").out)
    assert alone == {**one, "team": ["q1"], "cost": "total-distance"}
    text = cli("synthesize", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--cost", "makespan").out
    m = synthesize(SURVEILLANCE, MISSION, team=TEAM, cost="makespan")
    assert "team: q1@r5, q2@r3 (cost: makespan" in text and f"worst-case gap = {m.worst_case_gap:.3f} m (makespan)" in text


def test_run_plays_rounds_for_n_visits(cli):
    adv = json.loads(cli("run", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--adversary", "--visits", "9",
                         "--json").out)
    s = synthesize(SURVEILLANCE, MISSION, team=TEAM)
    assert len(adv["rounds"]) == 9 and adv["vehicles"] == ["q1", "q2"] and adv["accepted"] is None
    assert max(adv["gaps"]) <= s.worst_case_gap + 1e-9 and adv["cost"] == "total-distance"
    rounds = "/".join(",".join(f"{v}={x['observe']}" for v, x in rnd.items() if x["observe"] is not None)
                      for rnd in adv["rounds"])
    again = json.loads(cli("run", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--observe", rounds, "--json").out)
    assert again == adv
    one_line_error(cli("run", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--observe", "q1=base,q2=rwd3/q2=rwd3"),
                   "--observe: round 2: the environment can show one of")
    one_line_error(cli("run", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--observe", "base,rwd3"),
                   "--observe: a team of 2 reads rounds")
    one_line_error(cli("run", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--adversary"), "--visits")
    sample = json.loads(cli("run", "data/surveillance_probabilistic.yaml", "--formula", MISSION, "--team", TEAM,
                            "--objective", "max-probability", "--sample", "3", "--visits", "20", "--json").out)
    assert len(sample["rounds"]) == 20 and sample["gaps"]


def test_refusals_name_the_option(cli, tmp_path):
    game = tmp_path / "game.yaml"  # r4 adversarial, the others probabilistic or deterministic
    game.write_text(open("data/surveillance_probabilistic.yaml").read().replace("properties: {rwd2: 0.8, dmg2: 0.2}",
                                                                                 "properties: [rwd2, dmg2]"))
    one_line_error(cli("synthesize", "data/surveillance_probabilistic.yaml", "--formula", MISSION, "--team", TEAM,
                       "--cost", "makespan", "--objective", "max-probability"), "--cost: the makespan cost applies")
    one_line_error(cli("synthesize", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--optimise", "rwd9"),
                   "--optimise: 'rwd9' is not the g")
    res = cli("synthesize", SURVEILLANCE, "--formula", "G F rwd3@q3", "--team", TEAM)  # (a formula error shows the caret)
    assert res.code == 2 and res.err.startswith("quadlab: formula position 4: rwd3@q3: no vehicle 'q3' in the team")
    one_line_error(cli("synthesize", game, "--formula", MISSION, "--team", TEAM, "--objective",
                       "max-probability"), "--objective: max-probability for a team needs every region probabilistic")
    worst = json.loads(cli("synthesize", game, "--formula", MISSION, "--team", TEAM, "--json").out)
    assert worst["model"] == "game" and worst["worst_case_gap"] > 0


def _walk(C):
    """The adversary's rounds as texts, and the move the machine answers after each."""
    run = C.run(adversary=True, visits=10)
    keys = [round_key(obs, C.team.vehicles) for obs in run.observations]
    state, moves = 0, []
    for k in keys:
        state = C.options(state)[k]
        moves.append(C.row(state)["next_region"])
    return keys, moves


def test_persistent_team_exports_run_in_python_and_octave(tmp_path, cli):
    s = synthesize(SURVEILLANCE, MISSION, team=TEAM)
    C = s.control_automaton
    keys, moves = _walk(C)
    data = export_team_json(C, tmp_path / "team.json")
    assert data["format"] == TEAM_FORMAT and data["mission_class"] == "persistent" and data["optimise"] == "rwd3"
    assert data["worst_case_gap"] == round(s.worst_case_gap, 9) and all("memory" in st for st in data["states"])
    export_team_python(C, tmp_path / "pteam.py")
    code = ("import sys, json; sys.path.insert(0, sys.argv[1]); import pteam as m; m.reset(); "
            f"print(json.dumps([m.next_round(k) for k in {keys!r}]))")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == moves
    res = cli("synthesize", SURVEILLANCE, "--formula", MISSION, "--team", TEAM, "--export-json", tmp_path / "cli.json")
    assert res.code == 0 and json.loads((tmp_path / "cli.json").read_text()) == data
    octave = shutil.which("octave-cli") or shutil.which("octave")
    if octave is None:
        pytest.skip("GNU Octave is not installed")
    export_team_matlab(C, tmp_path / "pteam.m")
    script = "pteam('reset'); " + " ".join(f"n = pteam('{k}'); printf('%s|', strjoin(n, ',')); " for k in keys) + "printf('\\n');"
    res = subprocess.run([octave, "--no-gui", "--quiet", "--norc", "--eval", script], cwd=tmp_path, capture_output=True,
                         text=True, timeout=180)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "|".join(",".join(m[v] or "" for v in C.team.vehicles) for m in moves) + "|"


def test_hostile_missions_never_run_in_the_persistent_team_exports(tmp_path):
    s = synthesize(SURVEILLANCE, MISSION, team=TEAM)
    keys, _ = _walk(s.control_automaton)
    check_hostile_exports(tmp_path, keys, lambda text: dataclasses.replace(s.control_automaton, formula=text),
                          s.control_automaton, prefix="pt")


def test_simulate_takes_a_persistent_team_declared_in_the_file(cli, tmp_path):
    """Flown as --team flies it (tests/test_team_cycles.py): its scripted rounds are
    checked against the cycles before anything flies."""
    pytest.importorskip("pydrake")  # the team flight's option checks live with the team loop
    import yaml

    d = yaml.safe_load(open(SURVEILLANCE))
    d["team"] = [{"name": "q1", "initial_region": "r5"}, {"name": "q2", "initial_region": "r3"}]
    d["mission"] = MISSION
    path = tmp_path / "team.yaml"
    path.write_text(yaml.safe_dump(d))
    one_line_error(cli("simulate", path, "--cycles", "2", "--observe", "q1=base,q2=rwd3/q1=rwd1"), "--observe",
                   "ran out before pi was shown 2 times")


def test_an_unrealizable_team_mission_shows_the_counter_strategy_in_the_teams_words(cli, tmp_path):
    out = cli("synthesize", SURVEILLANCE, "--formula", "G F dmg1 & G F base", "--team", TEAM).out
    assert "no policy guarantees the mission (worst-case gap = infinity)" in out
    assert "if the start shows base with q1 at r5, q2 at r3" in out and "q1 -> r1, q2 holds: the environment shows" in out
    res = cli("synthesize", SURVEILLANCE, "--formula", "G F dmg1 & G F base", "--team", TEAM, "--export-json",
              tmp_path / "x.json")
    assert res.code == 2 and "nothing exported" in res.err and not (tmp_path / "x.json").exists()
