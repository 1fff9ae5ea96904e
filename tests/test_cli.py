"""The ``quadlab`` command: output formats, the paper's numbers, clear errors.

The error contract (issue 8): a user error exits with status 2 and a first
stderr line ``quadlab: ...`` naming the file and field, the option or the
formula position; a bug exits with 70 and its traceback; nothing echoed back
carries a control character.  The hostile-input property test is in
``test_cli_hostile.py``.
"""

import json
import os
import stat

import pytest
from conftest import SURVEILLANCE

from quadlab.cli import EXIT_BUG, build_parser
from quadlab.cli._common import escape
from quadlab.io.writing import OutputError, check_output_path

PAPER = SURVEILLANCE


def one_line_error(res, *needles):
    """Status 2, one line on stderr starting ``quadlab: ``, mentioning each needle."""
    assert res.code == 2, res
    lines = res.err.strip().splitlines()
    assert len(lines) == 1, res.err
    assert lines[0].startswith("quadlab: "), res.err
    assert "Traceback" not in res.err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def write_env(path, *, name="x", regions=None, obstacles="", mission=None):
    regions = regions or [
        "  - {id: r1, polygon: [[0.5,0.5],[1.5,0.5],[1.5,1.5],[0.5,1.5]], properties: [base]}",
        "  - {id: r2, polygon: [[2.5,2.5],[3.5,2.5],[3.5,3.5],[2.5,3.5]], properties: [a, b]}",
    ]
    text = (f"name: {json.dumps(name)}\nboundary: [[0,0],[4,0],[4,4],[0,4]]\nrobot: {{radius: 0.2, safety_margin: 0.05}}\n"
            "initial_region: r1\n" + (f"mission: {json.dumps(mission)}\n" if mission else "")
            + "regions:\n" + "\n".join(regions) + "\n" + obstacles)
    path.write_text(text, encoding="utf-8")
    return path


# ==========================================================================
# The paper's numbers in every output format
# ==========================================================================
def test_graph_table_and_json(cli):
    code, out, err = cli("graph", PAPER)
    assert code == 0 and err == ""
    assert "10 edges" in out
    assert "    r1     r5      1.5000" in out
    code, out, _ = cli("graph", PAPER, "--json")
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


def test_graph_figure(cli, tmp_path):
    out_png = tmp_path / "fig2.png"
    code, out, _ = cli("graph", PAPER, "--figure", out_png)
    assert code == 0
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out_png.stat().st_size > 20_000


def test_synthesize_json_reproduces_the_paper(cli, tmp_path):
    m, j, p = tmp_path / "policy.m", tmp_path / "policy.json", tmp_path / "policy.py"
    code, out, _ = cli("synthesize", PAPER, "--json", "--export-matlab", m, "--export-json", j, "--export-python", p)
    assert code == 0
    data = json.loads(out)
    assert {"formula", "acceptance", "sizes", "worst_case_distance", "value_iteration_iterations", "first_action",
            "realizable"} <= set(data)
    assert round(data["worst_case_distance"], 3) == 9.631
    assert data["first_action"] == ["r5", "r1"]
    assert data["realizable"] is True
    assert data["sizes"]["ts"] == {"states": 9, "transitions": 62}
    assert set(data["sizes"]["product"]) == {"states", "transitions"}
    assert "function next = policy(region, observation)" in m.read_text()
    assert json.loads(j.read_text())["initial_region"] == "r5"
    assert "def next_region" in p.read_text()
    assert sorted(os.listdir(tmp_path)) == ["policy.json", "policy.m", "policy.py"]  # no temporary left


def test_synthesize_table_prints_the_sizes_once(cli):
    code, out, _ = cli("synthesize", PAPER)
    assert code == 0
    assert "T: 9 states, 62 transitions" in out
    assert "P: 60 states, 409 transitions" in out
    assert "worst-case distance J* = 9.631 m" in out and "first action: r5 -> r1" in out


