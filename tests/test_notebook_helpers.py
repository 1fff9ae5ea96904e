"""quadlab.viz.notebook: errors of widget callbacks shown in their Output, the
meshcat page's player and legend, exported pages that name no CDN."""

from __future__ import annotations

import html
import re

import pytest

from quadlab.errors import InputError
from quadlab.viz.notebook import meshcat_iframe, playable_page, shows_errors


class FakeOutput:
    """What ``show_in`` uses of an ``ipywidgets.Output``."""

    def __init__(self):
        self.outputs = ()

    def append_stdout(self, text):
        self.outputs += ({"output_type": "stream", "name": "stdout", "text": text},)

    def append_display_data(self, obj):
        self.outputs += ({"output_type": "display_data", "data": obj},)


def test_user_error_in_a_callback_is_one_line_in_the_output():
    out = FakeOutput()
    out.append_stdout("old")

    @shows_errors(out)
    def on_sense(_=None):
        raise InputError("region r5 cannot show None")

    assert on_sense() is None
    assert [o["text"] for o in out.outputs] == ["InputError: region r5 cannot show None\n"]
    assert isinstance(on_sense.last_error, InputError)


def test_a_bug_in_a_callback_shows_its_traceback_and_a_good_call_clears_last_error():
    out = FakeOutput()
    calls = []

    @shows_errors(out)
    def redraw(fail):
        calls.append(fail)
        if fail:
            return {}["missing"]
        return 42

    assert redraw(True) is None
    text = out.outputs[0]["text"]
    assert text.startswith("Traceback (most recent call last):") and "KeyError: 'missing'" in text
    assert redraw(False) == 42 and redraw.last_error is None and calls == [True, False]
    assert redraw.__name__ == "redraw"


def test_ipywidgets_button_click_error_lands_in_the_output_widget():
    widgets = pytest.importorskip("ipywidgets")
    out = widgets.Output()
    button = widgets.Button(description="sense")

    @shows_errors(out)
    def on_click(_):
        raise InputError("region r5 cannot show None")

    button.on_click(on_click)
    button.click()                                   # what a user's click does; nothing escapes
    assert out.outputs[0]["text"] == "InputError: region r5 cannot show None\n"


def test_meshcat_page_waits_with_a_visible_player_and_collapsed_controls():
    page = "<html><body><div id='meshcat-pane'></div></body></html>"
    played = playable_page(page)
    assert played.index("quadlab-play") < played.index("</body>")       # inside the body, once
    assert played.count('id="quadlab-play"') == 1
    assert "IntersectionObserver" in played and "gui.close()" in played
    assert "a.pause(); a.reset();" in played                          # no autoplay on load
    assert playable_page("<p>no body</p>").startswith("<p>no body</p>")


def test_meshcat_iframe_has_the_legend_beside_it_escaped():
    shown = meshcat_iframe("<html><body>&</body></html>", height=300,
                           legend={"rwd1": "green", "<b>odd</b>": "tab:orange"}, caption="region shows").data
    m = re.search(r'<iframe srcdoc="([^"]*)"', shown)
    inner = html.unescape(m.group(1))
    assert "quadlab-play" in inner and "<body>&" in inner
    assert 'height:300px' in shown
    legend = shown[shown.index('class="quadlab-legend"'):]
    assert "#008000" in legend and "#ff7f0e" in legend                 # CSS colours, not matplotlib names
    assert "&lt;b&gt;odd&lt;/b&gt;" in legend and "<b>odd" not in legend
    assert "quadlab-legend" not in meshcat_iframe("<html></html>").data


def test_graphviz_view_draws_or_says_dot_is_missing(monkeypatch):
    import os
    import shutil

    from quadlab.viz import plotting
    from quadlab.viz.notebook import graphviz_view

    source = 'digraph { a [label="<x> & y"]; a -> b }'
    if plotting.automaton_engine() == "graphviz":
        shown = graphviz_view(source).data
        assert shown.count("<svg") == 1 and "<?xml" not in shown and "overflow-x:auto" in shown
        assert "&lt;x&gt; &amp; y" in shown                                  # Graphviz escaped the label
    elif os.environ.get("CI", "").lower() == "true":
        pytest.fail("CI=true: Graphviz is required")
    monkeypatch.setattr(shutil, "which", lambda name: None)
    fallback = graphviz_view(source).data
    assert "not installed" in fallback and "<svg" not in fallback
    assert html.escape(source) in fallback and "<x>" not in fallback


def test_data_file_is_found_next_to_the_package_from_any_folder(tmp_path, monkeypatch):
    """A notebook copied elsewhere (as the browser test's JupyterLab serves them) still finds data/."""
    from pathlib import Path

    import quadlab
    from quadlab.viz.notebook import data_file

    monkeypatch.chdir(tmp_path)
    assert data_file("surveillance.yaml") == Path(quadlab.__file__).resolve().parents[1] / "data" / "surveillance.yaml"
    with pytest.raises(FileNotFoundError, match="nowhere.yaml"):
        data_file("nowhere.yaml")
