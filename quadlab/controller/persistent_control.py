"""The control automaton of a persistent mission: a finite-memory machine whose runs never end.

Its states are the pairs (product state, memory) that the solver's strategy can
reach, numbered from 1 in breadth-first order (0 is ``q_C^init``, before the
initial property is sensed); each has the region it is at, the observation
sensed there, the memory, the next region and its successor per observation.
The table is built once; the machine is immutable and a
:class:`PersistentRun` holds one flight; :class:`CycleLimit` flies it for N
cycles.  :func:`~quadlab.controller.persistent_verification.verify_persistent`
(importable from here too) checks a machine against ``T`` and the Büchi
automaton without the solver.

Examples
--------
>>> from quadlab.objectives.persistent.persistent_synthesis import synthesize_persistent
>>> s = synthesize_persistent("data/surveillance.yaml", "G F rwd3 & G F base")
>>> C = s.control_automaton
>>> run = C.run(adversary=True, visits=5)
>>> run.regions, run.accepted, [round(g, 3) for g in run.gaps]
(['r5', 'r3', 'r5', 'r3', 'r5', 'r3'], None, [4.168, 8.336])
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any


from quadlab.controller.control_automaton import ObservationError, RunRecord, _listing
from quadlab.controller.persistent_verification import PersistentVerification, verify_persistent
from quadlab.errors import InputError
from quadlab.objectives import Objective, WorstCase
from quadlab.objectives.minmax import TIE
from quadlab.spec.scltl import holds_on_letter

__all__ = ["CycleLimit", "CycleRun", "PersistentControlAutomaton", "PersistentRun", "PersistentVerification",
           "TeamCycleRun", "verify_persistent"]


@dataclass(frozen=True, eq=False)
class PersistentControlAutomaton:
    """The finite-memory control automaton (immutable).

    Parameters
    ----------
    product : the product ``T x B`` (a :class:`quadlab.product.ProductAutomaton`).
    strategy : an object with ``initial_memory``, ``update(m, q)``, ``slot(m, q)`` and
        ``describe(m)`` (the solvers' strategies).
    pi : the optimising proposition's formula (None: no gaps are measured).
    value : per (product state, memory) the value the adversary plays against
        (larger is worse for the controller), or None for the first observation.
    objective : what the strategy optimises (an objective of :mod:`quadlab.objectives`:
        ``WorstCase()`` or ``MaxProbability()``).
    team : for a team of two or more, a :class:`~quadlab.controller.team_control.TeamControlAutomaton`
        over the same product, whose per-vehicle vocabulary the machine speaks: a
        state's ``region`` and ``next_region`` are then per vehicle (``{q1: r5, q2: r3}``,
        None for hold), and its observations a round's, ``q1=base,q2=rwd3``
        (:func:`~quadlab.controller.team_control.round_key`); a run plays rounds.
    """

    product: Any = field(repr=False)
    strategy: Any = field(repr=False)
    pi: Any = None
    value: Callable[[int, int], float] | None = field(default=None, repr=False)
    objective: Objective = field(default_factory=WorstCase)
    formula: str = ""
    worst_case_gap: float = math.inf
    team: Any = field(default=None, repr=False)

    # ------------------------------------------------------------------ the table
    @cached_property
    def _table(self):
        if self.team is not None:
            return self._team_table()
        P, st = self.product, self.strategy
        pairs: dict[tuple[int, int], int] = {}
        order: list[tuple[int, int]] = []

        def node(q: int, m: int) -> int:
            key = (q, st.update(m, q))
            if key not in pairs:
                pairs[key] = len(order) + 1
                order.append(key)
            return pairs[key]

        initial = {P.label(int(q)): node(int(q), st.initial_memory) for q in P.initial}
        rows = []
        k = 0
        while k < len(order):
            q, m = order[k]
            (region, prop), _ = P.state(q)
            s = st.slot(m, q)
            nxt, on = None, {}
            if s >= 0:
                post = P.successors(s).tolist()
                nxt = P.state(post[0])[0][0]
                on = {P.label(q2): node(int(q2), m) for q2 in post}
            rows.append({"id": k + 1, "region": region, "observation": prop, "memory": int(m),
                         "memory_meaning": st.describe(m), "product_state": int(q), "next_region": nxt,
                         "weight": None if s < 0 else float(P.slot_weight[s]), "on_observation": on})
            k += 1
        init_region = P.state(int(P.initial[0]))[0][0] if len(P.initial) else None
        return init_region, initial, rows

    def _team_table(self):
        """The table in the team's vocabulary: nodes are (product state, memory, places)."""
        P, st, T = self.product, self.strategy, self.team
        pairs: dict[tuple, int] = {}
        order: list[tuple] = []

        def node(q: int, m: int, places, where) -> int:
            key = (q, st.update(m, q), tuple(places))
            if key not in pairs:
                pairs[key] = len(order) + 1
                order.append((key, where))
            return pairs[key]

        initial = {text: node(q, st.initial_memory, places, where) for text, q, places, where in T.start_rounds()}
        rows = []
        k = 0
        while k < len(order):
            (q, m, places), where = order[k]
            s = st.slot(m, q)
            nxt, on = None, {}
            if s >= 0:
                nxt = T.move(s, places)
                on = {text: node(q2, m, p2, w2) for text, q2, p2, w2 in T.rounds_after(s, places, where)}
            rows.append({"id": k + 1, "region": dict(where), "observation": P.label(q), "memory": int(m),
                         "memory_meaning": st.describe(m), "product_state": int(q), "next_region": nxt,
                         "weight": None if s < 0 else float(P.slot_weight[s]), "on_observation": on})
            k += 1
        return dict(T.initial_regions), initial, rows

    def letter(self, observation) -> frozenset[str]:
        """The letter an observation makes true (one vehicle: its property; a team: a round's text or mapping)."""
        if self.team is None:
            return frozenset((observation,))
        if isinstance(observation, str):
            from quadlab.controller.team_control import parse_round_key

            observation = parse_round_key(observation)
        return self.team.letter_of(observation)

    @property
    def initial_region(self) -> str | None:
        return self._table[0]

    @property
    def number_of_states(self) -> int:
        """States of C, ``q_C^init`` included."""
        return len(self._table[2]) + 1

    @property
    def memory_size(self) -> int:
        return int(self.strategy.memory_size)

    def table(self) -> dict:
        """The machine as plain data: ``initial_region``, ``initial`` (id 0) and ``states``."""
        region, initial, rows = self._table
        return {"initial_region": region, "initial": {"id": 0, "on_observation": dict(initial)},
                "states": [{**r, "on_observation": dict(r["on_observation"])} for r in rows]}

    def row(self, c: int) -> dict:
        return self._table[2][c - 1]

    @cached_property
    def _shows(self) -> dict[str, tuple[str, ...]]:
        shows: dict[str, list[str]] = {}
        for region, prop in self.product.ts.states:
            shows.setdefault(region, []).append(prop)
        return {r: tuple(p) for r, p in shows.items()}

    def possible_observations(self, region: str) -> tuple[str, ...]:
        shows = self._shows.get(region) if isinstance(region, str) else None
        if shows is None:
            raise ObservationError(f"unknown region {region!r}; regions are {_listing(self._shows)}")
        return shows

    def delta(self, c: int, region: str, observation: str) -> int:
        """The next state on sensing ``observation`` at ``region``."""
        if c == 0:
            expected, on = self.initial_region, self._table[1]
        else:
            r = self.row(c)
            expected, on = r["next_region"], r["on_observation"]
            if expected is None:
                raise ObservationError(f"the policy has no move from {r['region']}")
        if region != expected:
            raise ObservationError(f"the policy sent the quadrotor to {expected}, but it reports being at {region!r}")
        if observation not in on:
            raise ObservationError(f"region {region} cannot show {observation!r}; it shows one of "
                                   f"{', '.join(self.possible_observations(region))}")
        return on[observation]

    # ------------------------------------------------------------------ runs
    def start(self) -> PersistentRun:
        if self.initial_region is None:
            raise InputError("the control automaton has no initial state (the initial region shows no property)")
        return PersistentRun(self)

    def worst_observation(self, run: PersistentRun, region: str) -> str:
        """The adversary: the observation that leaves the largest value (ties: the earlier one)."""
        best, worst = None, -math.inf
        for p in self.possible_observations(region):
            c = self.delta(run.state, region, p)
            r = self.row(c)
            v = self.value(r["product_state"], r["memory"]) if self.value is not None else 0.0
            if v > worst + TIE:
                best, worst = p, v
        return best  # type: ignore[return-value]

    def run(self, observations: Sequence[str] | None = None, adversary: bool = False,
            choose: Callable | None = None, visits: int | None = None) -> PersistentRun:
        """Play a finite prefix of a run that never ends.

        Give exactly one of ``observations`` (a finite prefix, consumed in order),
        ``adversary=True`` or ``choose(run, region) -> observation``; the last two
        need ``visits`` (how many observations, the initial one included).
        """
        given = (observations is not None) + bool(adversary) + (choose is not None)
        if given != 1:
            raise InputError("run: give exactly one of observations=[...], adversary=True or choose=f")
        kind = (str,) if self.team is None else (str, Mapping)
        if observations is not None:
            if isinstance(observations, (str, bytes, Mapping)) or not all(isinstance(o, kind) for o in observations):
                what = "property names" if self.team is None else "rounds (VEHICLE: PROPERTY mappings)"
                raise InputError(f"run: observations must be a list of {what}, got {observations!r}")
            if visits is not None:
                raise InputError("run: visits applies to adversary=True or choose=f; observations are a finite prefix")
            limit = len(observations)
        else:
            if visits is None:
                raise InputError.naming("run: the mission is persistent, so a run never ends: give {visits}=N "
                                        "(the number of observations to play)", ("visits",))
            if isinstance(visits, bool) or not isinstance(visits, int) or visits < 1:
                raise InputError.naming("run: {visits} must be a positive whole number, got {got}", ("visits",),
                                        got=repr(visits))
            if choose is not None and not callable(choose):
                raise InputError(f"run: choose must be a callable (run, region) -> observation, got {choose!r}")
            limit = visits
        if self.team is not None:
            return self._run_rounds(observations, adversary, choose, limit)
        run = self.start()
        while run.region is not None and len(run.observations) < limit:
            region, k = run.region, len(run.observations)
            if observations is not None:
                obs = observations[k]
            else:
                obs = self.worst_observation(run, region) if adversary else choose(run, region)  # type: ignore[misc]
            if obs not in self.possible_observations(region):
                raise ObservationError(f"observation {k + 1} ({obs!r}) cannot be shown at region {region} "
                                       f"(it shows {', '.join(self.possible_observations(region))})")
            run.step(region, obs)
        if observations is not None and len(run.observations) < len(observations):
            raise ObservationError(f"the policy has no move after {len(run.observations)} observations "
                                   f"({len(observations) - len(run.observations)} left over)")
        return run

    # ------------------------------------------------------------------ a team's rounds
    def options(self, c: int) -> dict[str, int]:
        """A team's machine: per round's observations (text), the next state from ``c`` ({}: no move)."""
        if c == 0:
            return dict(self._table[1])
        r = self.row(c)
        return {} if r["next_region"] is None else dict(r["on_observation"])

    def worst_round(self, c: int, options: Mapping[str, int] | None = None) -> str:
        """The adversary of a team's machine: the round (among ``options``, default all
        of ``options(c)``) that leaves the largest value (ties: the earlier one)."""
        best, worst = "", -math.inf
        for text, c2 in (self.options(c) if options is None else options).items():
            r = self.row(c2)
            v = self.value(r["product_state"], r["memory"]) if self.value is not None else 0.0
            if v > worst + TIE:
                best, worst = text, v
        return best

    def _run_rounds(self, observations, adversary: bool, choose, limit: int) -> PersistentRun:
        from quadlab.controller.team_control import round_key

        run = self.start()
        while len(run.observations) < limit:
            k, on = len(run.observations), self.options(run.state)
            if not on:
                break
            if observations is not None:
                obs = observations[k]
                text = round_key(obs, self.team.vehicles)
                if text not in on or len(obs) != len(text.split(",")):
                    raise ObservationError(f"round {k + 1}: the environment can show one of {', '.join(on)}; "
                                           f"got {', '.join(f'{v}={p}' for v, p in obs.items()) or 'nothing'}")
            else:
                text = self.worst_round(run.state) if adversary else choose(run, on)
            run.step_round(text)
        if observations is not None and len(run.observations) < len(observations):
            raise ObservationError(f"the policy has no move after {len(run.observations)} rounds "
                                   f"({len(observations) - len(run.observations)} left over)")
        return run


