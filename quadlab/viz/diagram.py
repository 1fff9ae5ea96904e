"""A Drake diagram's Graphviz drawing made readable at its natural size.

``Diagram.GetGraphvizString()`` lays the closed loop out left to right, about
2,800 pt wide, with each block named by its full Python path: scaled to a
notebook's width its text is about 4 px high.  :func:`readable_diagram` keeps
the blocks and their ports, drops the module path from the class names and lays
the graph out top to bottom, so that it is about 700 pt wide and is shown
unscaled (in :func:`quadlab.viz.notebook.graphviz_view`'s scrolling box).

>>> dot = 'digraph d {\\nrankdir=LR\\n<B>quadlab.simulation.sensing.MotionCapture</B>\\n}'
>>> print(readable_diagram(dot))
digraph d {
rankdir=TB
<B>MotionCapture</B>
}
"""

from __future__ import annotations

import re

__all__ = ["readable_diagram"]

_QUALIFIED = re.compile(r"<B>(?:[A-Za-z_][A-Za-z0-9_]*\.)+([A-Za-z_][A-Za-z0-9_]*)</B>")


def readable_diagram(dot: str) -> str:
    """The DOT text of a Drake diagram with short class names, laid out top to bottom."""
    dot = _QUALIFIED.sub(r"<B>\1</B>", dot)
    return re.sub(r"^rankdir=LR$", "rankdir=TB", dot, count=1, flags=re.M)