def test_synthesize_unrealizable_says_so(cli):
    code, out, _ = cli("synthesize", PAPER, "--formula", "F rwd1")
    assert code == 0
    assert "no policy guarantees the mission" in out
    assert "rwd2" in out
    code, out, _ = cli("synthesize", PAPER, "--formula", "F rwd1", "--json")
    data = json.loads(out)
    assert data["realizable"] is False and data["worst_case_distance"] is None


def test_formula_errors_show_position(cli):
    code, _, err = cli("synthesize", PAPER, "--formula", "F (rwd1 & ")
    assert code == 2
    lines = err.splitlines()
    assert lines[0].startswith("quadlab: formula position")
    assert lines[-1].strip() == "^"
    code, _, err = cli("synthesize", PAPER, "--formula", "G base")
    assert code == 2 and "co-safe" in err
    code, _, err = cli("synthesize", PAPER, "--formula", "F rwd9", "--strict")
    assert code == 2 and "rwd9" in err and "position 2" in err
    code, _, err = cli("synthesize", PAPER, "--formula", "F rwd9 | F base")
    assert code == 0 and "warning" in err and "rwd9" in err


def test_automaton_json(cli):
    code, out, _ = cli("automaton", "F (a & F b)", "--props", "a,b,c", "--format", "json")
    assert code == 0
    data = json.loads(out)
    assert data["props"] == ["a", "b", "c"]
    assert data["states"] == 3
    assert len(data["transitions"]) == 3 * 3  # one per state and singleton letter
    assert all(len(t["letter"]) == 1 for t in data["transitions"])
    code, out, _ = cli("automaton", "F (a & F b)", "--props", "a,b", "--alphabet", "powerset", "--format", "json")
    assert len(json.loads(out)["transitions"]) == 3 * 4
    code, out, _ = cli("automaton", "F a", "--format", "hoa")
    assert out.startswith("HOA: v1")
    code, out, _ = cli("automaton", "F a", "--format", "dot")
    assert "digraph" in out


def test_run_paper_runs(cli):
    code, out, _ = cli("run", PAPER, "--observe", "base,rwd1,base", "--json")
    assert code == 0
    data = json.loads(out)
    assert data == {"regions": ["r5", "r1", "r5"], "observations": ["base", "rwd1", "base"], "distance": 3.0, "accepted": True}
    code, out, _ = cli("run", PAPER, "--observe", "base,rwd2,dmg1,rwd3,base", "--json")
    data = json.loads(out)
    assert data["regions"] == ["r5", "r1", "r2", "r3", "r5"]
    assert round(data["distance"], 3) == 9.631
    code, out, _ = cli("run", PAPER, "--adversary", "--json")
    assert round(json.loads(out)["distance"], 3) == 9.631


def test_run_bad_observations(cli):
    one_line_error(cli("run", PAPER, "--observe", "base,dmg1"), "'dmg1') cannot be shown at region r1")
    one_line_error(cli("run", PAPER, "--observe", "base,rwd2"), "ran out at r2")
    one_line_error(cli("run", PAPER, "--observe", "base,rwd1,base,base"), "left over")


def test_powerset_alphabet_gives_the_same_policy(cli):
    _, single, _ = cli("synthesize", PAPER, "--json")
    _, power, _ = cli("synthesize", PAPER, "--json", "--alphabet", "powerset")
    a, b = json.loads(single), json.loads(power)
    assert b["worst_case_distance"] == pytest.approx(a["worst_case_distance"], abs=1e-9)
    assert b["first_action"] == a["first_action"]
    assert b["sizes"]["fsa"]["transitions"] == b["sizes"]["fsa"]["states"] * 2**6


# ==========================================================================
# The error format: status 2 and "quadlab: ..." for the user, 70 for a bug
# ==========================================================================
def test_bad_environment_file_is_one_line_status_2(cli, tmp_path):
    bad = write_env(tmp_path / "x.yaml", regions=[
        "  - {id: r1, polygon: [[1,1],[2,2],[2,1],[1,2]], properties: [a]}"])
    res = cli("graph", bad)
    assert res.out == ""
    one_line_error(res, f"{bad}: regions[0].polygon: polygon is self-intersecting")
    one_line_error(cli("graph", tmp_path / "missing.yaml"), "missing.yaml: no such file")