@dataclass(eq=False)
class PersistentRun(RunRecord):
    """A finite prefix of a run of a :class:`PersistentControlAutomaton`.

    ``accepted`` is None (a persistent mission is never accepted after finitely
    many visits); ``gaps`` are the gaps completed so far (metres between
    successive pi-visits, the first from the start).
    """

    machine: PersistentControlAutomaton = field(repr=False)
    state: int = 0
    regions: list[Any] = field(default_factory=list)  # region ids (a team's: per vehicle, {q1: r5, ...})
    observations: list[Any] = field(default_factory=list)  # properties (a team's: per arriving vehicle)
    distance: float = 0.0
    gaps: list[float] = field(default_factory=list)
    _since: float = 0.0

    @property
    def accepted(self) -> None:
        return None

    def step(self, region: str, observation: str) -> str | None:
        C = self.machine
        c2 = C.delta(self.state, region, observation)
        if self.state != 0:
            w = C.row(self.state)["weight"]
            self.distance += w
            self._since += w
        self._arrive(c2, C.letter(observation), observation)
        nxt = C.row(c2)["next_region"]
        if nxt is not None:
            self.regions.append(nxt)
        return nxt

    def _arrive(self, c2: int, letter: frozenset, observation) -> None:
        C = self.machine
        if C.pi is not None and holds_on_letter(C.pi, letter):
            self.gaps.append(self._since)
            self._since = 0.0
        self.state = c2
        self.observations.append(observation)

    def step_round(self, text: str) -> dict | None:
        """A team's round: its observations as text (``q1=base,q2=rwd3``, one of
        ``machine.options(state)``); returns the next move (per vehicle, None: hold)."""
        from quadlab.controller.team_control import parse_round_key

        C = self.machine
        on = C.options(self.state)
        if text not in on:
            raise ObservationError(f"round {len(self.observations) + 1}: the environment can show one of "
                                   f"{', '.join(on) or 'nothing (no move)'}; got {text!r}")
        if self.state != 0:
            w = C.row(self.state)["weight"]
            self.distance += w
            self._since += w
        obs = parse_round_key(text)
        self._arrive(on[text], C.letter(obs), obs)
        move = C.row(self.state)["next_region"]
        if move is not None:
            where = self.regions[-1]
            self.regions.append({v: r or where[v] for v, r in move.items()})
        return move

    def to_dict(self) -> dict:
        tail = {"distance": float(self.distance), "accepted": None, "gaps": [round(g, 9) for g in self.gaps]}
        if self.machine.team is None:
            return {"regions": list(self.regions), "observations": list(self.observations), **tail}
        vehicles = self.machine.team.vehicles
        rounds = [{v: {"region": where[v], "observe": obs.get(v)} for v in vehicles}
                  for where, obs in zip(self.regions, self.observations)]
        visited = {v: [rnd[v]["region"] for rnd in rounds if rnd[v]["observe"] is not None] for v in vehicles}
        return {"vehicles": list(vehicles), "rounds": rounds, "regions": visited, **tail}


