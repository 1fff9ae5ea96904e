"""The team control automaton written out: JSON, a Python module, a Matlab/Octave function.

The format is ``quadlab-team-control-automaton-1``: states ``0`` (the start:
every vehicle observes its initial region) and one per reachable controller
state; each state has its ``move`` (per vehicle, its next region or ``None``
for hold; ``None`` for the whole move once the mission is accepted) and, per
round's observations, the next state.  A round's observations are written
``q1=base,q2=rwd3``: the vehicles that arrive, in team order.

The same rules as :mod:`quadlab.controller.exports` keep input text out of code
(they share its helpers): comments are :func:`plain_text`, Python values
:func:`ascii` literals, Matlab strings :func:`_matlab_string`, the Matlab
function name :func:`check_matlab_name`.

Examples
--------
>>> from quadlab import synthesize
>>> C = synthesize("data/surveillance.yaml", team="q1@r5,q2@r3").control_automaton
>>> ns = {}
>>> exec(export_team_python(C), ns)
>>> ns["next_round"]("q1=base,q2=rwd3")
{'q1': 'r1', 'q2': None}
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

from quadlab.controller.exports import (
    PYTHON_RESET,
    UnrealizableError,
    _matlab_string,
    check_matlab_name,
    check_matlab_path,
    check_module_path,
    export_number,
    json_text,
    plain_text,
    write_checked,
    written,
)
from quadlab.io.writing import check_output_path

__all__ = ["TEAM_FORMAT", "export_team_files", "export_team_json", "export_team_matlab", "export_team_python", "team_table"]

TEAM_FORMAT = "quadlab-team-control-automaton-1"


@dataclass(frozen=True)
class _Table:
    formula: str
    vehicles: tuple[str, ...]
    worst_case: float
    cost: str
    moves: dict  # id -> {vehicle: region or None} or None (accepted); 0: the start (None)
    transitions: dict  # id -> {"q1=p,q2=p'": id}
    initial_regions: dict
    memory: dict | None = None  # a persistent machine's: id -> its memory (None: a co-safe machine)
    optimise: str | None = None
    memory_size: int = 0

    @property
    def what(self) -> str:
        return "Worst case" if self.memory is None else "Worst-case gap"


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _persistent_table(C) -> _Table:
    """A persistent team machine's table (:class:`~quadlab.controller.persistent_control.PersistentControlAutomaton`
    with its team): its states, each with its memory; no state ends the run."""
    data = C.table()
    rows = data["states"]
    return _Table(C.formula, C.team.vehicles, float(C.worst_case_gap), C.team.structure.cost,
                  {0: None, **{r["id"]: r["next_region"] for r in rows}},
                  {0: dict(data["initial"]["on_observation"]), **{r["id"]: dict(r["on_observation"]) for r in rows}},
                  dict(data["initial_region"]), {0: int(C.strategy.initial_memory), **{r["id"]: r["memory"] for r in rows}},
                  None if C.pi is None else str(C.pi), int(C.memory_size))


def team_table(C) -> _Table:
    """The reachable states of the team automaton, numbered breadth first (0: the start)."""
    t = _CACHE.get(C)
    if t is not None:
        return t
    if getattr(C, "team", None) is not None:  # a persistent machine speaking the team's vocabulary
        t = _CACHE[C] = _persistent_table(C)
        return t
    S = C.structure
    formula = C.product.fsa.formula
    if not C.policy.realizable and C.policy.objective.needs_guarantee:
        raise UnrealizableError(f"the mission {ascii(formula)} is not realizable (J* = infinity): no controller is exported")
    vehicles = C.vehicles
    ids: dict = {}
    moves: dict = {0: None}
    transitions: dict = {0: {}}
    todo = []

    def state(k, places, where):
        key = (k, places)
        if key not in ids:
            ids[key] = len(ids) + 1
            moves[ids[key]] = C.output(k, places)
            todo.append((k, places, where))
        return ids[key]

    where0 = dict(C.initial_regions)
    for key, k, places, where in C.start_rounds():
        transitions[0][key] = state(k, places, where)
    while todo:
        k, places, where = todo.pop(0)
        sid = ids[(k, places)]
        transitions[sid] = {}
        step = C.next_round(k, places, where)
        if step is None:
            continue
        transitions[sid] = {key: state(k2, p2, w2) for key, k2, p2, w2 in C.rounds_after(step[0], places, where)}
    t = _Table(formula, vehicles, float(C.policy.worst_case), S.cost, moves, transitions, where0)
    _CACHE[C] = t
    return t


def export_team_json(C, path=None) -> dict:
    """The team automaton as data: ``format``, ``formula``, ``vehicles``, ``initial_regions``,
    ``cost``, ``worst_case`` and ``states`` (``id``, ``move``, ``on_observations``).  A persistent
    mission's machine adds ``mission_class``, ``optimise``, ``worst_case_gap`` (= ``worst_case``,
    in the team's cost) and ``memory_size``, and each state its ``memory``."""
    data, text = _json_source(C, path)
    written(path, text)
    return data


