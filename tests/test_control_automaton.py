"""The control automaton C (Def. III.4): the machine, its runs, its exhaustive
verification and its exports (moved here from test_synthesis.py)."""

import dataclasses
import inspect
import math
import shutil
import subprocess
import sys

import networkx as nx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadlab import synthesize
from quadlab.controller.control_automaton import ControlAutomaton, ObservationError, Run, export_json, export_matlab, export_python, verify
from quadlab.environment.definition import environment_from_dict
from quadlab.errors import InputError
from quadlab.objectives.minmax import value_iteration
from quadlab.spec.scltl import evaluate_lasso

from conftest import SURVEILLANCE as PAPER  # noqa: E402
RUN1 = ["base", "rwd1", "base"]
RUN2 = ["base", "rwd2", "dmg1", "rwd3", "base"]


@pytest.fixture
def paper(paper_synthesis):
    """The paper's synthesis (shared by the session; do not mutate it)."""
    return paper_synthesis


def _fly(C, observations):
    """Step a fresh run by hand, observation by observation."""
    run = C.start()
    route, region = [C.initial_region], C.initial_region
    for obs in observations:
        nxt = run.step(region, obs)
        if nxt is None:
            break
        route.append(nxt)
        region = nxt
    return route, run


# --------------------------------------------------------------------------- runs


def test_run_1_and_run_2_of_the_paper(paper):
    C = paper.control_automaton
    route, run = _fly(C, RUN1)
    assert route == ["r5", "r1", "r5"]
    assert run.accepted and run.distance == pytest.approx(3.0, abs=1e-9)
    route, run = _fly(C, RUN2)
    assert route == ["r5", "r1", "r2", "r3", "r5"]
    assert run.accepted and run.distance == pytest.approx(paper.policy.worst_case, abs=1e-9)
    # C.run is the same stepping, and a Run records what happened
    full = C.run(RUN2)
    assert full.regions == route and full.observations == RUN2 and full.accepted
    assert full.history == list(zip(route, RUN2)) and full.region is None
    assert full.distance == pytest.approx(run.distance, abs=1e-12)
    assert full.guaranteed == 0.0 and C.start().guaranteed == pytest.approx(paper.policy.worst_case)
    assert full.to_dict() == {"regions": route, "observations": RUN2, "distance": full.distance, "accepted": True}


def test_adversary_forces_the_worst_case(paper):
    C = paper.control_automaton
    run = C.start()
    region = run.region
    while True:
        obs = C.worst_observation(run, region)
        region = run.step(region, obs)
        if region is None:
            break
    assert run.distance == pytest.approx(paper.policy.worst_case, abs=1e-9)
    assert C.run(adversary=True).history == run.history
    assert C.run(choose=C.worst_observation).history == run.history


def test_the_machine_is_immutable_and_runs_are_independent(paper):
    C = paper.control_automaton
    with pytest.raises(dataclasses.FrozenInstanceError):
        C.policy = None
    a, b = C.start(), C.start()
    a.step("r5", "base")
    a.step("r1", "rwd2")
    assert b.state == -1 and b.region == "r5" and b.observations == []
    assert b.step("r5", "base") == "r1" and b.step("r1", "rwd1") == "r5"
    assert a.region == "r2" and a.regions == ["r5", "r1", "r2"]
    C.run(RUN1)
    assert a.region == "r2" and C.start().state == -1


def test_choose_sees_the_run_and_region(paper):
    C = paper.control_automaton
    seen = []

    def choose(run, region):
        assert isinstance(run, Run) and region == run.region
        seen.append((region, len(run.observations)))
        return RUN2[len(run.observations)]

    run = C.run(choose=choose)
    assert run.observations == RUN2 and seen == [(r, k) for k, r in enumerate(C.run(RUN2).regions)]


