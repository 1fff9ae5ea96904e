"""Small display helpers for the notebooks in ``notebooks/``.

Nothing here computes anything about the paper; it only shows results:

* :class:`Table`: rows as an HTML table in Jupyter and as aligned text elsewhere
  (no pandas needed);
* :func:`meshcat_iframe`: a self-contained meshcat page (``Meshcat.StaticHtml()``)
  embedded inline as an ``<iframe srcdoc=...>`` inside a ``<div>``, with a
  colour legend beside it; :func:`playable_page` makes it wait until it is in
  view and gives it a visible play/replay button;
* :func:`show_in`: replace what an ``ipywidgets.Output`` shows (text, figures,
  tables) by setting its ``outputs`` from the kernel;
* :func:`shows_errors`: wrap a widget callback so that whatever it raises is
  shown inside the widget's ``Output`` (not only in JupyterLab's log console);
* :func:`debounced`: a widget callback that runs once a burst of changes has
  stopped (ten quick presses on a slider recompute once, not ten times);
* :func:`export_html`: execute a notebook and export it as a page whose widgets
  render offline in their saved state (``make html``), with the widget manager
  fetched once from the npm registry by :func:`fetch_widget_manager`;
* :func:`graphviz_view`: a DOT graph (a Drake diagram) drawn by Graphviz, or
  its source with a note when ``dot`` is missing;
* :func:`data_file`: the path of a file in the repository's ``data/`` folder,
  found from the working directory (a notebook runs in ``notebooks/``).

Why :func:`show_in` and not ``with out: ...``: capturing output into an Output
widget while a cell runs makes nbclient (``jupyter nbconvert --execute``)
answer the kernel on the shell channel from its IOPub task, which races with its
own wait for the cell's reply and can stall the run until the cell timeout
(jupyter/nbclient#312). Setting the widget's outputs from the kernel side shows
the same thing in Jupyter and never touches that path.

Examples
--------
>>> t = Table([{"region": "r1", "distance": 1.5}], caption="one row")
>>> print(t)
one row
region  distance
r1         1.500
>>> "<iframe srcdoc=" in meshcat_iframe("<html>&</html>").data
True
"""

from __future__ import annotations

import asyncio
import functools
import html as _html
import math
import shutil
import subprocess
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Any
from collections.abc import Iterable, Sequence

__all__ = ["Table", "data_file", "debounced", "export_html", "fetch_widget_manager", "graphviz_view", "meshcat_iframe",
           "playable_page", "show_in", "shows_errors"]


def _cell(value: Any, floatfmt: str, nested: bool = False) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else floatfmt.format(value)
    if isinstance(value, (tuple, list)):
        text = ", ".join(_cell(v, floatfmt, nested=True) for v in value)
        return f"({text})" if nested else text
    if isinstance(value, (set, frozenset)):
        return "{" + ", ".join(sorted(_cell(v, floatfmt) for v in value)) + "}"
    return str(value)