# --------------------------------------------------------------------------- verification


# --------------------------------------------------------------------------- a flight of N cycles


class CycleLimit:
    """``C`` seen by the closed loop as a mission that ends after ``cycles`` pi-visits
    after the start: its runs return no next region once pi has been shown that
    many times (and are then ``accepted``).  ``last_run`` is the run started last.

    A team's machine (``C.team``, two or more vehicles) is flown round by round: its
    runs are :class:`TeamCycleRun`, with the interface of the team flight's run, and
    the limit names the team (``team``, ``vehicles``, ``initial_regions``) as a co-safe
    :class:`~quadlab.controller.team_control.TeamControlAutomaton` does."""

    def __init__(self, C: PersistentControlAutomaton, cycles: int):
        if C.pi is None:
            raise InputError("cycles: the mission has no recurrence conjunct G F g whose visits could be counted")
        if isinstance(cycles, bool) or not isinstance(cycles, int) or cycles < 1:
            raise InputError(f"cycles: expected a positive whole number, got {cycles!r}")
        self.machine, self.cycles = C, cycles
        self.initial_region = C.initial_region
        self.last_run: CycleRun | TeamCycleRun | None = None

    @property
    def team(self) -> Any:
        """The team's :class:`~quadlab.controller.team_control.TeamControlAutomaton` (None: one vehicle)."""
        return self.machine.team

    @property
    def vehicles(self) -> tuple[str, ...]:
        """A team's vehicles, in team order (a team's limit only)."""
        return tuple(self.team.vehicles)

    @property
    def initial_regions(self) -> dict[str, str]:
        """A team's initial region per vehicle (a team's limit only)."""
        return dict(self.team.initial_regions)

    def possible_observations(self, region: str) -> tuple[str, ...]:
        return self.machine.possible_observations(region)

    def start(self) -> Any:
        """A fresh run: a :class:`CycleRun` (one vehicle) or a :class:`TeamCycleRun` (a team)."""
        inner = self.machine.start()
        self.last_run = CycleRun(self, inner) if self.team is None else TeamCycleRun(self, inner)
        return self.last_run

    def counts(self, observation: Any, first: bool) -> bool:
        """Whether an observation (a team's: a round's, VEHICLE: PROPERTY) is one of the
        counted pi-visits: pi holds on its letter and it is not the start's."""
        return not first and holds_on_letter(self.machine.pi, self.machine.letter(observation))

    def run(self, observations: Sequence[Any]) -> Any:
        """Play scripted observations (a team's: rounds, VEHICLE: PROPERTY mappings) until pi
        has been shown ``cycles`` times after the start."""
        run, what = self.start(), "observations" if self.team is None else "rounds"
        for k, obs in enumerate(observations):
            if run.ended:
                raise ObservationError(f"the {self.cycles} cycles were flown after {k} {what}; "
                                       f"{len(observations) - k} left over")
            if self.team is None:
                run.step(run.region, obs)
            else:
                run.step(obs)
        if not run.ended:
            at = f" at {run.region}" if self.team is None else ""
            raise ObservationError(f"the {len(observations)} {what} ran out{at} before pi was shown "
                                   f"{self.cycles} times after the start")
        return run