def test_control_automaton_rejects_bad_observations(paper):
    C = paper.control_automaton
    run = C.start()
    with pytest.raises(ObservationError, match="cannot show 'rwd1'"):
        run.step("r5", "rwd1")
    with pytest.raises(ObservationError, match="starts at r5"):
        run.step("r1", "rwd1")
    run.step("r5", "base")
    with pytest.raises(ObservationError, match="sent the quadrotor to r1"):
        run.step("r2", "rwd2")
    with pytest.raises(ObservationError, match="r1 cannot show 'dmg1'"):
        run.step("r1", "dmg1")
    assert run.observations == ["base"]  # a refused observation changes nothing
    run.step("r1", "rwd1")
    run.step("r5", "base")
    with pytest.raises(ObservationError, match="already accepted"):
        run.step("r5", "base")


def test_run_on_observations_has_one_line_errors(paper):
    C = paper.control_automaton
    cases = [
        (dict(observations=["base", "dmg1"]), ObservationError, r"observation 2 \('dmg1'\) cannot be shown at region r1 \(it shows rwd1, rwd2\)"),
        (dict(observations=["base", "rwd2"]), ObservationError, "the 2 observations ran out at r2 before the mission was accepted"),
        (dict(observations=[]), ObservationError, "ran out at r5"),
        (dict(observations=RUN1 + ["base", "x"]), ObservationError, r"accepted after 3 observations; 2 left over \(base,x\)"),
        (dict(observations="base"), InputError, "list of property names"),
        (dict(observations=["base", 3]), InputError, "list of property names"),
        (dict(), InputError, "exactly one of"),
        (dict(observations=RUN1, adversary=True), InputError, "exactly one of"),
        (dict(adversary=True, choose=lambda r, g: "base"), InputError, "exactly one of"),
        (dict(choose="base"), InputError, "callable"),
        (dict(adversary=True, max_steps=-1), InputError, "max_steps"),
        (dict(choose=lambda run, region: "nothing"), ObservationError, "cannot be shown at region r5"),
    ]
    for kw, error, message in cases:
        with pytest.raises(error, match=message) as info:
            C.run(**kw)
        assert "\n" not in str(info.value)
        assert issubclass(info.type, InputError) and issubclass(info.type, ValueError)


def test_public_entry_points_check_their_arguments(paper):
    C = paper.control_automaton
    with pytest.raises(ObservationError, match="unknown region 'nowhere'; regions are r1, r2, r3, r4, r5"):
        C.possible_observations("nowhere")
    with pytest.raises(ObservationError, match="unknown region"):
        C.possible_observations(None)
    with pytest.raises(InputError, match="not a state"):
        C.delta(10**6, ("r1", "rwd1"))
    with pytest.raises(InputError, match="not a state"):
        C.output("0")
    with pytest.raises(ObservationError, match="expected a sensed state"):
        C.delta(-1, "r5")
    with pytest.raises(InputError, match="needs a quadlab Policy"):
        ControlAutomaton("policy")
    with pytest.raises(InputError, match="started by this control automaton"):
        C.worst_observation(synthesize(PAPER).control_automaton.start(), "r5")
    for bad in (0, -3, 1.5, True, None):
        with pytest.raises(InputError, match="max_runs must be a positive int"):
            verify(C, max_runs=bad)
    with pytest.raises(InputError, match="expected a ControlAutomaton"):
        verify(paper.policy)
    with pytest.raises(InputError, match="fsa must be an automaton"):
        verify(C, fsa="F a")
    with pytest.raises(InputError, match="weight must be a callable"):
        verify(C, weight=1.0)


def test_unrealizable_missions_run_only_on_given_observations():
    s = synthesize(PAPER, "F rwd1")  # r1 may always show rwd2
    C = s.control_automaton
    with pytest.raises(InputError, match="may never end"):
        C.run(adversary=True)
    run = C.run(adversary=True, max_steps=7)
    assert len(run.observations) == 7 and not run.accepted and run.region is not None
    assert C.run(["base", "rwd1"]).accepted


