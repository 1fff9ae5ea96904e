"""The control automaton written out: a Matlab/Octave function, a Python module, JSON.

The paper exported its policy as a Matlab function; :func:`export_matlab` does
the same, :func:`export_python` writes a self-contained Python module and
:func:`export_json` the automaton as data.  All three are built from one set
of tables (made once per control automaton) and written atomically through
:func:`quadlab.io.writing.write_text`.

Input text never becomes code.  Every text embedded in an export (the mission,
region and property names, the function name) is either validated or encoded
for the target language:

* comments carry :func:`plain_text`, printable ASCII only, so no line break
  (``\\n``, ``\\r``, form feed, U+2028, ...) can end a comment;
* Python values are written with :func:`ascii` (an ASCII literal, every
  control character escaped); the module docstring holds no input text;
* Matlab strings are ``'...'`` with ``'`` doubled when they are printable
  ASCII, and ``native2unicode(uint8([...]), 'UTF-8')`` otherwise; they never
  reach a format string (messages pass them as ``%s`` arguments);
* the Matlab function name is an ASCII identifier of at most 63 characters
  that is neither a keyword nor a built-in it would shadow
  (:func:`check_matlab_name`); a Python module's file name is an identifier
  that is not a keyword.

An unrealizable mission has no controller: exporting it raises
:class:`UnrealizableError` (the environment's counter-strategy is
``quadlab.objectives.minmax.witness``).

Examples
--------
>>> from quadlab import synthesize
>>> C = synthesize("data/surveillance.yaml").control_automaton
>>> print(export_matlab(C).splitlines()[0])
function next = quadlab_policy(region, observation)
>>> ns = {}
>>> exec(export_python(C), ns)
>>> ns["next_region"]("r5", "base"), ns["next_region"]("r1", "rwd1"), ns["next_region"]("r5", "base")
('r1', 'r5', None)
>>> check_matlab_name("exit")
Traceback (most recent call last):
...
quadlab.errors.InputError: 'exit' cannot be the Matlab function name: it would shadow the built-in exit
"""

from __future__ import annotations

import json
import keyword
import math
import re
import weakref
from dataclasses import dataclass
from collections.abc import Callable
from pathlib import Path
from typing import Any

from quadlab.errors import InputError, UnrealizableError
from quadlab.io.writing import check_output_path, write_text

__all__ = [
    "UnrealizableError", "check_matlab_name", "export_files", "export_json", "export_matlab", "export_python", "plain_text",
]

#: Matlab's ``namelengthmax``.
MATLAB_NAME_MAX = 63

#: Keywords of Matlab and GNU Octave (Octave's ``iskeyword()`` plus Matlab's
#: contextual ones); the tests check this list against Octave.
MATLAB_KEYWORDS = frozenset(
    "__FILE__ __LINE__ arguments break case catch classdef continue do else elseif end end_try_catch "
    "end_unwind_protect endarguments endclassdef endenumeration endevents endfor endfunction endif endmethods "
    "endparfor endproperties endspmd endswitch endwhile enumeration events for function global if methods "
    "otherwise parfor persistent properties return spmd switch try until unwind_protect unwind_protect_cleanup "
    "while".split()
)

#: Built-ins a function of that name would shadow: those that run commands,
#: end the session, touch files or variables, the constants, and every function
#: the exported code calls.  The tests check that Octave knows each of them.
MATLAB_BUILTINS = frozenset(
    "ans assert builtin cd char clc clear close delete dir disp dos double eps error eval evalin exist exit "
    "false feval fprintf i inf Inf input isempty j keyboard load ls mkdir more NA nan NaN nargin nargout "
    "native2unicode pause pi printf quit rethrow rmdir run save source sprintf strcmp system "
    "true uint8 unix warning who whos".split()
)

_MATLAB_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")



# --------------------------------------------------------------------------- text


def plain_text(text: str) -> str:
    """``text`` as printable ASCII for a comment: backslashes, line breaks, other
    control characters and non-ASCII characters become escapes.

    >>> plain_text("F a |\\nexit \\u2028 K\\u00fcche")
    'F a |\\\\nexit \\\\u2028 K\\\\xfcche'
    """
    return str(text).encode("unicode_escape").decode("ascii")


