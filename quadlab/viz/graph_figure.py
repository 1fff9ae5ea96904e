"""Fig. 2, the environment graph: every edge along its shortest path in the
configuration space, in a colour and dash of its own that is no property's
colour (:data:`quadlab.viz.palette.EDGE_STYLES`), with a key naming each edge
and its weight.  Paths that share a corridor run side by side in lanes; each
weight label sits off the bundle, where it covers no other path, region or
label, tied to its own path by a thin leader when it had to move away."""

from __future__ import annotations

import math

import numpy as np

from quadlab.viz.drawing import fig_suffix, literal, region_labels
from quadlab.viz.palette import EDGE_STYLES

__all__ = ["edge_lanes", "label_spots", "plot_environment_graph"]


def edge_lanes(paths, lane: float):
    """A sideways offset per path, so that paths sharing a segment run side by
    side: overlapping paths get distinct lanes 0, +1, -1, +2, ... times ``lane``."""
    from shapely.geometry import LineString

    lines = [LineString(p) for p in paths]
    order = [0]
    for k in range(1, len(paths) + 1):
        order += [k, -k]
    lanes: list[int] = []
    for i, li in enumerate(lines):
        taken = {lanes[j] for j in range(i) if li.buffer(lane * 0.5).intersection(lines[j]).length > lane}
        lanes.append(next(k for k in order if k not in taken))
    out = []
    for li, k in zip(lines, lanes):
        if k == 0 or li.length == 0:
            out.append(np.asarray(li.coords))
            continue
        # offset in one frame for all paths (left to right), so that paths running opposite ways
        # along a shared corridor with opposite lanes do not land on the same side
        pts = np.asarray(li.coords)
        d = pts[-1] - pts[0]
        flip = bool(d[0] < 0 or (d[0] == 0 and d[1] < 0))
        base = LineString(pts[::-1]) if flip else li
        moved = base.offset_curve(k * lane, join_style="mitre", mitre_limit=3.0)
        if moved.geom_type != "LineString" or moved.is_empty:
            out.append(pts)
            continue
        m = np.asarray(moved.coords)
        out.append(m[::-1] if flip else m)
    return out


def _label_cost(spot, half, own, others, blocked, placed, inside):
    from shapely.geometry import box

    b = box(spot[0] - half[0], spot[1] - half[1], spot[0] + half[0], spot[1] + half[1])
    cost = 0.0
    cost += 10.0 * sum(1 for ln in others if ln.intersects(b))
    cost += 10.0 * sum(1 for g in blocked if g.intersects(b))
    cost += 20.0 * sum(1 for q in placed if q.intersects(b))
    cost += 0.0 if inside.contains(b) else 20.0
    cost += 3.0 * own.intersection(b).length / max(2 * half[0], 1e-9)   # on its own path: fine, but off is clearer
    return cost, b


def label_spots(paths, half, blocked, inside, reach: float):
    """For each path, ``(anchor, spot)``: the point of the path the label
    belongs to and where the label's centre goes (a box of half-sizes ``half``),
    off the other paths, the ``blocked`` shapes and the labels placed before;
    no further than ``reach`` from its path."""
    from shapely.geometry import LineString

    lines = [LineString(p) for p in paths]
    placed: list = []
    out = []
    for i, line in enumerate(lines):
        others = [ln for j, ln in enumerate(lines) if j != i]
        best = None
        for f in np.linspace(0.15, 0.85, 15):
            a = line.interpolate(f, normalized=True)
            b = line.interpolate(min(1.0, f + 0.02), normalized=True)
            t = np.array([b.x - a.x, b.y - a.y])
            t = t / (np.linalg.norm(t) or 1.0)
            n = np.array([-t[1], t[0]])
            for d in (0.0, 0.5, -0.5, 1.0, -1.0):
                spot = (a.x + d * reach * n[0], a.y + d * reach * n[1])
                cost, box_ = _label_cost(spot, half, line, others, blocked, placed, inside)
                cost += 1.5 * abs(d) + 0.5 * abs(f - 0.5)
                if best is None or cost < best[0]:
                    best = (cost, (a.x, a.y), spot, box_)
        assert best is not None
        placed.append(best[3])
        out.append((best[1], best[2]))
    return out


