"""The figures as a reader sees them: labels where they can be read, the
automaton laid out by Graphviz with merged letters, infinity drawn as such,
user text drawn literally, figures written atomically."""

from __future__ import annotations

import dataclasses
import os
import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from shapely.geometry import LineString, Point  # noqa: E402

from quadlab import environment_graph, fsa_from_formula, load_environment, synthesize  # noqa: E402
from quadlab.environment.generate import city  # noqa: E402
from quadlab.viz.plotting import (automaton_dot, automaton_engine, literal, plot_automaton,  # noqa: E402
                              plot_environment, plot_environment_graph, plot_value_iteration,
                              property_colors, save_figure)
from quadlab.objectives.minmax import solve_exact  # noqa: E402
from quadlab.spec.scltl import evaluate_lasso  # noqa: E402

from conftest import SURVEILLANCE  # noqa: E402
CI = os.environ.get("CI", "").lower() == "true"


@pytest.fixture(scope="module")
def env():
    return load_environment(SURVEILLANCE)


@pytest.fixture(scope="module")
def fsa(env):
    return fsa_from_formula(env.mission, props=env.properties)


def _texts(fig):
    return [t for ax in fig.axes for t in ax.texts]


def test_user_text_is_drawn_literally(env, tmp_path):
    # "$\frac$" is a mathtext error if it reaches the parser; "$x$" would be drawn as an italic x
    odd = dataclasses.replace(env, name=r"cost $\frac$ and $x$")
    ax = plot_environment(odd)
    assert ax.get_title() == r"cost \$\\frac\$ and \$x\$: environment"
    save_figure(ax, tmp_path / "odd.png")                  # draws every text: no mathtext error
    assert (tmp_path / "odd.png").stat().st_size > 1000
    assert literal("a$b") == r"a\$b" and literal("plain") == "plain"


def test_figure_numbers_only_for_the_papers_map(env):
    assert plot_environment(env).get_title().endswith("(Fig. 1)")
    c = city(8, n_blocks=(1, 2), seed=0)
    assert "Fig." not in plot_environment(c).get_title()
    assert "Fig." not in plot_environment_graph(c, environment_graph(c)).figure._suptitle.get_text()
    assert "(Fig. 2)" in plot_environment_graph(env, environment_graph(env)).figure._suptitle.get_text()
    plt.close("all")


def test_property_colours_are_distinct_and_keep_the_papers(env):
    c = city(30, n_blocks=(3, 4), seed=0)
    colors = property_colors(c)
    assert set(colors) == set(c.properties) and len(set(colors.values())) == len(colors)
    assert property_colors(env) == {p: matplotlib.colors.to_hex(env.color(p)) for p in sorted(env.properties)}
    # the legend swatches are those colours, not one grey
    ax = plot_environment(c)
    swatches = [matplotlib.colors.to_hex(h.get_facecolor()) for h in ax.get_legend().get_patches()]
    assert len(set(swatches)) == len(c.properties)
    plt.close("all")


@pytest.fixture
def city_map():
    """Notebook 08's city drawn at the notebook's size: (environment, figure, axes)."""
    c = city(30, n_blocks=(3, 4), seed=0)
    fig, ax = plt.subplots(figsize=(11, 9))
    plot_environment(c, ax=ax)
    fig.canvas.draw()
    yield c, fig, ax
    plt.close(fig)


def test_city_labels_only_where_they_fit(city_map):
    c, fig, ax = city_map
    r = fig.canvas.get_renderer()
    ids = set(c.region_ids)
    boxes = [t.get_window_extent(r) for t in ax.texts if t.get_text() in ids]
    assert len(boxes) >= len(ids) // 2                     # most regions are named ...
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])   # ... and no two collide
    plt.close(fig)