@pytest.mark.parametrize("argv, needle", [
    ([], "COMMAND"),
    (["bogus"], "invalid choice: 'bogus'"),
    (["graph"], "env"),
    (["synthesize", "x.yaml", "--alphabet", "nope"], "--alphabet"),
    (["automaton", "F a", "--format", "pdf"], "--format"),
    (["run", "x.yaml"], "--observe"),
    (["synthesize", "x.yaml", "--max-states", "-3"], "--max-states"),
    (["synthesize", "x.yaml", "--max-states", "9" * 400], "--max-states"),
    (["graph", "x.yaml", "--max-input-bytes", "lots"], "--max-input-bytes"),
    (["synthesize", "x.yaml", "--no-such-option"], "--no-such-option"),
])
def test_argparse_errors_are_user_errors(cli, argv, needle):
    """argparse errors keep status 2 but start with 'quadlab: ', with no usage dump first."""
    res = cli(*argv)
    assert res.code == 2 and res.out == ""
    first = res.err.splitlines()[0]
    assert first.startswith("quadlab: ") and needle in first
    assert not res.err.startswith("usage")


def test_choices_come_from_the_library(cli):
    from quadlab.spec.automaton import ACCEPTANCE_MODES, ALPHABETS
    from quadlab.simulation import CONTROLLERS

    sub = next(a for a in build_parser()._actions if a.dest == "command").choices
    def choices(cmd, dest):
        return tuple(next(a for a in sub[cmd]._actions if a.dest == dest).choices)
    for cmd in ("automaton", "synthesize", "run", "simulate"):
        assert choices(cmd, "alphabet") == tuple(ALPHABETS)
        assert choices(cmd, "acceptance") == tuple(ACCEPTANCE_MODES)
    assert choices("simulate", "controller") == tuple(CONTROLLERS)
    assert sub["mission"].get_default("controllers") == ",".join(CONTROLLERS)


def test_help_exits_0(cli):
    res = cli("synthesize", "--help")
    assert res.code == 0 and "--max-states" in res.out and "--max-input-bytes" in res.out


@pytest.mark.parametrize("exc", [RuntimeError("boom"), ValueError("an internal ValueError"), KeyError("k"),
                                 RecursionError("maximum recursion depth exceeded"), MemoryError()])
def test_an_unexpected_exception_is_a_bug_with_status_70(cli, monkeypatch, exc):
    """Only InputError is the user's; a bare ValueError escaping the library is a bug."""
    def broken(*a, **k):
        raise exc
    monkeypatch.setattr("quadlab.synthesis.synthesize", broken)
    res = cli("synthesize", PAPER)
    assert res.code == EXIT_BUG == 70
    assert "Traceback (most recent call last)" in res.err
    assert type(exc).__name__ in res.err
    assert "this is a bug in quadlab" in res.err.splitlines()[-1]


def test_escape_makes_text_terminal_safe():
    assert escape("F rwd1") == "F rwd1"
    assert escape("a\x1b[2Jb") == "a\\x1b[2Jb"
    assert escape("a\nb\rc\td") == "a\\nb\\rc\\td"
    assert escape("\x7f\x9b\xa0\u2028\u2029\u202e\ufeff") == "\\x7f\\x9b\\xa0\\u2028\\u2029\\u202e\\ufeff"
    assert escape("\udcff") == "\\udcff"  # an undecodable byte of a path (surrogateescape)
    assert escape("région ∧ 𝐅 😀") == "région ∧ 𝐅 😀"  # printable unicode is kept
    for ch in map(chr, [*range(0x3000), *range(0x3000, 0x110000, 97), 0xE0001, 0x10FFFF]):
        e = escape(ch)
        assert e.isprintable() and "\x1b" not in e


