"""The team supervisor: runs the team control automaton in one Drake diagram.

:class:`TeamFlightRun` drives a :class:`~quadlab.controller.team_control.TeamControlAutomaton`
round by round: it is given each round's observations and answers every
vehicle's next region (or ``None``: hold), and it plays the adversary for the
projector (``worst_observation``), as a single vehicle's run does.

:class:`TeamSupervisor` is the team's :class:`~quadlab.simulation.supervisor.Supervisor`:
every vehicle takes off at its initial region; a round's flying vehicles follow
their leg of ``E`` while the holding ones hover at their region centre; each
arriving vehicle hovers for the sensing time and reads the shared projector,
one vehicle at a time in team order; when every vehicle that flew in the round
has sensed, the automaton is stepped and the next round starts.  On acceptance
every vehicle lands.  The arrival test, the abort distance and the time limit
are the single supervisor's, applied to each vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from quadlab.abstraction.environment_graph import edge_path
from quadlab.errors import InputError, ObservationError
from quadlab.simulation.config import check_profile
from quadlab.simulation.supervisor import StatusRecord
from quadlab.simulation.trajectory import FlightPlan, hold_plan, path_plan, vertical_plan

__all__ = ["TeamFlightRun", "TeamStatus", "TeamSupervisor", "team_flight_run"]


class TeamFlightRun:
    """A run of the team automaton fed one round at a time (the flight's run).

    Attributes
    ----------
    where : dict
        Each vehicle's region at the end of the current round.
    arriving : list of str
        The vehicles that observe in the current round (every vehicle in round 1).
    rounds : list of dict
        Per round played, ``{vehicle: (region, observation or None)}`` (as :class:`TeamRun`).
    accepted : bool
    """

    def __init__(self, C):
        self.C = C
        self.where = dict(C.initial_regions)
        self.arriving = list(C.vehicles)
        self.rounds: list[dict] = []
        self.accepted = False
        self._k: int | None = None
        self._slot: int | None = None  # the slot of the round being flown (None: the initial round)
        self._places = C.structure.initial_place
        self._worst: dict[str, str] | None = None

    def _candidates(self):
        P = self.C.product
        return np.asarray([int(k) for k in P.initial]) if self._slot is None else P.successors(self._slot)

    def worst_observation(self, region: str) -> str:
        """What the adversary shows at ``region`` in the current round: its part of the
        round's worst letter (by the policy's values)."""
        if self._worst is None:
            k, mid = self.C.settle(self.C._worst(self._slot, self._candidates()))  # (mid: a round's chance draw)
            self._worst = self.C._observations_for(k, self.where, self.arriving, mid)
        for v in self.arriving:
            if self.where[v] == region:
                return self._worst[v]
        raise ObservationError(f"no vehicle of the team arrives at {region} in round {len(self.rounds) + 1}")

    def step(self, observations: dict[str, str]) -> dict[str, str | None] | None:
        """Play the current round with ``observations`` (one per arriving vehicle); return
        the next round's move per vehicle (None: hold), or None at the end."""
        C = self.C
        what = f"round {len(self.rounds) + 1}"
        C._check(observations, self.where, self.arriving, what)
        self._k = C.land(self._candidates(), observations, self.where, what)
        if self._slot is not None:
            self._places = C._places(self.where)
        self.rounds.append({v: (self.where[v], observations.get(v)) for v in C.vehicles})
        self.accepted = bool(C.product.final[self._k])
        self._worst = None
        step = C.next_round(self._k, self._places, self.where)
        if step is None:
            return None
        self._slot, self.arriving, nxt = step
        move = {v: (nxt[v] if v in self.arriving else None) for v in C.vehicles}
        self.where = nxt
        return move


def team_flight_run(C):
    """The run a team's flight drives: a :class:`TeamFlightRun` of a co-safe team automaton,
    or the run a persistent team's :class:`~quadlab.controller.persistent_control.CycleLimit`
    starts (a :class:`~quadlab.controller.persistent_control.TeamCycleRun`, the same interface)."""
    from quadlab.controller.persistent_control import CycleLimit

    return C.start() if isinstance(C, CycleLimit) else TeamFlightRun(C)


def team_dry_run(C, observations) -> dict[str, list[str]]:
    """Run the team automaton (or a persistent team's CycleLimit) on scripted observations in visit order (round after round,
    the arriving vehicles of a round in team order, round 1 every vehicle's initial one)
    without flying; per vehicle, the regions it senses.  One line (ObservationError) if
    the observations do not fit, run out before acceptance or are left over after it."""
    run, queue = team_flight_run(C), list(observations)
    while True:
        if len(queue) < len(run.arriving):
            raise ObservationError(f"{len(observations)} scripted observations ran out in round {len(run.rounds) + 1} "
                                   "before the mission is accepted")
        obs = {v: queue.pop(0) for v in run.arriving}
        try:
            if run.step(obs) is None:
                break
        except InputError as exc:  # the automaton's own one line (a property the region cannot show)
            raise ObservationError(str(exc)) from None
    if not run.accepted:
        raise ObservationError(f"the team automaton has no move after round {len(run.rounds)}")
    if queue:
        raise ObservationError(f"the mission is accepted after round {len(run.rounds)}; "
                               f"{len(queue)} observations are left over")
    return {v: [rnd[v][0] for rnd in run.rounds if rnd[v][1] is not None] for v in C.vehicles}


