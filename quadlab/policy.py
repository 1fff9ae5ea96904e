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
from dataclasses import dataclass, field

import numpy as np

from .product import ProductAutomaton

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


def _slot_costs(P: ProductAutomaton, V: np.ndarray) -> np.ndarray:
    """``J(q, a)`` for every slot given state values ``V``."""
    if len(P.slot_weight) == 0:
        return np.zeros(0)
    worst = np.maximum.reduceat(V[P.succ], P.succ_ptr[:-1])  # every slot has a successor
    return P.slot_weight + worst


def _reverse_index(P: ProductAutomaton):
    """``slot_state`` (the state of each slot) and, per state ``q``, the slots that
    have ``q`` as a successor: ``rev_slot[rev_ptr[q]:rev_ptr[q + 1]]``."""
    slot_state = np.repeat(np.arange(P.number_of_states), np.diff(P.slot_ptr))
    entry_slot = np.repeat(np.arange(len(P.slot_weight)), np.diff(P.succ_ptr))
    order = np.argsort(P.succ, kind="stable")
    rev_ptr = np.searchsorted(P.succ[order], np.arange(P.number_of_states + 1))
    return slot_state, entry_slot[order], rev_ptr


def _greedy(P: ProductAutomaton, J: np.ndarray):
    """Per state the minimum slot cost and the first slot within ``TIE`` of it."""
    n = P.number_of_states
    counts = np.diff(P.slot_ptr)
    has = counts > 0
    best = np.full(n, np.inf)
    choice = np.full(n, -1, dtype=np.int64)
    if len(J):
        starts = P.slot_ptr[:-1][has]
        best[has] = np.minimum.reduceat(J, starts)
        per_slot_best = np.repeat(best, counts)
        cand = np.flatnonzero(J <= per_slot_best + TIE)
        choice[has] = cand[np.searchsorted(cand, starts)]
    return best, choice


def value_iteration(P: ProductAutomaton, thr: float = 0.0, max_iterations: int | None = None) -> Policy:
    """The paper's value iteration on ``P`` (Sec. III-B), vectorised.

    Each sweep computes ``J^k`` from ``J^{k-1}`` for every state (Jacobi
    updates, as the paper writes it).  A state whose successors all kept their
    value in the previous sweep keeps its value too, so after the first sweep
    only the states with a changed successor are recomputed: the iterates, the
    policy and the number of sweeps are those of the plain algorithm.

    Parameters
    ----------
    P : ProductAutomaton
    thr : float
        Stop when ``max_q |J^k(q, mu^k(q)) - J^{k-1}(q, mu^{k-1}(q))| <= thr``.
        With positive weights the values are exact after at most ``|Q_P|``
        sweeps, so the default 0 stops at the exact fixed point.
    max_iterations : int, optional
        Safety bound (default ``|Q_P| + 1``).
    """
    from .product import _ranges

    final = P.final
    init = P.initial
    V = np.where(final, 0.0, np.inf)
    limit = max_iterations if max_iterations is not None else P.number_of_states + 1
    history = []

    def record(change):
        history.append((change, float(V[init].max()) if len(init) else float("inf")))

    # sweep 1 over everything
    J = _slot_costs(P, V)
    best, choice = _greedy(P, J)
    best[final] = 0.0
    diff = _change(best, V)
    changed = np.flatnonzero(diff > 0)
    V = best
    k = 1
    record(float(diff.max()) if len(diff) else 0.0)
    if limit > 1 and history[-1][0] > thr:
        slot_state, rev_slot, rev_ptr = _reverse_index(P)
        while k < limit:
            k += 1
            # slots with a successor that changed, and their states
            slots = np.unique(rev_slot[_ranges(rev_ptr[changed], rev_ptr[changed + 1] - rev_ptr[changed])])
            cnt = P.succ_ptr[slots + 1] - P.succ_ptr[slots]
            vals = V[P.succ[_ranges(P.succ_ptr[slots], cnt)]]
            J[slots] = P.slot_weight[slots] + np.maximum.reduceat(vals, np.cumsum(cnt) - cnt)
            states = np.unique(slot_state[slots])
            states = states[~final[states]]
            scnt = P.slot_ptr[states + 1] - P.slot_ptr[states]
            sidx = _ranges(P.slot_ptr[states], scnt)
            js = J[sidx]
            starts = np.cumsum(scnt) - scnt
            m = np.minimum.reduceat(js, starts) if len(js) else np.zeros(0)
            cand = np.flatnonzero(js <= np.repeat(m, scnt) + TIE)
            choice[states] = sidx[cand[np.searchsorted(cand, starts)]] if len(states) else choice[states]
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
    states at 0.  An action slot becomes available once every one of its
    successors is settled; its cost is then its weight plus the cost of the
    successor settled last (the largest).  A state is settled by its cheapest
    available slot.  Requires positive weights.
    """
    n = P.number_of_states
    slot_state, rev_slots, rev_ptr = _reverse_index(P)
    pending = np.diff(P.succ_ptr).astype(np.int64)
    rev_slots_l = rev_slots.tolist()
    rev_ptr_l = rev_ptr.tolist()
    weight = P.slot_weight.tolist()
    slot_state_l = slot_state.tolist()
    pending_l = pending.tolist()
    final = P.final

    value = [float("inf")] * n
    chosen = [-1] * n
    done = [False] * n
    heap = [(0.0, -1, int(q)) for q in np.flatnonzero(final)]
    heapq.heapify(heap)
    while heap:
        v, s, q = heapq.heappop(heap)
        if done[q]:
            continue
        done[q] = True
        value[q] = v
        chosen[q] = s
        for e in range(rev_ptr_l[q], rev_ptr_l[q + 1]):
            slot = rev_slots_l[e]
            pending_l[slot] -= 1
            if pending_l[slot] == 0:
                src = slot_state_l[slot]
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
