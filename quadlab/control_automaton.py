"""The control automaton ``C`` that runs the policy online (paper, Def. III.4).

``C = (Q_C, q_C^init, Sigma_C, delta_C, psi_C)``: its states are the product
states plus a fresh initial state; it reads what the quadrotor senses, a state
``(region, property)`` of ``T``, moves along the product and outputs the action
``mu_P*(q_C)``, i.e. the next region to fly to.

:class:`ControlAutomaton` is that machine with a small online interface
(``reset``, ``step``); :func:`verify` enumerates every behaviour of the
environment under it; :func:`export_matlab`, :func:`export_json` and
:func:`export_python` write it out (the paper exported a Matlab function).

Examples
--------
>>> from quadlab import synthesize
>>> C = synthesize("data/surveillance.yaml").control_automaton
>>> C.step("r5", "base")
'r1'
>>> C.step("r1", "rwd1")
'r5'
>>> C.step("r5", "base") is None, C.accepted, C.distance
(True, True, 3.0)
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .policy import Policy

__all__ = ["ControlAutomaton", "ObservationError", "Verification", "export_json", "export_matlab", "export_python", "verify"]

INITIAL = -1  # q_C^init


class ObservationError(ValueError):
    """An observation that the control automaton cannot accept."""


class ControlAutomaton:
    """Def. III.4: the policy ``mu_T*`` on ``T`` as an automaton.

    States are product-state indices, and ``INITIAL`` (-1) for ``q_C^init``.
    ``step(region, observation)`` feeds the property sensed at the current
    region (the initial region first) and returns the next region, or ``None``
    once the mission is accepted.
    """

    def __init__(self, policy: Policy):
        self.policy = policy
        self.product = P = policy.product
        self.ts = P.ts
        self.initial_region = self.ts.initial[0][0] if self.ts.initial else None
        self._init_by_ts = {int(P.state_ts[k]): int(k) for k in P.initial}
        self.reset()

    # ------------------------------------------------------------------ Def. III.4
    def delta(self, q_c: int, q_t: tuple[str, str]) -> int:
        """``delta_C(q_C, q_T')``: the next state on reading the sensed state ``q_T'``."""
        region, prop = q_t
        t = self.ts.state_index.get((region, prop))
        if q_c == INITIAL:
            if region != self.initial_region:
                raise ObservationError(f"the mission starts at {self.initial_region}, not at {region}")
            if t is None or t not in self._init_by_ts:
                raise ObservationError(self._cannot_show(region, prop))
            return self._init_by_ts[t]
        slot = int(self.policy.slot[q_c])
        if slot < 0:
            raise ObservationError("the mission is already accepted; reset() to fly it again")
        target = self.product.action(slot)[1]
        if region != target:
            raise ObservationError(f"the policy sent the quadrotor to {target}, but it reports being at {region}")
        if t is None:
            raise ObservationError(self._cannot_show(region, prop))
        for q2 in self.product.post(slot):
            if int(self.product.state_ts[q2]) == t:
                return int(q2)
        raise ObservationError(self._cannot_show(region, prop))  # pragma: no cover - T has every pair

    def output(self, q_c: int) -> tuple[str, str] | None:
        """``psi_C(q_C) = mu_P*(q_C)``: the action, undefined (None) at ``q_C^init``
        and at final states."""
        return None if q_c == INITIAL else self.policy.action(q_c)

    # ------------------------------------------------------------------ online use
    def reset(self) -> None:
        self.state = INITIAL
        self.distance = 0.0
        self.history: list[tuple[str, str]] = []

    @property
    def accepted(self) -> bool:
        return self.state != INITIAL and bool(self.product.final[self.state])

    @property
    def guaranteed(self) -> float:
        """Worst-case distance still to fly from the current state."""
        if self.state == INITIAL:
            return self.policy.worst_case
        return float(self.policy.values[self.state])

    def possible_observations(self, region: str) -> tuple[str, ...]:
        k = self.ts.regions.index(region)
        return tuple(self.ts.states[s][1] for s in self.ts.region_states[k])

    def step(self, region: str, observation: str) -> str | None:
        """Read the property sensed at ``region``; return the next region to fly
        to, or ``None`` when the mission is accepted."""
        q2 = self.delta(self.state, (region, observation))
        if self.state != INITIAL:
            self.distance += float(self.product.slot_weight[self.policy.slot[self.state]])
        self.state = q2
        self.history.append((region, observation))
        action = self.output(q2)
        return None if action is None else action[1]

    def worst_observation(self, region: str) -> str:
        """The adversary: the property ``region`` should show now, the one that
        leaves the largest guaranteed distance (ties: the earlier property)."""
        options = self.possible_observations(region)
        best, worst = None, -math.inf
        for p in options:
            q2 = self.delta(self.state, (region, p))
            v = float(self.policy.values[q2])
            if v > worst + 1e-9:
                best, worst = p, v
        return best

    def next_region(self) -> str | None:
        a = self.output(self.state)
        return None if a is None else a[1]

    def _cannot_show(self, region: str, prop: str) -> str:
        if region not in self.ts.regions:
            return f"unknown region {region!r}; regions are {', '.join(self.ts.regions)}"
        return f"region {region} cannot show {prop!r}; it shows one of {', '.join(self.possible_observations(region))}"

    # ------------------------------------------------------------------ structure
    def reachable_states(self) -> list[int]:
        """Product states the automaton can visit under the policy (BFS from the
        initial states), in discovery order."""
        P = self.product
        seen = {int(k): None for k in P.initial}
        queue = list(seen)
        while queue:
            q = queue.pop(0)
            s = int(self.policy.slot[q])
            if s < 0:
                continue
            for q2 in P.post(s):
                q2 = int(q2)
                if q2 not in seen:
                    seen[q2] = None
                    queue.append(q2)
        return list(seen)

    def table(self) -> dict:
        """The automaton restricted to the states it can visit, as plain data."""
        P = self.product
        states = self.reachable_states()
        number = {q: k + 1 for k, q in enumerate(states)}  # 0 is q_C^init
        rows = []
        for q in states:
            (region, prop), qa = P.state(q)
            s = int(self.policy.slot[q])
            nxt = {}
            if s >= 0:
                for q2 in P.post(s):
                    nxt[P.state(int(q2))[0][1]] = number[int(q2)]
            rows.append(
                {
                    "id": number[q],
                    "region": region,
                    "observation": prop,
                    "automaton_state": qa,
                    "final": bool(P.final[q]),
                    "next_region": None if s < 0 else P.action(s)[1],
                    "worst_case_to_go": None if not np.isfinite(self.policy.values[q]) else float(self.policy.values[q]),
                    "on_observation": nxt,
                }
            )
        init = {P.state(int(q))[0][1]: number[int(q)] for q in P.initial}
        return {"initial_region": self.initial_region, "initial": {"id": 0, "on_observation": init}, "states": rows}


# --------------------------------------------------------------------------- verification


@dataclass(frozen=True)
class Verification:
    """Result of :func:`verify`: every behaviour of the environment under the policy."""

    runs: int
    all_accepted: bool
    worst_distance: float
    worst_run: tuple[tuple[str, str], ...]
    bound: float
    failures: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return self.all_accepted and self.worst_distance <= self.bound + 1e-9


def verify(C: ControlAutomaton, fsa=None, weight=None, max_runs: int = 1_000_000) -> Verification:
    """Enumerate every behaviour of the environment under the control automaton.

    Each run starts with every property the initial region may show, follows
    the region the automaton outputs and branches on every property that region
    may show, until the automaton accepts.  Independently of the product, each
    run's word is checked on the automaton ``fsa`` (default: the policy's) and
    its length is summed from ``weight(a, b)`` (default: the transition system's
    weights).  A run that revisits a (region, property, automaton state) triple
    before accepting would loop forever and is a failure.
    """
    fsa = fsa if fsa is not None else C.product.fsa
    ts = C.ts
    weight = weight if weight is not None else (lambda a, b: ts.weight((a, b)))
    failures: list[str] = []
    worst, worst_run, runs = -math.inf, (), 0
    bound = C.policy.worst_case

    def explore(state_c: int, qa: int, region: str, word: list, dist: float, seen: frozenset):
        nonlocal worst, worst_run, runs
        for prop in C.possible_observations(region):
            if runs >= max_runs:
                return
            q_c2 = C.delta(state_c, (region, prop))
            action = C.output(q_c2)
            nxt = None if action is None else action[1]
            qa2 = fsa.step(qa, frozenset({prop}))
            w2 = word + [(region, prop)]
            key = (region, prop, qa2)
            if fsa.is_accepting(qa2):
                runs += 1
                if nxt is not None:
                    failures.append(f"automaton accepts but the policy goes on: {w2}")
                if dist > worst:
                    worst, worst_run = dist, tuple(w2)
                if dist > bound + 1e-9:
                    failures.append(f"run longer than J* ({dist:.6f} > {bound:.6f}): {w2}")
                continue
            if nxt is None:
                runs += 1
                failures.append(f"policy stops before acceptance: {w2}")
                continue
            if key in seen:
                runs += 1
                failures.append(f"run can loop forever: {w2}")
                continue
            explore(q_c2, qa2, nxt, w2, dist + weight(region, nxt), seen | {key})

    if C.initial_region is not None:
        explore(INITIAL, fsa.initial, C.initial_region, [], 0.0, frozenset())
    return Verification(runs, not failures, worst, worst_run, bound, tuple(failures[:20]))


# --------------------------------------------------------------------------- exports


def export_json(C: ControlAutomaton, path: str | Path | None = None) -> dict:
    """The control automaton as JSON (written to ``path`` if given)."""
    data = {"format": "quadlab-control-automaton-1", "formula": C.product.fsa.formula, "worst_case_distance": _num(C.policy.worst_case)}
    data.update(C.table())
    if path is not None:
        _write_atomically(path, json.dumps(data, indent=2) + "\n")
    return data


def _num(x: float):
    return None if not math.isfinite(x) else round(float(x), 9)


def export_python(C: ControlAutomaton, path: str | Path | None = None) -> str:
    """A self-contained Python module with ``reset()`` and
    ``next_region(region, observation)`` (no quadlab needed to run it)."""
    t = C.table()
    trans = {0: t["initial"]["on_observation"]}
    out = {0: None}
    for row in t["states"]:
        trans[row["id"]] = row["on_observation"]
        out[row["id"]] = row["next_region"]
    src = f'''"""Control automaton exported by quadlab (Def. III.4 of Ulusoy et al., ICRA 2013).

