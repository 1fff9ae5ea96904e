"""The package as a whole: the discrete core without Drake, runnable docstrings."""

import doctest
import importlib
import subprocess
import sys

import pytest

DISCRETE = [
    "quadlab.environment.definition", "quadlab.abstraction.environment_graph", "quadlab.abstraction.transition_system", "quadlab.spec.scltl",
    "quadlab.spec.scltl.formula", "quadlab.spec.scltl.parser", "quadlab.spec.scltl.normal_form", "quadlab.spec.scltl.semantics",
    "quadlab.spec.automaton", "quadlab.spec.automaton.fsa", "quadlab.spec.automaton.obligations",
    "quadlab.spec.automaton.progression", "quadlab.spec.automaton.powerset", "quadlab.spec.automaton.entailment",
    "quadlab.spec.automaton.labels",
    "quadlab.spec.automaton.construction", "quadlab.spec.automaton.minimize", "quadlab.spec.automaton.comparison",
    "quadlab.spec.automaton.formats", "quadlab.structure", "quadlab.product", "quadlab.objectives.minmax", "quadlab.controller.control_automaton", "quadlab.controller.exports",
    "quadlab.synthesis",
    "quadlab.viz.plotting", "quadlab.environment.generate", "quadlab.io.writing", "quadlab.errors", "quadlab.cli._common",
]


def test_discrete_core_imports_without_pydrake():
    code = (
        "import sys, quadlab, quadlab.cli, quadlab.objectives.reference, quadlab.simulation\n"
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
