"""The control automaton ``C`` that runs the policy online (paper, Def. III.4).

``C = (Q_C, q_C^init, Sigma_C, delta_C, psi_C)``: its states are the product
states plus a fresh initial state; it reads what the quadrotor senses, a state
``(region, property)`` of ``T``, moves along the product and outputs the action
``mu_P*(q_C)``, i.e. the next region to fly to.

:class:`ControlAutomaton` is the machine: immutable, it holds ``delta_C`` and
``psi_C`` and nothing of any one flight.  A flight is a :class:`Run`, a value
made by ``C.start()``: ``run.step(region, observation)`` feeds the property
sensed at the current region and returns the next region (``None`` once the
mission is accepted); ``C.run(...)`` plays a whole run, on a list of
observations, against the adversary or with any chooser.  :func:`verify`
enumerates every behaviour of the environment under ``C``.  :func:`export_matlab`,
:func:`export_json` and :func:`export_python` (from :mod:`quadlab.controller.exports`)
write it out, as the paper exported a Matlab function.

``C`` reads the product only as a :class:`quadlab.structure.TransitionStructure`
(``initial``, ``final``, ``slot_weight``, the successors of each slot) with
the ``(region, property)`` label of each product state, so a product that
carries more state per ``(q_T, q_A)`` works unchanged.

Examples
--------
>>> from quadlab import synthesize
>>> C = synthesize("data/surveillance.yaml").control_automaton
>>> run = C.start()
>>> run.step("r5", "base")
'r1'
>>> run.step("r1", "rwd1")
'r5'
>>> run.step("r5", "base") is None, run.accepted, run.distance
(True, True, 3.0)
>>> run = C.run(adversary=True)
>>> run.regions, round(run.distance, 3)
(['r5', 'r1', 'r2', 'r3', 'r5'], 9.631)
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from functools import cached_property
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from quadlab.errors import InputError, ObservationError
from quadlab.objectives.minmax import TIE, Policy

if TYPE_CHECKING:  # pragma: no cover
    from quadlab.objectives.stochastic.budget_product import BudgetProduct
    from quadlab.product import ProductAutomaton

__all__ = ["ControlAutomaton", "ObservationError", "Run", "Verification", "verify"]  # and the exports, see __getattr__

INITIAL = -1  # q_C^init



def guaranteed_run_length(policy, product, refusal: str) -> int:
    """The most steps a run of a guaranteeing ``policy`` on ``product`` takes when the
    environment chooses: its values fall strictly along the run, so no product state
    repeats.  Without a guarantee (``policy.realizable`` false) the run may never end:
    an :class:`InputError` saying ``refusal``."""
    if not policy.realizable:
        raise InputError(refusal)
    return product.number_of_states + 1


def _listing(names, limit: int = 12) -> str:
    names = list(names)
    more = f", ... ({len(names)} in all)" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more


@dataclass(frozen=True, eq=False)
class ControlAutomaton:
    """Def. III.4: the policy ``mu_T*`` on ``T`` as an automaton (immutable).

    States are product-state indices, and ``INITIAL`` (-1) for ``q_C^init``.
    :meth:`start` begins a :class:`Run`; :meth:`run` plays one to the end.

    Parameters
    ----------
    policy : Policy
        A policy on a product automaton (:func:`quadlab.value_iteration`).

    Examples
    --------
    >>> from quadlab import synthesize
    >>> C = synthesize("data/surveillance.yaml").control_automaton
    >>> C.initial_region, C.possible_observations("r1")
    ('r5', ('rwd1', 'rwd2'))
    >>> C.run(["base", "rwd2", "dmg1", "rwd3", "base"]).regions
    ['r5', 'r1', 'r2', 'r3', 'r5']
    """

    policy: Policy
    product: ProductAutomaton | BudgetProduct = field(init=False, repr=False)
    initial_region: str | None = field(init=False)

    def __post_init__(self):
        if not isinstance(self.policy, Policy):
            raise InputError(f"ControlAutomaton needs a quadlab Policy, got {type(self.policy).__name__}")
        P = self.policy.product
        object.__setattr__(self, "product", P)
        init = [int(q) for q in P.initial]
        object.__setattr__(self, "initial_region", self.state(init[0])[0] if init else None)

    # ------------------------------------------------------------------ the product, generically
    @cached_property
    def _ts_states(self):
        return self.product.ts.states

    def state(self, q: int) -> tuple[str, str]:
        """The ``(region, property)`` sensed in state ``q`` (a product state index)."""
        return self._ts_states[int(self.product.state_ts[q])]

    def label(self, q: int) -> str:
        """The property sensed in state ``q``."""
        return self.state(q)[1]

    # ------------------------------------------------------------------ sizes (the vocabulary of T, A and P)
    @property
    def number_of_states(self) -> int:
        """``|Q_C|``: the product's states and ``q_C^init``."""
        return self.product.number_of_states + 1

    @property
    def number_of_transitions(self) -> int:
        """The transitions of ``delta_C``: one per initial product state from
        ``q_C^init``, one per successor of the chosen slot elsewhere."""
        slots = np.asarray(self.policy.slot)
        chosen = slots[slots >= 0]
        P = self.product
        return len(P.initial) + int(P.set_size[P.slot_set[chosen]].sum())

    @property
    def initial(self) -> np.ndarray:
        """The initial state's index, ``[INITIAL]`` (``q_C^init``)."""
        return np.array([INITIAL])

    @cached_property
    def _initial(self) -> dict[tuple[str, str], int]:
        return {self.state(int(q)): int(q) for q in self.product.initial}

    @cached_property
    def _shows(self) -> dict[str, tuple[str, ...]]:
        shows: dict[str, list[str]] = {}
        for region, prop in self._ts_states:
            shows.setdefault(region, []).append(prop)
        return {r: tuple(p) for r, p in shows.items()}

    def _post(self, slot: int) -> np.ndarray:
        """``Post`` of a slot (its shared successor set: nothing is expanded per slot)."""
        return self.product.successors(slot)

    def _target(self, slot: int) -> str:
        """The region every successor of ``slot`` is over: where the action flies."""
        return self.state(int(self._post(slot)[0]))[0]

    def _slot(self, q_c: int) -> int:
        if isinstance(q_c, bool) or not isinstance(q_c, (int, np.integer)) or not INITIAL <= q_c < len(self.policy.slot):
            raise InputError(f"{q_c!r} is not a state of the control automaton (-1 or a product state index)")
        return -1 if q_c == INITIAL else int(self.policy.slot[q_c])

    # ------------------------------------------------------------------ Def. III.4
    def delta(self, q_c: int, q_t: tuple[str, str]) -> int:
        """``delta_C(q_C, q_T')``: the next state on reading the sensed state ``q_T'``.

        Raises :class:`ObservationError` when ``q_T'`` cannot follow ``q_C``.
        """
        slot = self._slot(q_c)
        if not (isinstance(q_t, tuple) and len(q_t) == 2):
            raise ObservationError(f"expected a sensed state (region, property), got {q_t!r}")
        region, prop = q_t
        if q_c == INITIAL:
            if region != self.initial_region:
                raise ObservationError(f"the mission starts at {self.initial_region}, not at {region!r}")
            q = self._initial.get((region, prop))
            if q is None:
                raise ObservationError(self._cannot_show(region, prop))
            return q
        if slot < 0:
            if self.product.final[q_c]:
                raise ObservationError("the mission is already accepted; start() a new run to fly it again")
            raise ObservationError(f"the policy has no move from {self.state(q_c)[0]}")
        target = self._target(slot)
        if region != target:
            raise ObservationError(f"the policy sent the quadrotor to {target}, but it reports being at {region!r}")
        for q2 in self._post(slot):
            if self.state(int(q2)) == (region, prop):
                return int(q2)
        raise ObservationError(self._cannot_show(region, prop))

    def output(self, q_c: int) -> tuple[str, str] | None:
        """``psi_C(q_C) = mu_P*(q_C)``: the action ``(region, next region)``,
        undefined (None) at ``q_C^init`` and at final states."""
        slot = self._slot(q_c)
        return None if slot < 0 else (self.state(q_c)[0], self._target(slot))

    def _next(self, q_c: int) -> str | None:
        """The region ``psi_C(q_C)`` flies to next (None: nothing to fly)."""
        a = self.output(q_c)
        return None if a is None else a[1]

    def possible_observations(self, region: str) -> tuple[str, ...]:
        """The properties ``region`` may show, in file order."""
        shows = self._shows.get(region) if isinstance(region, str) else None
        if shows is None:
            raise ObservationError(f"unknown region {region!r}; regions are {_listing(self._shows)}")
        return shows

    def _cannot_show(self, region: str, prop: str) -> str:
        return f"region {region} cannot show {prop!r}; it shows one of {', '.join(self.possible_observations(region))}"

    # ------------------------------------------------------------------ runs
    def start(self) -> Run:
        """A new :class:`Run` at ``q_C^init``: its first observation is the
        property sensed at the initial region."""
        if self.initial_region is None:
            raise InputError("the control automaton has no initial state (the initial region shows no property)")
        return Run(self)

    def worst_observation(self, run: Run, region: str) -> str:
        """The adversary: the property ``region`` should show next in ``run``, the
        one that leaves the largest guaranteed distance (ties: the earlier property).

        It has the signature of ``choose`` in :meth:`run`."""
        self._check_run(run)
        shows = self.possible_observations(region)
        best, worst = shows[0], -math.inf
        for p in shows:
            v = float(self.policy.values[self.delta(run.state, (region, p))])
            if v > worst + TIE:
                best, worst = p, v
        return best

    def run(self, observations: Sequence[str] | None = None, adversary: bool = False,
            choose: Callable[[Run, str], str] | None = None, max_steps: int | None = None) -> Run:
        """Play one run to the end and return it.

        Give exactly one source of observations:

        observations : list of str
            The property shown at each visited region, the initial region first,
            consumed in order; :class:`ObservationError` if one cannot be shown
            there, if they run out before the mission is accepted or if some are
            left over after it.
        adversary : bool
            The environment shows :meth:`worst_observation` at every region.
        choose : callable ``(run, region) -> observation``
            Any other environment (e.g. one that samples).
        max_steps : int, optional
            Stop after this many observations and return the run unaccepted.
            Without it a run under ``adversary`` or ``choose`` needs a realizable
            policy (a guaranteed end).

        Examples
        --------
        >>> from quadlab import synthesize
        >>> C = synthesize("data/surveillance.yaml").control_automaton
        >>> C.run(["base", "rwd1"])
        Traceback (most recent call last):
        ...
        quadlab.errors.ObservationError: the 2 observations ran out at r5 before the mission was accepted (visited r5 -> r1 -> r5)
        >>> C.run(choose=lambda run, region: C.possible_observations(region)[0]).history
        [('r5', 'base'), ('r1', 'rwd1'), ('r5', 'base')]
        """
        given = (observations is not None) + bool(adversary) + (choose is not None)
        if given != 1:
            raise InputError("run: give exactly one of observations=[...], adversary=True or choose=f")
        if observations is not None:
            if isinstance(observations, (str, bytes)) or not all(isinstance(o, str) for o in observations):
                raise InputError(f"run: observations must be a list of property names, got {observations!r}")
            observations = list(observations)
        elif choose is not None and not callable(choose):
            raise InputError(f"run: choose must be a callable (run, region) -> observation, got {choose!r}")
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 0):
            raise InputError(f"run: max_steps must be a non-negative int, got {max_steps!r}")
        limit = max_steps
        if observations is None and limit is None:
            limit = guaranteed_run_length(self.policy, self.product, "run: no policy guarantees this mission "
                                          "(J* = infinity), so the run may never end; give observations or max_steps")
        run = self.start()
        while run.region is not None and (limit is None or len(run.observations) < limit):
            region, k = run.region, len(run.observations)
            if observations is not None:
                if k == len(observations):
                    raise ObservationError(f"the {k} observations ran out at {region} before the mission was accepted "
                                           f"(visited {' -> '.join(run.regions)})")
                obs = observations[k]
            else:
                assert adversary or choose is not None  # exactly one source (checked above)
                obs = self.worst_observation(run, region) if adversary or choose is None else choose(run, region)
            if obs not in self.possible_observations(region):
                raise ObservationError(f"observation {k + 1} ({obs!r}) cannot be shown at region {region} "
                                       f"(it shows {', '.join(self.possible_observations(region))})")
            run.step(region, obs)
        if observations is not None and len(run.observations) < len(observations):
            left = observations[len(run.observations):]
            raise ObservationError(f"the mission was accepted after {len(run.observations)} observations; "
                                   f"{len(left)} left over ({','.join(left)})")
        if run.region is not None and max_steps is None and observations is None:
            raise RuntimeError(f"a run of the optimal policy did not end within {limit} steps")  # pragma: no cover
        return run

    def _check_run(self, run) -> None:
        if not isinstance(run, Run) or run.machine is not self:
            raise InputError("expected a Run started by this control automaton (C.start())")

    # ------------------------------------------------------------------ structure
    def reachable_states(self) -> list[int]:
        """Product states the automaton can visit under the policy (BFS from the
        initial states), in discovery order."""
        seen = {int(k): None for k in self.product.initial}
        queue = deque(seen)
        while queue:
            s = int(self.policy.slot[queue.popleft()])
            if s < 0:
                continue
            for q2 in self._post(s):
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
            region, prop = self.state(q)
            s = int(self.policy.slot[q])
            nxt = {} if s < 0 else {self.state(int(q2))[1]: number[int(q2)] for q2 in self._post(s)}
            value = float(self.policy.values[q])
            rows.append(
                {
                    "id": number[q],
                    "region": region,
                    "observation": prop,
                    "automaton_state": int(P.state_fsa[q]),
                    "final": bool(P.final[q]),
                    "next_region": None if s < 0 else self._target(s),
                    "worst_case_to_go": value if math.isfinite(value) else None,
                    "on_observation": nxt,
                }
            )
        init = {self.state(int(q))[1]: number[int(q)] for q in P.initial}
        return {"initial_region": self.initial_region, "initial": {"id": 0, "on_observation": init}, "states": rows}


