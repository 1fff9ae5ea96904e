"""Property test: the command on hostile input (issue 8).

``main()`` is driven in-process with generated names, formulas, options and
paths (control characters, unicode, huge numbers, empty strings).  Whatever the
input, the command answers with status 0 or 2, never 70 (a bug); a status 2
has one first stderr line ``quadlab: ...``; no traceback; and nothing it
prints carries a control character to the terminal (JSON output escapes its
own).
"""

import json

from conftest import DATA, SURVEILLANCE
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadlab.cli import main

HOSTILE_CHARS = ["\x1b", "\x1b[2J", "\x07", "\n", "\r", "\t", "\x7f", "\x9b", "\u2028", "\u202e", "\ufeff",
                 "\udcff", "$x$", "%", "'", '"', "\\", "{", "}", "é", "𝐅", "😀", ",", " ", "..", "-"]
NUMBERS = ["0", "-1", "1e309", "nan", "inf", "-inf", "9" * 400, "9" * 5000, "0x10", "1_000", "3.5", ""]

# argv strings cannot hold NUL (execve refuses them); everything else can, and
# undecodable bytes arrive as lone surrogates (surrogateescape)
hostile_text = st.one_of(
    st.text(st.characters(blacklist_characters="\x00"), max_size=30),
    st.lists(st.sampled_from(HOSTILE_CHARS + ["a", "b", "rwd1", "base", "F", "&", "(", ")"]), max_size=8).map("".join),
    st.sampled_from(NUMBERS),
)

ATOMS = ["a", "b", "base", "rwd1", "rwd2", "dmg1", "true", "false", "A", "1x", "a b"]


def _formula(children):
    return st.one_of(
        st.tuples(st.sampled_from(["!", "X ", "F ", "G "]), children).map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(children, st.sampled_from([" & ", " | ", " U ", " -> ", " R "]), children)
          .map(lambda t: f"({t[0]}{t[1]}{t[2]})"),
    )


formulas = st.one_of(
    st.recursive(st.sampled_from(ATOMS), _formula, max_leaves=6),
    st.tuples(st.recursive(st.sampled_from(ATOMS), _formula, max_leaves=4), hostile_text,
              st.integers(0, 40)).map(lambda t: t[0][:t[2]] + t[1] + t[0][t[2]:]),
    hostile_text,
)
prop_lists = st.one_of(st.lists(st.sampled_from(ATOMS + HOSTILE_CHARS), max_size=4).map(",".join), hostile_text)
options = st.lists(st.sampled_from(["--alphabet", "--acceptance", "--format", "--max-states", "--max-input-bytes",
                                    "--strict", "--json", "--props", "--formula", "--objective", "--budget",
                                    "--budget-resolution", "--sample", "max-probability", "budget",
                                    "expected-distance"]) | hostile_text, max_size=3)


def check(code, out, err):
    assert code in (0, 2), err[-2000:]
    assert "Traceback" not in err
    if code == 2:
        assert err.splitlines()[0].startswith("quadlab: "), err
    for ch in out + err:
        assert ch == "\n" or ch.isprintable(), (repr(ch), err[-500:], out[-500:])


def run(capsys, argv):
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    check(code, out, err)
    return code, out, err


SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture],
                    derandomize=True)


@SETTINGS
@given(formula=formulas, props=st.none() | prop_lists, extra=options,
       fmt=st.sampled_from(["table", "json", "dot", "hoa"]), alphabet=st.sampled_from(["singleton", "powerset"]))
def test_automaton_on_hostile_formulas_and_props(capsys, formula, props, extra, fmt, alphabet):
    argv = ["automaton", formula, "--format", fmt, "--alphabet", alphabet, "--max-states", "2000", *extra]
    if props is not None:
        argv += ["--props", props]
    code, out, _ = run(capsys, argv)
    if code == 0 and fmt == "json" and "--format" not in extra:
        json.loads(out)


@SETTINGS
@given(formula=formulas, observe=st.none() | prop_lists, extra=options, cmd=st.sampled_from(["synthesize", "run"]),
       env=st.sampled_from([SURVEILLANCE, DATA / "surveillance_probabilistic.yaml"]))
def test_synthesize_and_run_on_hostile_missions(capsys, formula, observe, extra, cmd, env):
    argv = [cmd, str(env), "--formula", formula, "--max-states", "2000", *extra]
    if cmd == "run":
        argv += ["--observe", observe] if observe is not None else ["--adversary"]
    run(capsys, argv)