Mission: {C.product.fsa.formula}
Worst-case distance: {_num(C.policy.worst_case)} m

Call ``next_region(region, observation)`` with the property observed at the
current region (the initial region {t["initial_region"]!r} first); it returns the
region to fly to next, or None when the mission is accepted. ``reset()`` starts over.
"""

INITIAL_REGION = {t["initial_region"]!r}
# state -> observation -> next state
TRANSITIONS = {trans!r}
# state -> region to fly to, where the next observation is expected (None: mission accepted)
OUTPUT = {out!r}

_state = 0


def reset():
    global _state
    _state = 0


def next_region(region, observation):
    global _state
    if _state != 0 and OUTPUT[_state] is None:
        raise ValueError("the mission is already accepted; call reset()")
    expected = INITIAL_REGION if _state == 0 else OUTPUT[_state]
    if region != expected:
        raise ValueError(f"expected an observation at {{expected}}, got one at {{region}}")
    options = TRANSITIONS[_state]
    if observation not in options:
        raise ValueError(f"region {{region}} cannot show {{observation!r}}; it shows one of {{', '.join(options)}}")
    _state = options[observation]
    return OUTPUT[_state]
'''
    if path is not None:
        _write_atomically(path, src)
    return src


def export_matlab(C: ControlAutomaton, path: str | Path | None = None, name: str | None = None) -> str:
    """A Matlab/Octave function ``next = NAME(region, observation)`` that keeps
    the automaton state between calls (``NAME('reset')`` starts over), as the
    paper exported its policy.  ``next`` is ``''`` once the mission is accepted."""
    if name is None:
        name = Path(path).stem if path is not None else "quadlab_policy"
    if not name.isidentifier():
        raise ValueError(f"{name!r} is not a valid Matlab function name (use letters, digits and _)")
    t = C.table()
    rows = t["states"]
    ids = [0] + [r["id"] for r in rows]
    expected = {0: t["initial_region"]}
    output = {0: ""}
    trans = {0: t["initial"]["on_observation"]}
    for r in rows:
        expected[r["id"]] = r["next_region"] or ""
        output[r["id"]] = r["next_region"] or ""
        trans[r["id"]] = r["on_observation"]
    lines = [
        f"function next = {name}(region, observation)",
        f"% {name.upper()} control automaton exported by quadlab (Def. III.4, Ulusoy et al., ICRA 2013).",
        f"%   next = {name}(region, observation) returns the region to fly to next,",
        "%   given the property observed at the current region (the initial region first);",
        "%   it returns '' once the mission is accepted.",
        f"%   {name}('reset') starts over.",
        f"%   Mission: {C.product.fsa.formula}",
        f"%   Worst-case distance: {_num(C.policy.worst_case)} m",
        "persistent state",
        "if isempty(state)",
        "  state = 0;",
        "end",
        "if nargin == 1 && strcmp(region, 'reset')",
        "  state = 0;",
        "  next = '';",
        "  return",
        "end",
        "switch state",
    ]
    for sid in ids:
        lines.append(f"  case {sid}")
        if sid != 0 and not trans[sid]:
            lines.append(f"    error('{name}:accepted', 'the mission is already accepted; call {name}(''reset'')');")
            continue
        lines.append(f"    if ~strcmp(region, '{expected[sid]}')")
        lines.append(f"      error('{name}:region', 'expected an observation at {expected[sid]}, got one at %s', region);")
        lines.append("    end")
        lines.append("    switch observation")
        for obs, nxt in trans[sid].items():
            lines.append(f"      case '{obs}'")
            lines.append(f"        state = {nxt};")
        allowed = ", ".join(trans[sid])
        lines.append("      otherwise")
        lines.append(f"        error('{name}:observation', 'region %s cannot show %s; it shows one of {allowed}', region, observation);")
        lines.append("    end")
    lines.append("end")
    lines.append("switch state")
    for sid in ids[1:]:
        lines.append(f"  case {sid}")
        lines.append(f"    next = '{output[sid]}';")
    lines.append("end")
    lines.append("end")
    src = "\n".join(lines) + "\n"
    if path is not None:
        _write_atomically(path, src)
    return src


def _write_atomically(path, text: str) -> None:
    """Write via a temporary file so a failure never leaves a half-written file."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