# --------------------------------------------------------------------------- verification


def test_exhaustive_verification_of_the_paper_policy(paper):
    v = verify(paper.control_automaton)
    assert v.ok and v.complete, v.failures
    assert v.worst_distance == pytest.approx(paper.policy.worst_case, abs=1e-9)
    assert [r for r, _ in v.worst_run][:4] == ["r5", "r1", "r2", "r3"]
    # every accepted word satisfies the formula by direct evaluation (any continuation)
    word = [frozenset({p}) for _, p in v.worst_run]
    assert evaluate_lasso(paper.formula, word, [frozenset({"base"})])
    # the worst run is the adversary's, and the number of runs is that of the behaviours
    assert list(v.worst_run) == paper.control_automaton.run(adversary=True).history
    assert v.runs == len(_all_behaviours(paper.control_automaton))
    # lengths come from the weights given, independently of the product's
    doubled = verify(paper.control_automaton, weight=lambda a, b: 2 * paper.ts.weight((a, b)))
    assert not doubled.ok and doubled.all_accepted is False and doubled.worst_distance == pytest.approx(2 * v.worst_distance)


def test_verification_stopped_by_max_runs_is_not_ok(paper):
    v = verify(paper.control_automaton, max_runs=1)
    assert v.runs == 1 and not v.complete and not v.ok
    v = verify(paper.control_automaton, max_runs=4)  # exactly the 4 behaviours
    assert v.runs == 4 and v.complete and v.ok


def test_verification_catches_a_bad_policy(paper):
    # the same product with a policy that always flies to r4 fails the check
    P = paper.product
    bad = value_iteration(P)
    slots = bad.slot.copy()
    for k in range(P.number_of_states):
        for s in P.slots(k):
            if P.action(s)[1] == "r4" or (P.action(s)[0] == "r4" and P.action(s)[1] == "r2"):
                slots[k] = s
                break
    object.__setattr__(bad, "slot", slots)
    v = verify(ControlAutomaton(bad))
    assert not v.ok


def _corridor(n):
    """n unit squares in a row; only the last shows g; E joins neighbours only."""
    regions = [{"id": f"c{k}", "polygon": [[2 * k, 0], [2 * k + 1, 0], [2 * k + 1, 1], [2 * k, 1]],
                "properties": ["g" if k == n - 1 else "c"]} for k in range(n)]
    env = environment_from_dict({"name": "corridor", "boundary": [[-1, -1], [2 * n, -1], [2 * n, 2], [-1, 2]],
                                 "robot": {"radius": 0.1}, "initial_region": "c0", "regions": regions})
    E = nx.Graph()
    for k in range(n - 1):
        E.add_edge(f"c{k}", f"c{k + 1}", weight=2.0)
    return env, E


def test_verify_and_run_do_not_recurse_on_run_length():
    n = 300
    env, E = _corridor(n)
    s = synthesize(env, "F g", graph=E)
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(len(inspect.stack()) + 120)  # far fewer frames than the run has steps
    try:
        v = verify(s.control_automaton)
        run = s.control_automaton.run(adversary=True)
    finally:
        sys.setrecursionlimit(limit)
    assert v.ok and v.runs == 1 and len(v.worst_run) == n
    assert v.worst_distance == pytest.approx(2.0 * (n - 1)) == run.distance
    assert run.regions == [f"c{k}" for k in range(n)]


# --------------------------------------------------------------------------- exports


def _all_behaviours(C):
    """Every sequence of observations the environment can produce under C,
    by replaying each prefix on a fresh run."""
    out, todo = [], [[]]
    while todo:
        prefix = todo.pop(0)
        run = C.start()
        for p in prefix:
            run.step(run.region, p)
        if run.region is None:
            out.append(prefix)
        else:
            todo.extend(prefix + [p] for p in C.possible_observations(run.region))
    return out


