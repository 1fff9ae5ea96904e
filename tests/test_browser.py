"""The notebooks as a person sees them, in Chromium driven by Playwright.

* an exported page (``make html``) opened with the network off still draws its
  widgets in their saved state, says that they are a snapshot, and asks for
  nothing but its own files;
* a real JupyterLab server on 127.0.0.1 (its kernels on Unix sockets) runs
  notebook 5, where the observation widget is played through Run 2 and shows a
  refused observation; notebook 2's pair selector redraws its figure; notebook
  7's meshcat iframe draws a non-blank canvas; notebook 9's slider redraws the
  policy's route at two values; notebook 10's campaign cell runs a second time;
* a team's meshcat page (``quadlab simulate --team ... --html``) names its
  vehicles and draws each in its own colour.

Debian's ``chromium`` is the browser (no Playwright download).  Under
``CI=true`` a missing browser fails; elsewhere these tests skip with the reason.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser

from conftest import ROOT, SURVEILLANCE  # noqa: E402
CI = os.environ.get("CI", "").lower() == "true"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def _need(condition: bool, reason: str):
    if not condition:
        if CI:
            pytest.fail(f"CI=true: {reason}")
        pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    _need(CHROMIUM is not None, "headless Chromium is not installed (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _need(False, "the playwright package is not installed (pip install playwright)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


# ---------------------------------------------------------------------------- exported page, offline

WIDGET_NOTEBOOK = """\
import ipywidgets as widgets
from IPython.display import display
from quadlab.viz.notebook import Table, show_in, shows_errors

pick = widgets.Dropdown(options=["r1", "r2", "r3"], value="r1", description="region")
out = widgets.Output()

@shows_errors(out)
def show(change=None):
    show_in(out, Table([{"region": pick.value, "picked": True}], caption="picked"))

