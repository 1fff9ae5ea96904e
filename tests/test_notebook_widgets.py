"""The notebooks' widgets driven through their objects, in this process.

The code cells of a notebook up to its widget cell run in one namespace (as a
kernel would run them, without a kernel); then the test moves the controls and
checks what the widget shows against an independent computation.  The same
widgets are played in a real JupyterLab by ``tests/test_browser.py``.
"""

from __future__ import annotations

import os

import nbformat
import numpy as np
import pytest
import yaml

from conftest import DATA, ROOT

pytest.importorskip("ipywidgets")
pytestmark = pytest.mark.notebook


def run_cells(name: str, through: str) -> dict:
    """Run the code cells of ``notebooks/<name>`` in order, up to and including
    the first one whose source contains ``through``; return the namespace."""
    import matplotlib

    matplotlib.use("Agg")
    cells = [c.source for c in nbformat.read(ROOT / "notebooks" / name, as_version=4).cells if c.cell_type == "code"]
    last = next(k for k, source in enumerate(cells) if through in source)
    ns: dict = {"__name__": "__notebook__"}
    cwd = os.getcwd()
    os.chdir(ROOT / "notebooks")                     # where a notebook runs
    try:
        for k, source in enumerate(cells[:last + 1]):
            code = "\n".join(line for line in source.splitlines() if not line.lstrip().startswith("%"))
            exec(compile(code, f"{name} code cell {k}", "exec"), ns)
    finally:
        os.chdir(cwd)
    return ns


def texts(out) -> str:
    return "".join(o.get("text", "") for o in out.outputs if o.get("output_type") == "stream")


# ---------------------------------------------------------------------------- notebook 9

def most_likely_route(p_rwd1: float) -> tuple[list[str], object]:
    """The expected-distance policy for the probabilistic map with
    P(r1 shows rwd1) = p_rwd1, written as its own file, and its run in which
    every region shows its most likely property (read from that file)."""
    import tempfile
    from fractions import Fraction
    from pathlib import Path

    from quadlab import load_environment, synthesize

    data = yaml.safe_load((DATA / "surveillance_probabilistic.yaml").read_text())
    p = Fraction(p_rwd1).limit_denominator(100)
    r1 = next(r for r in data["regions"] if r["id"] == "r1")
    r1["properties"] = {"rwd1": f"{p.numerator}/{p.denominator}", "rwd2": f"{(1 - p).numerator}/{(1 - p).denominator}"}
    shows = {r["id"]: r["properties"] for r in data["regions"]}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "map.yaml"
        path.write_text(yaml.safe_dump(data))
        s = synthesize(load_environment(path), objective="expected-distance")

    def likeliest(run, region):
        props = shows[region]
        return max(props, key=lambda k: Fraction(props[k])) if isinstance(props, dict) else props[0]

    run = s.control_automaton.run(choose=likeliest, max_steps=50)
    assert run.accepted
    return run.regions, s


def test_notebook9_map_draws_the_policys_most_likely_route_at_two_slider_values():
    from quadlab import edge_path

    ns = run_cells("09_probabilistic_environment.ipynb", "slider = widgets.FloatSlider(")
    slider, drawn, out = ns["slider"], ns["drawn"], ns["out"]
    routes = {}
    for p in (0.05, 0.9):                            # the slider starts at 0.7: both are changes
        slider.value = p
        assert ns["update"].last_error is None
        expected, s = most_likely_route(p)
        routes[p] = expected
        assert drawn["run"].regions == expected
        assert drawn["synthesis"].environment.region("r1").probability("rwd1") == pytest.approx(p)
        assert drawn["synthesis"].expected_distance == pytest.approx(s.expected_distance, abs=1e-9)
        fig = drawn["figure"]
        legs = [line for line in fig.axes[0].lines if line.get_color() == "tab:purple"]
        assert len(legs) == len(expected) - 1
        for line, a, b in zip(legs, expected, expected[1:]):
            np.testing.assert_allclose(np.column_stack(line.get_data()), np.array(edge_path(s.graph, a, b)))
        shown = " → ".join(expected)
        assert fig.axes[0].get_title().endswith(f"most likely route {shown}")
        assert f"P(r1: rwd1) = {p:.2f}: most likely route {shown}" in texts(out)
    # rare rwd1: on to r3 after r2; likely rwd1: home from r1 (the bug drew the second at every value)
    assert routes[0.05] == ["r5", "r1", "r2", "r3", "r5"] and routes[0.9] == ["r5", "r1", "r5"]


# ---------------------------------------------------------------------------- notebook 2

def test_notebook2_status_line_names_a_repeated_region_and_lists_pairs_in_words():
    ns = run_cells("02_environment_graph.ipynb", "pick_a = widgets.Dropdown(")
    pick_a, pick_b, margin, out = ns["pick_a"], ns["pick_b"], ns["margin"], ns["out"]
    # outside a kernel's event loop the debounced callback runs at once
    pick_b.value = pick_a.value
    status = texts(out)
    assert f"from and to are both {pick_a.value}: pick two different regions" in status
    figures = [o for o in out.outputs if o.get("output_type") == "display_data"]
    assert len(figures) == 1
    margin.value = 0.30
    status = texts(out)
    assert status.startswith("h = 0.50 m: ")
    env2, E2 = ns["with_margin"](0.30)
    missing = sorted(E2.graph["missing"])
    assert missing, "at margin 0.30 some pair has no path"
    assert "[" not in status and "(" not in status.split("pick")[0]       # no Python list or tuple
    assert f"pairs without a path: {', '.join(f'{a}–{b}' for a, b in missing)}" in status
    assert ns["redraw"].last_error is None