def _matlab_string(text: str) -> str:
    """A Matlab/Octave expression whose value is the char array ``text``."""
    if all(" " <= ch <= "~" for ch in text):
        return "'" + text.replace("'", "''") + "'"
    codes = " ".join(str(b) for b in text.encode("utf-8"))
    return f"native2unicode(uint8([{codes}]), 'UTF-8')"


def check_matlab_name(name) -> str:
    """Return ``name`` if it can be an exported Matlab/Octave function's name,
    else raise :class:`InputError` saying why.

    >>> check_matlab_name("surveillance_policy")
    'surveillance_policy'
    """
    if not isinstance(name, str):
        raise InputError(f"the Matlab function name must be a string, got {type(name).__name__}")
    shown = ascii(name)
    if not _MATLAB_NAME.match(name):
        raise InputError(f"{shown} cannot be the Matlab function name: use an ASCII letter, then letters, digits and _")
    if len(name) > MATLAB_NAME_MAX:
        raise InputError(f"{shown[:20]}...' cannot be the Matlab function name: {len(name)} characters, "
                         f"Matlab allows at most {MATLAB_NAME_MAX}")
    if name in MATLAB_KEYWORDS:
        raise InputError(f"{shown} cannot be the Matlab function name: it is a Matlab/Octave keyword")
    if name in MATLAB_BUILTINS:
        raise InputError(f"{shown} cannot be the Matlab function name: it would shadow the built-in {name}")
    return name


def _check_suffix(path, suffix: str, what: str) -> Path:
    p = Path(path)
    if p.suffix != suffix:
        raise InputError(f"{path}: a {what} file name must end in {suffix}")
    return p


# --------------------------------------------------------------------------- the tables, built once


@dataclass(frozen=True)
class _Tables:
    formula: str
    worst_case: float
    data: dict  # C.table(): the reachable automaton as plain data
    ids: tuple[int, ...]  # 0 is q_C^init
    transitions: dict  # id -> {observation: id}
    expect: dict  # id -> the region of the next observation (0: the initial region; None: accepted or no move)
    no_move: frozenset = frozenset()  # ids where the policy has no move and the mission is not accepted


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _tables(C) -> _Tables:
    """The tables every export is made from, once per control automaton."""
    t = _CACHE.get(C)
    if t is not None:
        return t
    formula = C.product.fsa.formula
    if not C.policy.realizable and C.policy.objective.needs_guarantee:
        raise UnrealizableError(f"the mission {ascii(formula)} is not realizable (J* = infinity): the environment can "
                                "defeat every policy, so no controller is exported")
    data = C.table()
    transitions = {0: data["initial"]["on_observation"]}
    expect = {0: data["initial_region"]}
    no_move = set()
    for row in data["states"]:
        transitions[row["id"]] = row["on_observation"]
        expect[row["id"]] = row["next_region"]
        if row["next_region"] is None and not row["final"]:
            no_move.add(row["id"])  # acceptance has probability 0 from here: not "accepted"
    t = _Tables(formula, float(C.policy.worst_case), data, tuple(expect), transitions, expect, frozenset(no_move))
    _CACHE[C] = t
    return t


def export_number(x: float) -> float | None:
    return None if not math.isfinite(x) else round(float(x), 9)


# --------------------------------------------------------------------------- JSON


def export_json(C, path=None) -> dict:
    """The control automaton as JSON data (written to ``path`` if given).

    Keys: ``format`` (``quadlab-control-automaton-2``), ``formula``, ``objective``
    (what the policy optimises), ``worst_case_distance``, ``initial_region``,
    ``initial`` and ``states`` (:meth:`ControlAutomaton.table`).
    """
    data, text = _json_source(C, path)
    written(path, text)
    return data


def json_text(data: dict) -> str:
    """The JSON text of every export: indented, ASCII, no NaN."""
    return json.dumps(data, indent=2, ensure_ascii=True, allow_nan=False) + "\n"


def written(path, text: str) -> str:
    """``text``, written atomically to ``path`` first when ``path`` is given."""
    if path is not None:
        write_text(path, text)
    return text


