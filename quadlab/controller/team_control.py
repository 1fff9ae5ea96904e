"""The team control automaton: one centralised controller for every vehicle.

Its input is a round's observations (the property each arriving vehicle sensed),
its output every vehicle's next region, or ``None`` for "hold".  It runs a policy
on the team product ``P = Team x A`` (or on the budget product over it), exactly
as :class:`quadlab.controller.control_automaton.ControlAutomaton` does on ``T x A``.

Under symmetry (:mod:`quadlab.abstraction.team`) a product state only knows the
*sorted* places of the team; a run keeps ``places``: per vehicle (in team order),
its place in the state, and re-sorts after each round.

Examples
--------
>>> from quadlab import synthesize
>>> C = synthesize("data/surveillance.yaml", team="q1@r5,q2@r3").control_automaton
>>> run = C.run([{"q1": "base", "q2": "rwd3"}, {"q1": "rwd2"}, {"q2": "rwd2"}, {"q2": "rwd3"}, {"q1": "base"}])
>>> run.regions, run.accepted
({'q1': ['r5', 'r1', 'r5'], 'q2': ['r3', 'r4', 'r3']}, True)
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from quadlab.controller.control_automaton import guaranteed_run_length
from quadlab.errors import InputError

__all__ = ["TeamControlAutomaton", "TeamRun", "TeamVerification", "move_text", "parse_round_key", "round_key", "verify_team"]


def round_key(observations: Mapping[str, str], vehicles) -> str:
    """A round's observations as text, ``q1=base,q2=rwd3``: the vehicles that arrive, in team order."""
    return ",".join(f"{v}={observations[v]}" for v in vehicles if v in observations)


def move_text(move: Mapping[str, str | None]) -> str:
    """A joint move in words: ``q1 -> r1, q2 holds``."""
    return ", ".join(f"{v} -> {r}" if r is not None else f"{v} holds" for v, r in move.items())


def parse_round_key(text: str) -> dict[str, str]:
    """The observations of :func:`round_key`'s text."""
    return dict(item.split("=", 1) for item in text.split(",")) if text else {}


class TeamObservationError(InputError):
    """Observations that do not fit the round (a vehicle that did not arrive, a property its region cannot show)."""


#: The rounds a run plays at most when it is given observations or ``choose`` and no ``max_rounds``.
MAX_ROUNDS = 100_000


@dataclass
class TeamRun:
    """One run: per round, where each vehicle is and what it observed (None: held)."""

    vehicles: tuple[str, ...]
    rounds: list[dict] = field(default_factory=list)
    cost: float = 0.0
    accepted: bool = False

    @property
    def regions(self) -> dict[str, list[str]]:
        """Per vehicle, the regions it visited (holding adds nothing)."""
        out: dict[str, list[str]] = {v: [] for v in self.vehicles}
        for rnd in self.rounds:
            for v, (r, o) in rnd.items():
                if o is not None:
                    out[v].append(r)
        return out

    def to_dict(self) -> dict:
        return {
            "vehicles": list(self.vehicles),
            "rounds": [{v: {"region": r, "observe": o} for v, (r, o) in rnd.items()} for rnd in self.rounds],
            "regions": self.regions,
            "cost": round(self.cost, 9),
            "accepted": self.accepted,
        }