class Table:
    """Rows shown as a table: HTML in a notebook, aligned text in ``print``.

    Parameters
    ----------
    rows : iterable of mappings or of sequences
    columns : column names; default: the keys of the first mapping row.
    caption : optional title.
    floatfmt : format of float cells (default 3 decimals).
    """

    def __init__(self, rows: Iterable, columns: Sequence[str] | None = None, caption: str | None = None,
                 floatfmt: str = "{:.3f}"):
        rows = list(rows)
        if columns is None:
            columns = list(rows[0].keys()) if rows and isinstance(rows[0], dict) else []
        self.columns = list(columns)
        self.rows = [[r.get(c) for c in self.columns] if isinstance(r, dict) else list(r) for r in rows]
        self.caption = caption
        self.floatfmt = floatfmt

    def __len__(self) -> int:
        return len(self.rows)

    def _text_cells(self):
        return [[_cell(v, self.floatfmt) for v in row] for row in self.rows]

    def __str__(self) -> str:
        cells = self._text_cells()
        widths = [max([len(str(c))] + [len(row[k]) for row in cells if k < len(row)]) for k, c in enumerate(self.columns)]
        numeric = [all(isinstance(r[k], (int, float)) and not isinstance(r[k], bool) for r in self.rows if k < len(r) and r[k] is not None)
                   for k in range(len(self.columns))]

        def line(values):
            return "  ".join(v.rjust(w) if numeric[k] else v.ljust(w) for k, (v, w) in enumerate(zip(values, widths))).rstrip()

        out = [self.caption] if self.caption else []
        out.append(line([str(c) for c in self.columns]))
        out.extend(line(row) for row in cells)
        return "\n".join(out)

    __repr__ = __str__

    def _repr_html_(self) -> str:
        esc = _html.escape
        parts = ['<table style="border-collapse:collapse">']
        if self.caption:
            parts.append(f'<caption style="text-align:left;font-weight:bold">{esc(self.caption)}</caption>')
        parts.append("<thead><tr>" + "".join(f'<th style="padding:2px 8px">{esc(str(c))}</th>' for c in self.columns) + "</tr></thead><tbody>")
        for raw, row in zip(self.rows, self._text_cells()):
            tds = []
            for v, text in zip(raw, row):
                align = "right" if isinstance(v, (int, float)) and not isinstance(v, bool) else "left"
                tds.append(f'<td style="padding:2px 8px;text-align:{align}">{esc(text)}</td>')
            parts.append("<tr>" + "".join(tds) + "</tr>")
        parts.append("</tbody></table>")
        return "".join(parts)


_PLAYER = """
<style>
  #quadlab-play { position: fixed; left: 10px; bottom: 10px; z-index: 1000; font: 14px sans-serif;
                  padding: 5px 12px; border: 1px solid #555; border-radius: 4px; background: #fff; cursor: pointer; }
</style>
<button id="quadlab-play" type="button" title="play the recorded flight">&#9654; play</button>
<script>
/* quadlab: the recording waits at its start until the page is scrolled into
   view, then plays once; the button pauses, resumes and replays it. The
   controls start collapsed. */
(function () {
  var button = document.getElementById("quadlab-play"), ready = false, seen = false;
  function anim() { return window.viewer && window.viewer.animator; }
  function atEnd(a) { return a.duration > 0 && a.time >= a.duration - 1e-3; }
  function label() {
    var a = anim();
    button.innerHTML = !ready ? "&#9654; play" : a.playing ? "&#10074;&#10074; pause"
                     : atEnd(a) ? "&#8635; replay" : "&#9654; play";
  }
  function start() { var a = anim(); a.reset(); a.play(); label(); }
  button.onclick = function () {
    var a = anim();
    if (!ready) { seen = true; return; }
    if (a.playing) { a.pause(); } else if (atEnd(a)) { start(); } else { a.play(); }
    label();
  };
  var poll = setInterval(function () {
    var a = anim();
    if (!a || !(a.duration > 0)) { return; }
    clearInterval(poll);
    ready = true;
    a.pause(); a.reset();
    if (window.viewer.gui) { window.viewer.gui.close(); }
    if (seen) { start(); } else { label(); }
  }, 50);
  if ("IntersectionObserver" in window) {
    new IntersectionObserver(function (entries) {
      if (!seen && entries.some(function (e) { return e.isIntersecting; })) {
        seen = true;
        if (ready) { start(); }
      }
    }, {threshold: 0.5}).observe(document.body);
  } else { seen = true; }
  setInterval(label, 200);
})();
</script>
"""


def playable_page(page: str) -> str:
    """A meshcat page (``Meshcat.StaticHtml()``) that does not play at once:
    its recording waits at the start until the page is in view, then plays
    once, and a visible button pauses, resumes and replays it; meshcat's
    controls start collapsed.  A page without ``</body>`` gets the player at
    its end.

    >>> "quadlab-play" in playable_page("<html><body></body></html>")
    True
    """
    at = page.rfind("</body>")
    return page + _PLAYER if at < 0 else page[:at] + _PLAYER + page[at:]


