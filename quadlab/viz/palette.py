"""One colour per property, for every picture: matplotlib figures, meshcat
scenes and the legends beside them all read :func:`property_colors`.

* a property keeps the colour its environment file gives it, else the paper's
  default (:data:`quadlab.environment.definition.DEFAULT_COLORS`), else the
  next colour of :data:`SPARE` not yet taken (never the same grey for all);
* every colour is returned as one ``#rrggbb`` string, so a named colour
  ("cyan") is the same shade wherever it is drawn;
* :data:`NOT_SENSED` is the neutral colour of a region whose property is not
  sensed yet (meshcat, before the vehicle gets there);
* :data:`PLAN_COLOR`, :data:`TRAIL_COLOR` and :data:`TRACK_COLOR` are the
  lines of a meshcat scene (planned paths, flown trail, ground track);
* :data:`VEHICLE_COLORS` are a team's vehicles, in team order
  (:func:`vehicle_colors`): the body, plans and trail of each in meshcat;
* :data:`EDGE_STYLES` are the colours and dashes of the paths of the
  environment graph: none of them is a property colour of the paper's map;
* :func:`legend_order` is the order legends list properties in: ``p2``
  before ``p10``, whatever order the file declares them in.

>>> from quadlab.environment.generate import city
>>> c = property_colors(city(6, n_blocks=(1, 2), seed=0))
>>> len(set(c.values())) == len(c) and all(v.startswith("#") for v in c.values())
True
>>> legend_order(["p10", "base", "p2"])
['base', 'p2', 'p10']
"""

from __future__ import annotations

import re
from typing import Literal

__all__ = ["EDGE_STYLES", "NOT_SENSED", "PLAN_COLOR", "SPARE", "TRACK_COLOR", "TRAIL_COLOR", "VEHICLE_COLORS", "legend_order",
           "property_colors", "to_hex", "vehicle_colors"]

#: The colour of a region whose property has not been sensed yet: a light
#: neutral grey, lighter than the paper's "base" grey and darker than the floor.
NOT_SENSED = "#bdbdbd"

#: Colours for properties that neither the file nor the defaults colour
#: (Okabe and Ito's colour-blind safe set, then Tol's muted set): distinct, none grey.
SPARE = ("#e69f00", "#56b4e9", "#009e73", "#f0e442", "#0072b2", "#d55e00", "#cc79a7",
         "#882255", "#44aa99", "#999933", "#332288", "#aa4499", "#117733", "#ddcc77", "#661100", "#6699cc")

#: The lines of a meshcat scene: the planned paths, the flown trail and its
#: ground track on the floor (none a property colour of the paper's map).
PLAN_COLOR, TRAIL_COLOR, TRACK_COLOR = "#e07b00", "#7b2d8e", "#555555"

#: A team's vehicles in turn (the body, planned paths and flown trail of each in a
#: meshcat scene): dark and saturated, none a property colour of the paper's map.
VEHICLE_COLORS = ("#7b2d8e", "#e07b00", "#8c510a", "#d6278d", "#6b8e23", "#222222")

#: (colour, dash) of the paths of the environment graph, in turn: dark colours
#: that are none of the paper's property colours (green, cyan, blue, red,
#: yellow, grey), solid and then dashed.
EDGE_STYLES: tuple[tuple[str, Literal["-", "--"]], ...] = tuple((c, ls) for ls in ("-", "--") for c in
                    ("#222222", "#7b2d8e", "#e07b00", "#8c510a", "#d6278d", "#6b8e23"))


def to_hex(color) -> str:
    """Any matplotlib colour ("cyan", "tab:blue", (r, g, b)) as ``#rrggbb``."""
    from matplotlib.colors import to_hex as _hex

    return str(_hex(color, keep_alpha=False))


def _natural(name: str):
    return [(0, int(t), "") if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", str(name)) if t]


def legend_order(props) -> list[str]:
    """``props`` in the order a legend lists them: natural order (``p2`` before ``p10``)."""
    return sorted(props, key=_natural)


def property_colors(env) -> dict[str, str]:
    """The colour of every property of ``env`` as ``#rrggbb``, keyed in
    :func:`legend_order`: the file's, then the paper's defaults, then the
    spare colours in turn (skipping those already taken)."""
    from quadlab.environment.definition import DEFAULT_COLORS

    order = legend_order(env.properties)
    fixed = {p: env.colors.get(p) or DEFAULT_COLORS.get(p) for p in order}
    taken = {to_hex(c) for c in fixed.values() if c}
    spare = iter(c for c in SPARE if c not in taken)
    return {p: to_hex(fixed[p]) if fixed[p] else next(spare, "#bbbbbb") for p in order}


def vehicle_colors(names) -> dict[str, str]:
    """Each vehicle's colour, in team order (:data:`VEHICLE_COLORS` in turn, repeated past six)."""
    return {str(v): VEHICLE_COLORS[i % len(VEHICLE_COLORS)] for i, v in enumerate(names)}
