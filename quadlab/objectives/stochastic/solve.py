"""Max-probability and expected-distance policies on the generic structure.

Both solvers are strategy iteration with exact evaluation:

1. the graph pre-computations of :mod:`.attractors` give the states of value 0
   (max-probability) or the almost-sure states and the slots that keep the play
   in them (expected-distance), and a first strategy that makes progress
   (attractor rank), improved greedily on optimistic distances;
2. on an MDP (no adversarial slot) the states are then solved block by block,
   strongly connected components in topological order (:mod:`.components`:
   compiled Gauss-Seidel value iteration inside a block for distances, then
   strategy iteration with exact evaluations, by sweeps of the chain where
   they reach rounding, else by the block's LU factorisation);
3. on a game, the strategy is evaluated exactly on the whole structure
   (:func:`.evaluate.chain_values`, against the adversary's best response) and
   each state switches to a strictly better slot, until none is better.

The values of the last strategy are a fixed point of the Bellman operator that
is attained by that strategy, so they are the optimum (for the probability:
the least fixed point is the value and is below any attained value; for the
distance: the fixed point on the almost-sure states is unique with positive
weights).  ``residual`` reports how far the Bellman operator moves them
(rounding only).  On games, among optimal slots the policy prefers progress
(attractor rank among the optimal slots, for probabilities), then the earlier
slot, i.e. the earlier region in the file, and the final policy is evaluated
again; on MDPs the block engine's strategy is kept (it took the first slot
within rounding of the best wherever it switched, and leaves every block with
positive probability).  The reported numbers are the policy's own.

Examples
--------
>>> import numpy as np
>>> from quadlab.structure import TransitionStructure
>>> # state 0: slot 0 (1 m) -> final 1 w.p. 0.6, dead 2 w.p. 0.4;
>>> #          slot 1 (5 m) -> final 1 surely.
>>> S = TransitionStructure.from_successors(np.array([0, 2, 2, 2]), np.array([1.0, 5.0]), np.array([0, 2, 3]),
...               np.array([1, 2, 1]), np.array([0.6, 0.4, 1.0]), np.array([0]), np.array([1.0]),
...               np.array([False, True, False]))
>>> r = max_probability(S)
>>> r.value, int(r.slot[0])
(1.0, 1)
>>> expected_distance(S).value
5.0
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadlab.objectives.stochastic.evaluate import best_response, chain_values, slot_values
from quadlab.objectives.stochastic.attractors import almost_sure, attractor, prob0
from quadlab.objectives.stochastic.components import BlockEngine
from quadlab.structure import Arrays, TransitionStructure

__all__ = ["StochasticPolicy", "max_probability", "expected_distance", "evaluate_policy"]


@dataclass(frozen=True)
class StochasticPolicy:
    """A memoryless policy on a generic structure, with the adversary's answer.

    Attributes
    ----------
    structure : the structure solved (the product, or the budget product).
    objective : ``"max-probability"``, ``"expected-distance"``, ``"budget"``
        or ``"worst-case"`` (the min-max policy evaluated).
    values : per state the policy's value (probability, or expected distance
        with inf where acceptance is not almost sure).
    slot : per state the chosen slot (-1 at final states and where none helps).
    adversary : per slot the successor entry the adversary picks (-1 where the
        successor is drawn, or the slot is not used).
    value : the value at the start, before the initial property is sensed.
    probability, expected_distance : of the policy against, each, its own worst
        adversary (expected_distance None when infinite).
    iterations : strategy-improvement rounds of the controller (on an MDP,
        the most rounds any block of :mod:`.components` needed).
    residual : ``max |B(V) - V|`` over the states (the Bellman residual).
    reason : why ``expected_distance`` is infinite, if it is.
    kind : what ``values`` holds, ``"probability"`` or ``"distance"``.
    """

    structure: TransitionStructure
    objective: str
    values: np.ndarray = field(repr=False)
    slot: np.ndarray = field(repr=False)
    adversary: np.ndarray = field(repr=False)
    value: float = 0.0
    probability: float = 0.0
    expected_distance: float | None = None
    iterations: int = 0
    residual: float = 0.0
    reason: str | None = None
    distance_adversary: np.ndarray | None = field(default=None, repr=False)
    #: what ``values`` holds: ``"probability"`` or ``"distance"``
    kind: str = "probability"


def _improve(A: Arrays, choice: np.ndarray, V: np.ndarray, kind: str, allowed: np.ndarray | None):
    """One improvement step: each state whose best slot is strictly better than
    its current one switches to the first slot within rounding of the best."""
    maximise = kind == "probability"
    worst = -np.inf if maximise else np.inf
    Q = slot_values(A, V, kind)
    if allowed is not None:
        Q = np.where(allowed, Q, worst)
    counts = np.diff(A.slot_ptr)
    has = (counts > 0) & ~A.final
    states = np.flatnonzero(has)
    if not len(states):
        return choice, False, Q
    best_state = A.per_state(Q, maximise, worst)
    best = best_state[states]
    cur = np.where(choice[states] >= 0, Q[np.maximum(choice[states], 0)], worst)
    fin = np.isfinite(best)
    tol = 1e-11 * (1 + np.abs(np.where(fin, best, 0.0)))
    rb = best_state[A.slot_state]
    rtol = 1e-12 * (1 + np.abs(np.where(np.isfinite(rb), rb, 0.0)))
    with np.errstate(invalid="ignore"):
        if maximise:
            better = best > cur + tol
            near = Q >= rb - rtol
        else:
            better = fin & ((best < cur - tol) | ~np.isfinite(cur))
            near = np.isfinite(Q) & (Q <= rb + rtol)
    if not better.any():
        return choice, False, Q
    cand = np.flatnonzero(near & has[A.slot_state])
    sw = states[better]
    new = choice.copy()
    new[sw] = cand[np.searchsorted(cand, A.slot_ptr[sw])]
    return new, True, Q


def _evaluate(A: Arrays, choice: np.ndarray, kind: str):
    if A.adversarial.any():
        V, adv, _ = best_response(A, choice, kind)
    else:
        adv = np.full(A.n_slots, -1, dtype=np.int64)
        V = chain_values(A, choice, adv, kind)
    return V, adv


def _optimistic(A: Arrays, kind: str, allowed: np.ndarray | None) -> np.ndarray | None:
    """Per state the shortest distance to acceptance when every successor could
    be chosen (Dijkstra on the reverse index, compiled: :mod:`._kernels`; for
    probabilities, the number of moves); unreachable states get a large finite
    number.  None without final states or slots."""
    from quadlab.objectives.stochastic._kernels import dijkstra

    ok = np.ones(A.n_slots, dtype=bool) if allowed is None else allowed
    if not A.final.any() or not A.n_slots:
        return None
    # per state the slots that reach it: the reverse index, its entries of ok slots and positive probability
    rev = A.rev_entry[(ok[A.entry_slot] & (A.prob > 0))[A.rev_entry]]
    ptr = np.r_[0, np.cumsum(np.bincount(A.succ[rev], minlength=A.n))]
    w = A.slot_weight if kind == "distance" else np.ones(A.n_slots)
    h = dijkstra(ptr, A.entry_slot[rev], A.slot_state, np.asarray(w, dtype=float), np.where(A.final, 0.0, np.inf))
    big = 2 * np.nanmax(np.where(np.isfinite(h), h, 0)) + 1
    return np.where(np.isfinite(h), h, big)


def _heuristic_start(A: Arrays, choice: np.ndarray, h: np.ndarray | None) -> np.ndarray:
    """A first max-probability strategy close to optimal, so that strategy
    iteration needs few exact evaluations: per state (where ``choice`` has a
    slot) the slot with the fewest expected optimistic moves to go
    ``1 + sum p h(successor)`` (``h``: :func:`_optimistic`'s moves)."""
    if h is None:
        return choice
    Q = 1.0 + np.add.reduceat(h[A.succ] * A.prob, A.succ_ptr[:-1])
    best = A.per_state(Q, False, np.inf)
    has = (np.diff(A.slot_ptr) > 0) & ~A.final
    near = Q <= best[A.slot_state] + 1e-12 * (1 + np.abs(best[A.slot_state]))
    cand = np.flatnonzero(near & has[A.slot_state] & np.isfinite(Q))
    states = np.flatnonzero(has & np.isfinite(best))
    greedy = choice.copy()
    if len(states):
        greedy[states] = cand[np.searchsorted(cand, A.slot_ptr[states])]
    return np.where(choice < 0, choice, greedy)


def _iterate(A: Arrays, choice: np.ndarray, kind: str, allowed: np.ndarray | None, max_rounds: int, known=None):
    """Strategy iteration from ``choice``; ``known`` is its evaluation ``(V, adv)`` if already done."""
    rounds = 0
    while True:
        rounds += 1
        V, adv = _evaluate(A, choice, kind) if known is None else known
        known = None
        choice, changed, _ = _improve(A, choice, V, kind, allowed)
        if not changed:
            return choice, V, adv, rounds
        if rounds >= max_rounds:  # pragma: no cover - strict improvement terminates
            raise RuntimeError(f"strategy iteration did not settle in {max_rounds} rounds")


def _residual(A: Arrays, V: np.ndarray, kind: str, allowed: np.ndarray | None) -> float:
    Q = slot_values(A, V, kind)
    if allowed is not None:
        Q = np.where(allowed, Q, -np.inf if kind == "probability" else np.inf)
    counts = np.diff(A.slot_ptr)
    has = (counts > 0) & ~A.final
    if not has.any():
        return 0.0
    best = A.per_state(Q, kind == "probability", 0.0)[has]
    v = V[has]
    fin = np.isfinite(best) & np.isfinite(v)
    if kind == "probability":
        best = np.maximum(best, 0.0)
    return float(np.abs(best[fin] - v[fin]).max()) if fin.any() else 0.0


def _optimal_slots(A: Arrays, V: np.ndarray, kind: str, allowed, tol: float = 1e-9) -> np.ndarray:
    Q = slot_values(A, V, kind)
    own = V[A.slot_state]
    with np.errstate(invalid="ignore"):
        if kind == "probability":
            ok = Q >= own - tol
        else:
            ok = np.isfinite(Q) & (Q <= own + tol * (1 + np.abs(np.where(np.isfinite(own), own, 0))))
    return ok if allowed is None else ok & allowed


def _tie_break(A: Arrays, V: np.ndarray, kind: str, allowed) -> np.ndarray:
    """Among the optimal slots: progress first (attractor rank over the optimal
    slots, for probabilities), then the earliest slot."""
    ok = _optimal_slots(A, V, kind, allowed)
    if kind == "probability":
        inside, _, slot = attractor(A, A.final, ok)
        choice = np.where(inside, slot, -1)
    else:
        choice = np.full(A.n, -1, dtype=np.int64)
    rest = np.flatnonzero((choice < 0) & ~A.final & (np.diff(A.slot_ptr) > 0))
    # elsewhere: the first optimal slot (or the first slot at all)
    cand = np.flatnonzero(ok)
    lo, hi = A.slot_ptr[rest], A.slot_ptr[rest + 1]
    i = np.searchsorted(cand, lo)
    found = i < len(cand)
    found[found] = cand[i[found]] < hi[found]
    choice[rest[found]] = cand[i[found]]
    if allowed is None or kind == "probability":
        choice[rest[~found]] = lo[~found]
    return choice


def _finish(A, S, objective, kind, choice, V, adv, rounds, allowed, engine=None):
    """Tie-break, re-evaluate, keep the tie-broken strategy if it is as good,
    and fill in both figures.  A strategy found by a
    :class:`.components.BlockEngine` is kept as it is: among near-equal slots
    it already took the first, and it leaves every block with positive
    probability (progress); re-evaluating another would cost a factorisation
    per block."""
    if engine is not None:
        return np.where(A.final, -1, choice), V, adv
    tb = _tie_break(A, V, kind, allowed)
    if allowed is not None and len(allowed):
        tb = np.where((tb >= 0) & ~allowed[np.maximum(tb, 0)], choice, tb)
    if np.array_equal(tb, choice):
        return np.where(A.final, -1, choice), V, adv
    V2, adv2 = _evaluate(A, tb, kind)
    fin = np.isfinite(V)
    with np.errstate(invalid="ignore"):
        same = np.abs(np.where(fin, V2 - V, 0.0)) <= 1e-9 * (1 + np.abs(np.where(fin, V, 0.0)))
    if same.all() and (np.isfinite(V2) == fin).all():
        choice, V, adv = tb, V2, adv2
    choice = np.where(A.final, -1, choice)
    return choice, V, adv


def max_probability(S, *, max_rounds: int = 100_000) -> StochasticPolicy:
    """The policy maximising the probability of reaching a final state
    (Storm's ``Pmax=? [F "accepting"]``); adversarial slots minimise it."""
    A = S if isinstance(S, Arrays) else Arrays.of(S)
    zero = prob0(A)
    # (the almost-sure states could be made targets of value 1 first, as model
    # checkers do; its nested fixpoint costs one backward sweep per layer of
    # states that can slip into a trap, which on grid worlds is slower than the
    # strategy iteration it saves, so the solver goes without it)
    A1 = A
    _, _, slot = attractor(A1, A1.final)
    choice = np.where(zero | A1.final, -1, slot)
    # value-0 states: any slot (their first), so that a run can go on
    z = zero & (np.diff(A.slot_ptr) > 0) & ~A.final
    choice[z] = A.slot_ptr[:-1][z]
    engine = None
    if not A.adversarial.any():
        # an MDP: component by component (.components)
        moves = _optimistic(A1, "probability", None)
        start = np.where(zero, choice, _heuristic_start(A1, choice, moves))
        live = ~zero & ~A.final
        engine = BlockEngine(A, "probability", np.ones(A.n_slots, dtype=bool), live, slot, key=moves)
        V, found, rounds = engine.solve(A.final.astype(float), start, None)
        choice = np.where(live, found, choice)
        adv = np.full(A.n_slots, -1, dtype=np.int64)
    else:
        choice, V, adv, rounds = _iterate(A1, choice, "probability", None, max_rounds)
    choice, V, adv = _finish(A, S, "max-probability", "probability", choice, V, adv, rounds, None, engine)
    return _policy(A, S, "max-probability", choice, V, adv, rounds, None)


def _check_weights(A: Arrays) -> None:
    """Expected distances need positive weights on every cycle: weights >= 0, and the
    slots of weight 0 (a team's intermediate nodes, :mod:`quadlab.abstraction.team`) on no cycle of their own."""
    w = A.slot_weight
    if (w < 0).any():
        raise ValueError("expected-distance needs slot weights >= 0")
    zero = w[A.entry_slot] == 0
    if not zero.any():
        return
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    src, dst = A.slot_state[A.entry_slot][zero], A.succ[zero]
    n_comp, label = connected_components(csr_matrix((np.ones(len(src)), (src, dst)), shape=(A.n, A.n)), directed=True,
                                         connection="strong")
    if (src == dst).any() or (np.bincount(label, minlength=n_comp)[label[src]] > 1).any():
        raise ValueError("expected-distance needs positive slot weights on every cycle")


def expected_distance(S, *, max_rounds: int = 100_000) -> StochasticPolicy:
    """The policy minimising the expected distance to a final state among those
    that reach one with probability 1 (Storm's ``R{"distance"}min=? [F "accepting"]``);
    adversarial slots maximise it.  When no policy reaches acceptance almost
    surely from the start, the max-probability policy is returned with
    ``expected_distance=None`` and a ``reason``."""
    A = S if isinstance(S, Arrays) else Arrays.of(S)
    _check_weights(A)
    win, strategy = almost_sure(A)
    start_ok = _start_almost_sure(A, win)
    if not start_ok:
        mp = max_probability(A, max_rounds=max_rounds)
        reason = (
            "no policy reaches acceptance with probability 1 from the start "
            f"(the highest probability is {mp.value:.6g}), so every expected distance is infinite"
        )
        return StochasticPolicy(S, "expected-distance", mp.values, mp.slot, mp.adversary, mp.value, mp.probability, None, mp.iterations, mp.residual, reason)
    from quadlab.objectives.stochastic.attractors import _stays

    allowed = _stays(A, win) & win[A.slot_state]
    engine = None
    if not A.adversarial.any():
        # an MDP: component by component (.components), value iteration from
        # the optimistic distances inside each block, then strategy iteration
        h = _optimistic(A, "distance", allowed)
        engine = BlockEngine(A, "distance", allowed, win & ~A.final, strategy, key=h)
        V, choice, rounds = engine.solve(np.where(A.final, 0.0, np.inf), strategy, h)
        adv = np.full(A.n_slots, -1, dtype=np.int64)
    else:
        choice, V, adv, rounds = _iterate(A, strategy.copy(), "distance", allowed, max_rounds)
    choice, V, adv = _finish(A, S, "expected-distance", "distance", choice, V, adv, rounds, allowed, engine)
    # outside the almost-sure states: the max-probability slot keeps a run going
    out = ~win & ~A.final & (np.diff(A.slot_ptr) > 0)
    if out.any():
        mp = max_probability(A, max_rounds=max_rounds)
        choice = np.where(out, mp.slot, choice)
    return _policy(A, S, "expected-distance", choice, V, adv, rounds, allowed, kind="distance")


def _start_almost_sure(A: Arrays, win: np.ndarray) -> bool:
    if not len(A.initial):
        return False
    if A.initial_prob is None:
        return bool(win[A.initial].all())
    return bool(win[A.initial[A.initial_prob > 0]].all())


def _policy(A, S, objective, choice, V, adv, rounds, allowed, kind: str = "probability") -> StochasticPolicy:
    res = _residual(A, V, kind, allowed)
    # the other figure of the same policy, against its own adversary; a policy
    # that fails with positive probability has an infinite expected distance
    if kind == "probability":
        p, adv_other = A.start_value(V, "min"), None
        d = float("inf")
        if p >= 1 - 1e-12:
            Vd, adv_other = _evaluate(A, choice, "distance")
            d = A.start_value(Vd, "max")
    else:
        d, adv_other = A.start_value(V, "max"), adv
        if np.isfinite(d):
            p = 1.0
        else:
            Vp, _ = _evaluate(A, choice, "probability")
            p = A.start_value(Vp, "min")
    value = p if kind == "probability" else d
    return StochasticPolicy(
        S, objective, V, choice, adv, value, p, d if np.isfinite(d) else None, rounds, res, None, adv_other, kind,
    )


def evaluate_policy(S, choice: np.ndarray, objective: str = "worst-case") -> StochasticPolicy:
    """Evaluate a given memoryless policy (e.g. the paper's min-max policy) under
    the structure's probabilities, each figure against its own worst adversary."""
    A = S if isinstance(S, Arrays) else Arrays.of(S)
    choice = np.where(A.final, -1, np.asarray(choice, dtype=np.int64))
    Vp, adv_p = _evaluate(A, choice, "probability")
    Vd, adv_d = _evaluate(A, choice, "distance")
    p = A.start_value(Vp, "min")
    d = A.start_value(Vd, "max")
    return StochasticPolicy(S, objective, Vp, choice, adv_p, p, p, d if np.isfinite(d) else None, 0, 0.0, None, adv_d)
