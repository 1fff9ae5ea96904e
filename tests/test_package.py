"""The package as a whole: the discrete core without Drake, runnable docstrings."""

import subprocess
import sys




def test_discrete_core_imports_without_pydrake():
    code = (
        "import sys, quadlab, quadlab.cli, quadlab.objectives.reference, quadlab.simulation\n"
        "assert 'numba' not in sys.modules, 'import quadlab loaded numba'\n"
        "s = quadlab.synthesize('data/surveillance.yaml')\n"
        "assert 'pydrake' not in sys.modules, sorted(m for m in sys.modules if 'drake' in m)\n"
        "assert 'numba' not in sys.modules  # the solvers' kernels load it when first used\n"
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


def test_pytest_collects_the_doctests_of_every_module():
    """No hand-kept list: every module whose docstrings hold examples yields a
    doctest item when pytest collects quadlab/ (``--doctest-modules``)."""
    from conftest import ROOT

    out = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", "quadlab"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    collected = {line.split("::")[0] for line in out.stdout.splitlines() if "::" in line}
    with_examples = {str(f.relative_to(ROOT)) for f in (ROOT / "quadlab").rglob("*.py") if ">>> " in f.read_text()}
    assert with_examples and with_examples <= collected, sorted(with_examples - collected)
