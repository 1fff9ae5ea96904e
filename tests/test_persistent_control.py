"""The persistent control automaton, its runs, exports (Python, Octave, hostile names) and the CLI."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import networkx as nx
import pytest

from quadlab import synthesize
from quadlab.cli import main
from quadlab.controller.persistent_control import verify_persistent
from quadlab.controller.persistent_exports import FORMAT, export_json, export_matlab, export_python
from quadlab.errors import InputError
from quadlab.objectives.persistent.persistent_synthesis import PersistentSynthesis, synthesize_persistent

DATA = Path(__file__).resolve().parent.parent / "data"
PAPER = DATA / "surveillance.yaml"
PROB = DATA / "surveillance_probabilistic.yaml"
MISSION = "G F rwd3 & G F base & G (dmg1 -> F base) & G !dmg2"
SENTINEL = "PWNED"


@pytest.fixture(scope="module")
def persistent():
    return synthesize(PAPER, MISSION)


def test_synthesize_returns_the_persistent_result(persistent):
    s = persistent
    assert isinstance(s, PersistentSynthesis) and s.realizable and s.optimise == "rwd3"
    d = s.summary()
    assert d["mission_class"] == "persistent" and d["worst_case_distance"] is None and d["expected_distance"] is None
    assert d["sizes"]["fsa"]["acceptance_sets"] == 3 and d["worst_case_gap"] == pytest.approx(s.worst_case_gap)
    for key in ("realizable", "probability", "objective", "model", "sizes", "first_action"):
        assert key in d
    v = verify_persistent(s.control_automaton)
    assert v.ok and v.worst_case_gap == pytest.approx(s.worst_case_gap, abs=1e-9)


def test_runs_never_end_and_need_visits(persistent):
    C = persistent.control_automaton
    with pytest.raises(InputError, match="visits=N"):
        C.run(adversary=True)
    with pytest.raises(InputError, match="visits=N"):
        C.run(choose=lambda run, region: C.possible_observations(region)[0])
    run = C.run(adversary=True, visits=25)
    assert len(run.observations) == 25 and run.accepted is None and run.to_dict()["accepted"] is None
    assert run.gaps and max(run.gaps) <= persistent.worst_case_gap + 1e-9
    assert run.gaps[0] == pytest.approx(run.distance if len(run.gaps) == 1 else run.gaps[0])
    first = C.run(choose=lambda run, region: C.possible_observations(region)[0], visits=7)
    prefix = C.run(first.observations)
    assert prefix.regions == first.regions and prefix.gaps == first.gaps
    with pytest.raises(InputError):
        C.run(["base", "dmg2"])
    with pytest.raises(dataclasses.FrozenInstanceError):
        C.formula = "x"  # type: ignore[misc]


def test_gaps_are_measured_from_the_start():
    s = synthesize(PAPER, "G F base & G F rwd3", optimise="base")
    run = s.control_automaton.run(adversary=True, visits=5)
    assert run.gaps[0] == 0.0  # the initial region shows base
    assert s.optimise == "base"


def test_optimise_from_the_file_and_the_option(tmp_path):
    text = PAPER.read_text().replace('mission: "base & X', 'optimise: " ( base ) "\nmission: "G F rwd3 & G F base & X')
    text = text.replace("(!dmg2 U base)))\"", "(!dmg2 U base)))\"")
    path = tmp_path / "env.yaml"
    path.write_text(text.replace('mission: "G F rwd3 & G F base & X(((!base U rwd1) | ((!base U rwd2) & (!base U rwd3))) '
                                 '& ((!dmg1 U base) | (!dmg2 U base)))"', 'mission: "G F rwd3 & G F base"'))
    assert synthesize(path).optimise == "base"
    assert synthesize(path, optimise="rwd3").optimise == "rwd3"
    assert synthesize(path, "G F rwd3 & G F base").optimise == "rwd3"  # the file's optimise is ignored with a formula
    with pytest.raises(InputError, match="G F rwd3, G F base"):
        synthesize(path, optimise="rwd1")
    with pytest.raises(InputError, match="co-safe"):
        synthesize(PAPER, optimise="base")


def test_objectives_that_a_persistent_mission_refuses():
    with pytest.raises(InputError, match="never accepted"):
        synthesize(PROB, MISSION, objective="expected-distance")
    with pytest.raises(InputError, match="never accepted"):
        synthesize(PROB, MISSION, objective="budget", budget=10.0)
    with pytest.raises(InputError, match="recurrence conjunct G F g"):
        synthesize(PAPER, "G !dmg1")
    assert synthesize(PAPER, "G !dmg1", objective="max-probability").probability == 1.0
    with pytest.raises(InputError, match="tight"):
        synthesize(PAPER, MISSION, acceptance="tight")


def test_the_objective_object_chooses_the_persistent_solver(persistent):
    """WorstCase and MaxProbability solve persistent missions (their mission classes);
    the objects are what the result and C carry, the JSON keeps the names."""
    from quadlab.objectives import Budget, ExpectedDistance, MaxProbability, ObjectiveError, WorstCase
    from quadlab.objectives.persistent import persistent_max_probability, solve_gap
    from quadlab.objectives.persistent.gap import GapSolution
    from quadlab.objectives.persistent.persistent_synthesis import _product_masks
    from quadlab.objectives.persistent.probability import ProbabilitySolution

    assert "persistent" in WorstCase.mission_classes and "persistent" in MaxProbability.mission_classes
    assert "persistent" not in ExpectedDistance.mission_classes and "persistent" not in Budget.mission_classes
    s = synthesize(PAPER, MISSION, objective=WorstCase())
    assert s.objective == WorstCase() == persistent.objective and isinstance(s.solution, GapSolution)
    assert s.summary() == persistent.summary() and s.summary()["objective"] == "worst-case"
    assert export_json(s.control_automaton)["objective"] == "worst-case"
    sets, alive = _product_masks(s.product, s.fsa)
    direct = solve_gap(s.product, sets[s.pi_index], sets, s.product.initial)  # the solver called directly
    assert WorstCase().solve_persistent(s.product, sets, alive, s.pi_index).worst_case_gap == direct.worst_case_gap
    assert direct.worst_case_gap == s.worst_case_gap == pytest.approx(verify_persistent(s.control_automaton).worst_case_gap, abs=1e-9)
    m = synthesize(PROB, MISSION, objective=MaxProbability())
    assert m.objective == MaxProbability() and isinstance(m.solution, ProbabilitySolution)
    assert m.summary()["objective"] == "max-probability" == export_json(m.control_automaton)["objective"]
    sets, alive = _product_masks(m.product, m.fsa)
    assert m.probability == persistent_max_probability(m.product, sets, alive).probability
    for goal in (ExpectedDistance(), Budget(10.0)):
        with pytest.raises(ObjectiveError, match="this mission is persistent .*never accepted.*max-probability") as e:
            synthesize(PROB, MISSION, objective=goal)
        assert e.value.parameter == "objective" and goal.name in str(e.value)
        with pytest.raises(ObjectiveError, match="never accepted"):
            goal.solve_persistent(m.product, sets, alive, 0)
    with pytest.raises(ObjectiveError, match="recurrence conjunct G F g"):
        WorstCase().solve_persistent(m.product, sets, alive, None)


def test_unrealizable_mission_has_no_controller():
    s = synthesize(PAPER, "G F rwd1")  # r1 may always show rwd2
    assert not s.realizable and s.control_automaton is None and s.summary()["worst_case_gap"] is None
    assert "rwd2" in s.witness().describe()


def test_max_probability_on_the_probabilistic_map():
    s = synthesize(PROB, "G F rwd1 & G (dmg1 -> F base)", objective="max-probability")
    assert s.probability == 1.0 and s.summary()["model"] == "mdp"
    run = s.sample_run(seed=1, visits=40)
    assert len(run.observations) == 40 and run.accepted is None


# ---------------------------------------------------------------- exports


def test_json_export_has_its_own_format(persistent, tmp_path):
    data = export_json(persistent.control_automaton, tmp_path / "p.json")
    assert data["format"] == FORMAT != "quadlab-control-automaton-2"
    assert data["mission_class"] == "persistent" and data["optimise"] == "rwd3"
    assert all("memory" in row for row in data["states"])
    assert json.loads((tmp_path / "p.json").read_text()) == data


def _octave():
    import shutil

    return shutil.which("octave-cli") or shutil.which("octave")


def _need_octave():
    octave = _octave()
    if octave is None:
        pytest.skip("GNU Octave is not installed")
    return octave


def _m(text):
    from quadlab.controller.exports import _matlab_string

    return _matlab_string(text)


def _play_exports(C, tmp_path, name, history):
    export_matlab(C, tmp_path / f"{name}.m")
    export_python(C, tmp_path / f"{name}.py")
    script = f"{name}('reset'); " + " ".join(f"printf('%s|', {name}({_m(r)}, {_m(o)}));" for r, o in history)
    out = subprocess.run([_need_octave(), "--no-gui", "--quiet", "--norc", "--eval", script], cwd=tmp_path,
                         capture_output=True, timeout=180)  # bytes: a \r in a name stays a \r
    assert out.returncode == 0, out.stderr.decode("utf-8", "replace")
    code = (f"import sys; sys.path.insert(0, '.'); import {name} as m; m.reset(); "
            f"print(ascii([m.next_region(r, o) for r, o in {history!r}]))")
    py = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert py.returncode == 0, py.stderr
    return out.stdout, py.stdout.strip()


def test_exports_replay_the_run_in_octave_and_python(persistent, tmp_path):
    C = persistent.control_automaton
    run = C.run(adversary=True, visits=12)
    octave, py = _play_exports(C, tmp_path, "persistent_policy", run.history)
    assert octave.decode("utf-8") == "".join(f"{r}|" for r in run.regions[1:])
    assert py == ascii(run.regions[1:])


def test_hostile_names_and_missions_are_data(tmp_path):
    from quadlab.abstraction.transition_system import transition_system
    from quadlab.controller.persistent_control import PersistentControlAutomaton
    from quadlab.objectives import WorstCase
    from quadlab.objectives.persistent import solve_gap
    from quadlab.objectives.persistent.persistent_synthesis import _product_masks
    from quadlab.product import product
    from quadlab.spec.buchi import buchi_from_formula
    from quadlab.spec.scltl import parse

    sentinel = tmp_path / SENTINEL
    x = f"x'); system('touch {sentinel}'); %\n%{{\nexit"
    y = f'y"""\u2028__import__("os").system("touch {sentinel}")\r\nK\u00fcche \\'
    shows = {"r0": ("base",), x: ("g",), y: ("g", "h")}
    env = SimpleNamespace(region_ids=tuple(shows), properties=("base", "g", "h"), initial_region="r0",
                          regions=tuple(SimpleNamespace(id=r, properties=p, probabilities=None) for r, p in shows.items()),
                          satisfaction=tuple((r, p) for r, ps in shows.items() for p in ps), model="nondeterministic")
    E = nx.Graph()
    E.add_weighted_edges_from([("r0", y, 1.0), ("r0", x, 5.0), (y, x, 1.0)])
    T = transition_system(env, E)
    B = buchi_from_formula("G F g & G F base", props=env.properties)
    P = product(T, B)
    sets, _ = _product_masks(P, B)
    sol = solve_gap(P, sets[0], sets, P.initial)
    hostile = f"G F g & G F base\nexit ')\"; system('touch {sentinel}')"
    C = PersistentControlAutomaton(P, sol.strategy, parse("g"), sol.value, WorstCase(), hostile, sol.worst_case_gap)
    run = C.run(adversary=True, visits=9)
    assert x in run.regions and y in run.regions
    for src in (export_matlab(C), export_python(C)):
        assert all(" " <= ch <= "~" for line in src.splitlines() for ch in line)
    octave, py = _play_exports(C, tmp_path, "hostile", run.history)
    assert not sentinel.exists(), "an export ran input text"
    assert py == ascii(run.regions[1:])
    assert octave == "".join(f"{r}|" for r in run.regions[1:]).encode("utf-8")
    assert export_json(C)["formula"] == hostile


