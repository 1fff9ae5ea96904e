"""A self-contained meshcat page (``Meshcat.StaticHtml()``) with its colour
legend and a caption: which run, which controller, what was observed.

The legend lists what the scene draws, in the colours it draws them with
(:mod:`quadlab.viz.palette`): each property, the "not yet sensed" grey, the
planned paths, the flown trail and its ground track.  Every text is
HTML-escaped.

>>> from quadlab import load_environment
>>> page = annotated_page("<html><body></body></html>", load_environment("data/surveillance.yaml"),
...                       "Run 1 <pid>")
>>> "quadlab-legend" in page and "Run 1 &lt;pid&gt;" in page and "not yet sensed" in page
True
"""

from __future__ import annotations

import html

from quadlab.viz.palette import NOT_SENSED, PLAN_COLOR, TRACK_COLOR, TRAIL_COLOR, property_colors, vehicle_colors

__all__ = ["annotated_page", "flight_caption", "meshcat_legend", "team_caption", "vehicle_legend"]


def meshcat_legend(env, vehicles=None) -> dict[str, str]:
    """What a region may look like in meshcat: every property's colour, then "not yet sensed";
    with a team's ``vehicles`` (names in team order), each vehicle's colour too (:func:`vehicle_legend`)."""
    out = {**property_colors(env), "not yet sensed": NOT_SENSED}
    return out if vehicles is None else {**out, **vehicle_legend(vehicles)}


def vehicle_legend(vehicles) -> dict[str, str]:
    """``{"vehicle q1": colour, ...}``: the colour of each vehicle's body, plans and flown path."""
    return {f"vehicle {v}": c for v, c in vehicle_colors(vehicles).items()}


def team_caption(title: str, controller: str, result) -> str:
    """``Team flight, flown by pid: q1 r5 → r1 → r5; q2 r3 → r4 → r3`` (a :class:`TeamSimulationResult`)."""
    routes = "; ".join(f"{v} {' → '.join(r.regions)}" for v, r in result.vehicles.items())
    return f"{title}, flown by {controller}: {routes}"


def flight_caption(title: str, controller: str, result) -> str:
    """``Run 1, flown by pid: observed base rwd1 base; route r5 → r1 → r5``."""
    return (f"{title}, flown by {controller}: observed {' '.join(result.observations)}; "
            f"route {' → '.join(result.regions)}")


def _swatch(color: str, line: bool = False) -> str:
    shape = "height:4px;margin:5px 0" if line else "height:14px;border:1px solid #333"
    return f'<span style="display:inline-block;width:14px;{shape};background:{html.escape(color)}"></span>'


def annotated_page(page: str, env, caption: str, vehicles=None) -> str:
    """``page`` with a caption and a colour legend over its top left corner
    (after ``<body>``, or at the start of a page without one).  With a team's
    ``vehicles`` (names in team order) the legend names each vehicle in its colour
    (its body, its planned paths, lighter, and its flown path)."""
    rows = [(name, color, False) for name, color in meshcat_legend(env).items()]
    if vehicles is None:
        rows += [("planned path", PLAN_COLOR, True), ("flown path", TRAIL_COLOR, True)]
    else:
        rows += [(f"{name}: body, planned (light) and flown path", c, True) for name, c in vehicle_legend(vehicles).items()]
    rows += [("ground track (and shadow) on the floor", TRACK_COLOR, True)]
    items = "".join(f'<div style="display:flex;align-items:center;gap:6px">{_swatch(c, line)}'
                    f"<span>{html.escape(str(name))}</span></div>" for name, c, line in rows)
    box = ('<div class="quadlab-legend" style="position:fixed;top:8px;left:8px;z-index:10;max-width:340px;'
           'background:rgba(255,255,255,0.88);border:1px solid #bbb;border-radius:4px;padding:6px 8px;'
           'font:12px sans-serif;color:#222">'
           f'<div class="quadlab-caption" style="font-weight:bold;margin-bottom:4px">{html.escape(caption)}</div>'
           f'<div style="margin-bottom:2px">region shows:</div>{items}</div>')
    at = page.find("<body")
    if at < 0:
        return box + page
    end = page.index(">", at) + 1
    return page[:end] + box + page[end:]
