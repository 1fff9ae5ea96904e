"""The second round of hostile input (issue 19) against the command and the
library: each class of the red team's report, not only its example.

Campaign folders, datasets, addresses and reports are in
``test_campaign_folder.py``.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pytest
from conftest import DATA, SURVEILLANCE
from hypothesis import given, settings
from hypothesis import strategies as st

from quadlab.cli import main
from quadlab.errors import InputError

PROBABILISTIC = DATA / "surveillance_probabilistic.yaml"


def one_line_error(capsys, argv, *, within: float = 30.0) -> str:
    """Run ``argv``; it must end with status 2 and one line ``quadlab: ...`` in
    ``within`` seconds, printing nothing on stdout."""
    capsys.readouterr()
    t0 = time.perf_counter()
    code = main([str(a) for a in argv])
    elapsed = time.perf_counter() - t0
    out, err = capsys.readouterr()
    assert code == 2, (code, out[-500:], err[-1000:])
    assert err.startswith("quadlab: ") and "Traceback" not in err, err
    assert elapsed < within, elapsed
    return err


# --------------------------------------------------------------------------- hangs


def test_a_numpy_warning_in_a_synthesis_is_passed_on_once_and_ends(capsys):
    """The relay re-emits warnings after the recording block: it terminates."""
    from quadlab.cli._common import reported_warnings

    with warnings.catch_warnings(record=True) as outer:
        warnings.simplefilter("always")
        with reported_warnings():
            np.float64(1e308) * 10  # RuntimeWarning: overflow
            np.float64(1e308) * 10
    assert [w.category for w in outer] == [RuntimeWarning], [(str(w.message), w.filename, w.lineno) for w in outer]


@pytest.mark.parametrize("text", ["1e-99999999", "1e99999999", "0." + "0" * 900 + "1", "1/" + "9" * 900,
                                  "9" * 41 + "e-41", "1e-0000000000000000000000000005"])
def test_probability_strings_are_bounded_before_any_arithmetic(tmp_path, capsys, text):
    env = tmp_path / "p.yaml"
    env.write_text(PROBABILISTIC.read_text().replace("{rwd1: 0.7, rwd2: 0.3}", f"{{rwd1: '{text}', rwd2: 0.3}}", 1))
    assert f"'{text}'" in env.read_text()
    err = one_line_error(capsys, ["synthesize", env, "--objective", "max-probability"], within=10)
    assert "probability" in err


@settings(max_examples=100, deadline=None, derandomize=True)
@given(num=st.integers(1, 10**6), den=st.integers(1, 10**6))
def test_probability_strings_within_the_bounds_are_read_exactly(num, den):
    from fractions import Fraction

    from quadlab.environment.fields import EnvironmentFileError, FieldValidator

    v = FieldValidator("x.yaml")
    q = Fraction(num, den)
    for text in (f"{num}/{den}", f" {num} / {den} "):
        if q <= 1:
            assert v.probability(text, "p", "r1") == q
        else:
            with pytest.raises(EnvironmentFileError, match=r"must be in \(0, 1\]"):
                v.probability(text, "p", "r1")
    decimal = f"{num}e-7"
    assert v.probability(decimal, "p", "r1") == Fraction(num, 10**7)


@pytest.mark.parametrize("budget", ["1e300", "1e9"])
def test_a_huge_budget_is_refused_before_the_budget_product_is_built(capsys, budget):
    err = one_line_error(capsys, ["synthesize", PROBABILISTIC, "--objective", "budget", "--budget", budget], within=15)
    assert "--budget: the budget product would exceed" in err


def test_a_disjunction_of_thousands_of_atoms_reaches_a_limit_at_once(capsys):
    from quadlab.spec.automaton import MAX_PROPS, AutomatonTooLarge, fsa_from_formula

    formula = " | ".join(f"a{i}" for i in range(2000))
    t0 = time.perf_counter()
    with pytest.raises(AutomatonTooLarge, match=f"more than the limit of {MAX_PROPS}"):
        fsa_from_formula(formula)
    with pytest.raises(AutomatonTooLarge, match="propositions"):
        fsa_from_formula("F a", props=[f"p{i}" for i in range(MAX_PROPS + 1)])
    assert time.perf_counter() - t0 < 5
    one_line_error(capsys, ["automaton", formula], within=10)
    assert fsa_from_formula(" | ".join(f"F a{i}" for i in range(MAX_PROPS))).number_of_states == 2


# --------------------------------------------------------------------------- silent wrong answers


def test_a_policy_with_no_move_is_never_accepted(capsys):
    """Budget 0.1 m: acceptance has probability 0, the policy has no first move."""
    from quadlab.synthesis import synthesize

    s = synthesize(PROBABILISTIC, objective="budget", budget=0.1)
    assert s.probability == 0.0
    run = s.sample_run(0)
    assert not run.accepted and run.to_dict()["accepted"] is False
    capsys.readouterr()
    assert main(["synthesize", str(PROBABILISTIC), "--objective", "budget", "--budget", "0.1"]) == 0
    assert "accepted at the start" not in capsys.readouterr().out


def test_exports_of_a_policy_with_no_move_do_not_say_accepted():
    from quadlab.controller.exports import export_matlab, export_python
    from quadlab.synthesis import synthesize

    C = synthesize(PROBABILISTIC, objective="budget", budget=0.1).control_automaton
    ns: dict = {}
    exec(export_python(C), ns)
    with pytest.raises(RuntimeError, match="cannot be accepted"):
        ns["next_region"]("r5", "base")
    m = export_matlab(C)
    assert "nomove" in m and "cannot be accepted" in m
    # a policy that accepts keeps its exports as they were
    paper = synthesize(SURVEILLANCE).control_automaton
    assert "NO_MOVE" not in export_python(paper) and "nomove" not in export_matlab(paper)


def test_a_policy_with_no_move_is_neither_flown_nor_accepted(capsys):
    """Probability 0 within a 0.1 m budget: the one flyability rule refuses the
    flight before it starts (status 2), so nothing is reported as accepted."""
    capsys.readouterr()
    code = main(["simulate", str(PROBABILISTIC), "--objective", "budget", "--budget", "0.1", "--json",
                 "--max-time", "30"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.startswith("quadlab: ") and "no move" in err and "nothing to fly" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("resolution", ["1e10", "1e9", "10", "1e-300", "1e-20"])
def test_a_resolution_that_breaks_the_lower_bound_is_an_error(capsys, resolution):
    err = one_line_error(capsys, ["synthesize", PROBABILISTIC, "--objective", "budget", "--budget", "9",
                                  "--budget-resolution", resolution], within=15)
    assert "budget_resolution" in err


def _chain(weights, probs):
    """A small structure: state k moves to k+1 at weights[k] with probs[k], else
    stays (a loop); the last state is final."""
    from quadlab.structure import TransitionStructure

    n = len(weights) + 1
    slot_ptr = np.concatenate([np.arange(n), [n - 1]])
    succ_ptr, succ, prob = [0], [], []
    for k, p in enumerate(probs):
        succ += [k + 1, k]
        prob += [p, 1 - p]
        succ_ptr.append(len(succ))
    final = np.zeros(n, dtype=bool)
    final[-1] = True
    return TransitionStructure.from_successors(slot_ptr, np.asarray(weights, float), np.asarray(succ_ptr), np.asarray(succ),
                     np.asarray(prob), np.array([0]), np.array([1.0]), final)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(weights=st.lists(st.floats(0.1, 3.0), min_size=1, max_size=3),
       probs=st.lists(st.floats(0.2, 1.0), min_size=3, max_size=3),
       budget=st.floats(0.5, 8.0), resolution=st.floats(0.01, 8.0))
def test_the_discretised_budget_is_a_lower_bound_of_the_exact_one(weights, probs, budget, resolution):
    """Cross-check: the discretised probability never exceeds the exact one
    (or the resolution is refused)."""
    from quadlab.objectives.stochastic.budget_product import BudgetError, budget_policy, budget_product

    S = _chain(weights, probs[: len(weights)])
    exact = budget_policy(budget_product(S, budget)).value
    try:
        coarse = budget_policy(budget_product(S, budget, resolution=resolution)).value
    except BudgetError:
        assert resolution > budget
        return
    assert coarse <= exact + 1e-12


def test_run_sample_on_an_unrealizable_mission_is_refused_like_observe(capsys):
    for mode in (["--sample", "1"], ["--adversary"], ["--observe", "base"]):
        err = one_line_error(capsys, ["run", SURVEILLANCE, "--formula", "false", *mode])
        assert "no policy guarantees the mission" in err


@pytest.mark.parametrize("argv", [["simulate", SURVEILLANCE, "--sample", "-1"],
                                  ["simulate", SURVEILLANCE, "--random", "-1"],
                                  ["simulate", SURVEILLANCE, "--seed", "-1"],
                                  ["run", SURVEILLANCE, "--sample", "-1"]])
def test_a_negative_seed_is_refused_whatever_option_gives_it(capsys, argv):
    assert ">= 0" in one_line_error(capsys, argv)


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True, None.__class__])
def test_sample_run_refuses_a_bad_seed_in_one_line(paper_synthesis, seed):
    with pytest.raises(InputError, match="seed"):
        paper_synthesis.sample_run(seed)


# --------------------------------------------------------------------------- unclear


def test_a_file_that_is_no_mapping_is_not_echoed(capsys, tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\n")
    for path in (secret, "/etc/passwd"):
        err = one_line_error(capsys, ["synthesize", path])
        assert "root:" not in err and "text (" in err
    spec = tmp_path / "c.yaml"
    spec.write_text("root:x:0:0:root:/root:/bin/bash\n")
    assert "root:" not in one_line_error(capsys, ["campaign", spec, "--out", tmp_path / "o", "--dry-run"])


# --------------------------------------------------------------------------- round 1, again


@pytest.mark.parametrize("suffix", [".xyz", ".png.exe", ".jpeg2000", ".html"])
def test_an_unknown_image_format_is_refused_before_the_work(capsys, tmp_path, suffix):
    err = one_line_error(capsys, ["graph", SURVEILLANCE, "--figure", tmp_path / f"out{suffix}"])
    assert "unknown image format" in err and not list(tmp_path.iterdir())


@pytest.mark.parametrize("formula", ["true", "false", "true & X false", "!false"])
@pytest.mark.parametrize("fmt", ["table", "json", "dot", "hoa"])
def test_automata_of_formulas_without_atoms_print_and_succeed(capsys, formula, fmt):
    capsys.readouterr()
    assert main(["automaton", formula, "--format", fmt]) == 0
    out, err = capsys.readouterr()
    assert out and not err


@pytest.mark.parametrize("ch", ["\x1c", "\x1d", "\x1e", "\x1f", "\x0b", "\x0c", "\x85", "\u2028", "\u3000", "\xa0"])
def test_only_space_tab_and_line_breaks_separate_tokens(capsys, ch):
    from quadlab.spec.scltl import FormulaError, parse

    with pytest.raises(FormulaError, match="position 1"):
        parse(f"F{ch}a")
    assert "position 1" in one_line_error(capsys, ["automaton", f"F{ch}a"])
    for ok in (" ", "\t", "\n", "\r", "\r\n"):
        assert str(parse(f"F{ok}a")) == str(parse("F a"))


def test_no_internal_tracker_references_in_user_facing_text():
    import re

    import quadlab
    from quadlab import synthesis
    from quadlab.campaign import engine
    from quadlab.cli import _common, campaign_commands
    from quadlab.controller import exports

    root = __import__("pathlib").Path(quadlab.__file__).parents[1]
    texts = [(root / "README.md").read_text()] + [m.__doc__ or "" for m in (synthesis, engine, _common,
                                                                             campaign_commands, exports)]
    texts += [synthesis.synthesize.__doc__ or "", _common.objective_args.__doc__ or ""]
    for text in texts:
        assert not re.search(r"\bissue [0-9]", text), re.search(r".{40}\bissue [0-9].{20}", text)


def test_budget_resolution_is_still_exact_where_it_is_fine():
    from quadlab.synthesis import synthesize

    exact = synthesize(PROBABILISTIC, objective="budget", budget=9.0).summary()["probability_within_budget"]
    fine = synthesize(PROBABILISTIC, objective="budget", budget=9.0,
                      budget_resolution=0.01).summary()["probability_within_budget"]
    assert math.isclose(exact, 0.9325, abs_tol=1e-9) and fine <= exact + 1e-12 and fine > 0.9