class TeamControlAutomaton:
    """The policy on the team product as a controller (see the module docstring)."""

    def __init__(self, policy, structure, team):
        self.policy = policy
        self.product = policy.product
        self.structure = structure
        self.vehicles = tuple(v.name for v in team)
        self.initial_regions = {v.name: v.initial_region for v in team}
        self._atom = {a: i for i, a in enumerate(structure.atoms)}

    # ------------------------------------------------------------------ the state
    def _team_state(self, k: int) -> int:
        return int(self.product.state_ts[k])

    def positions(self, k: int) -> tuple[str, ...]:
        """The regions of product state ``k``'s sorted places."""
        return self.structure.positions(self._team_state(k))

    def initial_places(self, k: int) -> tuple[int, ...]:
        return self.structure.initial_place

    def bits(self, observations: Mapping[str, str]) -> int:
        """The letter (bit mask over the mission's atoms) of a round's observations,
        as the structure keeps it."""
        return self.structure.representative(self._raw_bits(observations))

    def _raw_bits(self, observations: Mapping[str, str]) -> int:
        out = 0
        for v, p in observations.items():
            for name in (p, f"{p}@{v}"):
                if name in self._atom:
                    out |= 1 << self._atom[name]
        return out

    # ------------------------------------------------------------------ a round's intermediate node
    def _silent(self, k: int) -> bool:
        """Whether product state ``k`` is a round's intermediate node (chance has drawn, the adversary picks next)."""
        silent = self.structure.silent
        return silent is not None and bool(silent[self._team_state(k)])

    def _inner_slot(self, k: int) -> int:
        """The one slot of an intermediate node (weight 0, no move): to the adversary's choice of the letter."""
        return int(self.product.slot_ptr[k])

    def _chance_part(self, observations: Mapping[str, str], where: Mapping[str, str]) -> dict[str, str]:
        """The observations chance draws: those of the vehicles on regions the adversary does not choose."""
        adversarial = self.structure.adversarial_regions
        return {v: p for v, p in observations.items() if where[v] not in adversarial}

    def land(self, candidates, observations: Mapping[str, str], where: Mapping[str, str], what: str) -> int:
        """The state among ``candidates`` (a round's successors) that ``observations`` give, through
        the round's intermediate node when chance draws first and the adversary then picks."""
        cand = [int(k) for k in candidates]
        if cand and self._silent(cand[0]):
            mid = self._pick(cand, self._raw_bits(self._chance_part(observations, where)), what)
            cand = [int(k) for k in self.product.successors(self._inner_slot(mid))]
        return self._pick(cand, self.bits(observations), what)

    def settle(self, k: int, pick=None) -> tuple[int, int | None]:
        """From a round's successor ``k``: ``(the state the round ends in, the intermediate node passed or
        None)``; the adversary's part picked by ``pick(slot, candidates)`` (default: the worst by the values)."""
        if not self._silent(k):
            return k, None
        slot = self._inner_slot(k)
        return int((pick or self._worst)(slot, self.product.successors(slot))), k

    def output(self, k: int, places: Sequence[int]) -> dict[str, str | None] | None:
        """Per vehicle, its next region (None: hold); None at the end (accepted, or no action)."""
        slot = int(self.policy.slot[k])
        return None if slot < 0 else self.move(slot, places)

    def move(self, slot: int, places: Sequence[int]) -> dict[str, str | None]:
        """The joint move of product slot ``slot``: per vehicle, its next region (None: hold)."""
        action = int(self.product.slot_action[slot])
        assert action >= 0, "an intermediate node has no joint move"  # (run, the exports and verify pass through it)
        move = self.structure.action(action)
        return {v: move[places[i]][1] for i, v in enumerate(self.vehicles)}

    def letter_of(self, observations: Mapping[str, str]) -> frozenset[str]:
        """The mission's atoms a round's observations make true: ``p`` and ``p@v`` for each ``v=p``."""
        return frozenset(a for v, p in observations.items() for a in (p, f"{p}@{v}") if a in self._atom)

    def start_rounds(self):
        """Every initial observation of the team: ``(text, product state, places, where)``
        (the text is :func:`round_key`'s)."""
        where = dict(self.initial_regions)
        init = [int(k) for k in self.product.initial]
        for combo in itertools.product(*(self._shown(where[v]) for v in self.vehicles)):
            obs = dict(zip(self.vehicles, combo))
            yield round_key(obs, self.vehicles), self.land(init, obs, where, "round 1"), self.structure.initial_place, where

    def rounds_after(self, slot: int, places: Sequence[int], where: Mapping[str, str]):
        """Every observation the environment can give after the joint move of ``slot``
        from ``where``: ``(text, product state, places, where after)``."""
        nxt = {v: r or where[v] for v, r in self.move(slot, places).items()}
        arriving = [v for v in self.vehicles if nxt[v] != where[v]]
        new_places = self._places(nxt)
        succ = self.product.successors(slot)
        for combo in itertools.product(*(self._shown(nxt[v]) for v in arriving)):
            obs = dict(zip(arriving, combo))
            yield round_key(obs, self.vehicles), self.land(succ, obs, nxt, "round"), new_places, nxt

    def next_round(self, k: int, places, where: Mapping[str, str]):
        """The round the policy plays from ``k``: ``(slot, arriving vehicles, where each
        vehicle ends)``, or None at the end (accepted, or no action)."""
        slot = int(self.policy.slot[k])
        move = self.output(k, places)
        if move is None:
            return None
        arriving = [v for v in self.vehicles if move[v] is not None]
        return slot, arriving, {v: move[v] or where[v] for v in self.vehicles}

    def _regions_of(self, k: int, places) -> dict[str, str]:
        pos = self.positions(k)
        return {v: pos[places[i]] for i, v in enumerate(self.vehicles)}

    def _places(self, where: Mapping[str, str]) -> tuple[int, ...]:
        S = self.structure
        if not S.symmetric:
            return tuple(range(len(self.vehicles)))
        index = {r: i for i, r in enumerate(S.regions)}
        ranks = np.argsort(np.argsort([index[where[v]] for v in self.vehicles]))
        return tuple(int(x) for x in ranks)

    def _shown(self, region: str) -> tuple[str, ...]:
        return self.structure.region_properties[region]

    def _pick(self, candidates, mask: int, what: str) -> int:
        S = self.structure
        for k in candidates:
            if int(S.state_letter[self._team_state(int(k))]) == mask:
                return int(k)
        raise TeamObservationError(f"{what}: these observations are not a letter the environment can show here")

    def _check(self, observations: Mapping[str, str], where: Mapping[str, str], arriving, what: str) -> None:
        if not isinstance(observations, Mapping):
            raise TeamObservationError(f"{what}: expected VEHICLE=PROPERTY pairs, got {observations!r}")
        if set(observations) != set(arriving):
            names = ", ".join(sorted(arriving)) or "none"
            raise TeamObservationError(f"{what}: the vehicles that arrive are {names}; got observations for "
                                       f"{', '.join(sorted(map(str, observations))) or 'none'}")
        for v in arriving:
            shown = self._shown(where[v])
            if observations[v] not in shown:
                raise TeamObservationError(f"{what}: {v} is at {where[v]}, which shows {', '.join(shown)}, "
                                           f"not {observations[v]!r}")

    def _worst(self, slot, candidates) -> int:
        values = self.policy.values
        return max((int(k) for k in candidates), key=lambda k: values[k])

    def _observations_for(self, k: int, where: Mapping[str, str], arriving, mid: int | None = None) -> dict[str, str]:
        """Observations of the arriving vehicles that give state ``k``'s letter (and, through the
        intermediate node ``mid``, its chance draw)."""
        mask = int(self.structure.state_letter[self._team_state(k)])
        drawn = None if mid is None else int(self.structure.state_letter[self._team_state(mid)])
        for combo in itertools.product(*(self._shown(where[v]) for v in arriving)):
            obs = dict(zip(arriving, combo))
            if self.bits(obs) == mask and (drawn is None or self._raw_bits(self._chance_part(obs, where)) == drawn):
                return obs
        raise AssertionError("no observations give the state's letter")  # pragma: no cover

    # ------------------------------------------------------------------ runs
    def run(self, observations: Sequence[Mapping[str, str]] | None = None, adversary: bool = False, choose=None,
            max_rounds: int | None = None) -> TeamRun:
        """Play rounds: given ``observations`` (the first round: every vehicle's initial
        observation), against the adversary (the worst successor by the policy's
        values), or with ``choose(candidates) -> product state``.

        ``max_rounds`` stops the run there, unaccepted.  Without it, the adversary's run
        needs a policy whose worst case is finite (``policy.realizable``): it then ends
        within the product's states (the values fall along it), and it may never end
        otherwise, which is an :class:`~quadlab.errors.InputError`, as for one vehicle
        (:meth:`ControlAutomaton.run`); the other runs stop after :data:`MAX_ROUNDS`.
        """
        P = self.product
        if max_rounds is None:
            max_rounds = self._round_limit(observations is None and choose is None)
        run = TeamRun(self.vehicles)
        where = dict(self.initial_regions)
        rounds = iter(observations) if observations is not None else None
        pick = choose if choose is not None else self._worst
        init = [int(k) for k in P.initial]
        if rounds is not None:
            obs = next(rounds, None)
            if obs is None:
                raise TeamObservationError("round 1: give the initial observation of every vehicle")
            self._check(obs, where, self.vehicles, "round 1")
            k = self.land(init, obs, where, "round 1")
        else:
            k, mid = self.settle(pick(None, np.asarray(init)), pick)
            obs = self._observations_for(k, where, self.vehicles, mid)
        places = self.structure.initial_place
        run.rounds.append({v: (where[v], obs[v]) for v in self.vehicles})
        for n in range(2, max_rounds + 2):
            step = self.next_round(k, places, where)
            if step is None:
                break
            slot, arriving, where = step
            succ = P.successors(slot)
            if rounds is not None:
                obs = next(rounds, None)
                if obs is None:
                    break
                self._check(obs, where, arriving, f"round {n}")
                k = self.land(succ, obs, where, f"round {n}")
            else:
                k, mid = self.settle(pick(slot, succ), pick)
                obs = self._observations_for(k, where, arriving, mid)
            run.cost += float(P.slot_weight[slot])
            places = self._places(where)
            assert self._regions_of(k, places) == where
            run.rounds.append({v: (where[v], obs.get(v)) for v in self.vehicles})
        run.accepted = bool(P.final[k])
        return run

    def _round_limit(self, adversary: bool) -> int:
        """The rounds a run plays when ``max_rounds`` is not given (see :meth:`run`)."""
        if not adversary:
            return MAX_ROUNDS
        return guaranteed_run_length(self.policy, self.product, "run: no joint policy guarantees this mission "
                                     "(J* = infinity), so the adversary's run may never end; give observations, "
                                     "choose or max_rounds")

    def sampler(self, seed=None):
        """``choose`` for :meth:`run`: the round's letter drawn with the product's
        probabilities (each arriving vehicle's region independently); where the
        environment chooses, the adversary plays: the objective's solver's adversary
        (``StochasticPolicy.adversary``) where it has one, else the worst by the values."""
        rng = np.random.default_rng(seed)
        P = self.product
        sp = getattr(self.policy, "stochastic", None)
        sp = sp if sp is not None and sp.structure is P else None

        def choose(slot, candidates):
            p = P.initial_prob if slot is None else P.probabilities(slot)
            if p is None or np.isnan(p).any():
                e = -1 if sp is None or slot is None else int(sp.adversary[slot])
                return int(P.succ[e]) if e >= 0 else self._worst(slot, candidates)
            return int(candidates[rng.choice(len(candidates), p=np.asarray(p) / np.sum(p))])

        return choose