def check_module_path(path) -> None:
    """An export's ``.py`` path: an importable module name, and a safe place to write."""
    p = _check_suffix(path, ".py", "Python module")
    if not (p.stem.isascii() and p.stem.isidentifier()) or keyword.iskeyword(p.stem):
        raise InputError(f"{path}: {ascii(p.stem)} is not an importable module name (an ASCII identifier, not a keyword)")
    check_output_path(path)


def _json_source(C, path):
    if path is not None:
        check_output_path(path)
    t = _tables(C)
    data = {"format": "quadlab-control-automaton-2", "formula": t.formula,
            "objective": C.policy.objective.name, "worst_case_distance": export_number(t.worst_case)}
    data.update(json.loads(json.dumps(t.data)))  # a copy the caller may change
    return data, json_text(data)


# --------------------------------------------------------------------------- Python

#: The generated modules' state and ``reset()`` (every Python export: single, persistent, team).
PYTHON_RESET = '''_state = 0


def reset():
    global _state
    _state = 0
'''
#: ``next_region``'s checks of the region and the observation, then the step (single and persistent).
PYTHON_STEP = '''    if region != expected:
        raise ValueError(f"expected an observation at {{expected}}, got one at {{region!r}}")
    options = TRANSITIONS[_state]
    if observation not in options:
        raise ValueError(f"region {{region}} cannot show {{observation!r}}; it shows one of {{', '.join(options)}}")
    _state = options[observation]'''

_PYTHON = '''"""Control automaton exported by quadlab (Def. III.4 of Ulusoy et al., ICRA 2013).

Call ``next_region(region, observation)`` with the property observed at the
current region (``INITIAL_REGION`` first); it returns the region to fly to
next, or None when the mission is accepted.  ``reset()`` starts over.
``MISSION`` is the mission; ``WORST_CASE_DISTANCE`` the distance (m) the policy
guarantees.  No quadlab is needed to run it.
"""

# Mission: {comment_mission}
# Worst-case distance: {worst} m

MISSION = {mission}
WORST_CASE_DISTANCE = {worst}
INITIAL_REGION = {initial}
# state -> observation -> next state (0 is the initial state)
TRANSITIONS = {transitions}
# state -> the region where the next observation is expected (None: mission accepted)
NEXT_REGION = {expect}{no_move_table}

''' + PYTHON_RESET + '''

def next_region(region, observation):
    global _state
    expected = NEXT_REGION[_state]
    if expected is None:
        raise ValueError("the mission is already accepted; call reset()")
''' + PYTHON_STEP + '''{no_move_check}
    return NEXT_REGION[_state]
'''

#: What the Python export adds when the policy has states without a move that
#: are not accepting (a policy whose probability of acceptance is 0 there).
_PYTHON_NO_MOVE = '''
    if _state in NO_MOVE:
        raise RuntimeError(f"the mission cannot be accepted after {observation!r} at {region}: the policy has no move")'''
_NO_MOVE_MESSAGE = "the mission cannot be accepted from here: the policy has no move"


def export_python(C, path=None) -> str:
    """A self-contained Python module with ``reset()`` and
    ``next_region(region, observation)`` (no quadlab needed to run it).

    ``path`` (optional) must end in ``.py`` and be an importable module name.
    """
    return written(path, _python_source(C, path))


def _python_source(C, path) -> str:
    if path is not None:
        check_module_path(path)
    t = _tables(C)
    src = _PYTHON.format(comment_mission=plain_text(t.formula), worst=ascii(export_number(t.worst_case)), mission=ascii(t.formula),
                         initial=ascii(t.expect[0]), transitions=ascii(t.transitions), expect=ascii(t.expect),
                         no_move_table=("\n# states where the policy has no move: the mission is not accepted there\n"
                                        "NO_MOVE = {" + ", ".join(map(str, sorted(t.no_move))) + "}") if t.no_move else "",
                         no_move_check=_PYTHON_NO_MOVE if t.no_move else "")
    return src


# --------------------------------------------------------------------------- Matlab


def export_matlab(C, path=None, name: str | None = None) -> str:
    """A Matlab/Octave function ``next = NAME(region, observation)`` that keeps
    the automaton state between calls (``NAME('reset')`` starts over), as the
    paper exported its policy.  ``next`` is ``''`` once the mission is accepted.

    ``name`` defaults to the file name of ``path`` (which must end in ``.m``),
    else ``quadlab_policy``; it is checked by :func:`check_matlab_name`.
    """
    src = _matlab_source(C, path, name)
    if path is not None:
        write_text(path, src)
    return src