def test_exported_python_module_agrees_on_every_behaviour(paper, tmp_path):
    C = paper.control_automaton
    path = tmp_path / "policy.py"
    export_python(C, path)
    ns = {}
    exec(compile(path.read_text(), str(path), "exec"), ns)
    behaviours = _all_behaviours(C)
    assert len(behaviours) == 4  # rwd1 at r1; or rwd2 at r1 and any of three at r2
    for obs in behaviours:
        ns["reset"]()
        run = C.start()
        region = C.initial_region
        for p in obs:
            a = run.step(region, p)
            b = ns["next_region"](region, p)
            assert a == b
            region = a
            if a is None:
                break
    ns["reset"]()
    with pytest.raises(ValueError, match="cannot show"):
        ns["next_region"]("r5", "rwd1")


def test_exported_json_has_the_reachable_automaton(paper, tmp_path):
    data = export_json(paper.control_automaton, tmp_path / "policy.json")
    assert data["initial_region"] == "r5"
    assert data["worst_case_distance"] == pytest.approx(paper.policy.worst_case)
    assert data["initial"]["on_observation"] == {"base": 1}
    first = data["states"][0]
    assert first["region"] == "r5" and first["next_region"] == "r1"
    assert (tmp_path / "policy.json").exists()
    assert math.isclose(first["worst_case_to_go"], paper.policy.worst_case, abs_tol=1e-9)


def _octave():
    return shutil.which("octave-cli") or shutil.which("octave")


