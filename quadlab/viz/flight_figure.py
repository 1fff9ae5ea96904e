"""Fig. 4, the flown trajectories over the map, and the convergence of value
iteration.

A flown path is drawn a few centimetres to the right of its direction of
travel (:data:`KEEP_RIGHT` of the map's size), so that a leg flown back along
the leg flown out is seen beside it, with arrows for the direction of flight,
a marker at the start and at the end, and the visited regions numbered in the
order of the visits."""

from __future__ import annotations

import math

import numpy as np

from quadlab.viz.drawing import axes, fig_suffix, halo, literal, region_labels

__all__ = ["KEEP_RIGHT", "keep_right", "plot_runs", "plot_value_iteration"]

#: How far (a fraction of the map's size) a flown path is drawn to the right of its direction of travel.
KEEP_RIGHT = 0.008
#: The colours of the flown paths, in turn (none a property colour of the paper's map).
RUN_COLORS = ("#7b2d8e", "#e07b00", "#222222", "#d6278d", "#8c510a", "#6b8e23")


def keep_right(xy, offset: float, window: int = 15):
    """``xy`` moved ``offset`` to the right of its direction of travel (the
    direction smoothed over ``window`` samples; held where the vehicle hovers)."""
    xy = np.asarray(xy, dtype=float)
    if len(xy) < 3 or offset == 0:
        return xy.copy()
    d = np.gradient(xy, axis=0)
    window = max(1, min(window, len(xy)))
    kernel = np.ones(window) / window
    d = np.c_[np.convolve(d[:, 0], kernel, "same"), np.convolve(d[:, 1], kernel, "same")]
    speed = np.linalg.norm(d, axis=1)
    moving = speed > 1e-3 * max(float(speed.max()), 1e-12)
    if not moving.any():
        return xy.copy()
    # where it hovers, keep the direction of the last (or first) motion
    idx = np.where(moving, np.arange(len(xy)), 0)
    np.maximum.accumulate(idx, out=idx)
    idx[: int(np.argmax(moving))] = int(np.argmax(moving))
    t = d[idx] / speed[idx, None]
    return xy + offset * np.c_[t[:, 1], -t[:, 0]]


