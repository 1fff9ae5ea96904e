"""The package as a whole: the discrete core without Drake, runnable docstrings."""

import doctest
import importlib
import subprocess
import sys

import pytest

DISCRETE = [
    "quadlab.environment", "quadlab.environment_graph", "quadlab.transition_system", "quadlab.scltl",
    "quadlab.scltl.formula", "quadlab.scltl.parser", "quadlab.scltl.normal_form", "quadlab.scltl.semantics",
    "quadlab.automaton", "quadlab.automaton.fsa", "quadlab.automaton.obligations",
    "quadlab.automaton.progression", "quadlab.automaton.powerset", "quadlab.automaton.entailment",
    "quadlab.automaton.labels",
    "quadlab.automaton.construction", "quadlab.automaton.minimize", "quadlab.automaton.comparison",
    "quadlab.automaton.exports", "quadlab.structure", "quadlab.product", "quadlab.policy", "quadlab.control_automaton", "quadlab.exports",
    "quadlab.synthesis",
    "quadlab.plotting", "quadlab.generate", "quadlab.files", "quadlab.errors", "quadlab.cli._common",
]


def test_discrete_core_imports_without_pydrake():
    code = (
        "import sys, quadlab, quadlab.cli, quadlab.reference, quadlab.simulation\n"
        "s = quadlab.synthesize('data/surveillance.yaml')\n"
        "assert 'pydrake' not in sys.modules, sorted(m for m in sys.modules if 'drake' in m)\n"
        "print(round(s.policy.worst_case, 3))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "9.631"


def test_public_names_are_short_and_real():
    import quadlab

    assert len(quadlab.__all__) <= 25
    for name in quadlab.__all__:
        assert getattr(quadlab, name) is not None


@pytest.mark.parametrize("module", DISCRETE)
def test_docstring_examples_run(module):
    import matplotlib

    matplotlib.use("Agg")
    mod = importlib.import_module(module)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