@pytest.mark.octave
def test_exported_matlab_function_runs_in_octave(paper, tmp_path):
    import os

    src = export_matlab(paper.control_automaton, tmp_path / "quadlab_policy.m")
    assert src.startswith("function next = quadlab_policy(region, observation)")
    assert "persistent state" in src
    octave = _octave()
    if octave is None:
        if os.environ.get("CI") == "true":
            pytest.fail("GNU Octave is missing in CI (.ci/run installs Debian's octave)")
        pytest.skip("GNU Octave is not installed (apt-get install octave)")
    script = (
        "quadlab_policy('reset'); "
        "a = quadlab_policy('r5', 'base'); b = quadlab_policy('r1', 'rwd2'); c = quadlab_policy('r2', 'dmg1'); "
        "d = quadlab_policy('r3', 'rwd3'); e = quadlab_policy('r5', 'base'); "
        "printf('%s,%s,%s,%s,[%s]\\n', a, b, c, d, e); "
        "quadlab_policy('reset'); quadlab_policy('r5', 'base'); "
        "try, quadlab_policy('r1', 'dmg1'); catch err, disp(err.message); end"
    )
    out = subprocess.run([octave, "--no-gui", "--quiet", "--eval", script], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert lines[0] == "r1,r2,r3,r5,[]"
    assert "cannot show dmg1" in lines[1]


# --------------------------------------------------------------------------- hostile text in the exports

SENTINEL = "SENTINEL"


def _hostile_missions(sentinel):
    touch = f"system('touch {sentinel}')"
    py = f"__import__('os').system('touch {sentinel}')"
    return [
        "F rwd3 |\nexit",
        f"F rwd3 |\n{touch}",
        f"a\r{touch}\rexit",
        f"x\n%{{\n{touch}\n%}}\n",
        f"#{{\n{touch}\n#}}",
        f"'); {touch}; %",
        f'"""; {py}; """',
        f"'''\n{py}\n'''",
        f"a\u2028{py}\u2029{touch}",
        f"b\x0c\x0b\x1c\x1d\x1e\x85{touch}\n{py}",
        f"\\\n{py}\n\\",
        "\x1b[2J\x00exit",
        "",
    ]


def _with_formula(s, formula):
    """The paper's control automaton, but with ``formula`` as its mission text."""
    fsa = dataclasses.replace(s.fsa, formula=formula)
    P = dataclasses.replace(s.product, fsa=fsa)
    return ControlAutomaton(dataclasses.replace(s.policy, product=P))


def _need_octave():
    import os

    octave = _octave()
    if octave is None:
        if os.environ.get("CI") == "true":
            pytest.fail("GNU Octave is missing in CI (.ci/run installs Debian's octave)")
        pytest.skip("GNU Octave is not installed (apt-get install octave)")
    return octave


def _octave_run(octave, script, cwd):
    out = subprocess.run([octave, "--no-gui", "--quiet", "--norc", "--eval", script], cwd=cwd, capture_output=True,
                         text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.mark.octave
def test_hostile_missions_never_run_in_octave_or_python(paper, tmp_path):
    sentinel = tmp_path / SENTINEL
    missions = _hostile_missions(sentinel)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        real = synthesize(PAPER, missions[0])  # a mission that parses, with a newline before 'exit'
    bases = [real] + [paper] * (len(missions) - 1)
    automata = [real.control_automaton] + [_with_formula(paper, m) for m in missions[1:]]
    expected, calls = [], []
    pycode = ["import importlib, sys", f"sys.path.insert(0, {str(tmp_path)!r})"]
    for k, C in enumerate(automata):
        name = f"policy_{k}"
        src = export_matlab(C, tmp_path / f"{name}.m")
        plain = _with_formula(bases[k], "F x")
        assert src.count("\n") == export_matlab(plain, name=name).count("\n")  # no line added
        assert all(" " <= ch <= "~" for line in src.splitlines() for ch in line)
        py = export_python(C, tmp_path / f"{name}.py")
        assert py.count("\n") == export_python(plain).count("\n")
        assert all(" " <= ch <= "~" for line in py.splitlines() for ch in line)
        data = export_json(C, tmp_path / f"{name}.json")
        assert data["formula"] == missions[k]
        history = C.run(adversary=True).history
        expected.append("".join(f"{r}|" for r in C.run(adversary=True).regions[1:]) + "|")
        calls.append(f"{name}('reset'); " + " ".join(f"printf('%s|', {name}({_m(r)}, {_m(o)}));" for r, o in history)
                     + " printf('\\n');")
        pycode.append(f"m = importlib.import_module({name!r}); m.reset(); assert m.MISSION == {missions[k]!r}, m.MISSION")
        pycode.append(f"print(''.join((m.next_region(r, o) or '') + '|' for r, o in {history!r}))")
    octave_out = _octave_run(_need_octave(), " ".join(calls), tmp_path)
    assert not sentinel.exists(), "the Matlab export ran input text"
    lines = octave_out.strip().splitlines()
    assert lines == expected
    out = subprocess.run([sys.executable, "-c", "\n".join(pycode)], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert not sentinel.exists(), "the Python export ran input text"
    assert out.stdout.strip().splitlines() == expected


def _m(text):
    from quadlab.controller.exports import _matlab_string

    return _matlab_string(text)


def _hostile_names_automaton(sentinel):
    """A control automaton whose region names are hostile: from r0 it flies to
    ``y`` (which shows g or h), and on h on to ``x`` (which shows g); mission F g."""
    from types import SimpleNamespace

    from quadlab.spec.automaton import fsa_from_formula
    from quadlab.product import product
    from quadlab.abstraction.transition_system import transition_system

    x = f"x'); system('touch {sentinel}'); %\n%{{\nexit"
    y = f'y"""\u2028__import__("os").system("touch {sentinel}")\r\nK\u00fcche \\'
    shows = {"r0": ("base",), x: ("g",), y: ("g", "h")}
    env = SimpleNamespace(region_ids=tuple(shows), properties=("base", "g", "h"), initial_region="r0",
                          regions=tuple(SimpleNamespace(id=r, properties=p, probabilities=None) for r, p in shows.items()),
                          satisfaction=tuple((r, p) for r, ps in shows.items() for p in ps), model="nondeterministic")
    E = nx.Graph()
    E.add_edge("r0", y, weight=1.0)
    E.add_edge("r0", x, weight=5.0)
    E.add_edge(y, x, weight=1.0)
    T = transition_system(env, E)
    P = product(T, fsa_from_formula("F g", props=env.properties))
    return ControlAutomaton(value_iteration(P)), x, y


@pytest.mark.octave
def test_hostile_region_names_are_data_in_octave_and_python(tmp_path):
    sentinel = tmp_path / SENTINEL
    C, x, y = _hostile_names_automaton(sentinel)
    assert C.run(["base", "h", "g"]).regions == ["r0", y, x]
    src = export_matlab(C, tmp_path / "hostile.m")
    assert all(" " <= ch <= "~" for line in src.splitlines() for ch in line)
    # Octave answers with the names themselves (compared as UTF-8 bytes)
    script = ("hostile('reset'); a = hostile('r0', 'base'); b = hostile(a, 'h'); c = hostile(b, 'g'); "
              "printf('%d ', double(a)); printf('\\n'); printf('%d ', double(b)); printf('\\n'); printf('[%s]\\n', c); "
              f"hostile('reset'); d = hostile('r0', 'base'); e = hostile({_m(y)}, 'g'); printf('[%s]\\n', e); "
              "hostile('reset'); try, hostile('r0', 'h'); catch err, disp(err.message); end")
    lines = _octave_run(_need_octave(), script, tmp_path).splitlines()
    assert not sentinel.exists(), "the Matlab export ran a region name"
    assert [int(v) for v in lines[0].split()] == list(y.encode("utf-8"))
    assert [int(v) for v in lines[1].split()] == list(x.encode("utf-8"))
    assert lines[2:5] == ["[]", "[]", "region r0 cannot show h; it shows one of base"]
    py = export_python(C, tmp_path / "hostile.py")
    assert all(" " <= ch <= "~" for line in py.splitlines() for ch in line)
    code = ("import sys; sys.path.insert(0, '.'); import hostile; hostile.reset(); "
            "a = hostile.next_region('r0', 'base'); b = hostile.next_region(a, 'h'); c = hostile.next_region(b, 'g'); "
            "print(ascii([a, b, c]))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert not sentinel.exists(), "the Python export ran a region name"
    assert out.stdout.strip() == ascii([y, x, None])
    assert export_json(C)["states"][1]["region"] == y


def test_matlab_function_names_are_checked(paper, tmp_path):
    from quadlab.controller.exports import check_matlab_name

    C = paper.control_automaton
    ok = "a" + "_" * 61 + "z"
    assert len(ok) == 63 and export_matlab(C, name=ok).startswith(f"function next = {ok}(")
    bad = {
        "for": "keyword", "end": "keyword", "endfunction": "keyword", "unwind_protect": "keyword",
        "exit": "shadow", "quit": "shadow", "system": "shadow", "delete": "shadow", "eval": "shadow", "pi": "shadow",
        "i": "shadow", "strcmp": "shadow", "ok" * 32: "at most 63", "_x": "ASCII letter", "1x": "ASCII letter",
        "na\u00efve": "ASCII letter", "a-b": "ASCII letter", "a\nexit": "ASCII letter", "": "ASCII letter",
        "a b": "ASCII letter",
    }
    for name, why in bad.items():
        with pytest.raises(InputError, match=why) as info:
            export_matlab(C, name=name)
        assert "\n" not in str(info.value)
    with pytest.raises(InputError, match="must be a string"):
        check_matlab_name(3)
    for path, why in (("my-policy.m", "ASCII letter"), ("exit.m", "shadow"), ("policy.txt", "must end in .m"),
                      ("end.m", "keyword")):
        with pytest.raises(InputError, match=why) as info:
            export_matlab(C, tmp_path / path)
        assert str(tmp_path / path) in str(info.value)
    with pytest.raises(InputError, match="in a file of its name"):
        export_matlab(C, tmp_path / "a.m", name="b")
    for path in ("my-policy.py", "class.py", "policy.txt", "p\u00f6licy.py"):
        with pytest.raises(InputError, match="module name|must end in .py"):
            export_python(C, tmp_path / path)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.octave
def test_reserved_matlab_names_agree_with_octave(tmp_path):
    from quadlab.controller.exports import MATLAB_BUILTINS, MATLAB_KEYWORDS

    names = sorted(MATLAB_BUILTINS)
    script = ("k = iskeyword(); printf('%s ', k{:}); printf('\\n'); "
              + " ".join(f"printf('%d ', exist('{n}'));" for n in names) + " printf('\\n');")
    lines = _octave_run(_need_octave(), script, tmp_path).splitlines()
    assert set(lines[0].split()) <= MATLAB_KEYWORDS
    known = dict(zip(names, (int(v) for v in lines[1].split())))
    assert [n for n, e in known.items() if e == 0] == []  # each one is a function or variable Octave knows


def test_unrealizable_missions_are_not_exported(tmp_path):
    from quadlab.controller.exports import UnrealizableError, export_files

    C = synthesize(PAPER, "F rwd1").control_automaton
    for export in (export_matlab, export_python, export_json):
        with pytest.raises(UnrealizableError, match="not realizable .J\\* = infinity.: the environment can defeat every policy"):
            export(C)
    with pytest.raises(InputError, match="not realizable"):
        export_files(C, matlab=tmp_path / "p.m", json=tmp_path / "p.json", python=tmp_path / "p.py")
    assert list(tmp_path.iterdir()) == []


def test_export_files_checks_everything_before_writing_and_builds_the_tables_once(paper, tmp_path):
    from quadlab.controller.exports import export_files

    C = _with_formula(paper, paper.formula)  # a fresh machine: nothing built for it yet
    calls = []
    table = C.table
    object.__setattr__(C, "table", lambda: calls.append(1) or table())
    with pytest.raises(InputError, match="module name"):
        export_files(C, matlab=tmp_path / "ok.m", json=tmp_path / "ok.json", python=tmp_path / "not-ok.py")
    assert list(tmp_path.iterdir()) == []
    written = export_files(C, matlab=tmp_path / "ok.m", json=tmp_path / "ok.json", python=tmp_path / "ok.py")
    export_matlab(C, name="again")
    assert [p.name for p in written] == ["ok.m", "ok.json", "ok.py"] and len(calls) == 1
    assert (tmp_path / "ok.m").read_text() == export_matlab(C, name="ok")


def test_exports_replace_a_planted_symlink_instead_of_following_it(paper, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    target = tmp_path / "policy.m"
    target.symlink_to(victim)
    export_matlab(paper.control_automaton, target)
    assert victim.read_text() == "keep me"
    assert not target.is_symlink() and target.read_text().startswith("function next = policy(")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.m", "victim.txt"]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(st.characters(blacklist_categories=("Cs",)), max_size=40))
def test_any_mission_text_stays_data_in_every_export(paper, text):
    import ast

    C = _with_formula(paper, text)
    reference = _with_formula(paper, "F x")
    py, ref = export_python(C), export_python(reference)
    tree, ref_tree = ast.parse(py), ast.parse(ref)
    assert [type(n) for n in tree.body] == [type(n) for n in ref_tree.body]  # no statement added or removed
    ns = {}
    exec(compile(tree, "<export>", "exec"), ns)
    assert ns["MISSION"] == text and ns["__doc__"] == ast.get_docstring(ref_tree, clean=False)
    m = export_matlab(C).splitlines()
    m_ref = export_matlab(reference).splitlines()
    assert len(m) == len(m_ref) and all(" " <= ch <= "~" for line in m for ch in line)
    assert [a == b for a, b in zip(m, m_ref)].count(False) <= 1  # only the Mission comment differs
    assert export_json(C)["formula"] == text
