"""Checking a persistent control automaton without its solver: :func:`verify_persistent`.

The machine (:class:`~quadlab.controller.persistent_control.PersistentControlAutomaton`)
is run against every behaviour of the environment on ``C x T``, the observations
read by the Büchi automaton itself: every reachable cycle must visit every
acceptance set, the rejecting sink is never reached, and the worst-case gap is
the longest path free of the optimising proposition (infinite if a cycle is).
``verify_persistent`` and :class:`PersistentVerification` are importable from
:mod:`quadlab.controller.persistent_control` too.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from quadlab.errors import InputError
from quadlab.spec.scltl import holds_on_letter

if TYPE_CHECKING:  # pragma: no cover
    from quadlab.controller.persistent_control import PersistentControlAutomaton

__all__ = ["PersistentVerification", "verify_persistent"]


@dataclass(frozen=True)
class PersistentVerification:
    """:func:`verify_persistent`: the worst-case gap over every behaviour, and
    whether every reachable cycle of ``C x T`` satisfies the acceptance."""

    nodes: int
    worst_case_gap: float
    all_cycles_accepted: bool
    failures: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return self.all_cycles_accepted and not self.failures


def _has_cycle(nodes: list, succ: dict) -> bool:
    """Whether the subgraph induced by ``nodes`` has a cycle (Kahn's algorithm)."""
    inside = set(nodes)
    indeg = {u: 0 for u in nodes}
    for u in nodes:
        for v, _ in succ[u]:
            if v in inside:
                indeg[v] += 1
    queue = deque(u for u in nodes if indeg[u] == 0)
    done = 0
    while queue:
        u = queue.popleft()
        done += 1
        for v, _ in succ[u]:
            if v in inside:
                indeg[v] -= 1
                if indeg[v] == 0:
                    queue.append(v)
    return done < len(nodes)


def verify_persistent(C: PersistentControlAutomaton, buchi=None, pi=None, weight=None) -> PersistentVerification:
    """Check ``C`` on ``C x T``, reading the observations with the Büchi automaton itself.

    Nodes are (C state, Büchi state); every property ``T`` lets a region show
    is followed.  The worst-case gap is the longest pi-free path (infinite if a
    pi-free cycle is reachable); every reachable cycle must visit every
    acceptance set (for each set, the nodes outside it have no cycle) and the
    sink is never reached.
    """
    B = buchi if buchi is not None else C.product.fsa
    pi = pi if pi is not None else C.pi
    failures: list[str] = []
    start = []
    succ: dict = {}
    letter_of: dict = {}
    queue: deque = deque()
    for c, letter in _first_observations(C):
        node = (c, B.step(B.initial, letter))
        letter_of[node] = letter
        start.append(node)
        queue.append(node)
    moves = _team_moves(C, weight) if C.team is not None else _single_moves(C, weight)
    while queue:
        u = queue.popleft()
        if u in succ:
            continue
        c, b = u
        if b == B.sink:
            failures.append(f"the run reaches the automaton's rejecting sink at C state {c}")
        r = C.row(c)
        succ[u] = []
        if r["next_region"] is None:
            failures.append(f"the policy has no move from C state {c} at {r['region']}")
            continue
        for c2, letter, w in moves(r):
            v = (c2, B.step(b, letter))
            letter_of[v] = letter
            succ[u].append((v, w))
            queue.append(v)
    nodes = list(succ)
    ok = True
    for i, F in enumerate(B.acceptance_sets):
        if _has_cycle([u for u in nodes if u[1] not in F], succ):
            ok = False
            failures.append(f"a reachable cycle never visits acceptance set {i} ({B.set_names[i]})")
    gap = _longest_pi_free(nodes, start, succ, {u: pi is not None and holds_on_letter(pi, letter_of[u]) for u in nodes})
    return PersistentVerification(len(nodes), gap, ok, tuple(failures[:20]))


def _first_observations(C: PersistentControlAutomaton):
    """Every first observation the environment can give: ``(C state, letter)``."""
    if C.team is not None:
        return [(c, C.letter(text)) for text, c in C.options(0).items()]
    return [(C.delta(0, C.initial_region, p), frozenset((p,))) for p in C.possible_observations(C.initial_region)]  # type: ignore[arg-type]


def _single_moves(C: PersistentControlAutomaton, weight):
    """From a row of ``C``: every property ``T`` lets the next region show, with ``T``'s weight."""
    ts = C.product.ts
    weight = weight if weight is not None else (lambda a, b: ts.weight((a, b)))

    def moves(r):
        w = weight(r["region"], r["next_region"])
        return [(C.delta(r["id"], r["next_region"], p), frozenset((p,)), w) for p in C.possible_observations(r["next_region"])]

    return moves


def _team_moves(C: PersistentControlAutomaton, weight):
    """From a row of a team's ``C``: every round of observations of the vehicles that arrive
    (each property its region shows), with ``weight(where, move)`` (default: the row's)."""
    from quadlab.controller.team_control import round_key

    shows = C.team.structure.region_properties

    def moves(r):
        where, move = r["region"], r["next_region"]
        w = r["weight"] if weight is None else weight(where, move)
        arriving = [v for v in C.team.vehicles if move[v] is not None]
        out = []
        for combo in itertools.product(*(shows[move[v]] for v in arriving)):
            obs = dict(zip(arriving, combo))
            text = round_key(obs, arriving)
            if text not in r["on_observation"]:
                raise InputError(f"C state {r['id']}: no successor for the round {text}")
            out.append((r["on_observation"][text], C.letter(obs), w))
        return out

    return moves


def _longest_pi_free(nodes, start, succ, is_pi) -> float:
    """The longest distance from the start or a pi-node to the next pi-node."""
    free = [u for u in nodes if not is_pi[u]]
    if _has_cycle(free, succ):
        return math.inf
    seg: dict = {}
    for root in free:  # iterative post-order DFS over the pi-free DAG
        if root in seg:
            continue
        stack = [(root, False)]
        while stack:
            u, ready = stack.pop()
            if u in seg:
                continue
            if not ready:
                stack.append((u, True))
                stack.extend((v, False) for v, _ in succ[u] if not is_pi[v] and v not in seg)
                continue
            seg[u] = max((w + (0.0 if is_pi[v] else seg[v]) for v, w in succ[u]), default=-math.inf)

    def out(u):
        return max((w + (0.0 if is_pi[v] else seg[v]) for v, w in succ[u]), default=-math.inf)

    worst = max((0.0 if is_pi[u] else seg[u] for u in start), default=math.inf)
    for u in nodes:
        if is_pi[u]:
            worst = max(worst, out(u))
    return float(np.float64(worst))