@dataclass
class TeamVerification:
    """Every behaviour of the environment against the team automaton, enumerated."""

    runs: int
    accepted: int
    worst_cost: float
    guaranteed: float

    @property
    def ok(self) -> bool:
        return self.runs == self.accepted and self.worst_cost <= self.guaranteed + 1e-9


def verify_team(C: TeamControlAutomaton, max_runs: int = 1_000_000) -> TeamVerification:
    """Enumerate every behaviour of the environment against ``C``: every initial
    observation of every vehicle and, in every round, every property each arriving
    vehicle's region can show, fed to ``C`` as observations; check that each run
    ends accepted within the guaranteed cost ``J*``."""
    P = C.product
    values = C.policy.values
    guaranteed = float(max(values[int(k)] for k in P.initial))
    runs = accepted = 0
    worst = 0.0
    stack = [(k, places, where, 0.0, 0) for _, k, places, where in C.start_rounds()]
    while stack:
        k, places, where, cost, depth = stack.pop()
        step = C.next_round(k, places, where)
        if step is None or depth > P.number_of_states:
            runs += 1
            accepted += bool(P.final[k])
            worst = max(worst, cost)
            if runs >= max_runs:
                raise InputError(f"more than {max_runs} behaviours to enumerate")
            continue
        slot = step[0]
        w = float(P.slot_weight[slot])
        stack.extend((k2, p2, w2, cost + w, depth + 1) for _, k2, p2, w2 in C.rounds_after(slot, places, where))
    return TeamVerification(runs, accepted, worst, guaranteed)
