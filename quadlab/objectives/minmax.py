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
from typing import TYPE_CHECKING

import numpy as np

from quadlab.errors import InputError
from quadlab.objectives.base import Objective
from quadlab.objectives.worst_case import WorstCase

if TYPE_CHECKING:  # pragma: no cover
    from quadlab.objectives.stochastic.budget_product import BudgetProduct
from quadlab.product import ProductAutomaton
from quadlab.structure import CHUNK_SLOTS, TransitionStructure, ranges, slot_runs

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
    method : the solver that made it.
    objective : what it optimises (:mod:`quadlab.objectives`; the paper's
        :class:`~quadlab.objectives.WorstCase` for value iteration).
    """

    product: ProductAutomaton | BudgetProduct  # (a budget product for the budget objective's policy)
    values: np.ndarray = field(repr=False)
    slot: np.ndarray = field(repr=False)
    iterations: int = 0
    history: tuple[tuple[float, float], ...] = field(default=(), repr=False)
    method: str = "value iteration"
    objective: Objective = field(default_factory=WorstCase, repr=False)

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


def _state_chunks(P: TransitionStructure, states: np.ndarray | None):
    """Runs of ``states`` (default: all, in order) with about ``CHUNK_SLOTS`` slots each.

    Yields ``(run, scnt, sidx)``: the states of the run, the number of slots of
    each, and their slots state after state (a slice when the run is contiguous).
    """
    if states is None:
        n = P.number_of_states
        cuts = np.searchsorted(P.slot_ptr, np.arange(CHUNK_SLOTS, P.number_of_slots, CHUNK_SLOTS), side="right") - 1
        bounds = [0, *np.unique(cuts[(cuts > 0) & (cuts < n)]).tolist(), n]
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            if hi > lo:
                yield np.arange(lo, hi), np.diff(P.slot_ptr[lo : hi + 1]), slice(P.slot_ptr[lo], P.slot_ptr[hi])
        return
    for lo, hi, scnt, sidx in slot_runs(P.slot_ptr, states, CHUNK_SLOTS):
        yield states[lo:hi], scnt, sidx


def _greedy(P: TransitionStructure, G: np.ndarray, states: np.ndarray | None = None, choose: bool = False):
    """For each of ``states`` (default: all): ``min_a J(q, a)`` with ``J(q, a) = w(a) +
    G[set(a)]`` (``inf`` for a state without slots) and, with ``choose``, the first
    slot within ``TIE`` of it (-1 for a state without slots)."""
    count = P.number_of_states if states is None else len(states)
    best = np.full(count, np.inf)
    choice = np.full(count, -1, dtype=np.int64) if choose else np.zeros(0, dtype=np.int64)
    at = 0  # where the run starts in best / choice
    for run, scnt, sidx in _state_chunks(P, states):
        js = P.slot_weight[sidx] + G[P.slot_set[sidx]]  # J(q, a) of the run's slots
        has = scnt > 0
        if has.any():
            starts = (np.cumsum(scnt) - scnt)[has]  # where each state's slots start in js
            m = np.minimum.reduceat(js, starts)
            best[at : at + len(run)][has] = m
            if choose:
                cand = np.flatnonzero(js <= np.repeat(m, scnt[has]) + TIE)  # slots that tie with the best
                first = cand[np.searchsorted(cand, starts)]  # the first of them, per state
                slots = np.arange(sidx.start, sidx.stop)[first] if isinstance(sidx, slice) else sidx[first]
                choice[at : at + len(run)][has] = slots
        at += len(run)
    return best, choice


#: The sparse sweep after which value iteration builds its reverse index set -> slots;
#: None: after log2(slots) of them.  The index costs about as much as log2(slots)
#: masked passes (an argsort), so it is built once the masked passes have cost that
#: much (buy after renting for the price): never more than twice the better choice.
INDEX_AFTER = None


class _Lower:
    """For the states ``states`` (ascending): the least ``w(a) + G[set(a)]`` over each
    one's slots into given sets (``inf`` where there is none).

    When those slots are half of all or more, one pass over all the states' slots;
    else a pass that picks them out with a mask (one byte per slot), and from the
    ``INDEX_AFTER``-th such sweep on, through the reverse index set -> slots (an
    argsort of the slots, worth building only when many sparse sweeps follow, as
    on maps where each region has a few neighbours and sweeps number hundreds).
    """

    def __init__(self, P: TransitionStructure, states: np.ndarray):
        self.P, self.states = P, states
        self.slots_into = P.slots_into  # per set, the slots leading to it
        self.sparse_sweeps = 0
        self.index: tuple[np.ndarray, np.ndarray] | None = None  # (slots sorted by set, per set pointer)
        self.position: np.ndarray | None = None  # per state of P, its position in ``states`` (-1: not there)

    def __call__(self, G: np.ndarray, sets: np.ndarray) -> np.ndarray:
        P, states = self.P, self.states
        if 2 * int(self.slots_into[sets].sum()) >= P.number_of_slots:
            return _greedy(P, G, states)[0]
        out = np.full(len(states), np.inf)
        if not len(sets):
            return out
        self.sparse_sweeps += 1
        after = INDEX_AFTER if INDEX_AFTER is not None else max(1, int(np.log2(max(P.number_of_slots, 2))))
        if self.index is None and self.sparse_sweeps >= after:
            self.index = P.slots_of_set()
            position = np.full(P.number_of_states, -1, dtype=np.int64)
            position[states] = np.arange(len(states))
            self.position = position
        if self.index is not None and self.position is not None:
            by_set, ptr = self.index
            hit = np.sort(by_set[ranges(ptr[sets], ptr[sets + 1] - ptr[sets])])  # the slots into the sets
            where = self.position[np.searchsorted(P.slot_ptr, hit, side="right") - 1]  # their owners in states
            keep = where >= 0
            self._reduce(G, hit[keep], where[keep], 0, out)
            return out
        mark = np.zeros(P.number_of_sets, dtype=bool)
        mark[sets] = True
        at = 0
        for run, scnt, sidx in _state_chunks(P, states):
            slots = np.arange(sidx.start, sidx.stop) if isinstance(sidx, slice) else sidx
            pos = np.flatnonzero(mark[P.slot_set[slots]])  # the run's slots into a marked set
            self._reduce(G, slots[pos], np.searchsorted(np.cumsum(scnt), pos, side="right"), at, out)
            at += len(run)
        return out

    def _reduce(self, G, hit, owner, at, out):
        """``out[at + owner]`` = the least cost of the slots ``hit``, grouped by ``owner``
        (ascending)."""
        if not len(hit):
            return
        P = self.P
        js = P.slot_weight[hit] + G[P.slot_set[hit]]
        starts = np.flatnonzero(np.concatenate(([True], owner[1:] != owner[:-1])))
        out[at + owner[starts]] = np.minimum.reduceat(js, starts)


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
    updates, as the paper writes it), and ``mu^k`` takes the first slot within
    ``TIE`` of the minimum.  The work per sweep is much less than a pass over
    the transitions, and the iterates, the policy and the number of sweeps are
    those of the plain algorithm:

    * the worst successor value is computed once per successor set (slots share
      them), and again only for the sets with a member that changed;
    * the iterates only decrease, so a sweep looks only at the slots into a set
      whose worst value dropped, and ``V^k(q) = min(V^{k-1}(q), their costs)``;
    * states of one slot class (the same slots, and the same automaton state,
      hence the same values) are computed once.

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

    # The iterates only decrease (V^0 is inf off F_P and the operator is monotone), so
    # J^k(q, a) differs from J^{k-1}(q, a) only on the slots into a successor set whose
    # worst value dropped, and V^k(q) = min(V^{k-1}(q), those slots' new costs): each
    # sweep looks at those slots only.  States of one slot class (same slots, hence
    # same values) are computed once, at their class's first state.  The numbers are
    # those of the plain sweep.
    reps, of = P.class_representatives  # per class its first state; per state its class
    live = np.flatnonzero(~final[reps])  # the classes whose value the sweeps compute
    Vc = V[reps]  # the value per class
    G = np.full(P.number_of_sets, np.inf)  # per set, the worst member value used by the sweep
    G_new = _set_worst(P, V)  # ... and under the latest V
    dropped = np.flatnonzero(G_new < G)  # the sets whose worst value dropped
    lower = _Lower(P, reps[live])
    set_of, set_of_ptr = P.set_members_of()  # per state, the sets that contain it
    k = 0
    while k < limit:
        k += 1
        G[dropped] = G_new[dropped]
        new = lower(G, dropped)
        better = np.flatnonzero(new < Vc[live])
        cls = live[better]
        diff = _change(new[better], Vc[cls])
        Vc[cls] = new[better]
        V = Vc[of]
        record(float(diff.max()) if len(diff) else 0.0)
        if history[-1][0] <= thr:
            break
        # the states that changed, the sets that contain them, and their new worst values
        moved = np.zeros(len(reps), dtype=bool)
        moved[cls[diff > 0]] = True
        changed = np.flatnonzero(moved[of])
        sets = np.unique(set_of[ranges(set_of_ptr[changed], set_of_ptr[changed + 1] - set_of_ptr[changed])])
        G_new[sets] = _set_worst(P, V, sets)
        dropped = sets[G_new[sets] < G[sets]]
    # mu^k: per state the first slot within TIE of the best, under the G of the last
    # sweep; a state takes the slot of its class's first state at the same offset
    first = _greedy(P, G, reps, choose=True)[1]
    choice = np.where(first[of] < 0, -1, P.slot_ptr[:-1] + (first - P.slot_ptr[reps])[of])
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
    """The environment's counter-strategy on the states where ``J = inf`` (of a
    min-max policy: on a product automaton)."""
    P = policy.product
    if not isinstance(P, ProductAutomaton):
        raise InputError(f"witness: expected a policy on a product automaton, got one on a {type(P).__name__}")
    losing = ~np.isfinite(policy.values)
    counter = {}
    for q in np.flatnonzero(losing):
        for s in P.slots(int(q)):
            succ = P.post(s)
            bad = succ[losing[succ]]
            counter[s] = int(bad[0]) if len(bad) else int(succ[0])
    return Witness(P, losing, counter)
