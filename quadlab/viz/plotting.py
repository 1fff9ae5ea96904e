"""Pictures with matplotlib: the environment (Fig. 1), a configuration space with
its visibility graph, the environment graph (Fig. 2, :mod:`quadlab.viz.graph_figure`),
flown runs (Fig. 4) and value iteration (:mod:`quadlab.viz.flight_figure`) and
automata (:mod:`quadlab.viz.automaton_figure`); all are importable from here.

Every function draws on a given ``ax`` (or a new figure) and returns the axes.
Text that comes from the user (environment, region and property names) is drawn
literally: a ``$`` never starts matplotlib's mathtext.  Titles say "Fig. n" only
for the paper's own map (``paper=None`` decides by the environment's name).
Colours come from :mod:`quadlab.viz.palette`, the one palette of every picture.

Examples
--------
>>> import matplotlib
>>> matplotlib.use("Agg")
>>> from quadlab import load_environment
>>> ax = plot_environment(load_environment("data/surveillance.yaml"))
>>> ax.get_title()
'surveillance: environment (Fig. 1)'
>>> literal("cost $5 and $10")
'cost \\\\$5 and \\\\$10'
"""

from __future__ import annotations

import numpy as np

from quadlab.viz.drawing import PAPER_ENVIRONMENT, literal, save_figure
from quadlab.viz.drawing import axes as _axes
from quadlab.viz.drawing import fig_suffix as _fig
from quadlab.viz.drawing import halo as _halo
from quadlab.viz.drawing import patch as _patch
from quadlab.viz.drawing import region_labels as _region_labels
from quadlab.viz.palette import legend_order, property_colors

__all__ = [
    "PAPER_ENVIRONMENT",
    "automaton_dot",
    "automaton_engine",
    "literal",
    "plot_automaton",
    "plot_configuration_space",
    "plot_environment",
    "plot_environment_graph",
    "plot_runs",
    "plot_value_iteration",
    "property_colors",
    "save_figure",
]

#: Regions smaller than this fraction of the map's size are drawn as an
#: enlarged symbol (their true outline inside it), so their stripes can be seen.
MIN_REGION_FRACTION = 0.045


def region_stripes(ax, env, shown=None, alpha: float = 1.0, outline: bool = True, zorder: int = 2) -> bool:
    """Regions filled with their colours: the shown property, or one vertical
    stripe per possible property.  A region too small to see on the map
    (:data:`MIN_REGION_FRACTION`) is drawn as a square symbol of that size
    around its centre, with its true outline inside.  Returns whether any was."""
    from shapely.geometry import box

    colors = property_colors(env)
    x0, y0, x1, y1 = env.boundary.bounds
    least = MIN_REGION_FRACTION * max(x1 - x0, y1 - y0)
    enlarged = False
    for r in env.regions:
        props = [shown[r.id]] if shown and r.id in shown else list(r.properties)
        bx0, by0, bx1, by1 = r.polygon.bounds
        small = min(bx1 - bx0, by1 - by0) < least
        if small:
            cx, cy = r.center
            bx0, by0, bx1, by1 = cx - least / 2, cy - least / 2, cx + least / 2, cy + least / 2
            enlarged = True
        n = len(props)
        for k, p in enumerate(props):
            stripe = box(bx0 + (bx1 - bx0) * k / n, by0, bx0 + (bx1 - bx0) * (k + 1) / n, by1)
            if not small:
                stripe = stripe.intersection(r.polygon)
            _patch(ax, stripe, facecolor=colors[p], edgecolor="none", alpha=alpha, zorder=zorder)
        if outline:
            if small:
                _patch(ax, box(bx0, by0, bx1, by1), facecolor="none", edgecolor="black", linewidth=1.0,
                       zorder=zorder + 1)
            _patch(ax, r.polygon, facecolor="none", edgecolor="black", linewidth=1.0 if not small else 0.6,
                   zorder=zorder + 1)
    return enlarged