def test_fig2_weights_along_the_paths_away_from_the_regions(env):
    E = environment_graph(env)
    ax = plot_environment_graph(env, E)
    weights = {f"{d['weight']:.3f}" for _, _, d in E.edges(data=True)}
    labels = [t for t in ax.texts if t.get_text() in weights]
    assert sorted(t.get_text() for t in labels) == sorted(f"{d['weight']:.3f}" for _, _, d in E.edges(data=True))
    for t in labels:
        p = Point(t.xy)
        assert not any(r.polygon.contains(p) for r in env.regions), t.get_text()
        # near its own edge's path, and tied to it by a leader line when it had to move off it
        edge = next((u, v) for u, v, d in E.edges(data=True) if f"{d['weight']:.3f}" == t.get_text())
        own = LineString(E.edges[edge]["path"])
        assert own.distance(p) < 0.45
        if own.distance(p) > 0.2:                          # further than its lane: moved off, with a leader
            leaders = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2 and
                       Point(ln.get_xdata()[1], ln.get_ydata()[1]).distance(p) < 1e-9]
            assert leaders and own.distance(Point(leaders[0].get_xdata()[0], leaders[0].get_ydata()[0])) < 0.25  # lanes
        # off the bundle: no other edge's path under the label's centre
        others = [LineString(d["path"]) for u, v, d in E.edges(data=True) if (u, v) != edge]
        assert min(o.distance(p) for o in others) > 0.05, t.get_text()
    # every edge is drawn along its real path: a line through all of the path's vertices
    lines = [LineString(np.c_[ln.get_xdata(), ln.get_ydata()]) for ln in ax.get_lines() if len(ln.get_xdata()) > 1]
    for u, v, d in E.edges(data=True):
        path = LineString(d["path"])
        assert any(ln.hausdorff_distance(path) < 0.2 for ln in lines), (u, v)
    # region labels on top of the lines
    region_texts = [t for t in ax.texts if t.get_text() in env.region_ids]
    assert {t.get_text() for t in region_texts} == set(env.region_ids)
    assert min(t.get_zorder() for t in region_texts) > max(ln.get_zorder() for ln in ax.get_lines())
    plt.close("all")


def test_value_iteration_draws_infinity_at_the_top(env):
    s = synthesize(env)
    hist = np.array([h[1] for h in s.policy.history])
    assert np.isinf(hist).any() and np.isfinite(hist).any()
    ax = plot_value_iteration(s.policy, solve_exact(s.product).worst_case)
    finite = hist[np.isfinite(hist)]
    lo, hi = ax.get_ylim()
    assert lo > 0.5 * finite.min()                         # fitted to the finite values, not from 0
    inf_line = next(ln for ln in ax.get_lines() if "\\infty" in ln.get_label())
    assert np.all(inf_line.get_ydata() > finite.max()) and np.all(inf_line.get_ydata() < hi)
    assert len(inf_line.get_xdata()) == np.isinf(hist).sum()
    assert "∞" in [t.get_text() for t in ax.get_yticklabels()]
    plt.close("all")


def _dot_edges(source: str):
    return [(int(a), int(b), lab) for a, b, lab in
            re.findall(r'^\s*q(\d+) -> q(\d+) \[label=" (.*?) "', source, re.M)]


def test_automaton_letters_merged_into_one_label_per_pair(fsa):
    pytest.importorskip("graphviz")
    from quadlab.viz.automaton_figure import loop_guards

    source = automaton_dot(fsa).source
    loops = loop_guards(source)                 # self-loops are written inside their states, not on an edge
    edges = _dot_edges(source) + [(q, q, g) for q, g in loops.items()]
    assert loops and all(f"q{q} -> q{q}" not in source for q in loops)
    pairs = {(q, int(t)) for q in range(fsa.number_of_states) for t in fsa.delta[q]}
    assert sorted((a, b) for a, b, _ in edges) == sorted(pairs)       # one edge per pair, none missing
    for q, t, label in edges:
        guard = label.replace("\\n", " ")
        for j, letter in enumerate(fsa.alphabet):
            # the guard, read as a formula over the letter, holds exactly on the letters leading q to t
            assert evaluate_lasso(guard, [letter], [letter]) == (int(fsa.delta[q, j]) == t), (q, t, guard, letter)


def test_automaton_drawn_by_graphviz(fsa):
    if automaton_engine() != "graphviz":
        if CI:
            pytest.fail("CI=true: Graphviz (dot and the graphviz package) is required for the automaton drawing")
        pytest.skip("Graphviz's dot or the graphviz package is not installed")
    ax = plot_automaton(fsa)
    assert ax.get_gid() == "graphviz"
    img = ax.get_images()[0].get_array()
    h, w = img.shape[:2]
    assert w >= 800 and h >= 400                            # rendered large enough for the notebook's width
    plt.close("all")


def test_automaton_fallback_says_so(fsa, tmp_path):
    ax = plot_automaton(fsa, engine="matplotlib")
    assert ax.get_gid() == "matplotlib"
    assert any("not installed" in t.get_text() for t in ax.texts)
    save_figure(ax, tmp_path / "a.png")
    assert (tmp_path / "a.png").exists()


def test_save_figure_is_atomic(env, tmp_path):
    from quadlab.io.writing import OutputError

    target = tmp_path / "fig.png"
    target.write_bytes(b"old")
    ax = plot_environment(env)
    save_figure(ax, target)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png"]      # no temporary left behind
    with pytest.raises(OutputError):
        save_figure(plot_environment(env), tmp_path / "missing" / "fig.png")
    plt.close("all")