def _arrows(ax, xy, color, every: float, zorder: int):
    """Arrowheads along ``xy`` every ``every`` metres of path."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    for at in np.arange(every / 2, s[-1], every):
        i = int(np.searchsorted(s, at))
        i = min(max(i, 1), len(xy) - 1)
        a, b = xy[i - 1], xy[min(i + 2, len(xy) - 1)]
        if np.linalg.norm(b - a) < 1e-9:
            continue
        ax.annotate("", xy=b, xytext=a, zorder=zorder,
                    arrowprops=dict(arrowstyle="-|>", color=color, lw=0, mutation_scale=13))


def _dense(xy, step: float):
    """``xy`` with points at most ``step`` apart (a planned path has only its corners)."""
    xy = np.asarray(xy, dtype=float)
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)


def _draw_run(ax, env, xy, color, visits=None):
    x0, y0, x1, y1 = env.boundary.bounds
    size = max(x1 - x0, y1 - y0)
    moved = keep_right(_dense(xy, 0.004 * size), KEEP_RIGHT * size)
    ax.plot(moved[:, 0], moved[:, 1], color=color, linewidth=1.6, zorder=8)
    _arrows(ax, moved, color, every=0.12 * size, zorder=9)
    # above the region labels: a run often starts and ends in the same region, at its label
    ax.plot(*moved[0], "o", markersize=11, markerfacecolor="white", markeredgecolor="black", mew=1.5, zorder=32)
    ax.plot(*moved[-1], "s", markersize=5.5, markerfacecolor="black", markeredgecolor="black", zorder=33)
    if visits:
        where = {r.id: r for r in env.regions}
        seen: dict[str, list[str]] = {}
        for k, rid in enumerate(visits):
            if rid in where:
                seen.setdefault(rid, []).append(str(k + 1))
        for rid, ks in seen.items():
            bx0, by0, bx1, by1 = where[rid].polygon.bounds
            ax.annotate(",".join(ks), (bx0, by0), xytext=(-2, -2), textcoords="offset points", ha="right", va="top",
                        fontsize=7.5, color=color, weight="bold", zorder=31, path_effects=halo(2.5))


def _ends(env, runs) -> set[str]:
    """The regions a run starts or ends in (their labels move beside them, off the markers)."""
    from shapely.geometry import Point

    ends = [Point(xy[i]) for xy in runs if len(xy) for i in (0, -1)]
    return {r.id for r in env.regions if any(r.polygon.buffer(0.05).contains(p) for p in ends)}


def _run_key(colors, labels, visits):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Line2D([], [], color=c, linewidth=1.6, marker=">", markersize=6, label=lab)
               for c, lab in zip(colors, labels)]
    handles += [Line2D([], [], linestyle="none", marker="o", markerfacecolor="white", markeredgecolor="black",
                       markersize=11, mew=1.5, label="start"),
                Line2D([], [], linestyle="none", marker="s", markerfacecolor="black", markersize=5.5, label="end"),
                Patch(facecolor="0.78", label="margin h")]
    if visits:
        handles.append(Line2D([], [], linestyle="none", marker="$1,3$", markersize=14, color="0.2",
                              label="visit numbers"))
    return handles


def plot_runs(env, runs, ax=None, labels=None, paper: bool | None = None, visits=None):
    """Fig. 4: flown horizontal trajectories (arrays of x, y) over the map, one
    panel per run (or all on ``ax`` when given), each with arrows for the
    direction of flight, a start and an end marker, and a key below.  ``labels``
    name the runs (say which controller flew them); ``visits`` (one list of
    region ids per run) numbers the regions in the order they were visited."""
    import matplotlib.pyplot as plt

    runs = [np.asarray(xy) for xy in runs]
    labels = [literal(s) for s in (labels or [f"run {k + 1}" for k in range(len(runs))])]
    visits = list(visits) if visits is not None else [None] * len(runs)
    x0, y0, x1, y1 = env.boundary.bounds
    note = (f"paths drawn {KEEP_RIGHT * max(x1 - x0, y1 - y0):.2g} m to the right of the direction of flight, "
            "so that a leg flown back is seen beside the leg flown out")
    if ax is None:
        n = max(1, len(runs))
        cols = min(n, 3)
        rows = math.ceil(n / cols)
        fig, grid = plt.subplots(rows, cols, figsize=(5.4 * cols, 4.9 * rows + 0.9), squeeze=False)
        panels = grid.ravel()
        for extra in panels[n:]:
            extra.axis("off")
        colors = [RUN_COLORS[0]] * len(runs)
        for k, xy in enumerate(runs):
            plot_environment_for_runs(env, panels[k])
            _draw_run(panels[k], env, xy, colors[k], visits[k])
            panels[k].set_title(labels[k], fontsize=9)
            region_labels(panels[k], env, beside=_ends(env, [xy]))
        handles = _run_key(colors[:1], ["flown path (arrows: direction of flight)"], any(visits))
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=9, frameon=False,
                   bbox_to_anchor=(0.5, 0.0))
        fig.text(0.5, -0.02, note, ha="center", va="top", fontsize=8, color="0.3")
        fig.suptitle(f"{literal(env.name)}: flown trajectories of the centre of mass{fig_suffix(env, 4, paper)}")
        fig.set_layout_engine("tight", rect=(0, 0.07, 1, 0.95))
        return panels[0]
    plot_environment_for_runs(env, ax)
    colors = [RUN_COLORS[k % len(RUN_COLORS)] for k in range(len(runs))]
    for k, xy in enumerate(runs):
        _draw_run(ax, env, xy, colors[k], visits[k])
    region_labels(ax, env, beside=_ends(env, runs))
    handles = _run_key(colors, labels, any(visits))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=9, frameon=False,
              ncol=min(3, len(handles)))
    ax.set_title(f"{literal(env.name)}: flown trajectories{fig_suffix(env, 4, paper)}")
    return ax


def plot_environment_for_runs(env, ax):
    """The map under flown paths: margins shaded, no legend or labels yet."""
    from quadlab.viz.plotting import plot_environment

    plot_environment(env, ax=ax, title=False, legend=False, inflation=True, labels=False)


def _axis_break(ax, y):
    """A white gap with two slanted ticks on each side spine at ``y`` (data units)."""
    lo, hi = ax.get_ylim()
    gap = 0.025 * (hi - lo)
    ax.axhspan(y - gap, y + gap, color="white", zorder=20, clip_on=False, xmin=-0.02, xmax=1.02)
    trans = ax.get_yaxis_transform()
    for x in (0.0, 1.0):
        for dy in (-gap, gap):
            ax.plot([x - 0.012, x + 0.012], [y + dy - gap * 0.6, y + dy + gap * 0.6], color="black", lw=0.9,
                    transform=trans, clip_on=False, zorder=21)


def plot_value_iteration(policy, exact=None, ax=None):
    """Worst cost over the initial states per value-iteration sweep, against the
    exact value.  Sweeps where it is still infinite are drawn as markers on a
    row "∞" above an axis break; the y range fits the finite values; the
    legend sits below the axes, covering nothing."""
    from matplotlib.ticker import MaxNLocator

    ax = axes(ax, figsize=(6.4, 4.2))
    hist = np.array([h[1] for h in policy.history], dtype=float)
    k = np.arange(1, len(hist) + 1)
    finite = np.isfinite(hist)
    values = list(hist[finite]) + ([exact] if exact is not None and math.isfinite(exact) else [])
    lo, hi = (min(values), max(values)) if values else (0.0, 1.0)
    span = max(hi - lo, 0.05 * max(abs(hi), 1.0))
    bottom, top = lo - 0.15 * span, hi + 0.15 * span
    y_inf = top + 0.3 * span                     # the row of "infinite" sweeps, above the break
    if finite.any():
        ax.step(k[finite], hist[finite], where="post", marker="o", color="#7b2d8e",
                label="value iteration: worst $J^k$ over the initial states")
    if (~finite).any():
        ax.plot(k[~finite], np.full((~finite).sum(), y_inf), "^", color="0.35", markersize=9,
                label="$J^k = \\infty$ (no guarantee yet)")
        ax.axhline(y_inf, color="0.35", linewidth=0.5, linestyle=":")
    if exact is not None and math.isfinite(exact):
        ax.axhline(exact, color="#e07b00", linestyle="--", label=f"exact solver: {exact:.3f} m")
    ax.set_ylim(bottom, y_inf + 0.12 * span if (~finite).any() else top)
    if (~finite).any():
        ticks = [t for t in ax.get_yticks() if bottom <= t <= top]
        ax.set_yticks(ticks + [y_inf], [f"{t:g}" for t in ticks] + ["∞"])
        _axis_break(ax, (top + y_inf) / 2)
    ax.set_xlim(0.5, len(hist) + 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("sweep k")
    ax.set_ylabel("worst-case distance (m)")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.17), ncol=1, frameon=False)
    ax.set_title("value iteration")
    return ax
