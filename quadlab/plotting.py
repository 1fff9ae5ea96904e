"""Pictures with matplotlib: the environment (Fig. 1), a configuration space with
its visibility graph, the environment graph (Fig. 2), flown runs (Fig. 4), value
iteration and automata.

Every function draws on a given ``ax`` (or a new figure) and returns the axes.

Examples
--------
>>> import matplotlib
>>> matplotlib.use("Agg")
>>> from quadlab import load_environment
>>> ax = plot_environment(load_environment("data/surveillance.yaml"))
>>> ax.get_title()
'surveillance: environment (Fig. 1)'
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "plot_automaton",
    "plot_configuration_space",
    "plot_environment",
    "plot_environment_graph",
    "plot_runs",
    "plot_value_iteration",
    "save_figure",
]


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


def _region_patches(ax, env, shown=None):
    """Regions filled with their colours: the shown property, or one stripe per
    possible property."""
    from shapely.geometry import box

    for r in env.regions:
        props = [shown[r.id]] if shown and r.id in shown else list(r.properties)
        x0, y0, x1, y1 = r.polygon.bounds
        n = len(props)
        for k, p in enumerate(props):
            stripe = box(x0 + (x1 - x0) * k / n, y0, x0 + (x1 - x0) * (k + 1) / n, y1).intersection(r.polygon)
            _patch(ax, stripe, facecolor=env.color(p), edgecolor="none", alpha=0.85, zorder=2)
        _patch(ax, r.polygon, facecolor="none", edgecolor="black", linewidth=1.0, zorder=3)
        ax.annotate(r.id, r.center, xytext=(0, 0), textcoords="offset points", ha="center", va="center", fontsize=10, weight="bold", zorder=6)


def plot_environment(env, ax=None, shown=None, legend=True, title=True, inflation=False):
    """Fig. 1: boundary, regions in their properties' colours, obstacles.

    ``shown`` maps region ids to the property they show now (default: all
    possible properties as stripes).  ``inflation`` shades the configuration-space
    margins around the boundary and the obstacles, as in the paper's Fig. 4.
    """
    from matplotlib.patches import Patch

    from .environment_graph import erode_square, grow_square

    ax = _axes(ax)
    _patch(ax, env.boundary, facecolor="white", edgecolor="black", linewidth=2, zorder=0)
    h = env.robot.inflation
    if inflation:
        margin = env.boundary.difference(erode_square(env.boundary, h))
        _patch(ax, margin, facecolor="0.75", edgecolor="none", zorder=1)
        for o in env.obstacles:
            _patch(ax, grow_square(o.polygon, h), facecolor="0.75", edgecolor="none", zorder=1)
    for o in env.obstacles:
        _patch(ax, o.polygon, facecolor="0.25", edgecolor="black", zorder=4)
        c = o.polygon.representative_point()
        ax.annotate(o.id, (c.x, c.y), ha="center", va="center", color="white", fontsize=9, zorder=6)
    _region_patches(ax, env, shown)
    if legend:
        handles = [Patch(facecolor=env.color(p), edgecolor="black", label=p) for p in env.properties]
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, title="properties")
    x0, y0, x1, y1 = env.boundary.bounds
    pad = 0.03 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(f"{env.name}: environment (Fig. 1)")
    return ax


def plot_configuration_space(env, ri, rj, ax=None, show_visibility=True):
    """The configuration space ``C_ij`` of one pair: grown obstacles and regions,
    the shrunk boundary, the visibility graph ``V_ij`` and its shortest path."""
    import networkx as nx

    from .environment_graph import configuration_space, path_length, visibility_graph

    ax = _axes(ax)
    cs = configuration_space(env, ri, rj)
    _patch(ax, env.boundary, facecolor="0.8", edgecolor="black", linewidth=2, zorder=0)
    _patch(ax, cs.free, facecolor="white", edgecolor="0.4", linewidth=0.8, zorder=1)
    for o in env.obstacles:
        _patch(ax, o.polygon, facecolor="0.25", edgecolor="none", zorder=3)
    for r in env.regions:
        if r.id not in (ri, rj):
            _patch(ax, r.polygon, facecolor=env.color(r.properties[0]), edgecolor="none", alpha=0.6, zorder=3)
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
        ax.annotate(name, c, xytext=(4, 4), textcoords="offset points", zorder=6)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    return ax


def plot_environment_graph(env, E, ax=None, weights=True):
    """Fig. 2: the environment graph.

    With no ``ax`` the figure has two panels: the paths of every edge over the
    configuration-space map, and ``E`` as a graph (nodes at the region centres,
    one arc per edge) labelled with the weights ``w_E``.  Given an
    ``ax`` (or a pair of axes) it draws into it.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, (ax_paths, ax_graph) = plt.subplots(1, 2, figsize=(13, 5.2))
    elif isinstance(ax, (list, tuple, np.ndarray)):
        ax_paths, ax_graph = ax
    else:
        ax_paths, ax_graph = None, ax
    cmap = __import__("matplotlib").colormaps["tab10"]
    edges = list(E.edges(data=True))
    if ax_paths is not None:
        plot_environment(env, ax=ax_paths, title=False, legend=False, inflation=True)
        for k, (u, v, d) in enumerate(edges):
            p = np.asarray(d["path"])
            ax_paths.plot(p[:, 0], p[:, 1], "-", color=cmap(k % 10), linewidth=1.6, alpha=0.9, zorder=5)
        ax_paths.set_title("shortest paths in the configuration spaces C_ij", fontsize=10)
    plot_environment(env, ax=ax_graph, title=False, legend=False)
    for k, (u, v, d) in enumerate(edges):
        a, b = np.asarray(E.nodes[u]["center"]), np.asarray(E.nodes[v]["center"])
        # a gentle arc, so chords that line up with others stay apart
        d_ab = b - a
        perp = np.array([-d_ab[1], d_ab[0]])
        ctrl = a + 0.5 * d_ab + 0.12 * perp
        t = np.linspace(0, 1, 40)[:, None]
        arc = (1 - t) ** 2 * a + 2 * (1 - t) * t * ctrl + t**2 * b
        ax_graph.plot(arc[:, 0], arc[:, 1], "-", color=cmap(k % 10), linewidth=1.8, zorder=5)
        if weights:
            mid = arc[len(arc) // 2]
            ax_graph.annotate(f"{d['weight']:.3f}", mid, fontsize=8, color=cmap(k % 10), ha="center", va="center",
                              bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.9), zorder=7)
    ax_graph.set_title(f"E: {E.number_of_edges()} edges weighted by w_E (m)", fontsize=10)
    ax_graph.figure.suptitle(f"{env.name}: environment graph (Fig. 2)")
    return ax_graph