class RunRecord:
    """What every run of a machine records, the single vehicle's and the
    persistent one's: ``regions`` (the initial first; while the run goes on, the
    last is where the next observation is expected) and ``observations``."""

    machine: Any
    regions: list
    observations: list

    def __post_init__(self):
        if not self.regions:
            self.regions.append(self.machine.initial_region)

    @property
    def region(self) -> str | None:
        """Where the next observation is expected (None once the run has ended)."""
        return self.regions[-1] if len(self.regions) > len(self.observations) else None

    @property
    def history(self) -> list[tuple[str, str]]:
        """The sensed states ``(region, property)`` so far."""
        return list(zip(self.regions, self.observations))


@dataclass(eq=False)
class Run(RunRecord):
    """One run of a :class:`ControlAutomaton` (made by ``C.start()``).

    Attributes
    ----------
    machine : the control automaton.
    state : the automaton state ``q_C`` (``-1`` for ``q_C^init``).
    regions : the regions visited, the initial first; while the run goes on the
        last one is where the next observation is expected.
    observations : the property sensed at each visited region.
    distance : metres flown so far (``w`` of the actions taken).

    Examples
    --------
    >>> from quadlab import synthesize
    >>> run = synthesize("data/surveillance.yaml").control_automaton.start()
    >>> run.region, run.step("r5", "base"), run.history, run.regions
    ('r5', 'r1', [('r5', 'base')], ['r5', 'r1'])
    """

    machine: ControlAutomaton = field(repr=False)
    state: int = INITIAL
    regions: list[str] = field(default_factory=list)
    observations: list[str] = field(default_factory=list)
    distance: float = 0.0

    @property
    def accepted(self) -> bool:
        return self.state != INITIAL and bool(self.machine.product.final[self.state])

    @property
    def guaranteed(self) -> float:
        """Worst-case distance still to fly from the current state."""
        policy = self.machine.policy
        return policy.worst_case if self.state == INITIAL else float(policy.values[self.state])

    def step(self, region: str, observation: str) -> str | None:
        """Read the property sensed at ``region``; return the next region to fly
        to, or ``None`` when the mission is accepted."""
        C = self.machine
        q2 = C.delta(self.state, (region, observation))
        if self.state != INITIAL:
            self.distance += float(C.product.slot_weight[C.policy.slot[self.state]])
        self.state = q2
        self.observations.append(observation)
        nxt = C._next(q2)
        if nxt is not None:
            self.regions.append(nxt)
        return nxt

    def worst_observation(self, region: str) -> str:
        """``machine.worst_observation(self, region)``."""
        return self.machine.worst_observation(self, region)

    def to_dict(self) -> dict:
        """The run as plain data (no reference to the machine), e.g. to store or
        send many sampled runs: ``regions``, ``observations``, ``distance``, ``accepted``."""
        return {"regions": list(self.regions), "observations": list(self.observations), "distance": float(self.distance),
                "accepted": self.accepted}