def meshcat_iframe(page: str, height: int = 480, legend=None, caption: str | None = None):
    """Embed a self-contained meshcat page (``meshcat.StaticHtml()``) inline.

    The page (made :func:`playable_page`) is HTML-escaped into the ``srcdoc``
    of an ``<iframe>`` inside a ``<div>``, so it plays without a running meshcat
    server (and without the warning a bare iframe gives).  ``legend`` maps
    property names to colours (e.g. :func:`quadlab.viz.plotting.property_colors`):
    the swatches are drawn beside the frame, with ``caption`` above them.
    """
    from IPython.display import HTML

    doc = _html.escape(playable_page(page), quote=True)
    frame = (f'<div style="flex:1 1 auto;min-width:0;height:{int(height)}px">'
             f'<iframe srcdoc="{doc}" style="width:100%;height:100%;border:1px solid #ccc"></iframe></div>')
    side = ""
    if legend:
        from matplotlib.colors import to_hex

        rows = "".join(
            f'<div style="display:flex;align-items:center;gap:6px;margin:2px 0">'
            f'<span style="display:inline-block;width:14px;height:14px;border:1px solid #333;'
            f'background:{to_hex(color)}"></span><span>{_html.escape(str(name))}</span></div>'
            for name, color in dict(legend).items())
        head = f'<div style="font-weight:bold;margin-bottom:4px">{_html.escape(caption or "region shows")}</div>'
        side = f'<div class="quadlab-legend" style="flex:0 0 auto;font:13px sans-serif">{head}{rows}</div>'
    return HTML(f'<div style="display:flex;gap:10px;align-items:flex-start;width:100%">{frame}{side}</div>')


def graphviz_view(source: str, engine: str = "dot"):
    """A Graphviz graph (DOT text, e.g. a Drake diagram's ``GetGraphvizString()``)
    to display: drawn as SVG when Debian's ``dot`` and the ``graphviz`` package
    are installed, else a note saying so followed by the DOT source.

    >>> view = graphviz_view("digraph { a -> b }")
    >>> "<svg" in view.data or "DOT source" in view.data
    True
    """
    from IPython.display import HTML

    from quadlab.viz.plotting import automaton_engine

    if automaton_engine() == "graphviz":
        import graphviz

        svg = graphviz.Source(source, engine=engine).pipe(format="svg", encoding="utf-8")
        svg = svg[svg.index("<svg"):]                   # without the XML prolog and DOCTYPE
        # at its own size, in a box that scrolls sideways when it is wider than the page
        return HTML(f'<div class="quadlab-graphviz" style="overflow-x:auto;max-width:100%">{svg}</div>')
    return HTML("<p><b>Graphviz's <code>dot</code> is not installed</b> (<code>apt-get install graphviz</code>), "
                "so here is the diagram's DOT source instead of the drawing:</p>"
                f"<pre style='max-height:20em;overflow:auto'>{_html.escape(source)}</pre>")


def show_in(out, *items, clear: bool = True) -> None:
    """Show ``items`` in the ``ipywidgets.Output`` ``out`` (replacing what it
    showed unless ``clear`` is false).

    Strings are shown as text; matplotlib figures as images (and closed, so the
    inline backend does not show them a second time); anything else through its
    rich display (e.g. a :class:`Table`).
    """
    if clear:
        out.outputs = ()
    for item in items:
        if isinstance(item, str):
            out.append_stdout(item if item.endswith("\n") else item + "\n")
            continue
        out.append_display_data(item)
        if type(item).__name__ == "Figure" and type(item).__module__.startswith("matplotlib"):
            import matplotlib.pyplot as plt

            plt.close(item)


def data_file(name: str) -> Path:
    """``data/<name>`` of the repository: looked up from the working directory
    upwards, then next to the installed package (the folder holding ``quadlab/``)."""
    import quadlab

    here = Path.cwd().resolve()
    for d in (here, *here.parents, Path(quadlab.__file__).resolve().parents[1]):
        p = d / "data" / name
        if p.exists():
            return p
    raise FileNotFoundError(f"data/{name} not found from {here} or next to the quadlab package")


