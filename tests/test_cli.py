"""The ``quadlab`` command: output formats, the paper's numbers, clear errors."""

import json

import pytest

from quadlab.cli import main

PAPER = "data/surveillance.yaml"


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_graph_table_and_json(capsys):
    code, out, err = run(capsys, "graph", PAPER)
    assert code == 0 and err == ""
    assert "10 edges" in out
    assert "    r1     r5      1.5000" in out
    code, out, _ = run(capsys, "graph", PAPER, "--json")
    data = json.loads(out)
    assert data["environment"] == "surveillance"
    assert data["inflation"] == pytest.approx(0.25)
    assert data["regions"] == ["r1", "r2", "r3", "r4", "r5"]
    assert data["missing"] == []
    edges = {(e["u"], e["v"]): e for e in data["edges"]}
    assert len(edges) == 10
    assert edges[("r1", "r5")]["weight"] == pytest.approx(1.5)
    assert edges[("r1", "r5")]["path"] == [[0.6, 2.1], [0.6, 0.6]]
    assert round(edges[("r1", "r2")]["weight"], 3) == 1.906


def test_graph_figure(capsys, tmp_path):
    out_png = tmp_path / "fig2.png"
    code, out, _ = run(capsys, "graph", PAPER, "--figure", str(out_png))
    assert code == 0
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out_png.stat().st_size > 20_000


def test_bad_environment_file_is_one_line_status_2(capsys, tmp_path):
    bad = tmp_path / "x.yaml"
    bad.write_text(
        "name: x\nboundary: [[0,0],[4,0],[4,4],[0,4]]\nrobot: {radius: 0.2, safety_margin: 0.05}\n"
        "initial_region: r1\nregions:\n  - {id: r1, polygon: [[1,1],[2,2],[2,1],[1,2]], properties: [a]}\n"
    )
    code, out, err = run(capsys, "graph", str(bad))
    assert code == 2 and out == ""
    assert err.strip().count("\n") == 0
    assert f"{bad}: regions[0].polygon: polygon is self-intersecting" in err
    code, _, err = run(capsys, "graph", str(tmp_path / "missing.yaml"))
    assert code == 2 and "missing.yaml: no such file" in err


def test_synthesize_json_reproduces_the_paper(capsys, tmp_path):
    m, j, p = tmp_path / "policy.m", tmp_path / "policy.json", tmp_path / "policy.py"
    code, out, _ = run(capsys, "synthesize", PAPER, "--json", "--export-matlab", str(m), "--export-json", str(j), "--export-python", str(p))
    assert code == 0
    data = json.loads(out)
    assert set(data) == {"formula", "acceptance", "sizes", "worst_case_distance", "value_iteration_iterations", "first_action", "realizable"}
    assert round(data["worst_case_distance"], 3) == 9.631
    assert data["first_action"] == ["r5", "r1"]
    assert data["realizable"] is True
    assert data["sizes"]["ts"] == {"states": 9, "transitions": 62}
    assert set(data["sizes"]["product"]) == {"states", "transitions"}
    assert m.read_text().startswith("function next = policy(region, observation)")
    assert json.loads(j.read_text())["initial_region"] == "r5"
    assert "def next_region" in p.read_text()


def test_synthesize_unrealizable_says_so(capsys):
    code, out, _ = run(capsys, "synthesize", PAPER, "--formula", "F rwd1")
    assert code == 0
    assert "no policy guarantees the mission" in out
    assert "rwd2" in out
    code, out, _ = run(capsys, "synthesize", PAPER, "--formula", "F rwd1", "--json")
    data = json.loads(out)
    assert data["realizable"] is False and data["worst_case_distance"] is None


def test_formula_errors_show_position(capsys):
    code, _, err = run(capsys, "synthesize", PAPER, "--formula", "F (rwd1 & ")
    assert code == 2
    lines = err.splitlines()
    assert lines[0].startswith("quadlab: formula position")
    assert lines[-1].strip() == "^"
    code, _, err = run(capsys, "synthesize", PAPER, "--formula", "G base")
    assert code == 2 and "co-safe" in err
    code, _, err = run(capsys, "synthesize", PAPER, "--formula", "F rwd9", "--strict")
    assert code == 2 and "rwd9" in err and "position 2" in err
    code, _, err = run(capsys, "synthesize", PAPER, "--formula", "F rwd9 | F base")
    assert code == 0 and "warning" in err and "rwd9" in err


def test_automaton_json(capsys):
    code, out, _ = run(capsys, "automaton", "F (a & F b)", "--props", "a,b,c", "--format", "json")
    assert code == 0
    data = json.loads(out)
    assert data["props"] == ["a", "b", "c"]
    assert data["states"] == 3
    assert len(data["transitions"]) == 3 * 3  # one per state and singleton letter
    assert all(len(t["letter"]) == 1 for t in data["transitions"])
    code, out, _ = run(capsys, "automaton", "F (a & F b)", "--props", "a,b", "--alphabet", "powerset", "--format", "json")
    assert len(json.loads(out)["transitions"]) == 3 * 4
    code, out, _ = run(capsys, "automaton", "F a", "--format", "hoa")
    assert out.startswith("HOA: v1")
    code, out, _ = run(capsys, "automaton", "F a", "--format", "dot")
    assert "digraph" in out


def test_run_paper_runs(capsys):
    code, out, _ = run(capsys, "run", PAPER, "--observe", "base,rwd1,base", "--json")
    assert code == 0
    data = json.loads(out)
    assert data == {"regions": ["r5", "r1", "r5"], "observations": ["base", "rwd1", "base"], "distance": 3.0, "accepted": True}
    code, out, _ = run(capsys, "run", PAPER, "--observe", "base,rwd2,dmg1,rwd3,base", "--json")
    data = json.loads(out)
    assert data["regions"] == ["r5", "r1", "r2", "r3", "r5"]
    assert round(data["distance"], 3) == 9.631
    code, out, _ = run(capsys, "run", PAPER, "--adversary", "--json")
    assert round(json.loads(out)["distance"], 3) == 9.631


def test_run_bad_observations(capsys):
    code, _, err = run(capsys, "run", PAPER, "--observe", "base,dmg1")
    assert code == 2 and "'dmg1') cannot be shown at region r1" in err and err.count("\n") == 1
    code, _, err = run(capsys, "run", PAPER, "--observe", "base,rwd2")
    assert code == 2 and "ran out at r2" in err
    code, _, err = run(capsys, "run", PAPER, "--observe", "base,rwd1,base,base")
    assert code == 2 and "left over" in err


def test_powerset_alphabet_gives_the_same_policy(capsys):
    _, single, _ = run(capsys, "synthesize", PAPER, "--json")
    _, power, _ = run(capsys, "synthesize", PAPER, "--json", "--alphabet", "powerset")
    a, b = json.loads(single), json.loads(power)
    assert b["worst_case_distance"] == pytest.approx(a["worst_case_distance"], abs=1e-9)
    assert b["first_action"] == a["first_action"]
    assert b["sizes"]["fsa"]["transitions"] == b["sizes"]["fsa"]["states"] * 2**6
