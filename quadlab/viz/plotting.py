"""Pictures with matplotlib: the environment (Fig. 1), a configuration space with
its visibility graph, the environment graph (Fig. 2), flown runs (Fig. 4), value
iteration and automata (laid out by Graphviz's ``dot`` when it is installed).

Every function draws on a given ``ax`` (or a new figure) and returns the axes.
Text that comes from the user (environment, region and property names) is drawn
literally: a ``$`` never starts matplotlib's mathtext.  Titles say "Fig. n" only
for the paper's own map (``paper=None`` decides by the environment's name).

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

import math
import os
import shutil

import numpy as np

__all__ = [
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

#: The name of the paper's map (``data/surveillance.yaml``): its figures are the paper's.
PAPER_ENVIRONMENT = "surveillance"

# colours for properties that neither the file nor the defaults colour: distinct, none grey
_PALETTE = ("tab:orange", "tab:purple", "tab:olive", "tab:pink", "tab:brown", "gold", "tab:cyan",
            "lime", "navy", "salmon", "teal", "orchid", "tab:red", "tab:green", "tab:blue", "khaki")


def literal(text) -> str:
    """``text`` escaped so that matplotlib draws it as typed (no mathtext)."""
    return str(text).replace("\\", "\\\\").replace("$", r"\$")


def _fig(env, n: int, paper: bool | None) -> str:
    if paper is None:
        paper = env.name == PAPER_ENVIRONMENT
    return f" (Fig. {n})" if paper else ""


def property_colors(env) -> dict[str, str]:
    """The colour of every property: the file's, then the paper's defaults, then
    distinct palette colours (never the same grey for all).

    >>> from quadlab.environment.generate import city
    >>> c = property_colors(city(6, n_blocks=(1, 2), seed=0))
    >>> len(set(c.values())) == len(c)
    True
    """
    from quadlab.environment.definition import DEFAULT_COLORS

    colors: dict[str, str] = {}
    fixed = {p: env.colors.get(p) or DEFAULT_COLORS.get(p) for p in env.properties}
    spare = iter(c for c in _PALETTE if c not in fixed.values())
    for p in env.properties:
        colors[p] = fixed[p] or next(spare, "lightgray")
    return colors


def _axes(ax, figsize=(7.5, 6)):
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=figsize)
    return ax


def _patch(ax, geom, **kw):
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MPath

    polys = [geom] if geom.geom_type == "Polygon" else list(getattr(geom, "geoms", []))
    for poly in polys:
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        verts, codes = [], []
        for ring in [poly.exterior, *poly.interiors]:
            pts = np.asarray(ring.coords)
            verts.extend(pts.tolist())
            codes.extend([MPath.MOVETO] + [MPath.LINETO] * (len(pts) - 2) + [MPath.CLOSEPOLY])
        ax.add_patch(PathPatch(MPath(verts, codes), **kw))


def _halo(width: float = 3.0):
    import matplotlib.patheffects as pe

    return [pe.withStroke(linewidth=width, foreground="white")]


def _region_labels(ax, env, fontsize=10):
    """Region ids on top of everything: inside the region when the text fits,
    beside it when that spot is free, else not at all."""
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    to_px = ax.transData.transform
    placed = []
    for r in env.regions:
        x0, y0, x1, y1 = r.polygon.bounds
        (px0, py0), (px1, py1) = to_px((x0, y0)), to_px((x1, y1))
        t = ax.text(*r.center, literal(r.id), ha="center", va="center", fontsize=fontsize, weight="bold",
                    zorder=30, path_effects=_halo())
        bb = t.get_window_extent(renderer)
        if bb.width <= (px1 - px0) * 0.85 and bb.height <= (py1 - py0) * 0.6:
            placed.append(bb)
            continue
        # beside: above right of the region, smaller
        t.set_fontsize(max(6, fontsize - 3))
        t.set_position((x1, y1))
        t.set_ha("left")
        t.set_va("bottom")
        bb = t.get_window_extent(renderer)
        if any(bb.overlaps(o) for o in placed):
            t.remove()
        else:
            placed.append(bb)


def _region_patches(ax, env, shown=None, labels=True):
    """Regions filled with their colours: the shown property, or one stripe per
    possible property."""
    from shapely.geometry import box

    colors = property_colors(env)
    for r in env.regions:
        props = [shown[r.id]] if shown and r.id in shown else list(r.properties)
        x0, y0, x1, y1 = r.polygon.bounds
        n = len(props)
        for k, p in enumerate(props):
            stripe = box(x0 + (x1 - x0) * k / n, y0, x0 + (x1 - x0) * (k + 1) / n, y1).intersection(r.polygon)
            _patch(ax, stripe, facecolor=colors[p], edgecolor="none", alpha=0.85, zorder=2)
        _patch(ax, r.polygon, facecolor="none", edgecolor="black", linewidth=1.0, zorder=3)


def plot_environment(env, ax=None, shown=None, legend=True, title=True, inflation=False, labels=True,
                     paper: bool | None = None):
    """Fig. 1: boundary, regions in their properties' colours, obstacles.

    ``shown`` maps region ids to the property they show now (default: all
    possible properties as stripes).  ``inflation`` shades the configuration-space
    margins around the boundary and the obstacles, as in the paper's Fig. 4.
    Region labels are drawn on top, and only where they fit (``labels=False``:
    none, for a caller that draws more and labels last).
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
    _region_patches(ax, env, shown)
    colors = property_colors(env)
    if legend:
        handles = [Patch(facecolor=colors[p], edgecolor="black", label=literal(p)) for p in env.properties]
        if inflation:
            handles.append(Patch(facecolor="0.78", edgecolor="none", label=f"margin h = {h:.2f} m"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, title="properties")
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
    the shrunk boundary, the visibility graph ``V_ij`` and its shortest path."""
    import networkx as nx
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from quadlab.abstraction.environment_graph import configuration_space, path_length, visibility_graph

    ax = _axes(ax)
    cs = configuration_space(env, ri, rj)
    colors = property_colors(env)
    _patch(ax, env.boundary, facecolor="0.8", edgecolor="black", linewidth=2, zorder=0)
    _patch(ax, cs.free, facecolor="white", edgecolor="0.4", linewidth=0.8, zorder=1)
    for o in env.obstacles:
        _patch(ax, o.polygon, facecolor="0.25", edgecolor="none", zorder=3)
    for r in env.regions:
        if r.id not in (ri, rj):
            _patch(ax, r.polygon, facecolor=colors[r.properties[0]], edgecolor="none", alpha=0.6, zorder=3)
            ax.text(*r.center, literal(r.id), ha="center", va="center", fontsize=8, zorder=30, path_effects=_halo())
    V = visibility_graph(cs)
    if show_visibility:
        for u, v in V.edges():
            ax.plot([u[0], v[0]], [u[1], v[1]], color="tab:blue", linewidth=0.4, alpha=0.5, zorder=2)
        pts = np.array(list(V.nodes()))
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], ".", color="tab:blue", markersize=4, zorder=4)
    title = f"C({ri}, {rj}) and V({ri}, {rj}): {V.number_of_nodes()} nodes, {V.number_of_edges()} edges"
    try:
        path = nx.dijkstra_path(V, cs.start, cs.goal, weight="weight")
        p = np.array(path)
        ax.plot(p[:, 0], p[:, 1], color="tab:red", linewidth=2.5, zorder=5)
        title += f"; shortest path {path_length(path):.3f} m"
    except nx.NetworkXNoPath:
        title += "; no path"
    for name, c in ((ri, cs.start), (rj, cs.goal)):
        ax.plot(*c, "o", color="black", zorder=6)
        ax.annotate(literal(name), c, xytext=(4, 4), textcoords="offset points", zorder=30, weight="bold",
                    path_effects=_halo())
    handles = [Patch(facecolor="white", edgecolor="0.4", label="free space"),
               Patch(facecolor="0.8", edgecolor="none",
                     label=f"grown by h = {env.robot.inflation:.2f} m (obstacles, other regions, boundary)"),
               Patch(facecolor="0.25", label="obstacle"),
               Line2D([], [], color="tab:blue", marker=".", linewidth=0.6, label="visibility graph"),
               Line2D([], [], color="tab:red", linewidth=2.5, label="shortest path")]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=8, frameon=False)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(literal(title), fontsize=9)
    return ax


def _lanes(paths, lane: float):
    """A sideways offset per path, so that paths sharing a segment run side by
    side: overlapping paths get distinct lanes 0, +1, -1, +2, ... times ``lane``."""
    from shapely.geometry import LineString

    lines = [LineString(p) for p in paths]
    order = [0]
    for k in range(1, len(paths) + 1):
        order += [k, -k]
    lanes: list[int] = []
    for i, li in enumerate(lines):
        taken = {lanes[j] for j in range(i) if li.intersection(lines[j]).length > 1e-6}
        lanes.append(next(k for k in order if k not in taken))
    out = []
    for li, k in zip(lines, lanes):
        if k == 0 or li.length == 0:
            out.append(np.asarray(li.coords))
            continue
        moved = li.offset_curve(k * lane, join_style="mitre", mitre_limit=3.0)
        out.append(np.asarray(moved.coords) if moved.geom_type == "LineString" and not moved.is_empty
                   else np.asarray(li.coords))
    return out


def _label_spot(path, avoid, placed, span=(0.2, 0.8)):
    """The point of ``path`` (between the fractions ``span`` of its length) that
    is furthest from the shapes in ``avoid`` and from labels already placed."""
    from shapely.geometry import LineString, Point

    line = LineString(path)
    best, best_score = None, -math.inf
    for f in np.linspace(span[0], span[1], 31):
        p = line.interpolate(f, normalized=True)
        d_shape = min((p.distance(s) for s in avoid), default=1.0)
        d_label = min((math.hypot(p.x - q[0], p.y - q[1]) for q in placed), default=2.0)
        score = min(d_shape, 0.5) + 2.0 * min(d_label, 0.7) - 0.2 * abs(f - 0.5)
        if score > best_score:
            best, best_score = (p.x, p.y), score
    return best if best is not None else tuple(Point(path[0]).coords[0])


def plot_environment_graph(env, E, ax=None, weights=True, paper: bool | None = None):
    """Fig. 2: the environment graph.

    With no ``ax`` the figure has two panels: the configuration-space map (the
    margins grown by ``h``) with the path of every edge, and ``E`` itself, each
    edge drawn along the same path and labelled with its weight ``w_E``.  Paths
    that share a segment run side by side; the weight labels sit along the
    paths, as far from the regions as the path allows.  Given an ``ax`` (or a
    pair of axes) it draws into it.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, (ax_paths, ax_graph) = plt.subplots(1, 2, figsize=(14, 5.4))
    elif isinstance(ax, (list, tuple, np.ndarray)):
        ax_paths, ax_graph = ax
    else:
        ax_paths, ax_graph = None, ax
    cmap = __import__("matplotlib").colormaps["tab10"]
    edges = sorted(E.edges(data=True), key=lambda e: (str(e[0]), str(e[1])))
    x0, y0, x1, y1 = env.boundary.bounds
    paths = _lanes([np.asarray(d["path"], dtype=float) for _, _, d in edges], lane=0.012 * max(x1 - x0, y1 - y0))
    if ax_paths is not None:
        plot_environment(env, ax=ax_paths, title=False, legend=False, inflation=True, labels=False)
        for k, p in enumerate(paths):
            ax_paths.plot(p[:, 0], p[:, 1], "-", color=cmap(k % 10), linewidth=1.6, alpha=0.9, zorder=5)
        from matplotlib.patches import Patch

        ax_paths.legend(handles=[Patch(facecolor="0.78", label=f"margin h = {env.robot.inflation:.2f} m")],
                        loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=8, frameon=False)
        ax_paths.set_title("shortest paths in the configuration spaces C_ij", fontsize=10, loc="right")
        _region_labels(ax_paths, env)
    plot_environment(env, ax=ax_graph, title=False, legend=False, labels=False)
    avoid = [r.polygon for r in env.regions]
    placed: list[tuple[float, float]] = []
    for k, ((_u, _v, d), p) in enumerate(zip(edges, paths)):
        ax_graph.plot(p[:, 0], p[:, 1], "-", color=cmap(k % 10), linewidth=1.8, zorder=5)
        if weights and len(p) > 1:
            spot = _label_spot(p, avoid, placed)
            placed.append(spot)
            ax_graph.annotate(f"{d['weight']:.3f}", spot, fontsize=8, color=cmap(k % 10), ha="center", va="center",
                              weight="bold", zorder=25,
                              bbox=dict(boxstyle="round,pad=0.15", fc="white", ec=cmap(k % 10), lw=0.6, alpha=0.95))
    _region_labels(ax_graph, env)
    ax_graph.set_title(f"E: {E.number_of_edges()} edges weighted by w_E (m)", fontsize=10)
    ax_graph.figure.suptitle(f"{literal(env.name)}: environment graph{_fig(env, 2, paper)}")
    return ax_graph


def plot_runs(env, runs, ax=None, labels=None, paper: bool | None = None):
    """Fig. 4: flown horizontal trajectories (arrays of x, y) over the map, one
    panel per run (or all on ``ax`` when given)."""
    import matplotlib.pyplot as plt

    runs = [np.asarray(xy) for xy in runs]
    labels = [literal(s) for s in (labels or [f"run {k + 1}" for k in range(len(runs))])]
    if ax is None:
        n = max(1, len(runs))
        cols = min(n, 3)
        rows = math.ceil(n / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.6 * rows), squeeze=False)
        axes = axes.ravel()
        for extra in axes[n:]:
            extra.axis("off")
        for k, xy in enumerate(runs):
            plot_environment(env, ax=axes[k], title=False, legend=False, inflation=True, labels=False)
            axes[k].plot(xy[:, 0], xy[:, 1], color="tab:blue", linewidth=1.5, zorder=8)
            axes[k].set_title(labels[k], fontsize=9)
            _region_labels(axes[k], env)
        fig.suptitle(f"{literal(env.name)}: flown trajectories of the centre of mass{_fig(env, 4, paper)}")
        return axes[0]
    plot_environment(env, ax=ax, title=False, legend=False, inflation=True, labels=False)
    cmap = __import__("matplotlib").colormaps["tab10"]
    for k, xy in enumerate(runs):
        ax.plot(xy[:, 0], xy[:, 1], color=cmap(k % 10), linewidth=1.5, label=labels[k], zorder=8)
    _region_labels(ax, env)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    ax.set_title(f"{literal(env.name)}: flown trajectories{_fig(env, 4, paper)}")
    return ax