def plot_environment_graph(env, E, ax=None, weights=True, paper: bool | None = None):
    """Fig. 2: the environment graph.

    With no ``ax`` the figure has two panels: the configuration-space map (the
    margins grown by ``h``) with the path of every edge, and ``E`` itself, each
    edge drawn along the same path and labelled with its weight ``w_E``; a key
    below names each edge's style.  Given an ``ax`` (or a pair of axes) it draws
    into it (and puts the key in the last axes).
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from quadlab.viz.plotting import plot_environment

    if ax is None:
        fig, (ax_paths, ax_graph) = plt.subplots(1, 2, figsize=(14, 6.4))
    elif isinstance(ax, (list, tuple, np.ndarray)):
        ax_paths, ax_graph = ax
        fig = ax_graph.figure
    else:
        ax_paths, ax_graph = None, ax
        fig = ax.figure
    edges = sorted(E.edges(data=True), key=lambda e: (str(e[0]), str(e[1])))
    x0, y0, x1, y1 = env.boundary.bounds
    size = max(x1 - x0, y1 - y0)
    paths = edge_lanes([np.asarray(d["path"], dtype=float) for _, _, d in edges], lane=0.016 * size)
    styles = [EDGE_STYLES[k % len(EDGE_STYLES)] for k in range(len(edges))]
    if ax_paths is not None:
        plot_environment(env, ax=ax_paths, title=False, legend=False, inflation=True, labels=False)
        for p, (c, ls) in zip(paths, styles):
            ax_paths.plot(p[:, 0], p[:, 1], ls, color=c, linewidth=1.7, zorder=5)
        ax_paths.legend(handles=[Patch(facecolor="0.78", label=f"margin h = {env.robot.inflation:.2f} m")],
                        loc="upper right", fontsize=8, framealpha=0.95)
        ax_paths.set_title("shortest paths in the configuration spaces C_ij", fontsize=10)
        region_labels(ax_paths, env)
    plot_environment(env, ax=ax_graph, title=False, legend=False, labels=False)
    for p, (c, ls) in zip(paths, styles):
        ax_graph.plot(p[:, 0], p[:, 1], ls, color=c, linewidth=1.8, zorder=5)
    if weights and edges:
        from shapely.geometry import box

        half = (0.055 * size, 0.022 * size)
        blocked = [r.polygon for r in env.regions] + [o.polygon for o in env.obstacles]
        spots = label_spots(paths, half, blocked, box(x0, y0, x1, y1), reach=0.07 * size)
        for (_u, _v, d), (c, _ls), (anchor, spot) in zip(edges, styles, spots):
            if math.dist(anchor, spot) > 1e-9:
                ax_graph.plot(*zip(anchor, spot), "-", color=c, linewidth=0.7, zorder=20)
            ax_graph.annotate(f"{d['weight']:.3f}", spot, fontsize=8, color=c, ha="center", va="center",
                              weight="bold", zorder=25,
                              bbox=dict(boxstyle="round,pad=0.15", fc="white", ec=c, lw=0.6, alpha=0.95))
    region_labels(ax_graph, env)
    ax_graph.set_title(f"E: {E.number_of_edges()} edges weighted by w_E (m)", fontsize=10)
    key = [Line2D([], [], color=c, linestyle=ls, linewidth=1.8,
                  label=f"{literal(u)}–{literal(v)}: {d['weight']:.3f} m") for (u, v, d), (c, ls) in zip(edges, styles)]
    if key:
        rows = math.ceil(len(key) / 5)
        fig.legend(handles=key, loc="lower center", ncol=min(5, len(key)), fontsize=8.5, frameon=False,
                   title="edges of E (the same style in both panels)", title_fontsize=9)
        fig.set_layout_engine("tight", rect=(0, 0.04 * (rows + 2), 1, 0.96))
    fig.suptitle(f"{literal(env.name)}: environment graph{fig_suffix(env, 2, paper)}")
    return ax_graph