# ---------------------------------------------------------------- the command


def test_cli_synthesize_and_run(tmp_path, capsys):
    m = str(tmp_path / "pp.m")
    assert main(["synthesize", str(PAPER), "--formula", MISSION, "--json", "--export-matlab", m,
                 "--export-json", str(tmp_path / "pp.json"), "--export-python", str(tmp_path / "pp.py")]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["mission_class"] == "persistent" and d["optimise"] == "rwd3" and d["worst_case_gap"] > 0
    assert json.loads((tmp_path / "pp.json").read_text())["format"] == FORMAT
    assert main(["run", str(PAPER), "--formula", MISSION, "--adversary", "--visits", "6", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["accepted"] is None and len(r["observations"]) == 6 and "gaps" in r
    assert main(["run", str(PAPER), "--formula", MISSION, "--observe", "base,rwd3,base"]) == 0
    out = capsys.readouterr().out
    assert "persistent" in out and "accepted" in out and "accepted: " not in out
    for extra, what in [(["--adversary"], "--visits"), (["--sample", "3"], "--visits")]:
        assert main(["run", str(PAPER), "--formula", MISSION, *extra]) == 2
        assert capsys.readouterr().err.startswith(f"quadlab: {what}")
    assert main(["run", str(PAPER), "--adversary", "--visits", "3"]) == 2  # a co-safe mission
    assert "co-safe" in capsys.readouterr().err
    assert main(["synthesize", str(PAPER), "--formula", MISSION, "--acceptance", "tight"]) == 2
    assert "tight" in capsys.readouterr().err
    assert main(["synthesize", str(PAPER), "--formula", MISSION, "--optimise", "rwd1"]) == 2
    assert "G F rwd3, G F base" in capsys.readouterr().err
    assert main(["synthesize", str(PROB), "--formula", MISSION, "--objective", "expected-distance"]) == 2
    assert "persistent" in capsys.readouterr().err
    assert main(["synthesize", str(PAPER), "--formula", "G F rwd1", "--export-json", str(tmp_path / "no.json")]) == 2
    assert not (tmp_path / "no.json").exists()
    assert main(["run", str(PROB), "--formula", MISSION, "--objective", "max-probability", "--sample", "4",
                 "--visits", "10", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["observations"]) == 10


def test_co_safe_missions_are_unchanged(capsys):
    s = synthesize(PAPER)
    assert not isinstance(s, PersistentSynthesis) and "optimise" not in s.summary() and "worst_case_gap" not in s.summary()
    alone = synthesize_persistent(PAPER, "G F rwd3")  # r3 and r4 back and forth, after the approach r5 -> r3
    assert alone.worst_case_gap == pytest.approx(verify_persistent(alone.control_automaton).worst_case_gap)
    assert alone.control_automaton.run(adversary=True, visits=4).regions[:4] == ["r5", "r3", "r4", "r3"]


# ---------------------------------------------------------------- flights of N cycles


def test_cycle_limit_ends_after_n_pi_visits(persistent):
    from quadlab.controller.persistent_control import CycleLimit

    limit = CycleLimit(persistent.control_automaton, 2)
    run = limit.start()
    while run.region is not None:
        run.step(run.region, run.worst_observation(run.region))
    assert run.accepted and sum(o == "rwd3" for o in run.observations[1:]) == 2
    assert len(run.gaps) == 2 and limit.last_run is run
    scripted = limit.run(run.observations)
    assert scripted.regions == run.regions
    with pytest.raises(InputError, match="ran out"):
        limit.run(run.observations[:-1])
    with pytest.raises(InputError, match="left over"):
        limit.run(run.observations + ["base"])


def test_simulate_needs_cycles_on_a_persistent_mission(capsys):
    assert main(["simulate", str(PAPER), "--formula", MISSION]) == 2
    assert capsys.readouterr().err.startswith("quadlab: --cycles")
    assert main(["simulate", str(PAPER), "--cycles", "2"]) == 2  # the file's co-safe mission
    assert "co-safe" in capsys.readouterr().err


@pytest.mark.drake
def test_simulate_flies_n_cycles_in_drake(capsys):
    pytest.importorskip("pydrake")
    assert main(["simulate", str(PAPER), "--formula", "G F rwd3 & G F base", "--cycles", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["observations"] == ["base", "rwd3"] and out["gaps"] == [pytest.approx(4.16816176)]


def test_the_verification_is_importable_from_the_machine_module():
    """``verify_persistent`` lives beside the machine it checks (persistent_verification) and is
    importable from persistent_control as before; one object, not a copy."""
    from quadlab.controller import persistent_control, persistent_verification

    for name in ("verify_persistent", "PersistentVerification"):
        assert getattr(persistent_control, name) is getattr(persistent_verification, name)
        assert name in persistent_control.__all__