def shows_errors(out):
    """Decorator for a widget callback: an exception it raises is shown in the
    ``Output`` ``out`` and kept as ``callback.last_error`` instead of going to
    JupyterLab's log console, where a reader never sees it.

    A user error (:class:`quadlab.errors.InputError`) is shown as its one
    line; anything else with its traceback.  The callback then returns None.

    >>> class Out:                      # stands in for ipywidgets.Output
    ...     outputs = ()
    ...     def append_stdout(self, text): self.outputs += ({"text": text},)
    >>> from quadlab.errors import InputError
    >>> out = Out()
    >>> @shows_errors(out)
    ... def sense(value):
    ...     raise InputError(f"region r5 cannot show {value}")
    >>> sense(None) is None, out.outputs[0]["text"]
    (True, 'InputError: region r5 cannot show None\\n')
    >>> type(sense.last_error).__name__
    'InputError'
    """
    from quadlab.errors import InputError

    def wrap(callback):
        @functools.wraps(callback)
        def run(*args, **kwargs):
            try:
                result = callback(*args, **kwargs)
            except Exception as err:  # noqa: BLE001  (shown to the reader, kept for the caller)
                run.last_error = err
                if isinstance(err, InputError) or type(err).__module__.startswith("quadlab"):
                    text = f"{type(err).__name__}: {err}"
                else:
                    text = "".join(traceback.format_exception(err)).rstrip()
                show_in(out, text)
                return None
            run.last_error = None
            return result

        run.last_error = None
        return run

    return wrap


def debounced(callback=None, *, seconds: float = 0.3):
    """A widget callback that runs once changes have stopped for ``seconds``.

    Every call schedules ``callback`` on the kernel's event loop and cancels
    the call scheduled before it, so a burst of slider steps runs it once, with
    the last arguments.  Outside a running event loop (a plain script, a test)
    it runs at once.  Use it where the callback is connected
    (``w.observe(debounced(redraw), names="value")``) and keep ``redraw``
    itself for direct calls.

    >>> calls = []
    >>> later = debounced(calls.append)
    >>> later(1), calls                 # no event loop here: at once
    (None, [1])
    >>> async def burst():
    ...     for k in range(10):
    ...         later(k)
    ...     await asyncio.sleep(0.5)
    >>> asyncio.run(burst()); calls
    [1, 9]
    """
    if callback is None:
        return functools.partial(debounced, seconds=seconds)
    pending: list[asyncio.TimerHandle] = []

    @functools.wraps(callback)
    def schedule(*args, **kwargs) -> None:
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            callback(*args, **kwargs)
            return
        while pending:
            pending.pop().cancel()
        pending.append(loop.call_later(seconds, functools.partial(callback, *args, **kwargs)))

    return schedule


# ---------------------------------------------------------------------------- exported pages

#: The widget manager that draws saved widget state in an exported page, and
#: the AMD loader it needs; both from the npm registry, served beside the pages.
WIDGET_MANAGER = "@jupyter-widgets/html-manager@1.0.15"
REQUIRE_JS = "requirejs@2.3.7"


def fetch_widget_manager(static: str | Path) -> Path:
    """Put ``embed-amd.js`` (with its fonts) and ``require.js`` into ``static``,
    fetched with ``npm pack`` from the registry unless they are there already.
    Returns ``static``."""
    from quadlab.io.writing import OutputError, write_bytes

    static = Path(static)
    if (static / "embed-amd.js").exists() and (static / "require.js").exists():
        return static
    npm = shutil.which("npm")
    if npm is None:
        raise OutputError(f"{static}: npm is needed once to fetch {WIDGET_MANAGER} (apt-get install npm)")
    static.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run([npm, "pack", "--silent", WIDGET_MANAGER, REQUIRE_JS], cwd=tmp,
                              capture_output=True, text=True, timeout=300)
        if done.returncode != 0:
            raise OutputError(f"{static}: npm pack {WIDGET_MANAGER} failed: {done.stderr.strip().splitlines()[-1:]}")
        import tarfile

        for tgz in Path(tmp).glob("*.tgz"):
            with tarfile.open(tgz) as tar:
                for m in tar.getmembers():
                    name = m.name.split("/", 1)[-1]
                    keep = (name.startswith("dist/") and not name.endswith((".map", "embed.js", "libembed-amd.js"))
                            and "/" not in name[5:]) or name == "require.js"
                    data = tar.extractfile(m) if m.isfile() and keep else None
                    if data is not None:
                        write_bytes(static / Path(name).name, data.read())
    return static