class _Cycles:
    """What a run of a :class:`CycleLimit` (one vehicle's or a team's) keeps: the limit, the
    machine's run it drives and the pi-visits shown so far after the start."""

    def __init__(self, limit: CycleLimit, inner: PersistentRun):
        self.limit, self.inner, self.shown = limit, inner, 0

    @property
    def observations(self) -> list[Any]:
        return self.inner.observations

    @property
    def gaps(self) -> list[float]:
        return self.inner.gaps

    @property
    def accepted(self) -> bool:
        return self.shown >= self.limit.cycles


class CycleRun(_Cycles):
    """A :class:`PersistentRun` that ends after the machine's number of cycles."""

    @property
    def regions(self) -> list[str]:
        return self.inner.regions if self.region is not None else self.inner.regions[:len(self.inner.observations)]

    @property
    def region(self) -> str | None:
        return None if self.accepted else self.inner.region

    @property
    def ended(self) -> bool:
        """No next region: the cycles are flown (or the policy has no move)."""
        return self.region is None

    def step(self, region: str, observation: str) -> str | None:
        first = not self.inner.observations
        nxt = self.inner.step(region, observation)
        self.shown += self.limit.counts(observation, first)
        return None if self.accepted else nxt

    def worst_observation(self, region: str) -> str:
        return self.limit.machine.worst_observation(self.inner, region)


