"""The persistent control automaton written out: Matlab/Octave, Python, JSON.

The same rules as :mod:`quadlab.controller.exports` (whose helpers encode every
input text for its target language): each state carries its memory; no state
ends the run, so ``next_region`` always answers with a region.  The JSON
format is ``quadlab-persistent-control-automaton-1``.

Examples
--------
>>> from quadlab.objectives.persistent.persistent_synthesis import synthesize_persistent
>>> C = synthesize_persistent("data/surveillance.yaml", "G F rwd3 & G F base").control_automaton
>>> ns = {}
>>> exec(export_python(C), ns)
>>> [ns["next_region"](r, o) for r, o in [("r5", "base"), ("r3", "rwd3"), ("r5", "base")]]
['r3', 'r5', 'r3']
"""

from __future__ import annotations

import math

from quadlab.controller.exports import (
    PYTHON_RESET,
    PYTHON_STEP,
    _matlab_string,
    check_matlab_name,
    check_matlab_path,
    matlab_step,
    check_module_path,
    json_text,
    plain_text,
    write_checked,
    written,
)
from quadlab.io.writing import check_output_path

__all__ = ["FORMAT", "export_files", "export_json", "export_matlab", "export_python"]

#: The JSON export's format name.
FORMAT = "quadlab-persistent-control-automaton-1"


def _tables(C):
    data = C.table()
    transitions = {0: data["initial"]["on_observation"]}
    expect = {0: data["initial_region"]}
    memory = {0: C.strategy.initial_memory}
    for row in data["states"]:
        transitions[row["id"]] = row["on_observation"]
        expect[row["id"]] = row["next_region"]
        memory[row["id"]] = row["memory"]
    return data, transitions, expect, memory


def _header(C) -> dict:
    gap = getattr(C, "worst_case_gap", math.inf)
    return {"format": FORMAT, "formula": C.formula, "objective": C.objective.name, "mission_class": "persistent",
            "optimise": None if C.pi is None else str(C.pi),
            "worst_case_gap": round(gap, 9) if math.isfinite(gap) else None, "memory_size": C.memory_size}


def _json_source(C, path):
    if path is not None:
        check_output_path(path)
    data = {**_header(C), **_tables(C)[0]}
    return data, json_text(data)


def export_json(C, path=None) -> dict:
    """The machine as JSON data (written to ``path`` if given): the header keys and
    ``initial_region``, ``initial``, ``states`` (each with its ``memory``)."""
    data, text = _json_source(C, path)
    written(path, text)
    return data


_PYTHON = '''"""Persistent control automaton exported by quadlab (a finite-memory machine; its runs never end).

Call ``next_region(region, observation)`` with the property observed at the
current region (``INITIAL_REGION`` first); it returns the region to fly to
next.  ``reset()`` starts over; ``memory()`` is the machine's memory now.
No quadlab is needed to run it.
"""

# Mission: {comment_mission}
# Worst-case gap: {gap} m

MISSION = {mission}
OPTIMISE = {optimise}
WORST_CASE_GAP = {gap}
INITIAL_REGION = {initial}
# state -> observation -> next state (0 is the initial state)
TRANSITIONS = {transitions}
# state -> the region where the next observation is expected
NEXT_REGION = {expect}
# state -> the memory of the machine in that state
MEMORY = {memory}

''' + PYTHON_RESET + '''

def memory():
    return MEMORY[_state]


def next_region(region, observation):
    global _state
    expected = NEXT_REGION[_state]
    if expected is None:
        raise ValueError("the policy has no move from here")
''' + PYTHON_STEP + '''
    return NEXT_REGION[_state]
'''


def _python_source(C, path) -> str:
    if path is not None:
        check_module_path(path)
    _, transitions, expect, memory = _tables(C)
    h = _header(C)
    return _PYTHON.format(comment_mission=plain_text(C.formula), gap=ascii(h["worst_case_gap"]), mission=ascii(C.formula),
                          optimise=ascii(h["optimise"]), initial=ascii(expect[0]), transitions=ascii(transitions),
                          expect=ascii(expect), memory=ascii(memory))


def export_python(C, path=None) -> str:
    """A self-contained Python module with ``reset()``, ``memory()`` and ``next_region(region, observation)``."""
    return written(path, _python_source(C, path))


def _matlab_source(C, path, name) -> str:
    if path is not None:
        name = check_matlab_path(path, name)
    name = check_matlab_name("quadlab_policy" if name is None else name)
    _, transitions, expect, memory = _tables(C)
    m = _matlab_string
    lines = [
        f"function [next, mem] = {name}(region, observation)",
        f"% {name.upper()} persistent control automaton exported by quadlab (a finite-memory machine).",
        f"%   [next, mem] = {name}(region, observation) returns the region to fly to next and the",
        "%   machine's memory, given the property observed at the current region (the initial",
        f"%   region first); the run never ends.  {name}('reset') starts over.",
        f"%   Mission: {plain_text(C.formula)}",
        f"%   Worst-case gap: {_header(C)['worst_case_gap']} m",
        "persistent state",
        "if isempty(state)", "  state = 0;", "end",
        "if nargin == 1 && strcmp(region, 'reset')", "  state = 0;", "  next = '';", "  mem = 0;", "  return", "end",
        "if nargin ~= 2",
        f"  error('{name}:usage', 'call {name}(region, observation), or {name}(''reset'')');",
        "end",
        "switch state",
    ]
    for sid in expect:
        lines.append(f"  case {sid}")
        if expect[sid] is None:
            lines.append(f"    error('{name}:stuck', 'the policy has no move from here');")
            continue
        lines += matlab_step(name, m(expect[sid]), transitions[sid])
    lines += ["end", "switch state"]
    for sid in list(expect)[1:]:
        lines += [f"  case {sid}", f"    next = {m(expect[sid] or '')};", f"    mem = {int(memory[sid])};"]
    lines += ["end", "end"]
    return "\n".join(lines) + "\n"


def export_matlab(C, path=None, name: str | None = None) -> str:
    """A Matlab/Octave function ``[next, mem] = NAME(region, observation)`` keeping the
    machine's state between calls (``NAME('reset')`` starts over)."""
    return written(path, _matlab_source(C, path, name))


def export_files(C, *, matlab=None, json=None, python=None) -> list:
    """Write the exports asked for; every name and path is checked before the first file is written."""
    return write_checked((matlab, lambda: _matlab_source(C, matlab, None)), (json, lambda: _json_source(C, json)[1]),
                         (python, lambda: _python_source(C, python)))
