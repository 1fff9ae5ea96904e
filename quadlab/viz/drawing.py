"""The drawing helpers every figure of :mod:`quadlab.viz` shares: literal text,
axes, shapely polygons as patches, halos, region labels that never collide,
"Fig. n" suffixes, and atomic saving."""

from __future__ import annotations

import os

import numpy as np

__all__ = ["PAPER_ENVIRONMENT", "axes", "fig_suffix", "halo", "literal", "patch", "region_labels", "save_figure"]

#: The name of the paper's map (``data/surveillance.yaml``): its figures are the paper's.
PAPER_ENVIRONMENT = "surveillance"


def literal(text) -> str:
    """``text`` escaped so that matplotlib draws it as typed (no mathtext)."""
    return str(text).replace("\\", "\\\\").replace("$", r"\$")


def fig_suffix(env, n: int, paper: bool | None) -> str:
    """`` (Fig. n)`` for the paper's own map (``paper=None`` decides by its name), else ``""``."""
    if paper is None:
        paper = env.name == PAPER_ENVIRONMENT
    return f" (Fig. {n})" if paper else ""


def axes(ax, figsize=(7.5, 6)):
    """``ax``, or the axes of a new figure of ``figsize``."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=figsize)
    return ax


def patch(ax, geom, **kw):
    """Draw a shapely (multi)polygon, holes included, as patches of ``ax``."""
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


def halo(width: float = 3.0):
    """A white outline that keeps text readable over lines and colours."""
    import matplotlib.patheffects as pe

    return [pe.withStroke(linewidth=width, foreground="white")]


def region_labels(ax, env, fontsize=10, beside=()):
    """Region ids on top of everything: inside the region when the text fits
    (and the region is not in ``beside``, whose centre holds a marker),
    beside it when that spot is free, else not at all."""
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    to_px = ax.transData.transform
    placed = []
    for r in env.regions:
        x0, y0, x1, y1 = r.polygon.bounds
        (px0, py0), (px1, py1) = to_px((x0, y0)), to_px((x1, y1))
        t = ax.text(*r.center, literal(r.id), ha="center", va="center", fontsize=fontsize, weight="bold",
                    zorder=30, path_effects=halo())
        bb = t.get_window_extent(renderer)
        if r.id not in beside and bb.width <= (px1 - px0) * 0.85 and bb.height <= (py1 - py0) * 0.6:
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


def save_figure(ax, path) -> None:
    """Save the figure of ``ax`` to ``path`` (PNG, PDF, SVG by suffix), atomically, and close it."""
    import matplotlib.pyplot as plt

    from quadlab.io.writing import atomic_path, check_figure_path

    check_figure_path(path)
    fig = ax.figure
    if fig.get_layout_engine() is None:             # a figure with its own layout (a key below) keeps it
        fig.tight_layout()
    fmt = os.path.splitext(str(path))[1].lstrip(".").lower() or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format=fmt)
    plt.close(fig)