def test_echoed_text_is_escaped(cli, tmp_path):
    esc = "\x1b]0;owned\x07\x1b[2J"
    for res in (cli("synthesize", PAPER, "--formula", f"F {esc}rwd1"),
                cli("automaton", f"F a{esc}"),
                cli("run", PAPER, "--observe", f"base,{esc}"),
                cli("graph", tmp_path / f"no{esc}file.yaml"),
                cli("synthesize", PAPER, "--export-json", tmp_path / f"nodir{esc}" / "x.json"),
                cli(f"bogus{esc}")):
        assert res.code == 2 and res.err.startswith("quadlab: ")
        assert "\x1b" not in res.err and "\x07" not in res.err
        assert "\\x1b" in res.err
    # a name from a file, echoed on stdout
    env = write_env(tmp_path / "e.yaml", name=f"evil{esc}name")
    res = cli("graph", env)
    assert res.code in (0, 2)
    assert "\x1b" not in res.out + res.err


# ==========================================================================
# File system: every target checked before the work, one line naming it
# ==========================================================================
def _no_work(monkeypatch):
    def forbidden(*a, **k):
        raise AssertionError("the target should have been checked before any work")
    monkeypatch.setattr("quadlab.synthesis.synthesize", forbidden)
    monkeypatch.setattr("quadlab.environment.definition.load_environment", forbidden)


@pytest.mark.parametrize("option", ["--export-matlab", "--export-json", "--export-python"])
def test_bad_export_targets_are_one_line_before_the_work(cli, tmp_path, monkeypatch, option):
    _no_work(monkeypatch)
    one_line_error(cli("synthesize", PAPER, option, tmp_path), str(tmp_path), "directory")
    one_line_error(cli("synthesize", PAPER, option, tmp_path / "no" / "p.x"), "p.x", "does not exist")
    one_line_error(cli("synthesize", PAPER, option, "/sys/quadlab_policy.x"), "/sys/quadlab_policy.x")
    one_line_error(cli("synthesize", PAPER, option, ""), option, "file name")
    assert os.listdir(tmp_path) == []


def test_bad_figure_and_html_targets_are_one_line_before_the_work(cli, tmp_path, monkeypatch):
    _no_work(monkeypatch)
    one_line_error(cli("graph", PAPER, "--figure", tmp_path), "directory")
    one_line_error(cli("graph", PAPER, "--figure", "/proc/fig.png"), "/proc/fig.png")
    one_line_error(cli("simulate", PAPER, "--adversary", "--html", tmp_path), "directory")
    one_line_error(cli("simulate", PAPER, "--adversary", "--html", "/sys/x.html"), "/sys/x.html")