# --------------------------------------------------------------------------- verification


@dataclass(frozen=True)
class Verification:
    """Result of :func:`verify`: every behaviour of the environment under the policy.

    ``complete`` is false when ``max_runs`` stopped the enumeration; then
    ``ok`` is false too, since not every behaviour was checked.
    """

    runs: int
    all_accepted: bool
    worst_distance: float
    worst_run: tuple[tuple[str, str], ...]
    bound: float
    failures: tuple[str, ...]
    complete: bool = True

    @property
    def ok(self) -> bool:
        return self.complete and self.all_accepted and self.worst_distance <= self.bound + TIE


def verify(C: ControlAutomaton, fsa=None, weight=None, max_runs: int = 1_000_000) -> Verification:
    """Enumerate every behaviour of the environment under the control automaton.

    Each run starts with every property the initial region may show, follows
    the region the automaton outputs and branches on every property that region
    may show, until the automaton accepts.  Independently of the product, each
    run's word is checked on the automaton ``fsa`` (default: the policy's) and
    its length is summed from ``weight(a, b)`` (default: the transition system's
    weights).  A run that revisits a (region, property, automaton state) triple
    before accepting would loop forever and is a failure.  The search is a
    depth-first walk with an explicit stack (no recursion on run length).

    Examples
    --------
    >>> from quadlab import synthesize
    >>> v = verify(synthesize("data/surveillance.yaml").control_automaton)
    >>> v.ok, v.runs, round(v.worst_distance, 3)
    (True, 4, 9.631)
    """
    if not isinstance(C, ControlAutomaton):
        raise InputError(f"verify: expected a ControlAutomaton, got {type(C).__name__}")
    if isinstance(max_runs, bool) or not isinstance(max_runs, (int, np.integer)) or max_runs < 1:
        raise InputError(f"verify: max_runs must be a positive int (the number of runs to check), got {max_runs!r}")
    fsa = fsa if fsa is not None else C.product.fsa
    if not all(hasattr(fsa, a) for a in ("initial", "step", "is_accepting")):
        raise InputError(f"verify: fsa must be an automaton (quadlab.FSA), got {type(fsa).__name__}")
    if weight is not None and not callable(weight):
        raise InputError(f"verify: weight must be a callable weight(region, next_region), got {type(weight).__name__}")
    ts = C.product.ts
    weight = weight if weight is not None else (lambda a, b: ts.weight((a, b)))
    failures: list[str] = []
    worst, runs = -math.inf, 0
    worst_run: tuple[tuple[str, str], ...] = ()
    bound = C.policy.worst_case
    if C.initial_region is None:
        return Verification(0, False, worst, (), bound, ("the control automaton has no initial state",))
    # one frame per visited region: (q_C, q_A, region, distance so far, observations left to try)
    stack = [(INITIAL, fsa.initial, C.initial_region, 0.0, iter(C.possible_observations(C.initial_region)))]
    word: list[tuple[str, str]] = []  # the sensed states leading to the top frame
    keys: list[tuple] = []  # their (region, property, automaton state), also in ``seen``
    seen: set[tuple] = set()
    while stack and runs < max_runs:
        state_c, qa, region, dist, props = stack[-1]
        prop = next(props, None)
        if prop is None:
            stack.pop()
            if word:
                word.pop()
                seen.discard(keys.pop())
            continue
        q_c2 = C.delta(state_c, (region, prop))
        nxt = C._next(q_c2)
        qa2 = fsa.step(qa, frozenset({prop}))
        key = (region, prop, qa2)
        if fsa.is_accepting(qa2):
            runs += 1
            if nxt is not None:
                failures.append(f"automaton accepts but the policy goes on: {word + [(region, prop)]}")
            if dist > worst:
                worst, worst_run = dist, tuple(word) + ((region, prop),)
            if dist > bound + TIE:
                failures.append(f"run longer than J* ({dist:.6f} > {bound:.6f}): {word + [(region, prop)]}")
        elif nxt is None:
            runs += 1
            failures.append(f"policy stops before acceptance: {word + [(region, prop)]}")
        elif key in seen:
            runs += 1
            failures.append(f"run can loop forever: {word + [(region, prop)]}")
        else:
            word.append((region, prop))
            keys.append(key)
            seen.add(key)
            stack.append((q_c2, qa2, nxt, dist + weight(region, nxt), iter(C.possible_observations(nxt))))
    complete = all(next(frame[4], None) is None for frame in stack)  # stopped by max_runs with work left?
    return Verification(runs, not failures, worst, worst_run, bound, tuple(failures[:20]), complete)


_EXPORTS = ("UnrealizableError", "export_json", "export_matlab", "export_python")


def __getattr__(name: str):
    """The exports live in :mod:`quadlab.controller.exports`, loaded when first asked for
    (so that ``import quadlab`` stays light)."""
    if name in _EXPORTS:
        from quadlab.controller import exports

        return getattr(exports, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