def plot_runs(env, runs, ax=None, labels=None):
    """Fig. 4: flown horizontal trajectories (arrays of x, y) over the map, one
    panel per run (or all on ``ax`` when given)."""
    import matplotlib.pyplot as plt

    runs = [np.asarray(xy) for xy in runs]
    labels = labels or [f"run {k + 1}" for k in range(len(runs))]
    if ax is None:
        n = max(1, len(runs))
        cols = min(n, 3)
        rows = math.ceil(n / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.6 * rows), squeeze=False)
        axes = axes.ravel()
        for extra in axes[n:]:
            extra.axis("off")
        for k, xy in enumerate(runs):
            plot_environment(env, ax=axes[k], title=False, legend=False, inflation=True)
            axes[k].plot(xy[:, 0], xy[:, 1], color="tab:blue", linewidth=1.5, zorder=8)
            axes[k].set_title(labels[k], fontsize=9)
        fig.suptitle(f"{env.name}: flown trajectories of the centre of mass (Fig. 4)")
        return axes[0]
    plot_environment(env, ax=ax, title=False, legend=False, inflation=True)
    cmap = __import__("matplotlib").colormaps["tab10"]
    for k, xy in enumerate(runs):
        ax.plot(xy[:, 0], xy[:, 1], color=cmap(k % 10), linewidth=1.5, label=labels[k], zorder=8)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    ax.set_title(f"{env.name}: flown trajectories (Fig. 4)")
    return ax


