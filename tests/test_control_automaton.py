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

from quadlab import synthesize
from quadlab.control_automaton import ControlAutomaton, ObservationError, Run, export_json, export_matlab, export_python, verify
from quadlab.environment import environment_from_dict
from quadlab.errors import InputError
from quadlab.policy import value_iteration
from quadlab.scltl import evaluate_lasso

PAPER = "data/surveillance.yaml"
RUN1 = ["base", "rwd1", "base"]
RUN2 = ["base", "rwd2", "dmg1", "rwd3", "base"]


@pytest.fixture(scope="module")
def paper():
    return synthesize(PAPER)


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