def _json_source(C, path):
    if path is not None:
        check_output_path(path)
    t = team_table(C)
    objective = C.objective if t.memory is not None else C.policy.objective
    data = {"format": TEAM_FORMAT, "formula": t.formula, "vehicles": list(t.vehicles), "initial_regions": t.initial_regions,
            "cost": t.cost, "objective": objective.name, "worst_case": export_number(t.worst_case),
            "states": [{"id": s, "move": t.moves[s], "on_observations": t.transitions[s]} for s in sorted(t.moves)]}
    if t.memory is not None:
        data.update({"mission_class": "persistent", "optimise": t.optimise, "worst_case_gap": export_number(t.worst_case),
                     "memory_size": t.memory_size})
        for row in data["states"]:
            row["memory"] = t.memory[row["id"]]
    return data, json_text(data)


_PYTHON = '''"""Team control automaton exported by quadlab.

Call ``next_round(observations)`` with a round's observations, written
``"q1=base,q2=rwd3"`` (the vehicles that arrived, in team order; the first call:
every vehicle at its initial region).  It returns, per vehicle, the region to
fly to next or None to hold; None once the mission is accepted.  ``reset()``
starts over.  No quadlab is needed to run it.
"""

# Mission: {comment_mission}
# {what} ({cost}): {worst} m

MISSION = {mission}
VEHICLES = {vehicles}
INITIAL_REGIONS = {initial}
WORST_CASE = {worst}
# state -> a round's observations -> next state (0 is the start)
TRANSITIONS = {transitions}
# state -> per vehicle, its next region (None: hold); None: the mission is accepted
MOVES = {moves}

''' + PYTHON_RESET + '''

def next_round(observations):
    global _state
    options = TRANSITIONS[_state]
    if not options:
        raise ValueError("the mission is already accepted; call reset()")
    if observations not in options:
        raise ValueError(f"expected one of {{', '.join(options)}}, got {{observations!r}}")
    _state = options[observations]
    return MOVES[_state]
'''


def export_team_python(C, path=None) -> str:
    """A self-contained Python module with ``reset()`` and ``next_round(observations)``."""
    if path is not None:
        check_module_path(path)
    return written(path, _python_source(C))


def _python_source(C) -> str:
    t = team_table(C)
    return _PYTHON.format(comment_mission=plain_text(t.formula), what=t.what, cost=t.cost, worst=ascii(export_number(t.worst_case)),
                          mission=ascii(t.formula), vehicles=ascii(t.vehicles), initial=ascii(t.initial_regions),
                          transitions=ascii(t.transitions), moves=ascii(t.moves))


def export_team_matlab(C, path=None, name: str | None = None) -> str:
    """A Matlab/Octave function ``next = NAME(observations)``: ``observations`` is a
    round's text (``'q1=base,q2=rwd3'``); ``next`` a cell array with each vehicle's
    next region in team order (``''``: hold), ``{}`` once the mission is accepted;
    ``NAME('reset')`` starts over."""
    if path is not None:
        name = check_matlab_path(path, name)
    return written(path, _matlab_source(C, check_matlab_name("quadlab_team_policy" if name is None else name)))


def _matlab_source(C, name: str) -> str:
    t = team_table(C)
    m = _matlab_string
    lines = [
        f"function next = {name}(observations)",
        f"% {name.upper()} team control automaton exported by quadlab.",
        f"%   next = {name}(observations) takes a round's observations, e.g. 'q1=base,q2=rwd3',",
        "%   and returns each vehicle's next region in team order ('' to hold), {} once accepted.",
        f"%   {name}('reset') starts over.",
        f"%   Vehicles: {plain_text(', '.join(t.vehicles))}",
        f"%   Mission: {plain_text(t.formula)}",
        f"%   {t.what} ({t.cost}): {export_number(t.worst_case)} m",
        "persistent state",
        "if isempty(state)",
        "  state = 0;",
        "end",
        "if strcmp(observations, 'reset')",
        "  state = 0;",
        "  next = {};",
        "  return",
        "end",
        "switch state",
    ]
    for sid in sorted(t.moves):
        lines.append(f"  case {sid}")
        if not t.transitions[sid]:
            lines.append(f"    error('{name}:accepted', 'the mission is already accepted; call {name}(''reset'')');")
            continue
        lines.append("    switch observations")
        for obs, nxt in t.transitions[sid].items():
            lines += [f"      case {m(obs)}", f"        state = {int(nxt)};"]
        lines.append("      otherwise")
        lines.append(f"        error('{name}:observation', 'expected one of %s, got %s', {m(' or '.join(t.transitions[sid]))}, observations);")
        lines.append("    end")
    lines.append("end")
    lines.append("switch state")
    for sid in sorted(t.moves):
        if sid == 0:
            continue
        move = t.moves[sid]
        cells = "{}" if move is None else "{" + ", ".join(m(move[v] or "") for v in t.vehicles) + "}"
        lines += [f"  case {sid}", f"    next = {cells};"]
    lines += ["end", "end"]
    return "\n".join(lines) + "\n"


def export_team_files(C, *, matlab=None, json=None, python=None) -> list:
    """Write the exports asked for; every name and text is checked and built before the first write."""
    def python_text() -> str:
        check_module_path(python)
        return _python_source(C)

    return write_checked((matlab, lambda: _matlab_source(C, check_matlab_path(matlab, None))),
                         (json, lambda: _json_source(C, json)[1]), (python, python_text))
