"""Automata drawn for people: laid out by Graphviz's ``dot`` (one edge per pair
of states with its merged letters, self-loops above their state with the label
over the loop), or by matplotlib with a note saying so when Graphviz is missing."""

from __future__ import annotations

import html
import shutil

from quadlab.spec.automaton.formats import dot_elements
from quadlab.viz.drawing import axes as _axes
from quadlab.viz.drawing import literal

__all__ = ["automaton_dot", "automaton_engine", "loop_guards", "plot_automaton"]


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


def _top_level_terms(guard: str) -> list[str]:
    """The disjuncts of ``guard`` split at its top-level ``" | "`` (not inside parentheses).

    >>> _top_level_terms("rwd1 | !(dmg1 | base)")
    ['rwd1', '!(dmg1 | base)']
    """
    terms, depth, start = [], 0, 0
    for i, ch in enumerate(guard):
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if depth == 0 and guard.startswith(" | ", i):
            terms.append(guard[start:i])
            start = i + 3
    return [*terms, guard[start:]]


def loop_guards(dot_source: str) -> dict[int, str]:
    """``{state: guard}`` of the self-loops drawn inside their states by :func:`automaton_dot`."""
    import re

    out = {}
    for q, text in re.findall(r'q(\d+) \[label=<\d+<BR/><FONT POINT-SIZE="9">&#8635; (.*?)</FONT>>', dot_source):
        out[int(q)] = html.unescape(text.replace(" |<BR/>", " | "))
    return out


def automaton_dot(fsa, sink_edges: bool = True, width: float = 10.0):
    """The automaton as a ``graphviz.Digraph``, left to right, one edge per pair of
    states labelled with its merged letters, except that a state's self-loop is
    written inside the state (``↻`` and its letters, read by :func:`loop_guards`)
    instead of on a loop whose label would cross the edges coming in; accepting states doubled and green,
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
    states, edges = dot_elements(fsa)  # the one builder; this is its figure styling
    for st in states:
        if st.accepting:
            g.node(f"q{st.q}", str(st.q), shape="doublecircle", fillcolor="#b8e3b0", color="#2a7a2a")
        elif st.sink:
            g.node(f"q{st.q}", f"{st.q}\\nsink", style="filled,dashed", fillcolor="#e6e6e6", color="#777777",
                   fontsize="10", width="0.55")
        else:
            g.node(f"q{st.q}", str(st.q))
    for q, t, guard in edges:
        if t == sink and not sink_edges and q != sink:
            continue
        kw = dict(label=" " + guard.replace(" | ", " |\\n") + " ")
        if t == sink:
            kw.update(color="#aaaaaa", fontcolor="#888888", style="dashed")
        if q == t and q != sink:
            # the loop's guard inside its state, under the number, in a rounded box: a label on the loop
            # itself sits across the edges coming in from above
            lines = " |<BR/>".join(html.escape(part) for part in _top_level_terms(guard))
            g.node(f"q{q}", label=f'<{q}<BR/><FONT POINT-SIZE="9">&#8635; {lines}</FONT>>', shape="box",
                   style="rounded,filled", fixedsize="false", margin="0.06,0.03", width="0.42", height="0.42",
                   **({"peripheries": "2"} if states[q].accepting else {}))
            continue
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
    ax.set_title(f"automaton of {literal(fsa.formula)}: {fsa.number_of_states} states "
                 "(green: accepting, grey: rejecting sink, ↻: the letters that stay in a state)", fontsize=9)
    return ax


def _plot_automaton_matplotlib(fsa, ax, sink_edges):
    import networkx as nx

    ax = _axes(ax, figsize=(11, 6))
    G = nx.DiGraph()
    G.add_nodes_from(range(fsa.number_of_states))
    text = {(q, t): guard for q, t, guard in dot_elements(fsa)[1]}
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
