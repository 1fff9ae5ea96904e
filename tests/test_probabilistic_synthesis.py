"""Issue 9 through the whole pipeline: random probabilistic environments and
formulas against Storm, games against plain value iteration, Monte Carlo runs
of the control automaton against the computed values, the JSON keys and the CLI."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from quadlab import synthesize
from quadlab.environment.definition import environment_from_dict
from quadlab.errors import InputError
from quadlab.environment.generate import city_dict
from quadlab.objectives.stochastic.sampling import sample_runs
from quadlab.structure import Arrays

from conftest import DATA, SURVEILLANCE  # noqa: E402

PROB = str(DATA / "surveillance_probabilistic.yaml")
PAPER = str(SURVEILLANCE)
TEMPLATES = ["F {a} & F {b}", "!{c} U {a}", "F ({a} & F {b})", "(!{c} U {a}) & F {b}", "F {a} | (F {b} & F {c})"]


def probabilistic_environment(seed, game=False):
    """A small generated city whose multi-property regions get random
    probabilities (with ``game``, some stay adversarial), and a random mission."""
    rng = np.random.default_rng(seed)
    d = city_dict(int(rng.integers(4, 7)), n_blocks=(1, 2), seed=seed)
    props = set()
    for r in d["regions"]:
        ps = r["properties"]
        props.update(ps)
        if len(ps) > 1 and not (game and rng.random() < 0.5):
            c = rng.integers(1, 6, size=len(ps))
            r["properties"] = {p: f"{int(x)}/{int(c.sum())}" for p, x in zip(ps, c)}
    props = sorted(props - {"base"})
    a, b, c = rng.choice(props, size=3, replace=len(props) < 3)
    return environment_from_dict(d), TEMPLATES[int(rng.integers(len(TEMPLATES)))].format(a=a, b=b, c=c)


def quiet_synthesize(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return synthesize(*args, **kw)


# --------------------------------------------------------------------------- Storm


@pytest.mark.parametrize("seed", range(5))
def test_random_probabilistic_environments_agree_with_storm(seed, tmp_path):
    pytest.importorskip("stormpy")
    from quadlab.objectives.stochastic.storm import storm_value

    env, formula = probabilistic_environment(seed)
    assert env.model in ("mdp", "nondeterministic")
    path = tmp_path / "p.prism"
    mp = quiet_synthesize(env, formula, objective="max-probability")
    P = mp.product
    assert mp.summary()["probability"] == pytest.approx(storm_value(P, path, "max-probability"), abs=1e-6)
    ed = quiet_synthesize(env, formula, objective="expected-distance")
    ref = storm_value(P, path, "expected-distance")
    if math.isinf(ref):
        assert ed.summary()["expected_distance"] is None and "reason" in ed.summary()
        assert ed.summary()["probability"] == pytest.approx(mp.summary()["probability"], abs=1e-9)
    else:
        assert ed.summary()["expected_distance"] == pytest.approx(ref, rel=1e-6)
    # discretised budget against Storm on the same rounded model (Storm's reward
    # bounds need whole rewards)
    delta, D = 0.5, round(float(np.random.default_rng(seed).uniform(2, 12)), 2)
    b = quiet_synthesize(env, formula, objective="budget", budget=D, budget_resolution=delta)
    units = np.ceil(np.asarray(P.slot_weight) / delta - 1e-9)
    ref_b = storm_value(P, path, "budget", budget=math.floor(D / delta + 1e-9), weights=units)
    s = b.summary()
    assert (s["budget_method"], s["budget_resolution"], s["budget"]) == ("discretised", delta, D)
    assert s["probability_within_budget"] == s["probability"] == pytest.approx(ref_b, abs=1e-6)


def test_exact_budget_reaches_one_at_the_worst_case_distance():
    s = synthesize(PROB)
    J = s.summary()["worst_case_distance"]
    assert synthesize(PROB, objective="budget", budget=J).probability == pytest.approx(1.0, abs=1e-12)
    below = synthesize(PROB, objective="budget", budget=J - 1e-3).probability
    assert below < 1.0
    curve = [synthesize(PROB, objective="budget", budget=D).probability for D in (2.0, 4.0, 6.0, 8.0)]
    assert curve == sorted(curve) and curve[-1] <= below
    # discretised: a lower bound, and 1 once the rounding along the route is covered
    d = synthesize(PROB, objective="budget", budget=J, budget_resolution=0.25)
    assert d.probability <= 1.0 and synthesize(PROB, objective="budget", budget=J + 2, budget_resolution=0.25).probability == pytest.approx(1.0)


# --------------------------------------------------------------------------- games


def plain_value_iteration(P, sweeps=20000):
    """max over slots of (expectation, or min over an adversarial slot's
    successors), iterated from 0: converges from below to Pmax."""
    A = Arrays.of(P)
    V = A.final.astype(float)
    counts = np.diff(A.succ_ptr)
    for _ in range(sweeps):
        vs = V[A.succ]
        exp = np.add.reduceat(vs * A.prob, A.succ_ptr[:-1])
        worst = np.minimum.reduceat(vs, A.succ_ptr[:-1])
        Q = np.where(A.adversarial & (counts > 1), worst, exp)
        new = np.where(A.final, 1.0, A.per_state(Q, True, 0.0))
        if np.abs(new - V).max() < 1e-13:
            break
        V = new
    return A.start_value(V, "min")


@pytest.mark.parametrize("seed", [1, 3, 4])
def test_game_environments_agree_with_plain_value_iteration(seed):
    env, formula = probabilistic_environment(seed, game=True)
    s = quiet_synthesize(env, formula, objective="max-probability")
    assert s.summary()["model"] == env.model
    assert s.probability == pytest.approx(plain_value_iteration(s.product), abs=1e-6)


# --------------------------------------------------------------------------- Monte Carlo


def within(mean, expected, se, k=4.0):
    return abs(mean - expected) <= k * se + 1e-12


def test_monte_carlo_expected_distance_policy():
    s = synthesize(PROB, objective="expected-distance")
    d, ok = sample_runs(s.stochastic, s.control_automaton, 10_000, seed=11)
    assert ok.all() and s.probability == pytest.approx(1.0)
    assert within(d.mean(), s.expected_distance, d.std(ddof=1) / math.sqrt(len(d)))


def test_monte_carlo_worst_case_policy_and_budget():
    s = synthesize(PROB)
    d, ok = sample_runs(s.stochastic, s.control_automaton, 10_000, seed=12)
    assert ok.all() and within(d.mean(), s.expected_distance, d.std(ddof=1) / 100)
    assert d.max() <= s.minmax_policy.worst_case + 1e-9
    b = synthesize(PROB, objective="budget", budget=6.0)
    d, ok = sample_runs(b.stochastic, b.control_automaton, 10_000, seed=13)
    p = b.probability
    assert 0 < p < 1 and within(ok.mean(), p, math.sqrt(p * (1 - p) / len(ok)))
    assert d[ok].max() <= 6.0 + 1e-9


# --------------------------------------------------------------------------- summary and CLI


def test_summary_keys_per_objective():
    base = {"formula", "acceptance", "sizes", "worst_case_distance", "value_iteration_iterations", "first_action", "realizable",
            "objective", "model", "probability", "expected_distance", "solver_iterations", "mission_class"}
    wc = synthesize(PROB).summary()
    assert set(wc) == base and wc["model"] == "mdp"
    assert wc["probability"] == 1.0 and wc["expected_distance"] > synthesize(PROB, objective="expected-distance").expected_distance
    b = synthesize(PROB, objective="budget", budget=5).summary()
    assert set(b) == base | {"budget", "probability_within_budget", "budget_method", "budget_resolution"}
    assert (b["budget_method"], b["budget_resolution"]) == ("exact", None)
    paper = synthesize(PAPER, objective="max-probability").summary()
    assert paper["model"] == "nondeterministic" and paper["probability"] == 1.0
    wc_paper = synthesize(PAPER).summary()
    assert wc_paper["probability"] == 1.0 and wc_paper["expected_distance"] == pytest.approx(wc_paper["worst_case_distance"])


def test_first_actions_when_the_move_depends_on_the_initial_observation(tmp_path):
    text = open(PROB).read().replace("properties: [base]}", "properties: {base: 0.5, rwd1: 0.5}}")
    text = text.replace('mission: "base & X', 'mission: "(base | rwd1) & X')
    f = tmp_path / "start.yaml"
    f.write_text(text)
    s = synthesize(f, "F rwd3 & (!dmg1 U rwd3)", objective="expected-distance").summary()
    assert s["first_action"] is None or "first_actions" not in s
    u = synthesize(f, "rwd1 | F rwd3", objective="max-probability").summary()
    assert u["first_action"] is None and set(u["first_actions"]) == {"base", "rwd1"}
    assert u["first_actions"]["rwd1"] is None and u["first_actions"]["base"] is not None


def test_unreachable_mission_reports_zero_and_null():
    s = synthesize(PAPER, "!base U rwd1", objective="expected-distance").summary()
    assert s["expected_distance"] is None and s["probability"] == 0.0 and "reason" in s
    w = synthesize(PAPER, "!base U rwd1").summary()
    assert (w["probability"], w["expected_distance"], w["realizable"]) == (0.0, None, False)


def test_bad_objective_options_are_one_line_errors():
    # the library names its parameters; the command names its options (test_cli_objectives)
    with pytest.raises(InputError, match="^budget: ") as info:
        synthesize(PROB, objective="budget")
    assert info.value.parameter == "budget"
    with pytest.raises(InputError, match="^budget: ") as info:
        synthesize(PROB, objective="max-probability", budget=3)
    assert info.value.message_with({"budget": "--budget", "objective": "--objective"}).startswith(
        "--budget: a budget applies only to --objective budget")
    with pytest.raises(InputError, match="^objective: ") as info:
        synthesize(PROB, objective="fastest")
    assert info.value.parameter == "objective"


def test_cli_objectives(cli, tmp_path):
    code, out, _ = cli("synthesize", PROB, "--objective", "budget", "--budget", "6", "--json")
    data = json.loads(out)
    assert code == 0 and data["objective"] == "budget" and 0 < data["probability_within_budget"] < 1
    code, _, err = cli("synthesize", PROB, "--objective", "budget")
    assert code == 2 and err.startswith("quadlab: --budget") and err.count("\n") == 1
    code, _, err = cli("synthesize", PROB, "--budget", "6")
    assert code == 2 and "--budget" in err and err.count("\n") == 1
    code, out, _ = cli("synthesize", PROB, "--objective", "expected-distance")
    assert code == 0 and "expected distance 4.376 m" in out
    j = tmp_path / "c.json"
    code, _, _ = cli("synthesize", PROB, "--objective", "max-probability", "--export-json", str(j))
    exported = json.loads(j.read_text())
    assert exported["format"] == "quadlab-control-automaton-2" and exported["objective"] == "max-probability"
    runs = []
    for seed in (1, 2, 1):
        code, out, _ = cli("run", PROB, "--objective", "expected-distance", "--sample", str(seed), "--json")
        assert code == 0
        runs.append(json.loads(out))
    assert runs[0] == runs[2] and all(r["accepted"] for r in runs)


# --------------------------------------------------------------------------- objectives as values


def test_an_objective_object_gives_what_its_name_gives():
    from quadlab.objectives import Budget, ExpectedDistance, MaxProbability, WorstCase

    pairs = [(WorstCase(), {}), (MaxProbability(), {"objective": "max-probability"}),
             (ExpectedDistance(), {"objective": "expected-distance"}),
             (Budget(6.0), {"objective": "budget", "budget": 6.0}),
             (Budget(6.0, method="discretised", resolution=0.5), {"objective": "budget", "budget": 6.0, "budget_resolution": 0.5})]
    for obj, kw in pairs:
        by_object, by_name = synthesize(PROB, objective=obj), synthesize(PROB, **kw)
        assert by_object.objective == by_name.objective == obj
        assert by_object.summary() == by_name.summary()
        assert by_object.summary()["mission_class"] == "co-safe"
        assert np.array_equal(by_object.policy.slot, by_name.policy.slot)
        # the policy C runs is the synthesis' policy; the paper's is minmax_policy
        assert by_object.control_automaton.policy is by_object.policy
        assert (by_object.policy is by_object.minmax_policy) == (obj == WorstCase())
    with pytest.raises(InputError, match="budget"):
        synthesize(PROB, objective=Budget(6.0), budget=6.0)
    with pytest.raises(InputError, match="^resolution: the discretised budget method needs a resolution"):
        Budget(6.0, method="discretised")


def test_simulate_and_campaign_share_one_flyability_rule(cli):
    """The bug of issue 15: on the probabilistic map, ``F rwd1`` has no
    worst-case guarantee (r1 may show rwd2 forever) but probability 1; the
    max-probability policy must be flyable by ``simulate`` and campaigns alike."""
    from quadlab.campaign.engine import synthesize_once
    from quadlab.cli._common import refuse_unflyable
    from quadlab.environment.definition import load_environment

    env = load_environment(PROB)
    for formula, objective, flyable in [("F rwd1", "max-probability", True), ("F rwd1", "worst-case", False),
                                        ("F rwd1", "expected-distance", True), ("!base U rwd1", "max-probability", False)]:
        s = synthesize(env, formula, objective=objective)
        once = synthesize_once(env, formula, objective, None)
        assert (s.flight_refusal() is None) == flyable, (formula, objective)
        assert once.error == s.flight_refusal()
        if flyable:
            assert once.control_automaton is not None
            refuse_unflyable(s)  # simulate's check lets it through
        else:
            with pytest.raises(InputError):
                refuse_unflyable(s)
    s = synthesize(env, "F rwd1", objective="max-probability")
    assert not s.minmax_policy.realizable and s.probability == 1.0
    code, _, err = cli("simulate", PROB, "--formula", "!base U rwd1", "--objective", "max-probability")
    assert code == 2 and "nothing to fly" in err and err.count("\n") == 1
