"""Teams on the command line and in the exports (issue 17)."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys

import pytest
import yaml
from conftest import SURVEILLANCE

from quadlab import synthesize
from quadlab.errors import InputError
from quadlab.controller.team_control import TeamControlAutomaton
from quadlab.controller.team_exports import TEAM_FORMAT, export_team_json, export_team_matlab, export_team_python

TEAM = "q1@r5,q2@r3"


def one_line_error(res, *needles):
    assert res.code == 2, res
    lines = res.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("quadlab: ") and "Traceback" not in res.err, res.err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def test_synthesize_json_adds_the_team_keys(cli):
    res = cli("synthesize", SURVEILLANCE, "--team", TEAM, "--json")
    d = json.loads(res.out)
    s = synthesize(SURVEILLANCE, team=TEAM)
    assert d["team"] == ["q1", "q2"] and d["cost"] == "total-distance"
    assert d["worst_case_distance"] == round(s.policy.worst_case, 9) and "worst_case_makespan" not in d
    assert d["first_action"] == {"q1": "r1", "q2": None}
    m = json.loads(cli("synthesize", SURVEILLANCE, "--team", TEAM, "--cost", "makespan", "--json").out)
    assert "worst_case_distance" not in m and m["worst_case_makespan"] < d["worst_case_distance"]
    assert m["worst_case_makespan"] == round(synthesize(SURVEILLANCE, team=TEAM, cost="makespan").policy.worst_case, 9)


def test_a_team_of_one_keeps_todays_output(cli):
    today = json.loads(cli("synthesize", SURVEILLANCE, "--json").out)
    one = json.loads(cli("synthesize", SURVEILLANCE, "--team", "q1@r5", "--json").out)
    assert one.pop("team") == ["q1"] and one.pop("cost") == "total-distance"
    assert one == today and one["first_action"] == ["r5", "r1"]
    text = cli("synthesize", SURVEILLANCE).out
    assert cli("synthesize", SURVEILLANCE, "--team", "q1@r5").out == text
    run = json.loads(cli("run", SURVEILLANCE, "--observe", "base,rwd2,dmg1,rwd3,base", "--json").out)
    rounds = json.loads(cli("run", SURVEILLANCE, "--team", "q1@r5", "--observe", "q1=base/q1=rwd2/q1=dmg1/q1=rwd3/q1=base", "--json").out)
    assert rounds == run


def test_synthesize_text_names_the_team(cli):
    out = cli("synthesize", SURVEILLANCE, "--team", TEAM).out
    assert "team: q1@r5, q2@r3 (cost: total-distance, separation 0.5 m, vehicles interchangeable)" in out
    assert "first round: q1 -> r1, q2 holds" in out and "worst-case distance J* = 6.709 m" in out


def test_the_file_declares_the_team(cli, tmp_path):
    d = yaml.safe_load(open(SURVEILLANCE))
    del d["initial_region"]
    d.update(team=[{"name": "q1", "initial_region": "r5"}, {"name": "q2", "initial_region": "r3"}], cost="makespan",
             team_separation=0.4)
    path = tmp_path / "team.yaml"
    path.write_text(yaml.safe_dump(d))
    got = json.loads(cli("synthesize", path, "--json").out)
    want = synthesize(SURVEILLANCE, team=TEAM, cost="makespan", team_separation=0.4).summary()
    assert got == json.loads(json.dumps(want))
    # the command line overrides the file
    over = json.loads(cli("synthesize", path, "--team", "q1@r5,q2@r4", "--cost", "total-distance", "--json").out)
    assert over["cost"] == "total-distance" and over["first_action"] is not None


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d.update(team=[{"name": "q1", "initial_region": "r9"}]), "team[0].initial_region: unknown region 'r9'"),
    (lambda d: d.update(team=[{"name": "q1", "initial_region": "r5"}, {"name": "q2", "initial_region": "r5"}]),
     "team[1].initial_region: vehicles q1 and q2 both start on region 'r5'"),
    (lambda d: d.update(team=[{"name": "rwd1", "initial_region": "r5"}]), "team[0].name: vehicle 'rwd1' has the name of a property"),
    (lambda d: d.update(team=[{"name": "q" * 65, "initial_region": "r5"}]), "team[0].name: vehicle names are"),
    (lambda d: d.update(team=[{"name": "q2", "initial_region": "r3"}]), "initial_region: 'r5' is not the first vehicle's"),
    (lambda d: d.update(team_separation=-1), "team_separation: must not be negative"),
    (lambda d: d.update(cost="fuel"), "cost: expected one of total-distance, makespan"),
    (lambda d: d.update(graph={"neighbours": 0}), "graph.neighbours: expected a whole number"),
    (lambda d: d.update(graph={"nearest": 3}), "graph.nearest: unknown key"),
])
def test_bad_team_fields_name_the_field(cli, tmp_path, edit, needle):
    d = yaml.safe_load(open(SURVEILLANCE))
    edit(d)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(d))
    one_line_error(cli("synthesize", path), needle)


@pytest.mark.parametrize("argv, needle", [
    (["--team", "q1@r5,q2@r5"], "--team: q2@r5: vehicles q1 and q2 both start on region 'r5'"),
    (["--team", TEAM, "--formula", "F rwd1@q3"], "formula position 2: rwd1@q3: no vehicle 'q3' in the team"),
    (["--team", TEAM, "--team-separation", "-2"], "--team-separation: expected a distance >= 0"),
    (["--team", TEAM, "--cost", "makespan", "--objective", "max-probability"], "--cost: the makespan cost applies to the worst-case"),
])
def test_bad_team_options(cli, argv, needle):
    res = cli("synthesize", SURVEILLANCE, *argv)
    assert res.code == 2 and needle in res.err and "Traceback" not in res.err, res.err


def test_run_rounds_adversary_and_sample(cli):
    adv = json.loads(cli("run", SURVEILLANCE, "--team", TEAM, "--adversary", "--json").out)
    assert adv["accepted"] and adv["total"] == pytest.approx(6.708854271)
    obs = "/".join(",".join(f"{v}={x['observe']}" for v, x in rnd.items() if x["observe"] is not None) for rnd in adv["rounds"])
    again = json.loads(cli("run", SURVEILLANCE, "--team", TEAM, "--observe", obs, "--json").out)
    assert again == adv
    one_line_error(cli("run", SURVEILLANCE, "--team", TEAM, "--observe", "q1=base,q2=rwd3/q2=rwd3"),
                   "--observe: round 2: the vehicles that arrive are q1; got observations for q2")
    one_line_error(cli("run", SURVEILLANCE, "--team", TEAM, "--observe", "base,rwd2"), "--observe: a team of 2 reads rounds")
    one_line_error(cli("run", SURVEILLANCE, "--team", TEAM, "--observe", "q1=base,q2"), "--observe: round 1: expected VEHICLE=PROPERTY")
    sample = json.loads(cli("run", "data/surveillance_probabilistic.yaml", "--team", TEAM, "--objective", "max-probability",
                            "--sample", "3", "--json").out)
    assert sample["accepted"] and sample["vehicles"] == ["q1", "q2"]


@pytest.mark.parametrize("formula", ["F dmg2", None])
def test_the_adversary_run_of_an_unguaranteed_policy_is_refused(cli, formula):
    """max-probability on a chance file: ``F dmg2`` has probability 1 but no guarantee
    (the adversary shows rwd2 at r4 for ever); the adversary's run used to play
    100,000 rounds silently.  The refusal follows the policy's worst case, and the
    run of a bounded adversary shows it: it never accepts and its rounds repeat."""
    chance = "data/surveillance_probabilistic.yaml"
    s = synthesize(chance, formula, team=TEAM, objective="max-probability")
    C = s.control_automaton
    n = C.product.number_of_states
    long = C.run(adversary=True, max_rounds=3 * n)
    argv = ("run", chance, "--team", TEAM, "--objective", "max-probability", "--adversary", "--json")
    if formula is None:  # the paper's mission: guaranteed, so the run ends as it did with 100,000 rounds at most
        assert C.policy.realizable and long.accepted and len(long.rounds) <= n
        assert C.run(adversary=True) == long == C.run(adversary=True, max_rounds=100_000)
        assert json.loads(cli(*argv).out)["accepted"]
        return
    assert s.probability == pytest.approx(1.0) and not C.policy.realizable
    assert not long.accepted and len(long.rounds) == 3 * n + 1  # still going after every state
    keys = [tuple(sorted(rnd.items())) for rnd in long.rounds]
    assert len(set(keys[n:])) < len(keys[n:])  # a positional play that repeats: it never ends
    with pytest.raises(InputError, match="may never end"):
        C.run(adversary=True)
    one_line_error(cli(*argv, "--formula", formula), "--adversary: the max-probability policy does not guarantee",
                   "give --observe or --sample")
    sample = json.loads(cli(*argv[:-2], "--sample", "1", "--formula", formula, "--json").out)
    assert sample["accepted"]  # the chance draws end it


def test_automaton_accepts_vehicle_atoms(cli):
    res = cli("automaton", "F rwd1@q1 & F rwd2", "--props", "rwd1@q1,rwd2", "--format", "json")
    assert res.code == 0 and json.loads(res.out)["props"] == ["rwd1@q1", "rwd2"]
    one_line_error(cli("automaton", "F a", "--props", "a@Q1"), "props[0]")


# --------------------------------------------------------------------------- exports


def _adversary_rounds(C):
    run = C.run(adversary=True)
    keys = [",".join(f"{v}={o}" for v, (_, o) in rnd.items() if o is not None) for rnd in run.rounds]
    moves = [{v: rnd[v][0] if rnd[v][1] is not None else None for v in C.vehicles} for rnd in run.rounds[1:]]
    return keys, moves


def test_team_exports_run_in_python_and_octave(tmp_path, cli):
    s = synthesize(SURVEILLANCE, team=TEAM)
    C = s.control_automaton
    keys, moves = _adversary_rounds(C)
    data = export_team_json(C, tmp_path / "team.json")
    assert data["format"] == TEAM_FORMAT and data["vehicles"] == ["q1", "q2"]
    assert json.loads((tmp_path / "team.json").read_text()) == data
    export_team_python(C, tmp_path / "team_policy.py")
    code = ("import sys, json; sys.path.insert(0, sys.argv[1]); import team_policy as m; m.reset(); "
            f"print(json.dumps([m.next_round(k) for k in {keys!r}]))")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True).stdout
    got = json.loads(out)
    assert got[:-1] == moves and got[-1] is None
    octave = shutil.which("octave-cli") or shutil.which("octave")
    if octave is None:
        pytest.skip("GNU Octave is not installed")
    export_team_matlab(C, tmp_path / "team_policy.m")
    script = "team_policy('reset'); " + " ".join(
        f"n = team_policy('{k}'); printf('%s|', strjoin(n, ',')); " for k in keys) + "printf('\\n');"
    res = subprocess.run([octave, "--no-gui", "--quiet", "--norc", "--eval", script], cwd=tmp_path, capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr
    want = "|".join(",".join(m[v] or "" for v in C.vehicles) for m in moves) + "||"
    assert res.stdout.strip() == want
    # the CLI writes the same files
    res = cli("synthesize", SURVEILLANCE, "--team", TEAM, "--export-json", tmp_path / "cli.json", "--export-python", tmp_path / "cli_policy.py")
    assert res.code == 0 and json.loads((tmp_path / "cli.json").read_text()) == data


HOSTILE = ["F rwd3 |\nexit", "'); system('touch SENTINEL'); %", '"""; __import__("os").system("touch SENTINEL"); """',
           "a\u2028__import__('os').system('touch SENTINEL')\u2029", "#{\nsystem('touch SENTINEL')\n#}"]


def check_hostile_exports(tmp_path, keys, make, reference, prefix: str = "team") -> None:
    """Every hostile mission text, put into a team machine by ``make(text)``, stays out of
    the Matlab and Python code (ASCII, as many lines as ``reference``'s export), and both
    run the rounds ``keys`` in Python and Octave without running the text."""
    calls, pycode = [], ["import importlib, sys", f"sys.path.insert(0, {str(tmp_path)!r})"]
    for k, text in enumerate(HOSTILE):
        text = text.replace("SENTINEL", str(tmp_path / "SENTINEL"))
        C = make(text)
        src = export_team_matlab(C, tmp_path / f"{prefix}_{k}.m")
        py = export_team_python(C, tmp_path / f"{prefix}_{k}.py")
        for code in (src, py):
            assert all(" " <= ch <= "~" for line in code.splitlines() for ch in line)
        assert src.count("\n") == export_team_matlab(reference).count("\n")
        assert export_team_json(C)["formula"] == text
        calls.append(f"{prefix}_{k}('reset'); " + " ".join(f"{prefix}_{k}('{key}');" for key in keys))
        pycode.append(f"m = importlib.import_module('{prefix}_{k}'); m.reset(); assert m.MISSION == {text!r}; "
                      f"[m.next_round(x) for x in {keys!r}]")
    subprocess.run([sys.executable, "-c", "\n".join(pycode)], check=True, cwd=tmp_path)
    octave = shutil.which("octave-cli") or shutil.which("octave")
    if octave is not None:
        res = subprocess.run([octave, "--no-gui", "--quiet", "--norc", "--eval", " ".join(calls)], cwd=tmp_path,
                             capture_output=True, text=True, timeout=180)
        assert res.returncode == 0, res.stderr
    assert not (tmp_path / "SENTINEL").exists()


def test_hostile_missions_never_run_in_the_team_exports(tmp_path):
    s = synthesize(SURVEILLANCE, team=TEAM)
    keys, _ = _adversary_rounds(s.control_automaton)

    def make(text):
        P = dataclasses.replace(s.product, fsa=dataclasses.replace(s.fsa, formula=text))
        return TeamControlAutomaton(dataclasses.replace(s.policy, product=P), s.structure, s.team)

    check_hostile_exports(tmp_path, keys, make, s.control_automaton)


def test_simulate_refuses_the_camera_for_a_team_in_one_line(cli, tmp_path):
    d = yaml.safe_load(open(SURVEILLANCE))
    d["team"] = [{"name": "q1", "initial_region": "r5"}, {"name": "q2", "initial_region": "r3"}]
    path = tmp_path / "team.yaml"
    path.write_text(yaml.safe_dump(d))
    one_line_error(cli("simulate", path, "--sensing", "camera"), "--sensing camera", "projector only")