#: The page template: JupyterLab's, without MathJax and Mermaid (no notebook
#: writes TeX or Mermaid diagrams in its text, and both scripts come from a CDN).
PAGE_TEMPLATE = """{%- extends 'lab/index.html.j2' -%}
{%- block html_head_js_mathjax -%}{%- endblock html_head_js_mathjax -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
"""

#: Shown above every widget in an exported page.
SNAPSHOT_NOTE = ('<p class="quadlab-snapshot" style="font:13px sans-serif;color:#555;margin:4px 0">'
                 "<b>Saved snapshot.</b> These controls show the state the notebook's run left them in. "
                 "Nothing runs behind this page, so changing them does not recompute anything; "
                 "open the notebook in JupyterLab (<code>make lab</code>) to use them.</p>")

WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"


def note_widget_snapshots(nb) -> int:
    """Put :data:`SNAPSHOT_NOTE` before the first widget output of every cell
    that shows widgets; returns the number of such cells."""
    import nbformat

    noted = 0
    for cell in nb.cells:
        outputs = cell.get("outputs", [])
        at = next((k for k, o in enumerate(outputs) if WIDGET_VIEW in o.get("data", {})), None)
        if at is not None:
            outputs.insert(at, nbformat.v4.new_output("display_data", data={"text/html": SNAPSHOT_NOTE}))
            noted += 1
    return noted


def _execute(nb, folder: Path, timeout: int) -> None:
    """Run ``nb`` in ``folder`` in a fresh ``python3`` kernel that talks to this
    process over Unix sockets (ZeroMQ's IPC transport) in a private temporary
    folder, not over TCP: nothing listens on a port, and the kernel has no
    reason to warn that its TCP traffic is unencrypted."""
    from nbclient import NotebookClient
    from traitlets.config import Config

    with tempfile.TemporaryDirectory(prefix="quadlab-kernel-") as sockets:
        ipc = Config({"KernelManager": {"transport": "ipc", "ip": str(Path(sockets) / "kernel")}})
        NotebookClient(nb, timeout=timeout, kernel_name="python3", store_widget_state=True, config=ipc,
                       resources={"metadata": {"path": str(folder)}}).execute()


def export_html(notebook: str | Path, out_dir: str | Path, static: str = "_static", execute: bool = True,
                timeout: int = 900) -> Path:
    """Execute ``notebook`` (in its own folder) and write ``out_dir/<name>.html``.

    The page loads its widget manager and ``require.js`` from ``out_dir/static``
    (see :func:`fetch_widget_manager`), not from a CDN, so the widgets render
    offline in the state the run left them in; a note above each widget says
    so (:func:`note_widget_snapshots`).  The page loads no MathJax and makes no
    network request.  Returns the page's path.
    """
    import jinja2
    import nbformat
    from nbconvert import HTMLExporter

    from quadlab.io.writing import write_text

    notebook, out_dir = Path(notebook), Path(out_dir)
    fetch_widget_manager(out_dir / static)
    nb = nbformat.read(notebook, as_version=4)
    if execute:
        _execute(nb, notebook.parent.resolve(), timeout)
    note_widget_snapshots(nb)
    exporter = HTMLExporter(template_name="lab", widget_renderer_url=f"{static}/embed-amd.js",
                            require_js_url=f"{static}/require.js",
                            extra_loaders=[jinja2.DictLoader({"quadlab-page.html.j2": PAGE_TEMPLATE})],
                            template_file="quadlab-page.html.j2")
    body, _ = exporter.from_notebook_node(nb, resources={"metadata": {"name": notebook.stem}})
    return write_text(out_dir / f"{notebook.stem}.html", body)


def _main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m quadlab.viz.notebook",
                                 description="Execute notebooks and export pages whose widgets render offline.")
    ap.add_argument("notebooks", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=Path("build/html"))
    args = ap.parse_args(argv)
    from quadlab.errors import InputError

    try:
        for nb in args.notebooks:
            print(f"{nb} -> {export_html(nb, args.out)}", flush=True)
    except InputError as err:
        print(f"quadlab: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(_main())