def test_fig2_edges_have_a_key_and_no_property_colour(env):
    E = environment_graph(env)
    ax_graph = plot_environment_graph(env, E)
    fig = ax_graph.figure
    props = {matplotlib.colors.to_hex(c) for c in property_colors(env).values()}
    key = fig.legends[0]
    entries = [t.get_text() for t in key.get_texts()]
    assert len(entries) == E.number_of_edges()
    for u, v, d in E.edges(data=True):
        a, b = sorted((u, v))
        assert any(e.startswith((f"{a}–{b}:", f"{b}–{a}:")) and f"{d['weight']:.3f}" in e for e in entries), (u, v)
    for ax in fig.axes:
        for ln in ax.get_lines():                           # the edges' paths (and the labels' leaders)
            assert matplotlib.colors.to_hex(ln.get_color()) not in props
    styles = {(matplotlib.colors.to_hex(ln.get_color()), ln.get_linestyle()) for ln in fig.axes[0].get_lines()}
    assert len(fig.axes[0].get_lines()) == len(styles) == E.number_of_edges()   # each edge its own colour and dash
    # the margin legend sits inside the left panel's axes
    ax_paths = fig.axes[0]
    fig.canvas.draw()
    assert ax_paths.get_window_extent().contains(*ax_paths.get_legend().get_window_extent().p0)
    plt.close("all")


def test_keep_right_separates_a_leg_flown_back():
    from quadlab.viz.flight_figure import keep_right

    out = np.c_[np.zeros(50), np.linspace(0, 1, 50)]
    xy = np.vstack([out, out[::-1]])                        # up and back down the same line
    moved = keep_right(xy, 0.04)
    assert np.allclose(moved[10:40, 0], 0.04) and np.allclose(moved[60:90, 0], -0.04)
    assert np.allclose(moved[:, 1], xy[:, 1])


def test_fig4_has_a_key_direction_markers_and_the_controller(env):
    from quadlab.viz.flight_figure import plot_runs

    s = synthesize(env)
    route = ["r5", "r1", "r5"]
    xy = np.vstack([np.asarray(s.graph.edges[a, b]["path"] if (a, b) in s.graph.edges else
                               s.graph.edges[b, a]["path"][::-1]) for a, b in zip(route, route[1:])])
    ax = plot_runs(env, [xy, xy], labels=["Run 1, flown by pid", "Run 1, flown by lqr"], visits=[route, route])
    fig = ax.figure
    assert [a.get_title() for a in fig.axes[:2]] == ["Run 1, flown by pid", "Run 1, flown by lqr"]
    entries = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"start", "end"} <= set(entries) and any("direction of flight" in e for e in entries)
    arrows = [c for c in ax.get_children() if isinstance(c, matplotlib.text.Annotation) and c.arrow_patch is not None]
    assert len(arrows) >= 2
    assert {t.get_text() for t in ax.texts} >= {"1,3", "2"}  # r5 visited first and third, r1 second
    plt.close("all")


def test_legends_list_properties_in_natural_order():
    c = city(30, n_blocks=(3, 4), seed=0)
    assert list(c.properties) != sorted(c.properties)         # the file's order is not the legend's
    ax = plot_environment(c)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["base", "p0", "p1", "p2", "p3", "p4", "p5"]
    plt.close("all")


def test_small_regions_are_drawn_large_enough_to_see_their_stripes(city_map):
    c, fig, ax = city_map
    colours = set(property_colors(c).values())
    widths = [p.get_window_extent().width for p in ax.patches
              if matplotlib.colors.to_hex(p.get_facecolor()) in colours]
    assert min(widths) >= 7                                    # pixels: every stripe can be told apart
    plt.close(fig)


def test_configuration_space_stripes_other_regions_by_all_their_properties(env):
    from quadlab.viz.plotting import plot_configuration_space

    ax = plot_configuration_space(env, "r1", "r5")
    colours = property_colors(env)
    drawn = {matplotlib.colors.to_hex(p.get_facecolor()) for p in ax.patches}
    for r in env.regions:
        if r.id not in ("r1", "r5"):
            for p in r.properties:                              # r2 shows rwd2, rwd3 and dmg1: three stripes
                assert colours[p] in drawn, (r.id, p)
    plt.close("all")


def test_value_iteration_legend_below_and_math_labels(env):
    s = synthesize(env)
    ax = plot_value_iteration(s.policy, solve_exact(s.product).worst_case)
    fig = ax.figure
    fig.canvas.draw()
    legend = ax.get_legend()
    assert legend.get_window_extent().y1 < ax.get_window_extent().y0    # below the axes: covers no data
    labels = [t.get_text() for t in legend.get_texts()]
    assert any("$J^k$" in t for t in labels)
    assert not any("J^k" in part for t in labels for part in t.split("$")[::2])   # J^k only inside $...$
    plt.close("all")