def plot_environment(env, ax=None, shown=None, legend=True, title=True, inflation=False, labels=True,
                     paper: bool | None = None):
    """Fig. 1: boundary, regions in their properties' colours, obstacles.

    ``shown`` maps region ids to the property they show now (default: all
    possible properties as stripes).  ``inflation`` shades the configuration-space
    margins around the boundary and the obstacles, as in the paper's Fig. 4.
    Region labels are drawn on top, and only where they fit (``labels=False``:
    none, for a caller that draws more and labels last).  The legend lists the
    properties in :func:`~quadlab.viz.palette.legend_order`.
    """
    from matplotlib.patches import Patch

    from quadlab.abstraction.environment_graph import erode_square, grow_square

    ax = _axes(ax)
    _patch(ax, env.boundary, facecolor="white", edgecolor="black", linewidth=2, zorder=0)
    h = env.robot.inflation
    if inflation:
        margin = env.boundary.difference(erode_square(env.boundary, h))
        _patch(ax, margin, facecolor="0.78", edgecolor="none", zorder=1)
        for o in env.obstacles:
            _patch(ax, grow_square(o.polygon, h), facecolor="0.78", edgecolor="none", zorder=1)
    for o in env.obstacles:
        _patch(ax, o.polygon, facecolor="0.25", edgecolor="black", zorder=4)
        c = o.polygon.representative_point()
        ax.annotate(literal(o.id), (c.x, c.y), ha="center", va="center", color="white", fontsize=9, zorder=6)
    enlarged = region_stripes(ax, env, shown)
    colors = property_colors(env)
    if legend:
        handles = [Patch(facecolor=colors[p], edgecolor="black", label=literal(p)) for p in legend_order(env.properties)]
        if inflation:
            handles.append(Patch(facecolor="0.78", edgecolor="none", label=f"margin h = {h:.2f} m"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, title="properties")
        if enlarged:
            ax.text(1.01, 0.0, "small regions drawn\nenlarged, true outline\ninside", transform=ax.transAxes,
                    fontsize=8, va="bottom", color="0.3")
    x0, y0, x1, y1 = env.boundary.bounds
    pad = 0.03 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(f"{literal(env.name)}: environment{_fig(env, 1, paper)}")
    if labels:
        _region_labels(ax, env)
    return ax


def plot_configuration_space(env, ri, rj, ax=None, show_visibility=True):
    """The configuration space ``C_ij`` of one pair: grown obstacles and regions,
    the shrunk boundary, the visibility graph ``V_ij`` and its shortest path.
    The other regions show every property they may show, as stripes."""
    import dataclasses

    import networkx as nx
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from quadlab.abstraction.environment_graph import configuration_space, path_length, visibility_graph

    ax = _axes(ax)
    cs = configuration_space(env, ri, rj)
    _patch(ax, env.boundary, facecolor="0.8", edgecolor="black", linewidth=2, zorder=0)
    _patch(ax, cs.free, facecolor="white", edgecolor="0.4", linewidth=0.8, zorder=1)
    for o in env.obstacles:
        _patch(ax, o.polygon, facecolor="0.25", edgecolor="none", zorder=3)
    others = dataclasses.replace(env, regions=tuple(r for r in env.regions if r.id not in (ri, rj)))
    region_stripes(ax, others, alpha=0.6, outline=False, zorder=3)
    for r in others.regions:
        ax.text(*r.center, literal(r.id), ha="center", va="center", fontsize=8, zorder=30, path_effects=_halo())
    V = visibility_graph(cs)
    if show_visibility:
        for u, v in V.edges():
            ax.plot([u[0], v[0]], [u[1], v[1]], color="#7b2d8e", linewidth=0.4, alpha=0.5, zorder=2)
        pts = np.array(list(V.nodes()))
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], ".", color="#7b2d8e", markersize=4, zorder=4)
    title = f"C({ri}, {rj}) and V({ri}, {rj}): {V.number_of_nodes()} nodes, {V.number_of_edges()} edges"
    try:
        path = nx.dijkstra_path(V, cs.start, cs.goal, weight="weight")
        p = np.array(path)
        ax.plot(p[:, 0], p[:, 1], color="#e07b00", linewidth=2.5, zorder=5)
        title += f"; shortest path {path_length(path):.3f} m"
    except nx.NetworkXNoPath:
        title += "; no path"
    for name, c in ((ri, cs.start), (rj, cs.goal)):
        ax.plot(*c, "o", color="black", zorder=6)
        ax.annotate(literal(name), c, xytext=(4, 4), textcoords="offset points", zorder=30, weight="bold",
                    path_effects=_halo())
    colors = property_colors(env)
    handles = [Patch(facecolor="white", edgecolor="0.4", label="free space"),
               Patch(facecolor="0.8", edgecolor="none",
                     label=f"grown by h = {env.robot.inflation:.2f} m (obstacles, other regions, boundary)"),
               Patch(facecolor="0.25", label="obstacle"),
               Line2D([], [], color="#7b2d8e", marker=".", linewidth=0.6, label="visibility graph"),
               Line2D([], [], color="#e07b00", linewidth=2.5, label="shortest path"),
               *(Patch(facecolor=colors[p], alpha=0.6, label=literal(p)) for p in legend_order(others.properties))]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=8, frameon=False)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(literal(title), fontsize=9)
    return ax


# the other figures, importable from here as before
from quadlab.viz.automaton_figure import automaton_dot, automaton_engine, plot_automaton  # noqa: E402
from quadlab.viz.flight_figure import plot_runs, plot_value_iteration  # noqa: E402
from quadlab.viz.graph_figure import plot_environment_graph  # noqa: E402