def test_a_device_or_fifo_target_is_refused_not_replaced(cli, tmp_path, monkeypatch):
    """The atomic rename would replace a FIFO or a device (as root, /dev/null) by a regular file."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    one_line_error(cli("synthesize", PAPER, "--export-json", fifo), str(fifo), "not a regular file", "FIFO")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    with pytest.raises(OutputError, match="/dev/null: is not a regular file .a character device."):
        check_output_path("/dev/null")  # only the check: a broken one must not get to replace /dev/null
    # a symlink to the FIFO is replaced by the file; the FIFO itself is untouched
    link = tmp_path / "link.json"
    link.symlink_to(fifo)
    assert cli("synthesize", PAPER, "--export-json", link).code == 0
    assert link.is_file() and not link.is_symlink() and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "policy.json")
    monkeypatch.setattr("quadlab.case_study.compute_case_study", lambda *a, **k: pytest.fail("no work"))
    one_line_error(cli("mission", "--out", out), "policy.json", "FIFO")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_unwritable_folder(cli, tmp_path, monkeypatch):
    _no_work(monkeypatch)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        one_line_error(cli("synthesize", PAPER, "--export-json", ro / "p.json"), "not writable")
        one_line_error(cli("mission", "--out", ro / "out"), "not writable")
    finally:
        ro.chmod(0o755)


def test_mission_out_must_be_a_writable_folder_checked_first(cli, tmp_path, monkeypatch):
    def forbidden(*a, **k):
        raise AssertionError("--out should have been checked before any work")
    monkeypatch.setattr("quadlab.case_study.compute_case_study", forbidden)
    f = tmp_path / "file.txt"
    f.write_text("keep me")
    one_line_error(cli("mission", "--out", f), str(f), "is not a folder")
    assert f.read_text() == "keep me"
    one_line_error(cli("mission", "--out", "/sys/quadlab-out"), "/sys")
    one_line_error(cli("mission", "--out", "/proc/self/x/y"), "/proc/self")
    one_line_error(cli("mission", "--out", ""), "folder name")
    (tmp_path / "out" / "summary.json").mkdir(parents=True)  # a file name of the case study taken by a folder
    one_line_error(cli("mission", "--out", tmp_path / "out"), "summary.json")


# ==========================================================================
# Silent wrong answers are errors or warnings
# ==========================================================================
@pytest.mark.parametrize("cmd", ["run", "simulate"])
@pytest.mark.parametrize("text", ["", " ", ",", "base,,rwd1", "base,"])
def test_empty_observations_are_refused(cli, cmd, text):
    one_line_error(cli(cmd, PAPER, "--observe", text), "--observe")


@pytest.mark.parametrize("text, needle", [("", "--controllers"), (",", "--controllers"), ("pid,", "--controllers"),
                                          ("pid,mpc", "'mpc'"), ("pid,pid", "twice")])
def test_bad_controller_lists_are_refused_before_flying(cli, monkeypatch, text, needle):
    def forbidden(*a, **k):
        raise AssertionError("nothing should be flown")
    monkeypatch.setattr("quadlab.case_study.compute_case_study", forbidden)
    one_line_error(cli("mission", "--controllers", text), needle)


@pytest.mark.parametrize("props, needle", [("A,b", "'A'"), ("a,1x", "'1x'"), ("a b,c", "'a b'"), ("true,a", "'true'"),
                                           ("a,a", "'a'"), ("", "--props"), (",", "--props"), ("a,,b", "--props")])
def test_automaton_props_are_validated(cli, props, needle):
    one_line_error(cli("automaton", "F a", "--props", props), needle)


def test_automaton_warns_of_atoms_missing_from_props(cli):
    res = cli("automaton", "F a & F c", "--props", "a,b")
    assert res.code == 0
    assert res.err.startswith("quadlab: warning: ") and "c" in res.err and "--props" in res.err
    res = cli("automaton", "F a & F b", "--props", "a,b")
    assert res.code == 0 and res.err == ""


def test_exporting_an_unrealizable_mission_is_refused_with_the_counter_strategy(cli, tmp_path):
    for option, name in (("--export-matlab", "p.m"), ("--export-json", "p.json"), ("--export-python", "p.py")):
        res = cli("synthesize", PAPER, "--formula", "F rwd1", option, tmp_path / name)
        assert res.code == 2
        lines = res.err.splitlines()
        assert lines[0].startswith(f"quadlab: {PAPER}: no policy guarantees the mission 'F rwd1'")
        assert "nothing exported" in lines[0]
        assert "if r5 shows base at the start" in res.err and "the environment shows rwd2" in res.err
        assert os.listdir(tmp_path) == []
    res = cli("run", PAPER, "--formula", "F rwd1", "--adversary")
    assert res.code == 2 and "counter-strategy" in res.err


def test_the_mission_true_has_nothing_to_fly(cli, tmp_path):
    res = cli("synthesize", PAPER, "--formula", "true", "--export-json", tmp_path / "p.json")
    assert res.code == 0
    assert "J* = 0.000 m" in res.out and "nothing to fly" in res.out
    res = cli("synthesize", PAPER, "--formula", "true", "--json")
    assert json.loads(res.out)["worst_case_distance"] == 0 and json.loads(res.out)["first_action"] is None
    res = cli("run", PAPER, "--formula", "true", "--adversary", "--json")
    assert res.code == 0 and json.loads(res.out)["regions"] == ["r5"]
    one_line_error(cli("run", PAPER, "--formula", "true", "--observe", "base,rwd1"), "left over")


def test_unusual_but_valid_environments_work(cli, tmp_path):
    single = write_env(tmp_path / "one.yaml", regions=[
        "  - {id: r1, polygon: [[0.5,0.5],[1.5,0.5],[1.5,1.5],[0.5,1.5]], properties: [base]}"], mission="base")
    for argv in (("graph", single), ("synthesize", single), ("synthesize", single, "--json"),
                 ("run", single, "--adversary"), ("synthesize", write_env(tmp_path / "no_obstacles.yaml", mission="F a"))):
        res = cli(*argv)
        assert res.code == 0, res


def test_no_formula_and_no_mission_is_one_line(cli, tmp_path):
    env = write_env(tmp_path / "quiet.yaml")
    for argv in (("synthesize", env), ("run", env, "--adversary"), ("mission", "--env", env, "--out", tmp_path / "o")):
        one_line_error(cli(*argv), f"{env}: mission: no formula given")
    assert not (tmp_path / "o").exists()


# ==========================================================================
# Size limits: one line naming the limit and the option that raises it
# ==========================================================================
def test_max_states_limits_the_automaton(cli):
    formula = " & ".join(f"F p{k}" for k in range(20))
    for argv in (("automaton", formula, "--max-states", "2000"), ("automaton", "F a & F b & F c", "--max-states", "3"),
                 ("synthesize", PAPER, "--max-states", "3")):
        line = one_line_error(cli(*argv), "--max-states")
        assert "states" in line
    assert cli("automaton", "F a & F b & F c", "--max-states", "1000").code == 0


def test_max_input_bytes_limits_the_environment_file(cli):
    size = PAPER.stat().st_size
    for cmd in ("graph", "synthesize"):
        one_line_error(cli(cmd, PAPER, "--max-input-bytes", size - 1), str(PAPER), "--max-input-bytes")
        assert cli(cmd, PAPER, "--max-input-bytes", size, "--json").code == 0


# ==========================================================================
# Depth: deep input works, or is a one-line error; never a RecursionError (70)
# ==========================================================================
def _nested_eventually(depth):
    text = "a"
    for _ in range(depth):
        text = f"F(a & {text})"
    return text


@pytest.mark.parametrize("depth", [1000, 6000])
def test_deep_formulas_never_crash(cli, depth):
    shapes = ["(" * depth + "a" + ")" * depth, " & ".join(["a"] * depth), _nested_eventually(depth)]
    if depth <= 1000:  # X^n a has n + 2 states: deep and large, kept to the depth that must work
        shapes.append("X " * depth + "a")
    for formula in shapes:
        res = cli("automaton", formula, "--format", "json")
        if depth <= 1000:
            assert res.code == 0, res.err[-500:]
        else:
            assert res.code in (0, 2), res.err[-500:]
            if res.code == 2:
                assert res.err.startswith("quadlab: ") and len(res.err.strip().splitlines()) <= 3


def test_deep_yaml_never_crashes(cli, tmp_path):
    env = write_env(tmp_path / "deep.yaml")
    env.write_text(env.read_text() + "units: " + "[" * 2000 + "]" * 2000 + "\n")
    res = cli("graph", env)
    assert res.code == 2 and res.err.startswith("quadlab: ") and "Traceback" not in res.err


def test_a_closed_pipe_is_not_an_error():
    """``quadlab ... | head``: the reader goes away; status 0 and nothing on stderr."""
    import subprocess
    import sys

    from conftest import ROOT

    formula = " & ".join(f"F p{k}" for k in range(8))  # a DOT text of ~200 kB, more than a pipe holds
    proc = subprocess.Popen([sys.executable, "-m", "quadlab.cli", "automaton", formula, "--format", "dot"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.stdout.read(10) == b"digraph FS"
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0 and err == ""