class TeamCycleRun(_Cycles):
    """A team's :class:`PersistentRun` that ends after the limit's number of cycles, fed one
    round at a time: the interface of the team flight's run
    (:class:`~quadlab.simulation.team_supervisor.TeamFlightRun`).

    Attributes
    ----------
    where : dict, each vehicle's region at the end of the current round.
    arriving : list of str, the vehicles that observe in the current round (round 1: every vehicle).
    rounds : list of dict, per round played ``{vehicle: (region, observation or None)}``.
    """

    def __init__(self, limit: CycleLimit, inner: PersistentRun):
        super().__init__(limit, inner)
        self.where = limit.initial_regions
        self.arriving = list(limit.vehicles)
        self.rounds: list[dict] = []
        self.ended = False

    def worst_observation(self, region: str) -> str:
        """What the adversary shows at ``region`` in the current round: its part of the
        machine's worst round (:meth:`PersistentControlAutomaton.worst_round`)."""
        from quadlab.controller.team_control import parse_round_key

        worst = parse_round_key(self.limit.machine.worst_round(self.inner.state))
        for v in self.arriving:
            if self.where[v] == region and v in worst:
                return worst[v]
        raise ObservationError(f"no vehicle of the team arrives at {region} in round {len(self.rounds) + 1}")

    def step(self, observations: Mapping[str, str]) -> dict[str, str | None] | None:
        """Play the current round with ``observations`` (one per arriving vehicle); return
        the next round's move per vehicle (None: hold), or None at the end."""
        from quadlab.controller.team_control import round_key

        team, what = self.limit.team, f"round {len(self.rounds) + 1}"
        if self.ended:
            raise ObservationError(f"{what}: the flight has ended")
        team._check(observations, self.where, self.arriving, what)
        first = not self.inner.observations
        move = self.inner.step_round(round_key(observations, team.vehicles))
        self.rounds.append({v: (self.where[v], observations.get(v)) for v in team.vehicles})
        self.shown += self.limit.counts(dict(observations), first)
        if self.accepted or move is None:
            self.ended = True
            return None
        self.arriving = [v for v in team.vehicles if move[v] is not None]
        self.where = {v: move[v] or self.where[v] for v in team.vehicles}
        return move