def plot_value_iteration(policy, exact=None, ax=None):
    """Worst cost over the initial states per value-iteration sweep, against the
    exact value."""
    ax = _axes(ax, figsize=(6, 3.5))
    hist = np.array([h[1] for h in policy.history])
    k = np.arange(1, len(hist) + 1)
    finite = np.isfinite(hist)
    ax.step(k[finite], hist[finite], where="post", marker="o", label="value iteration: J^k at the start")
    if (~finite).any():
        ax.plot(k[~finite], np.zeros((~finite).sum()), "x", color="gray", label="J^k = inf")
    if exact is not None and math.isfinite(exact):
        ax.axhline(exact, color="tab:red", linestyle="--", label=f"exact solver: {exact:.3f} m")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("iteration k")
    ax.set_ylabel("worst-case distance (m)")
    ax.legend(fontsize=8)
    ax.set_title("value iteration")
    return ax


def plot_automaton(fsa, ax=None, sink_edges=False):
    """The automaton as a drawn graph: one arrow per pair of states, labelled
    with its letters; self-loops, and unless ``sink_edges`` the arrows into the
    rejecting sink, are left out to keep it readable."""
    import networkx as nx

    ax = _axes(ax, figsize=(11, 6))
    G = nx.DiGraph()
    labels: dict = {}
    for q in range(fsa.states):
        G.add_node(q)
        for a, letter in enumerate(fsa.alphabet):
            q2 = int(fsa.delta[q, a])
            labels.setdefault((q, q2), []).append(",".join(sorted(letter)) or "{}")
            G.add_edge(q, q2)
    # layers by distance from the initial state, left to right; the accepting
    # and rejecting sinks in a last layer of their own
    depth = nx.single_source_shortest_path_length(G, fsa.initial)
    last = max(depth.values(), default=0) + 1
    for q in G.nodes:
        if q == fsa.sink or (q in fsa.accepting and all(int(fsa.delta[q, a]) == q for a in range(len(fsa.alphabet)))):
            depth[q] = last
        G.nodes[q]["layer"] = depth.get(q, last)
    pos = nx.multipartite_layout(G, subset_key="layer")
    colors = ["tab:green" if q in fsa.accepting else ("0.6" if q == fsa.sink else "tab:blue") for q in G.nodes]
    nx.draw_networkx_nodes(G, pos, ax=ax, node_color=colors, node_size=600)
    nx.draw_networkx_labels(G, pos, ax=ax, font_color="white")
    edges = [e for e in G.edges if e[0] != e[1] and (sink_edges or e[1] != fsa.sink)]
    nx.draw_networkx_edges(G, pos, edgelist=edges, ax=ax, arrows=True, connectionstyle="arc3,rad=0.12", node_size=600,
                           edge_color="0.45", width=0.8)
    text = {e: "\n".join(labels[e]) if len(labels[e]) < 3 else f"{len(labels[e])} letters" for e in edges}
    nx.draw_networkx_edge_labels(G, pos, edge_labels=text, ax=ax, font_size=6, connectionstyle="arc3,rad=0.12",
                                 bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.7))
    ax.set_title(f"automaton: {fsa.states} states, left to right by distance from the initial state {fsa.initial} "
                 f"(green accepting, gray rejecting sink; self-loops{'' if sink_edges else ' and arrows into the sink'} not drawn)",
                 fontsize=9)
    ax.axis("off")
    return ax


def save_figure(ax, path) -> None:
    """Save the figure of ``ax`` to ``path`` (PNG, PDF, SVG by suffix) and close it."""
    import matplotlib.pyplot as plt

    fig = ax.figure
    fig.tight_layout()
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
