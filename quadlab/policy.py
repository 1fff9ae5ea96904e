"""Optimal satisfying control policies on the product (paper, Sec. III-B).

The policy ``mu_P*`` minimises, over the quadrotor's choices, the worst case over
the environment's choices of the distance flown until a final state of ``P`` is
reached.  :func:`value_iteration` is the paper's algorithm as written:

* ``J^0(q, a) = 0`` on final states and ``infinity`` elsewhere;
* ``J^k(q, a) = max_{q' in Post(q, a)} w_P(q, a, q') + J^{k-1}(q', mu^{k-1}(q'))``;
* ``mu^k(q) = argmin_a J^k(q, a)``, stopping when the largest change of
  ``J^k(q, mu^k(q))`` is at most ``thr``.

:func:`solve_exact` computes the same values independently with a Dijkstra-like
algorithm for min-max reachability with positive weights (Knuth's generalisation
of Dijkstra's algorithm to AND-OR graphs): a state is settled when the cheapest
action whose successors are all settled is known.  The tests check that both
agree on every state.

An unrealizable mission (infinite worst case) is an answer: :attr:`Policy.realizable`
is false and :func:`witness` gives the environment behaviour that defeats every
policy.

Examples
--------
>>> from quadlab import synthesize
>>> s = synthesize("data/surveillance.yaml")
>>> round(s.policy.worst_case, 3)
9.631
>>> s.policy.action(s.product.initial[0])
('r5', 'r1')
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .product import ProductAutomaton
from .structure import TransitionStructure, ranges

__all__ = ["Policy", "Witness", "solve_exact", "value_iteration", "witness"]

#: Two costs closer than this (m) are a tie; ties go to the earlier target region.
TIE = 1e-9


@dataclass(frozen=True)
class Policy:
    """A stationary policy ``mu_P`` on a product with its costs.

    Attributes
    ----------
    product : the product automaton.
    values : ``J(q, mu(q))`` per product state (``inf`` where no policy
        guarantees the mission from ``q``).
    slot : the chosen action slot per state (``-1`` for final states and states
        without actions; where ``J = inf`` every action is as bad and the first
        one is kept).
    iterations : the number of value-iteration sweeps (0 for the exact solver).
    history : per sweep, ``(max change, worst cost over the initial states)``.
    """

    product: ProductAutomaton
    values: np.ndarray = field(repr=False)
    slot: np.ndarray = field(repr=False)
    iterations: int = 0
    history: tuple[tuple[float, float], ...] = field(default=(), repr=False)
    method: str = "value iteration"

    @property
    def worst_case(self) -> float:
        """``J(mu_P) = max_{q in Q_P^init} J(q, mu(q))``: the guaranteed distance."""
        init = self.product.initial
        return float(self.values[init].max()) if len(init) else float("inf")

    @property
    def realizable(self) -> bool:
        return bool(np.isfinite(self.worst_case))

    def action(self, k: int) -> tuple[str, str] | None:
        """``mu_P(q)`` for product state index ``k`` (None at final states)."""
        s = int(self.slot[k])
        return None if s < 0 else self.product.action(s)


def _set_worst(P: TransitionStructure, V: np.ndarray, sets: np.ndarray | None = None) -> np.ndarray:
    """``max_{q' in set} V(q')`` for every successor set (or for ``sets``)."""
    if sets is None:
        if P.number_of_sets == 0:
            return np.zeros(0)
        return np.maximum.reduceat(V[P.set_succ], P.set_ptr[:-1])  # every set has a member
    size = P.set_size[sets]
    vals = V[P.set_succ[ranges(P.set_ptr[sets], size)]]
    return np.maximum.reduceat(vals, np.cumsum(size) - size) if len(vals) else np.zeros(0)


def _greedy(P: TransitionStructure, G: np.ndarray, states: np.ndarray):
    """For each of ``states``: the minimum slot cost ``J(q, a) = w + G[set]`` and the
    first slot within ``TIE`` of it (``inf`` and -1 for a state without slots)."""
    scnt = P.slot_ptr[states + 1] - P.slot_ptr[states]  # number of slots of each state
    best = np.full(len(states), np.inf)
    choice = np.full(len(states), -1, dtype=np.int64)
    has = scnt > 0
    if not has.any():
        return best, choice
    states, scnt = states[has], scnt[has]
    sidx = ranges(P.slot_ptr[states], scnt)  # their slots, state after state
    js = P.slot_weight[sidx] + G[P.slot_set[sidx]]  # J(q, a) of each of those slots
    starts = np.cumsum(scnt) - scnt  # where each state's slots start in sidx / js
    m = np.minimum.reduceat(js, starts)
    cand = np.flatnonzero(js <= np.repeat(m, scnt) + TIE)  # slots that tie with the best
    best[has] = m
    choice[has] = sidx[cand[np.searchsorted(cand, starts)]]  # the first of them per state
    return best, choice


def _check_iteration_args(thr, max_iterations) -> None:
    if isinstance(thr, bool) or not isinstance(thr, (int, float, np.integer, np.floating)) or not math.isfinite(thr) or thr < 0:
        raise InputError(f"thr must be a finite number >= 0, got {thr!r}")
    if max_iterations is not None and (
        isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1
    ):
        raise InputError(f"max_iterations must be a whole number >= 1, got {max_iterations!r}")


def value_iteration(P: ProductAutomaton, thr: float = 0.0, max_iterations: int | None = None) -> Policy:
    """The paper's value iteration on ``P`` (Sec. III-B), vectorised.

    Each sweep computes ``J^k`` from ``J^{k-1}`` for every state (Jacobi
    updates, as the paper writes it).  The worst successor value is computed
    once per successor set (slots share them).  A state none of whose slots
    leads to a set with a changed member keeps its value too, so after the
    first sweep only the states with a changed successor are recomputed: the
    iterates, the policy and the number of sweeps are those of the plain
    algorithm.

    Parameters
    ----------
    P : ProductAutomaton
    thr : float
        Stop when ``max_q |J^k(q, mu^k(q)) - J^{k-1}(q, mu^{k-1}(q))| <= thr``.
        With positive weights the values are exact after at most ``|Q_P|``
        sweeps, so the default 0 stops at the exact fixed point.
    max_iterations : int, optional
        Safety bound (default ``|Q_P| + 1``).

    Raises
    ------
    InputError
        ``thr`` not a finite number >= 0, or ``max_iterations`` not a whole number >= 1.
    """
    _check_iteration_args(thr, max_iterations)
    final = P.final
    init = P.initial
    n = P.number_of_states
    V = np.where(final, 0.0, np.inf)
    limit = max_iterations if max_iterations is not None else n + 1
    history = []

    def record(change):
        history.append((change, float(V[init].max()) if len(init) else float("inf")))

    # sweep 1 over everything
    G = _set_worst(P, V)
    best, choice = _greedy(P, G, np.arange(n))
    best[final] = 0.0
    diff = _change(best, V)
    changed = np.flatnonzero(diff > 0)
    V = best
    k = 1
    record(float(diff.max()) if len(diff) else 0.0)
    if limit > 1 and history[-1][0] > thr:
        set_of, set_of_ptr = P.set_members_of()  # per state, the sets that contain it
        while k < limit:
            k += 1
            # the sets with a member that changed, their new worst values, and the
            # (non-final) states with a slot into one of them
            sets = np.unique(set_of[ranges(set_of_ptr[changed], set_of_ptr[changed + 1] - set_of_ptr[changed])])
            G[sets] = _set_worst(P, V, sets)
            touched = np.zeros(P.number_of_sets, dtype=bool)
            touched[sets] = True
            states = np.unique(P.slot_state[touched[P.slot_set]])
            states = states[~final[states]]
            m, c = _greedy(P, G, states)
            choice[states] = c
            d = _change(m, V[states])
            changed = states[d > 0]
            V[states] = m
            record(float(d.max()) if len(d) else 0.0)
            if history[-1][0] <= thr:
                break
    choice[final] = -1
    return Policy(P, V, choice, iterations=k, history=tuple(history), method="value iteration")


def _change(new: np.ndarray, old: np.ndarray) -> np.ndarray:
    """``|new - old|`` with ``inf - inf`` counted as no change."""
    both_inf = np.isinf(new) & np.isinf(old)
    with np.errstate(invalid="ignore"):
        return np.where(both_inf, 0.0, np.abs(new - old))


def solve_exact(P: ProductAutomaton) -> Policy:
    """Exact min-max reachability values by a Dijkstra-like algorithm.

    States are settled in increasing order of cost, starting from the final
    states at 0.  A successor set is settled once every one of its members is;
    its worst value is that of the member settled last (the largest).  Every
    slot into it then becomes available, at its weight plus that value; a state
    is settled by its cheapest available slot.  Requires positive weights.
    """
    n = P.number_of_states
    set_of, set_of_ptr = P.set_members_of()
    set_slots, set_slots_ptr = P.slots_of_set()
    set_of_l, set_of_ptr_l = set_of.tolist(), set_of_ptr.tolist()
    set_slots_l, set_slots_ptr_l = set_slots.tolist(), set_slots_ptr.tolist()
    pending = P.set_size.tolist()  # members of each set not settled yet
    weight = P.slot_weight.tolist()
    slot_state = P.slot_state.tolist()

    value = [float("inf")] * n
    chosen = [-1] * n
    done = [False] * n
    heap = [(0.0, -1, int(q)) for q in np.flatnonzero(P.final)]
    heapq.heapify(heap)
    while heap:
        v, s, q = heapq.heappop(heap)
        if done[q]:
            continue
        done[q] = True
        value[q] = v
        chosen[q] = s
        for e in range(set_of_ptr_l[q], set_of_ptr_l[q + 1]):
            j = set_of_l[e]
            pending[j] -= 1
            if pending[j] == 0:
                for slot in set_slots_l[set_slots_ptr_l[j] : set_slots_ptr_l[j + 1]]:
                    src = slot_state[slot]
                    if not done[src]:
                        heapq.heappush(heap, (v + weight[slot], slot, src))
    return Policy(P, np.array(value), np.array(chosen, dtype=np.int64), iterations=0, method="exact (Dijkstra-like)")


@dataclass(frozen=True)
class Witness:
    """Why no policy guarantees the mission: the environment's counter-strategy.

    ``losing`` marks the product states from which the environment can keep the
    mission from ever being accepted; from such a state every action has a
    successor that is losing again (``counter``: slot -> that successor), or the
    state has no action at all.
    """

    product: ProductAutomaton
    losing: np.ndarray = field(repr=False)
    counter: dict = field(repr=False)

    def describe(self, limit: int = 12) -> str:
        """A few lines a person can read: the losing initial states and, for
        each first move, the property that defeats it."""
        P = self.product
        lines = []
        for q in P.initial:
            if not self.losing[q]:
                continue
            (region, prop), qa = P.state(int(q))
            lines.append(f"if {region} shows {prop} at the start (automaton state {qa}):")
            slots = list(P.slots(int(q)))
            if not slots:
                lines.append(f"  {region} has no edge in E: the quadrotor cannot move")
            if P.fsa.sink is not None and qa == P.fsa.sink:
                lines.append("  the mission is already violated")
                continue
            for s in slots[:limit]:
                (r2, p2), qa2 = P.state(self.counter[s])
                note = "violates the mission" if P.fsa.sink is not None and qa2 == P.fsa.sink else "and so on"
                lines.append(f"  go to {r2}: the environment shows {p2} there ({note})")
            if len(slots) > limit:
                lines.append(f"  ... {len(slots) - limit} more actions")
        return "\n".join(lines)

    def play(self, policy_choice, start: int | None = None, max_steps: int = 50) -> list:
        """A run of ``max_steps`` against a policy (``state -> slot``) in which
        the environment follows the counter-strategy; it never reaches a final state."""
        P = self.product
        q = int(start if start is not None else next(int(i) for i in P.initial if self.losing[i]))
        run = [P.state(q)]
        for _ in range(max_steps):
            s = policy_choice(q)
            if s is None or s < 0:
                break
            q = self.counter[s]
            run.append(P.state(q))
        return run


def witness(policy: Policy) -> Witness:
    """The environment's counter-strategy on the states where ``J = inf``."""
    P = policy.product
    losing = ~np.isfinite(policy.values)
    counter = {}
    for q in np.flatnonzero(losing):
        for s in P.slots(int(q)):
            succ = P.post(s)
            bad = succ[losing[succ]]
            counter[s] = int(bad[0]) if len(bad) else int(succ[0])
    return Witness(P, losing, counter)