def plot_value_iteration(policy, exact=None, ax=None):
    """Worst cost over the initial states per value-iteration sweep, against the
    exact value.  Sweeps where it is still infinite are drawn as markers on a
    band at the top labelled "∞"; the y range fits the finite values."""
    from matplotlib.ticker import MaxNLocator

    ax = _axes(ax, figsize=(6, 3.5))
    hist = np.array([h[1] for h in policy.history], dtype=float)
    k = np.arange(1, len(hist) + 1)
    finite = np.isfinite(hist)
    values = list(hist[finite]) + ([exact] if exact is not None and math.isfinite(exact) else [])
    lo, hi = (min(values), max(values)) if values else (0.0, 1.0)
    span = max(hi - lo, 0.05 * max(abs(hi), 1.0))
    bottom, top = lo - 0.15 * span, hi + 0.15 * span
    y_inf = top + 0.25 * span                     # the band of "infinite" sweeps, above the finite range
    if finite.any():
        ax.step(k[finite], hist[finite], where="post", marker="o", label="value iteration: worst J^k at the start")
    if (~finite).any():
        ax.plot(k[~finite], np.full((~finite).sum(), y_inf), "^", color="tab:gray", markersize=9,
                label="J^k = ∞ (no guarantee yet)")
        ax.axhline(y_inf, color="tab:gray", linewidth=0.5, linestyle=":")
    if exact is not None and math.isfinite(exact):
        ax.axhline(exact, color="tab:red", linestyle="--", label=f"exact solver: {exact:.3f} m")
    ax.set_ylim(bottom, y_inf + 0.15 * span if (~finite).any() else top)
    if (~finite).any():
        ticks = [t for t in ax.get_yticks() if bottom <= t <= top]
        ax.set_yticks(ticks + [y_inf], [f"{t:g}" for t in ticks] + ["∞"])
    ax.set_xlim(0.5, len(hist) + 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("sweep k")
    ax.set_ylabel("worst-case distance (m)")
    ax.legend(fontsize=8, loc="center right")
    ax.set_title("value iteration")
    return ax


def automaton_engine() -> str:
    """``"graphviz"`` when automata are laid out by Graphviz (Debian's ``dot``
    and the ``graphviz`` Python package are both there), else ``"matplotlib"``."""
    if shutil.which("dot") is None:
        return "matplotlib"
    try:
        import graphviz  # noqa: F401
    except ImportError:
        return "matplotlib"
    return "graphviz"


def _automaton_edges(fsa):
    """``{(q, q2): label}`` with all letters from ``q`` to ``q2`` merged into one guard."""
    from quadlab.spec.automaton.formats import edge_guards

    return edge_guards(fsa)


def automaton_dot(fsa, sink_edges: bool = True, width: float = 10.0):
    """The automaton as a ``graphviz.Digraph``, left to right, one edge per pair of
    states labelled with its merged letters; accepting states doubled and green,
    the rejecting sink grey and dashed (with the arrows into it, unless
    ``sink_edges`` is false).  ``width`` (inches) bounds the drawing's size."""
    import graphviz

    sink = fsa.sink
    g = graphviz.Digraph("automaton")
    g.attr(rankdir="LR", nodesep="0.18", ranksep="0.55", size=f"{width},{width}", ratio="compress",
           fontname="Helvetica", newrank="true")
    g.attr("node", shape="circle", style="filled", fillcolor="#d7e6f5", color="#1f5f9f", fontname="Helvetica",
           fontsize="13", width="0.42", fixedsize="true")
    g.attr("edge", fontname="Helvetica", fontsize="10", color="#555555", arrowsize="0.6")
    g.node("start", label="", shape="point", width="0.06")
    g.edge("start", f"q{fsa.initial}")
    for q in range(fsa.states):
        if q in fsa.accepting:
            g.node(f"q{q}", str(q), shape="doublecircle", fillcolor="#b8e3b0", color="#2a7a2a")
        elif q == sink:
            g.node(f"q{q}", f"{q}\\nsink", style="filled,dashed", fillcolor="#e6e6e6", color="#777777",
                   fontsize="10", width="0.55")
        else:
            g.node(f"q{q}", str(q))
    for (q, t), guard in _automaton_edges(fsa).items():
        if t == sink and not sink_edges and q != sink:
            continue
        kw = dict(label=" " + guard.replace(" | ", " |\\n") + " ")
        if t == sink:
            kw.update(color="#aaaaaa", fontcolor="#888888", style="dashed")
        if q == t:
            kw.update(fontsize="9")
        g.edge(f"q{q}", f"q{t}", **kw)
    return g


def plot_automaton(fsa, ax=None, sink_edges=True, engine: str | None = None):
    """The automaton drawn in ``ax``: laid out by Graphviz (:func:`automaton_dot`)
    when :func:`automaton_engine` finds it, else by matplotlib with a note saying
    so.  ``ax.get_gid()`` says which drew it."""
    engine = engine or automaton_engine()
    if engine == "graphviz":
        import io

        import matplotlib.image as mpimg

        png = automaton_dot(fsa, sink_edges=sink_edges).pipe(format="png", engine="dot",
                                                             renderer="cairo", formatter="cairo")
        img = mpimg.imread(io.BytesIO(png), format="png")
        if ax is None:
            h, w = img.shape[:2]
            ax = _axes(None, figsize=(11, max(2.5, 11 * h / w)))
        ax.imshow(img, interpolation="lanczos")
        ax.axis("off")
        ax.set_gid("graphviz")
    else:
        ax = _plot_automaton_matplotlib(fsa, ax, sink_edges)
        ax.text(0.0, -0.02, "Graphviz's dot (or the graphviz Python package) is not installed: "
                "a simpler matplotlib layout (apt-get install graphviz for the readable one)",
                transform=ax.transAxes, fontsize=8, color="tab:red", va="top")
        ax.set_gid("matplotlib")
    ax.set_title(f"automaton of {literal(fsa.formula)}: {fsa.states} states "
                 "(green: accepting, grey: rejecting sink)", fontsize=9)
    return ax


def _plot_automaton_matplotlib(fsa, ax, sink_edges):
    import networkx as nx

    ax = _axes(ax, figsize=(11, 6))
    G = nx.DiGraph()
    G.add_nodes_from(range(fsa.states))
    text = _automaton_edges(fsa)
    G.add_edges_from(text)
    # layers by distance from the initial state, left to right; the sinks last
    depth = nx.single_source_shortest_path_length(G, fsa.initial)
    last = max(depth.values(), default=0) + 1
    for q in G.nodes:
        if q == fsa.sink or (q in fsa.accepting and all(int(t) == q for t in fsa.delta[q])):
            depth[q] = last
        G.nodes[q]["layer"] = depth.get(q, last)
    pos = nx.multipartite_layout(G, subset_key="layer")
    colors = ["tab:green" if q in fsa.accepting else ("0.6" if q == fsa.sink else "tab:blue") for q in G.nodes]
    nx.draw_networkx_nodes(G, pos, ax=ax, node_color=colors, node_size=600)
    nx.draw_networkx_labels(G, pos, ax=ax, font_color="white")
    edges = [e for e in G.edges if e[0] != e[1] and (sink_edges or e[1] != fsa.sink)]
    nx.draw_networkx_edges(G, pos, edgelist=edges, ax=ax, arrows=True, connectionstyle="arc3,rad=0.12", node_size=600,
                           edge_color="0.45", width=0.8)
    nx.draw_networkx_edge_labels(G, pos, edge_labels={e: literal(text[e]) for e in edges}, ax=ax, font_size=7,
                                 connectionstyle="arc3,rad=0.12",
                                 bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.7))
    ax.axis("off")
    return ax


def save_figure(ax, path) -> None:
    """Save the figure of ``ax`` to ``path`` (PNG, PDF, SVG by suffix), atomically, and close it."""
    import matplotlib.pyplot as plt

    from quadlab.io.writing import atomic_path, check_figure_path

    check_figure_path(path)
    fig = ax.figure
    fig.tight_layout()
    fmt = os.path.splitext(str(path))[1].lstrip(".").lower() or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format=fmt)
    plt.close(fig)