def check_matlab_path(path, name: str | None) -> str:
    """The function name for an export's ``.m`` path (``name``, which must match the
    file, or the file's stem), checked, and the path a safe place to write."""
    p = _check_suffix(path, ".m", "Matlab function")
    if name is not None and name != p.stem:
        raise InputError(f"{path}: the function {ascii(name)} must be in a file of its name ({name}.m)")
    try:
        check_matlab_name(p.stem)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    check_output_path(path)
    return p.stem


def matlab_step(name: str, where: str, transitions: dict) -> list[str]:
    """A Matlab state's check of the region (``where``, a Matlab string) and its switch
    over the observation to the next state (single and persistent machines)."""
    m = _matlab_string
    lines = [f"    if ~strcmp(region, {where})",
             f"      error('{name}:region', 'expected an observation at %s, got one at %s', {where}, region);",
             "    end", "    switch observation"]
    for obs, nxt in transitions.items():
        lines += [f"      case {m(obs)}", f"        state = {int(nxt)};"]
    lines += ["      otherwise",
              f"        error('{name}:observation', 'region %s cannot show %s; it shows one of %s', region, "
              f"observation, {m(', '.join(transitions))});", "    end"]
    return lines


def _matlab_source(C, path, name) -> str:
    if path is not None:
        name = check_matlab_path(path, name)
    name = check_matlab_name("quadlab_policy" if name is None else name)
    t = _tables(C)
    m = _matlab_string
    lines = [
        f"function next = {name}(region, observation)",
        f"% {name.upper()} control automaton exported by quadlab (Def. III.4, Ulusoy et al., ICRA 2013).",
        f"%   next = {name}(region, observation) returns the region to fly to next,",
        "%   given the property observed at the current region (the initial region first);",
        "%   it returns '' once the mission is accepted.",
        f"%   {name}('reset') starts over.",
        f"%   Mission: {plain_text(t.formula)}",
        f"%   Worst-case distance: {export_number(t.worst_case)} m",
        "persistent state",
        "if isempty(state)",
        "  state = 0;",
        "end",
        "if nargin == 1 && strcmp(region, 'reset')",
        "  state = 0;",
        "  next = '';",
        "  return",
        "end",
        "if nargin ~= 2",
        f"  error('{name}:usage', 'call {name}(region, observation), or {name}(''reset'')');",
        "end",
        "switch state",
    ]
    for sid in t.ids:
        lines.append(f"  case {sid}")
        if sid in t.no_move:
            lines.append(f"    error('{name}:nomove', '{_NO_MOVE_MESSAGE}; call {name}(''reset'')');")
            continue
        if t.expect[sid] is None:
            lines.append(f"    error('{name}:accepted', 'the mission is already accepted; call {name}(''reset'')');")
            continue
        lines += matlab_step(name, m(t.expect[sid]), t.transitions[sid])
    lines.append("end")
    lines.append("switch state")
    for sid in t.ids[1:]:
        lines.append(f"  case {sid}")
        if sid in t.no_move:
            lines.append(f"    error('{name}:nomove', '{_NO_MOVE_MESSAGE}');")
            continue
        lines.append(f"    next = {m(t.expect[sid] or '')};")
    lines.append("end")
    lines.append("end")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- all at once


def export_files(C, *, matlab=None, json=None, python=None) -> list[Path]:
    """Write the exports asked for (a path each, or None): every name and path
    is checked and every text built before the first file is written.

    Returns the paths written, in the order Matlab, JSON, Python.
    """
    return write_checked((matlab, lambda: _matlab_source(C, matlab, None)), (json, lambda: _json_source(C, json)[1]),
                         (python, lambda: _python_source(C, python)))


def write_checked(*exports: tuple[Any, Callable[[], str]]) -> list[Path]:
    """Write the ``(path, build)`` pairs whose path is not None: every ``build()``
    (which checks its path and names) runs before the first file is written, so
    a bad one writes nothing.  Returns the paths written, in order."""
    texts = [(path, build()) for path, build in exports if path is not None]
    return [write_text(path, text) for path, text in texts]