@dataclass(frozen=True)
class TeamStatus(StatusRecord):
    """The team supervisor's state (immutable; each update makes a new one).

    ``legs`` per vehicle: 'fly' (flying its leg or taking off), 'hover' (arrived,
    to sense), 'done' (sensed or holding); ``pending`` the vehicles still to sense
    in this round, in team order; ``sensing`` the one asking the projector (-1: none).
    Events are ``(time, kind, 'vehicle:detail')``; 'accepted' and 'end' name the team.
    """

    phase: str  # 'round', 'land' or 'end'
    legs: tuple
    targets: tuple
    plans: tuple
    hover_since: tuple
    pending: tuple
    round_observations: tuple = ()
    sensing: int = -1

    def set(self, i: int, **fields) -> TeamStatus:
        """Change vehicle ``i``'s entries of the per-vehicle tuples."""
        return replace(self, **{k: _put(getattr(self, k), i, v) for k, v in fields.items()})


def _put(values: tuple, i: int, value) -> tuple:
    return values[:i] + (value,) + values[i + 1:]


class TeamSupervisor(LeafSystem):
    """Runs the team control automaton (see the module docstring).

    Parameters
    ----------
    env, E : the environment and its graph.
    run : TeamFlightRun
    vehicles : sequence of str, the team's names in team order.
    starts : sequence of str, each vehicle's initial region.
    on_plans : sequence of callables, each vehicle's ``on_plan`` (its trajectory source).
    The other parameters are the single :class:`~quadlab.simulation.supervisor.Supervisor`'s.

    Input ports
    -----------
    estimate_<vehicle> : 6-vector per vehicle; properties; acknowledged_visit.

    Output ports
    ------------
    plan_<vehicle> : abstract FlightPlan per vehicle; sensing : 2-vector (to the projector).
    """

    def __init__(self, env, E, run: TeamFlightRun, *, vehicles, starts, on_plans, altitude: float = 1.0,
                 cruise_speed: float = 0.5, max_acceleration: float = 0.5, climb_speed: float = 0.3,
                 hover_time: float = 1.0, tolerance: float = 0.05, rest_speed: float = 0.05, land: bool = True,
                 final_hold: float = 1.0, max_time: float = 300.0, abort_distance: float = 0.5, rate: float = 50.0):
        super().__init__()
        check_profile(cruise_speed, max_acceleration)
        check_profile(climb_speed, max_acceleration, "climb")
        self.env, self.E, self.run = env, E, run
        self.vehicles = tuple(vehicles)
        self._on_plans = tuple(on_plans)
        self.altitude, self.cruise_speed, self.max_acceleration = altitude, cruise_speed, max_acceleration
        self.climb_speed, self.hover_time, self.tolerance, self.rest_speed = climb_speed, hover_time, tolerance, rest_speed
        self.land, self.final_hold, self.max_time, self.abort_distance = land, final_hold, max_time, abort_distance
        self._ids, self._props = env.region_ids, env.properties
        n = len(self.vehicles)
        takeoffs = tuple(vertical_plan(env.region(r).center, 0.0, altitude, 0.0, climb_speed, max_acceleration)
                         for r in starts)
        initial = TeamStatus("round", ("fly",) * n, tuple(starts), takeoffs, (math.nan,) * n, tuple(range(n)),
                             regions=((),) * n, observations=((),) * n)
        for v, r in zip(self.vehicles, starts):
            initial = initial.event(0.0, "takeoff", f"{v}:{r}")
        self._status = self.DeclareAbstractState(AbstractValue.Make(initial))
        self._estimates = [self.DeclareVectorInputPort(f"estimate_{v}", 6) for v in self.vehicles]
        self._properties_port = self.DeclareVectorInputPort("properties", len(self._ids))
        self._ack_port = self.DeclareVectorInputPort("acknowledged_visit", 1)
        ticket = {self.abstract_state_ticket(self._status)}
        for i, v in enumerate(self.vehicles):
            self.DeclareAbstractOutputPort(f"plan_{v}", lambda p=takeoffs[i]: AbstractValue.Make(p),
                                           lambda c, o, i=i: o.set_value(self.status(c).plans[i]), ticket)
        self.DeclareVectorOutputPort("sensing", BasicVector(2), self._calc_sensing, ticket)
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate, 0.0, self._update)

    def status(self, context) -> TeamStatus:
        return context.get_abstract_state(self._status).get_value()

    def _calc_sensing(self, context, output):
        s = self.status(context)
        region = self._ids.index(s.targets[s.sensing]) if s.sensing >= 0 else -1
        output.SetFromVector((region, s.visit))

    # ------------------------------------------------------------------ update
    def _update(self, context, state):
        t = context.get_time()
        s = self.status(context)
        estimates = [port.Eval(context) for port in self._estimates]
        new = self._step(t, s, estimates, context)
        if new is not s:
            state.get_mutable_abstract_state(self._status).set_value(new)
            for plan, old, on_plan in zip(new.plans, s.plans, self._on_plans):
                if plan is not old:
                    on_plan(plan)
        if new.phase == "end":
            return EventStatus.ReachedTermination(self, new.failure or "mission over")
        return EventStatus.Succeeded()

    @staticmethod
    def _distance(point, est) -> float:
        return math.sqrt(sum((est[k] - point[k]) ** 2 for k in range(3)))

    def _fail(self, t: float, s: TeamStatus, message: str) -> TeamStatus:
        return replace(s.event(t, "failure", message), phase="end", failure=message)

    def _step(self, t: float, s: TeamStatus, estimates, context) -> TeamStatus:
        if s.phase == "end":
            return s
        for v, plan, est in zip(self.vehicles, s.plans, estimates):
            off = self._distance(plan.evaluate(t), est)
            if off > self.abort_distance:
                return self._fail(t, s, f"aborted: {v} is {off:.2f} m from its setpoint at t = {t:.1f} s "
                                        f"(limit {self.abort_distance:.2f} m)")
        if t >= self.max_time:
            if s.accepted:
                return replace(s.event(t, "end", "max_time"), phase="end")
            return self._fail(t, s, f"timeout: mission not accepted after {self.max_time:g} s")
        if s.phase == "land":
            if t >= max(p.t_end for p in s.plans) + self.final_hold:
                return replace(s.event(t, "end", "land"), phase="end")
            return s
        for i in s.pending:
            s = self._watch(t, s, i, estimates[i])
        if s.pending:
            return self._sense_next(t, s, context)
        return self._next_round(t, s)

    def _watch(self, t: float, s: TeamStatus, i: int, est) -> TeamStatus:
        """Arrival of vehicle ``i`` and, once hovering, the hover time's restart when pushed off."""
        plan = s.plans[i]
        if s.legs[i] == "fly":
            speed = math.sqrt(est[3] ** 2 + est[4] ** 2 + est[5] ** 2)
            if t >= plan.t_end and self._distance(plan.target, est) <= self.tolerance and speed <= self.rest_speed:
                s = s.set(i, legs="hover", hover_since=t).event(t, "arrive", f"{self.vehicles[i]}:{s.targets[i]}")
        elif s.legs[i] == "hover" and self._distance(plan.target, est) > 2.0 * self.tolerance:
            s = s.set(i, hover_since=t)
        return s

    def _sense_next(self, t: float, s: TeamStatus, context) -> TeamStatus:
        """The first vehicle still to sense asks the projector once it hovers, and reads it
        once the hover time is over and the projector has answered."""
        i = s.pending[0]
        if s.legs[i] != "hover":
            return s
        if s.sensing != i:
            return replace(s, sensing=i, visit=s.visit + 1)
        ack = self._ack_port.Eval(context)[0]
        if t - s.hover_since[i] < self.hover_time - 1e-9 or ack < s.visit:
            return s
        v, region = self.vehicles[i], s.targets[i]
        prop = self._props[int(round(self._properties_port.Eval(context)[self._ids.index(region)]))]
        s = s.set(i, legs="done", hover_since=math.nan, regions=s.regions[i] + (region,),
                  observations=s.observations[i] + (prop,))
        return replace(s.event(t, "sense", f"{v}:{region}:{prop}"), pending=s.pending[1:], sensing=-1,
                       round_observations=s.round_observations + ((v, prop),))

    def _next_round(self, t: float, s: TeamStatus) -> TeamStatus:
        """Every arriving vehicle has sensed: step the automaton and start the next round (or land)."""
        move = self.run.step(dict(s.round_observations))
        s = replace(s, round_observations=())
        if move is None:
            if not self.run.accepted:
                return self._fail(t, s, f"the team policy has no move after round {len(self.run.rounds)}: "
                                        "the mission cannot be accepted from here")
            s = replace(s.event(t, "accepted", "team"), accepted=True, phase="land")
            return replace(s, plans=tuple(self._descent(p, t) if self.land else hold_plan(p.target, t) for p in s.plans))
        pending = []
        for i, v in enumerate(self.vehicles):
            nxt = move[v]
            if nxt is None:
                continue
            here = s.targets[i]
            if not self.E.has_edge(here, nxt):
                return self._fail(t, s, f"no path for {v} from {here} to {nxt} in the environment graph")
            plan = path_plan(edge_path(self.E, here, nxt), self.altitude, t, self.cruise_speed, self.max_acceleration)
            s = s.set(i, legs="fly", targets=nxt, plans=plan).event(t, "path", f"{v}:{here}->{nxt}")
            pending.append(i)
        return replace(s, pending=tuple(pending))

    def _descent(self, plan: FlightPlan, t: float) -> FlightPlan:
        x, y, z = plan.target
        return vertical_plan((x, y), z, 0.0, t, self.climb_speed, self.max_acceleration)
