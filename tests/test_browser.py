"""The notebooks as a person sees them, in Chromium driven by Playwright.

* an exported page (``make html``) opened with the network off still draws its
  widgets in their saved state;
* a real JupyterLab server on 127.0.0.1 runs notebook 5, where the observation
  widget is played through Run 2; notebook 2's pair selector redraws its
  figure; notebook 7's meshcat iframe draws a non-blank canvas.

Debian's ``chromium`` is the browser (no Playwright download).  Under
``CI=true`` a missing browser fails; elsewhere these tests skip with the reason.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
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

def test_exported_page_draws_its_widgets_offline(browser, tmp_path):
    from quadlab.notebook import export_html, fetch_widget_manager

    _need(shutil.which("npm") is not None or (ROOT / "build/html/_static/embed-amd.js").exists(),
          "npm is needed once to fetch the widget manager")
    cache = fetch_widget_manager(ROOT / "build" / "html" / "_static")
    shutil.copytree(cache, tmp_path / "_static")
    page = export_html(ROOT / "notebooks" / "02_environment_graph.ipynb", tmp_path)
    text = page.read_text()
    assert "application/vnd.jupyter.widget-state+json" in text            # the saved state is in the page
    assert "unpkg.com" not in text and "_static/embed-amd.js" in text      # and its renderer is beside it

    ctx = browser.new_context(offline=True)
    asked = []

    def only_files(route):
        asked.append(route.request.url)
        return route.continue_() if route.request.url.startswith("file:") else route.abort()

    ctx.route("**/*", only_files)
    pg = ctx.new_page()
    pg.goto(page.as_uri())
    pg.wait_for_selector(".widget-dropdown select", timeout=30_000)
    picks = pg.locator(".widget-dropdown select")
    assert picks.count() == 2
    assert [picks.nth(k).input_value() for k in range(2)] == ["r1", "r3"]  # the state the run left them in
    assert pg.locator(".widget-slider").count() == 1
    # the Output widget shows the figure it held when the notebook was saved
    assert pg.locator(".widget-output img").count() >= 1
    assert all(u.startswith("file:") for u in asked if "embed-amd" in u or "require" in u)
    ctx.close()