def _env_text(name, rid, prop, number):
    return (f"name: {json.dumps(name)}\nboundary: [[0,0],[4,0],[4,4],[0,{number}]]\n"
            f"robot: {{radius: 0.2, safety_margin: 0.05}}\ninitial_region: {json.dumps(rid)}\n"
            f"mission: {json.dumps('F ' + prop)}\nregions:\n"
            f"  - {{id: {json.dumps(rid)}, polygon: [[0.5,0.5],[1.5,0.5],[1.5,1.5],[0.5,1.5]], "
            f"properties: [{json.dumps(prop)}, base]}}\n"
            f"  - {{id: r9, polygon: [[2.5,2.5],[3.5,2.5],[3.5,3.5],[2.5,3.5]], properties: [base]}}\n")


@SETTINGS
@given(name=hostile_text, rid=st.sampled_from(["r1", "no", "on", "x y", "é"]) | hostile_text,
       prop=st.sampled_from(["a", "yes", "true", "A"]) | hostile_text,
       number=st.sampled_from(["4", "4.0", "4e0", "1:30", "1e300", "9" * 400, ".inf", "'4'", "null"]),
       cmd=st.sampled_from(["graph", "synthesize", "run"]), out_name=st.none() | hostile_text)
def test_commands_on_hostile_environment_files(capsys, tmp_path_factory, name, rid, prop, number, cmd, out_name):
    folder = tmp_path_factory.mktemp("hostile")
    env = folder / "env.yaml"
    env.write_text(_env_text(name, rid, prop, number), encoding="utf-8", errors="surrogatepass")
    argv = [cmd, str(env)]
    if cmd == "run":
        argv.append("--adversary")
    if out_name is not None and cmd == "synthesize":
        # a hostile file name inside the test's folder (never a path elsewhere)
        argv += ["--export-json", str(folder / out_name.replace("/", "_"))]
    run(capsys, argv)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture], derandomize=True)
@given(argv=st.lists(hostile_text | st.sampled_from(["graph", "automaton", "synthesize", "run", "--help", "-h",
                                                     "--json", str(SURVEILLANCE)]), max_size=5),
       help_of=st.sampled_from(["mission", "simulate", None]))
def test_arbitrary_argument_lists(capsys, argv, help_of):
    """Any argument list; the flying commands only with --help (flights are not for a property test)."""
    run(capsys, [help_of, "--help", *argv] if help_of else argv)


class _ReachedTheWork(BaseException):  # not an Exception: main() lets it through
    pass


def run_until_the_work(capsys, monkeypatch, work, argv):
    """Run ``argv`` with ``work`` (a dotted name) replaced by a sentinel: the
    command either stops at its checks (checked like any run) or gets there."""
    def reached(*a, **k):
        raise _ReachedTheWork
    monkeypatch.setattr(work, reached)
    capsys.readouterr()
    try:
        code = main(argv)
    except _ReachedTheWork:
        return
    check(code, *capsys.readouterr())


@SETTINGS
@given(out=hostile_text, controllers=prop_lists | st.sampled_from(["pid", "lqr", "pid,lqr", "lqr,pid"]),
       env=st.none() | st.sampled_from([str(SURVEILLANCE), "/dev/zero", "", "missing.yaml"]),
       extra=st.lists(st.sampled_from(["--max-states", "--max-input-bytes", "--meshcat-host"]) | hostile_text, max_size=2))
def test_mission_options_are_checked_before_the_work(capsys, monkeypatch, tmp_path_factory, out, controllers, env, extra):
    """Every option of ``mission`` is checked before anything is flown."""
    folder = tmp_path_factory.mktemp("mission")
    argv = ["mission", "--out", str(folder / out.replace("/", "_")), "--controllers", controllers, *extra]
    if env is not None:
        argv += ["--env", env]
    run_until_the_work(capsys, monkeypatch, "quadlab.case_study.compute_case_study", argv)


@SETTINGS
@given(values=st.lists(st.tuples(st.sampled_from(["--speed", "--noise", "--dropout", "--latency", "--gust", "--seed",
                                                  "--max-time", "--controller", "--observe", "--random", "--html"]),
                                 hostile_text | st.sampled_from(NUMBERS)), max_size=3))
def test_simulate_options_are_checked_before_the_flight(capsys, monkeypatch, tmp_path_factory, values):
    """Every option of ``simulate`` is checked before the flight."""
    folder = tmp_path_factory.mktemp("simulate")
    argv = ["simulate", str(SURVEILLANCE)]
    for option, value in values:
        argv += [option, str(folder / value.replace("/", "_")) if option == "--html" else value]
    run_until_the_work(capsys, monkeypatch, "quadlab.simulation.simulate", argv)