pick.observe(show, names="value")
display(widgets.VBox([pick, out]))
pick.value = "r2"                       # the state the page must show
"""


def test_exported_page_draws_its_widgets_offline(browser, tmp_path):
    """A notebook with the notebooks' widget pattern (a menu driving an Output
    through show_in), executed and exported as ``make html`` does."""
    import nbformat

    from quadlab.viz.notebook import export_html, fetch_widget_manager

    _need(shutil.which("npm") is not None or (ROOT / "build/html/_static/embed-amd.js").exists(),
          "npm is needed once to fetch the widget manager")
    cache = fetch_widget_manager(ROOT / "build" / "html" / "_static")
    shutil.copytree(cache, tmp_path / "html" / "_static")        # as make html leaves it beside the pages
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(WIDGET_NOTEBOOK)])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, tmp_path / "widgets.ipynb")
    page = export_html(tmp_path / "widgets.ipynb", tmp_path / "html")
    text = page.read_text()
    assert "application/vnd.jupyter.widget-state+json" in text            # the saved state is in the page
    assert "unpkg.com" not in text and "_static/embed-amd.js" in text      # and its renderer is beside it
    assert "mathjax" not in text.lower() and "mermaid.esm" not in text    # no script from a CDN

    ctx = browser.new_context(offline=True)
    asked = []

    def only_files(route):
        asked.append(route.request.url)
        return route.continue_() if route.request.url.startswith("file:") else route.abort()

    ctx.route("**/*", only_files)
    pg = ctx.new_page()
    pg.goto(page.as_uri())
    pg.wait_for_selector(".widget-dropdown select", timeout=30_000)
    assert pg.locator(".widget-dropdown select").input_value() == "r2"      # as the run left it
    table = pg.locator(".widget-output table")
    table.wait_for(timeout=10_000)
    assert "picked" in table.inner_text() and "r2" in table.inner_text()
    note = pg.locator(".quadlab-snapshot")
    assert note.count() == 1 and "Saved snapshot" in note.inner_text()     # once, where the widget is
    assert note.evaluate("(e, sel) => !!e.closest('.jp-Cell').querySelector(sel)", ".widget-dropdown")
    assert any(u.endswith("_static/embed-amd.js") for u in asked)
    pg.wait_for_timeout(2000)                       # anything the page's scripts would still fetch
    assert [u for u in asked if not u.startswith(("file:", "data:"))] == []  # the page asks for nothing else
    ctx.close()


# ---------------------------------------------------------------------------- a real JupyterLab

def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def lab(browser, tmp_path_factory):
    """JupyterLab on 127.0.0.1 (a token, as a user would have) serving copies of
    the notebooks, so that nothing it saves touches the repository."""
    try:
        import jupyterlab  # noqa: F401
    except ImportError:
        _need(False, "jupyterlab is not installed (make lab installs it)")
    root = tmp_path_factory.mktemp("lab")
    for nb in ("02_environment_graph.ipynb", "05_control_automaton.ipynb", "07_mission_in_the_loop.ipynb",
               "09_probabilistic_environment.ipynb", "10_campaign.ipynb"):
        shutil.copy(ROOT / "notebooks" / nb, root / nb)
    # every cell rendered (no windowing, so that the page holds every cell), no news pop-up
    settings = root / ".jupyter" / "lab" / "user-settings" / "@jupyterlab"
    (settings / "notebook-extension").mkdir(parents=True)
    (settings / "notebook-extension" / "tracker.jupyterlab-settings").write_text('{"windowingMode": "none"}')
    (settings / "apputils-extension").mkdir(parents=True)
    (settings / "apputils-extension" / "notification.jupyterlab-settings").write_text('{"fetchNews": "false"}')
    port, token = _free_port(), os.urandom(12).hex()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep),
               JUPYTER_CONFIG_DIR=str(root / ".jupyter"), JUPYTER_RUNTIME_DIR=str(root / ".runtime"))
    log = open(root / "lab.log", "w")
    server = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={port}", "--ServerApp.ip=127.0.0.1",
         f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}", "--ServerApp.open_browser=False",
         "--KernelManager.transport=ipc",                                  # as make lab: no kernel port
         "--LabApp.news_url=", "--allow-root"],
        cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2)
                break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"JupyterLab did not start: {(root / 'lab.log').read_text()[-2000:]}")
                time.sleep(0.3)
        ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
        opener = lambda name: _open(ctx, f"{base}/lab/tree/{name}?reset&token={token}")  # noqa: E731
        opener.root = root
        yield opener
        ctx.close()
    finally:
        server.terminate()
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()
        if os.environ.get("QUADLAB_BROWSER_SHOTS"):                       # kept for a failure's post-mortem
            shutil.copy(root / "lab.log", Path(os.environ["QUADLAB_BROWSER_SHOTS"]) / "quadlab-lab.log")


def _open(ctx, url):
    """The notebook at ``url``, every cell rendered, its kernel idle."""
    import nbformat

    name = url.split("/tree/", 1)[1].split("?", 1)[0]
    n = len(nbformat.read(ROOT / "notebooks" / name, as_version=4).cells)
    pg = ctx.new_page()
    pg.goto(url)
    pg.wait_for_function("([sel, n]) => document.querySelectorAll(sel).length === n",
                         arg=[f"{NB} .jp-Cell", n], timeout=60_000)
    pg.wait_for_selector(f"{NB} .jp-Notebook-ExecutionIndicator[data-status='idle'], "
                         ".jp-Notebook-ExecutionIndicator[data-status='idle']", timeout=60_000)
    return pg


def _menu(pg, menu: str, item: str):
    pg.locator(f'.lm-MenuBar-itemLabel:text-is("{menu}")').click()
    pg.locator(f'.lm-Menu-itemLabel:text-is("{item}")').click()


#: the notebook on show (other tabs that JupyterLab restores stay out of every query)
NB = ".jp-NotebookPanel:not(.lm-mod-hidden)"
_COUNTS = f"""() => [...document.querySelectorAll("{NB} .jp-CodeCell .jp-InputPrompt")].map(p => p.textContent.trim())"""


def _run(pg, item: str, cells: int | None = None, timeout_s: float = 180):
    """Run cells through the Run menu and wait until the first ``cells`` code
    cells (default: all) show an execution count newer than any before, and
    the kernel is idle."""
    before = max([int(c) for c in re.findall(r"\d+", " ".join(pg.evaluate(_COUNTS)))], default=0)
    _menu(pg, "Run", item)
    try:
        pg.wait_for_function(
            """([before, n, sel]) => {
                 let prompts = [...document.querySelectorAll(sel)].map(p => p.textContent);
                 if (n !== null) prompts = prompts.slice(0, n);
                 return prompts.every(p => /\\d+/.test(p) && parseInt(p.match(/\\d+/)[0]) > before)
                     && document.querySelector(".jp-Notebook-ExecutionIndicator[data-status='idle']") !== null;
               }""", arg=[before, cells, f"{NB} .jp-CodeCell .jp-InputPrompt"], timeout=timeout_s * 1000, polling=250)
    except Exception:
        shot = Path(os.environ.get("QUADLAB_BROWSER_SHOTS", "/tmp")) / "quadlab-lab-timeout.png"
        pg.screenshot(path=str(shot), full_page=True)
        raise AssertionError(f"cells did not finish ({pg.evaluate(_COUNTS)}); screenshot {shot}") from None


def _no_errors(pg):
    errors = pg.locator(f"{NB} .jp-RenderedText[data-mime-type='application/vnd.jupyter.stderr']")
    assert errors.count() == 0, errors.first.inner_text()[:2000]


def _run_in_new_cell(pg, code: str):
    """Type ``code`` into a new cell at the end of the notebook and run it, as a
    reader would (the kernel's state is the notebook's)."""
    pg.locator(f"{NB} .jp-Cell").last.click()
    pg.keyboard.press("Escape")                     # command mode
    pg.keyboard.press("b")                          # a new cell below, in edit mode
    pg.wait_for_timeout(300)
    pg.keyboard.press("Enter")
    pg.keyboard.insert_text(code)
    before = len(pg.evaluate(_COUNTS))
    pg.keyboard.press("Shift+Enter")
    pg.wait_for_function("([sel, n]) => { const p = [...document.querySelectorAll(sel)];"
                         " return p.length > n - 1 && /\\d+/.test(p[n - 1].textContent)"
                         " && document.querySelector(\".jp-Notebook-ExecutionIndicator[data-status='idle']\") !== null; }",
                         arg=[f"{NB} .jp-CodeCell .jp-InputPrompt", before], timeout=60_000, polling=250)


def test_notebook5_widget_plays_run2_in_jupyterlab(lab):
    from quadlab import synthesize

    s = synthesize(SURVEILLANCE)
    C, J, E = s.control_automaton, s.policy.worst_case, s.graph
    run2 = C.run(["base", "rwd2", "dmg1", "rwd3", "base"])

    pg = lab("05_control_automaton.ipynb")
    # the cells up to the widget's, as a reader runs them: the menu is not empty on first display
    import nbformat

    source = [c.source for c in nbformat.read(ROOT / "notebooks" / "05_control_automaton.ipynb", as_version=4).cells]
    widget_cell = next(k for k, text in enumerate(source) if "widgets.Dropdown(" in text)
    cells = pg.locator(f"{NB} .jp-Cell")
    assert cells.count() == len(source)
    cells.nth(widget_cell + 1).click()
    code_cells = sum(c.cell_type == "code" for c in nbformat.read(ROOT / "notebooks" / "05_control_automaton.ipynb",
                                                                   as_version=4).cells[:widget_cell + 1])
    _run(pg, "Run All Above Selected Cell", cells=code_cells)
    menu = pg.locator(f"{NB} .widget-dropdown select").first
    menu.wait_for(timeout=30_000)
    assert menu.evaluate("e => e.options.length") > 0
    assert menu.input_value() == C.possible_observations(C.initial_region)[0]

    _run(pg, "Run All Cells")
    _no_errors(pg)
    box = pg.locator(f"{NB} .widget-vbox").filter(has=pg.locator(".widget-dropdown")).first
    menu = box.locator(".widget-dropdown select")
    sense = box.locator("button:text-is('sense')")
    assert menu.input_value() != ""                                  # after the notebook's own reset too
    for k, (region, obs) in enumerate(run2.history):
        box.locator(f"text=the quadrotor hovers over {region}").wait_for(timeout=10_000)
        menu.select_option(obs)
        sense.click()
        box.locator(".widget-output tbody tr").nth(k).wait_for(timeout=10_000)
    box.locator(f"text=mission accepted after {J:.3f} m").wait_for(timeout=10_000)
    assert f"{J:.3f}" == "9.631"                                     # the paper's map, as the issue states it
    # the run tables' columns, with the same meaning: flown on arrival is the distance
    # flown when the quadrotor reaches the region (the sum of E's weights so far)
    head = [th.strip() for th in box.locator(".widget-output thead th").all_inner_texts()]
    assert head == ["region", "observation", "next region", "automaton state", "flown on arrival (m)",
                    "worst case still to fly (m)"]
    rows = box.locator(".widget-output tbody tr")
    assert rows.count() == len(run2.history)
    cells_text = [[td.strip() for td in rows.nth(k).locator("td").all_inner_texts()] for k in range(rows.count())]
    nxt = run2.regions[1:] + ["(accepted)"]
    assert [(c[0], c[1], c[2]) for c in cells_text] == [(r, o, n) for (r, o), n in zip(run2.history, nxt)]
    arrival = [0.0]
    for a, b in zip(run2.regions, run2.regions[1:]):
        arrival.append(arrival[-1] + E[a][b]["weight"])
    assert [c[4] for c in cells_text] == [f"{d:.3f}" for d in arrival]
    assert cells_text[0][4] == "0.000" and cells_text[-1][4] == f"{run2.distance:.3f}"
    assert sense.is_disabled()
    box.locator("button:text-is('reset')").click()
    box.locator(f"text=the quadrotor hovers over {C.initial_region}").wait_for(timeout=10_000)
    assert menu.input_value() == C.possible_observations(C.initial_region)[0]
    assert box.locator(".widget-output table").count() == 0

    # an observation the region cannot show (the menu never offers one: forced from a cell),
    # then "sense" clicked: the refusal is shown inside the widget, in one line
    _run_in_new_cell(pg, 'choice.options = ("dmg2",)')
    assert menu.input_value() == "dmg2"
    sense.click()
    refused = box.locator(".widget-output").filter(has_text="ObservationError")
    refused.wait_for(timeout=10_000)
    text = refused.inner_text().strip()
    assert "r5" in text and "dmg2" in text and "Traceback" not in text, text
    assert box.locator(".widget-output table").count() == 0               # nothing was logged
    box.locator("button:text-is('reset')").click()
    box.locator(f"text=the quadrotor hovers over {C.initial_region}").wait_for(timeout=10_000)
    assert menu.input_value() == C.possible_observations(C.initial_region)[0]
    pg.close()


def test_notebook2_pair_selector_redraws_the_figure(lab):
    pg = lab("02_environment_graph.ipynb")
    _run(pg, "Run All Cells")
    _no_errors(pg)
    box = pg.locator(f"{NB} .widget-vbox").filter(has=pg.locator(".widget-dropdown")).first
    img = box.locator(".widget-output img").first
    img.wait_for(timeout=30_000)
    before = img.get_attribute("src")
    box.locator(".widget-dropdown select").nth(1).select_option("r4")     # "to": r3 -> r4
    after, deadline = before, time.monotonic() + 30        # the Output's image is replaced by a new one
    while after == before and time.monotonic() < deadline:
        pg.wait_for_timeout(250)
        shown = box.locator(".widget-output img")
        after = shown.first.get_attribute("src") if shown.count() else before
    assert after != before and after.startswith("data:image/png")
    assert box.locator(".widget-output").first.inner_text().startswith("h = ")
    pg.close()


def test_notebook7_meshcat_frame_draws_the_scene(lab):
    import io

    import numpy as np
    from PIL import Image

    pg = lab("07_mission_in_the_loop.ipynb")
    _run(pg, "Run All Cells", timeout_s=240)
    _no_errors(pg)
    frames = pg.locator(f"{NB} .jp-OutputArea-output iframe")
    assert frames.count() >= 3                                        # Runs 1, 2 and the adversary
    legend = pg.locator(f"{NB} .quadlab-legend").first
    assert "rwd1" in legend.inner_text() and "dmg2" in legend.inner_text()
    # a frame out of view waits at its start (no autoplay of every animation at once) ...
    pg.locator(f"{NB} .jp-Cell").first.scroll_into_view_if_needed()
    waiting = frames.nth(frames.count() - 1).content_frame.locator("#quadlab-play")
    waiting.wait_for(timeout=30_000)
    pg.wait_for_timeout(1500)
    assert waiting.inner_text().strip().endswith("play"), waiting.inner_text()
    # ... and the one scrolled into view plays
    frame = frames.first
    frame.scroll_into_view_if_needed()
    inner = frame.content_frame
    inner.locator("canvas").first.wait_for(timeout=30_000)
    play = inner.locator("#quadlab-play")
    play.wait_for(timeout=30_000)
    # in view, the recording plays (or has played) by itself: the button offers pause or replay
    deadline = time.monotonic() + 30
    while "play" == play.inner_text().strip()[-4:] and time.monotonic() < deadline:
        pg.wait_for_timeout(250)
    assert play.inner_text().strip().endswith(("pause", "replay")), play.inner_text()
    # a region shows its colour once it is sensed (grey before): wait for the end of Run 1's recording
    deadline = time.monotonic() + 120
    while not play.inner_text().strip().endswith("replay") and time.monotonic() < deadline:
        pg.wait_for_timeout(500)
    assert play.inner_text().strip().endswith("replay"), play.inner_text()
    pixels = np.asarray(Image.open(io.BytesIO(frame.screenshot())).convert("RGB"), dtype=float)
    # a drawn scene: many colours, the map's white floor and the regions' colours, not one flat background
    colours = len(np.unique((pixels // 16).reshape(-1, 3), axis=0))
    assert colours > 40 and pixels.std() > 20, (colours, pixels.std())
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    greenish = ((g - r > 60) & (g - b > 60)).sum()                     # green's hue, however meshcat's lights brighten it
    assert greenish > 100                                              # r1, sensed as rwd1, in rwd1's green
    pg.close()


def test_notebook9_slider_redraws_the_policys_route(lab):
    """The slider typed to two values: the map's route and the decision table
    are those of the policy computed here for that probability."""
    from test_notebook_widgets import most_likely_route

    pg = lab("09_probabilistic_environment.ipynb")
    _run(pg, "Run All Cells", timeout_s=300)
    _no_errors(pg)
    box = pg.locator(f"{NB} .widget-vbox").filter(has=pg.locator(".widget-slider")).first
    readout = box.locator(".widget-readout")
    img = box.locator(".widget-output img").first
    img.wait_for(timeout=30_000)
    seen = {img.get_attribute("src")}
    for p in (0.05, 0.9):
        route, s = most_likely_route(p)
        C = s.control_automaton
        readout.click()
        pg.keyboard.press("Control+A")
        pg.keyboard.type(f"{p:.2f}")
        pg.keyboard.press("Enter")
        status = f"P(r1: rwd1) = {p:.2f}: most likely route {' → '.join(route)}"
        box.locator(".widget-output").filter(has_text=status).wait_for(timeout=60_000)
        src = box.locator(".widget-output img").first.get_attribute("src")
        assert src not in seen and src.startswith("data:image/png")          # a new map was drawn
        seen.add(src)
        rows = box.locator(".widget-output tbody tr")
        shown = {tuple(td.strip() for td in rows.nth(k).locator("td").all_inner_texts()) for k in range(rows.count())}
        policy = {(*C.state(q), C.output(q)[1]) for q in C.reachable_states() if C.output(q)}
        assert shown == policy
    assert "Error" not in box.locator(".widget-output").first.inner_text()
    pg.close()


def test_notebook10_campaign_cell_runs_again_on_the_same_cluster(lab):
    """Running the campaign cell a second time: no error, the notebook's own
    cluster again (no second LocalCluster), and nothing flown twice."""
    import nbformat

    pg = lab("10_campaign.ipynb")
    _run(pg, "Run All Cells", timeout_s=600)
    _no_errors(pg)
    cells = nbformat.read(ROOT / "notebooks" / "10_campaign.ipynb", as_version=4).cells
    k = next(k for k, c in enumerate(cells) if "run_campaign(" in c.source and c.cell_type == "code")
    cell = pg.locator(f"{NB} .jp-Cell").nth(k)
    first = cell.locator(".jp-OutputArea").inner_text()
    address = re.search(r"cluster (tcp://127\.0\.0\.1:\d+), 2 workers", first)
    assert address and re.search(r"\d+ flights in [\d.]+ s", first), first
    # the last cell closed the cluster: the campaign cell starts one, then a second run reuses it
    for attempt in range(2):
        cell.locator(".jp-InputArea-prompt").click()
        before = cell.locator(".jp-InputPrompt").inner_text()
        pg.keyboard.press("Control+Enter")
        pg.wait_for_function("([el, before]) => el.textContent !== before && /\\d/.test(el.textContent)"
                             " && document.querySelector(\".jp-Notebook-ExecutionIndicator[data-status='idle']\") !== null",
                             arg=[cell.locator(".jp-InputPrompt").element_handle(), before], timeout=180_000, polling=250)
        _no_errors(pg)
        text = cell.locator(".jp-OutputArea").inner_text()
        assert "nothing to fly" in text and "Error" not in text, text
        again = re.search(r"cluster (tcp://127\.0\.0\.1:\d+), 2 workers", text)
        assert again, text
        if attempt == 0:
            reopened = again.group(1)
        else:
            assert again.group(1) == reopened                     # the same cluster, not a second one
    assert "without encryption" not in (lab.root / "lab.log").read_text()     # kernels on Unix sockets
    assert not list(lab.root.glob("kernel-ipc*"))                              # and not in the notebooks' folder
    pg.close()


# ---------------------------------------------------------------------------- a team's meshcat page


def test_team_meshcat_page_draws_each_vehicle_in_its_colour(browser, tmp_path):
    """A team's recorded flight (``quadlab simulate --team ... --html``): the legend names both
    vehicles, and the scene shows q1's purple and q2's orange (no property of the map has either)."""
    import io

    import numpy as np
    from PIL import Image

    page = tmp_path / "team.html"
    from quadlab.cli import main

    assert main(["simulate", str(SURVEILLANCE), "--team", "q1@r5,q2@r3", "--fidelity", "fast", "--html", str(page)]) == 0
    pg = browser.new_page(viewport={"width": 1000, "height": 700})
    pg.goto(page.as_uri())
    legend = pg.locator(".quadlab-legend")
    legend.wait_for(timeout=30_000)
    assert "vehicle q1" in legend.inner_text() and "vehicle q2" in legend.inner_text()
    pg.locator("canvas").first.wait_for(timeout=30_000)
    pg.wait_for_timeout(8000)  # the recording plays: both vehicles fly their first legs
    pixels = np.asarray(Image.open(io.BytesIO(pg.screenshot())).convert("RGB"), dtype=float)
    pixels = pixels[260:, :]  # below the legend box, which has the same swatches
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    purple = np.nonzero((r - g > 40) & (b - g > 40))[1]      # q1's #7b2d8e, however meshcat's lights brighten it
    orange = np.nonzero((r > 150) & (g > 60) & (g < r - 50) & (b < g - 30))[1]  # q2's #e07b00
    pg.close()
    # q1 (body and trail) flies on the map's left (r5 -> r1), q2 on its right (r3 -> r4); a single
    # vehicle's page has a purple trail and orange plans too, but both beside the one vehicle
    assert len(purple) > 20 and len(orange) > 20, (len(purple), len(orange))
    assert purple.mean() < 0.4 * pixels.shape[1] < 0.6 * pixels.shape[1] < orange.mean(), (purple.mean(), orange.mean())
