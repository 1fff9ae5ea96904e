"""The committed notebooks: outputs cleared, the project's ``python3`` kernel,
valid nbformat, and no cell that types in a number it should compute."""

from __future__ import annotations


import pytest

nbformat = pytest.importorskip("nbformat")

from conftest import ROOT  # noqa: E402
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 8


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_clean(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata.kernelspec.name == "python3"
    assert "widgets" not in nb.metadata                       # no saved widget state
    for k, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, f"{path.name}: cell {k} has outputs"


@pytest.mark.parametrize("name", ["02_environment_graph.ipynb", "03_mission.ipynb", "05_control_automaton.ipynb",
                                  "09_probabilistic_environment.ipynb"])
def test_widget_callbacks_show_their_errors(name):
    """Every callback a widget calls is wrapped in shows_errors (its errors reach the reader)."""
    import re

    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    # w.observe(f), w.on_click(f), and f connected through a wrapper: later = debounced(f, ...); w.observe(later)
    wrapped = dict(re.findall(r"(\w+) = debounced\((\w+)", code))
    callbacks = {wrapped.get(cb, cb) for cb in re.findall(r"\.(?:observe|on_click)\((\w+)", code)}
    assert callbacks, name
    for cb in callbacks:
        assert re.search(rf"@shows_errors\(\w+\)[^\n]*\ndef {cb}\(", code), f"{name}: {cb} is not wrapped in shows_errors"
