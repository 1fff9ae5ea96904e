"""The supervisor: runs the control automaton in the loop (paper Sec. III-B, IV-B).

:class:`Supervisor` takes off at the initial region, then repeats: fly the
commanded path; on arrival (estimated position within a tolerance of the
region centre and nearly at rest) hover for the sensing time; read the
property the projector shows there; step the control automaton with it; fly
the path of ``E`` to the region it returns.  When the automaton accepts, the
quadrotor lands (or hovers) at the last region and the simulation ends.  A
maximum simulation time and a maximum distance from the setpoint guard
against runs that never end or get out of control.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Self

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from quadlab.abstraction.environment_graph import edge_path
from quadlab.simulation.config import check_profile
from quadlab.simulation.trajectory import FlightPlan, hold_plan, path_plan, vertical_plan

__all__ = ["MissionStatus", "StatusRecord", "Supervisor"]


@dataclass(frozen=True, kw_only=True)
class StatusRecord:
    """What a supervisor's state records of the mission, for one vehicle
    (:class:`MissionStatus`) or a team (``team_supervisor.TeamStatus``, a tuple
    per vehicle in ``regions`` and ``observations``): keyword-only fields after
    each state's own, immutable (copied as itself), events appended by :meth:`event`.
    """

    visit: int = 0
    regions: tuple = ()
    observations: tuple = ()
    events: tuple = ()
    accepted: bool = False
    failure: str | None = None

    def __deepcopy__(self, memo):
        return self

    def event(self, t: float, kind: str, detail: str = "") -> Self:
        """This state with the event ``(t, kind, detail)`` appended."""
        return replace(self, events=self.events + ((float(t), kind, detail),))

    def times(self, kind: str) -> list[float]:
        return [t for t, k, _ in self.events if k == kind]


@dataclass(frozen=True)
class MissionStatus(StatusRecord):
    """The supervisor's state (immutable; each update makes a new one).

    Attributes
    ----------
    phase : str
        'takeoff', 'fly', 'hover', 'land', 'final' (hold after acceptance) or 'end'.
    target : str
        Region being flown to or hovered over.
    plan : FlightPlan
        Current flight plan.
    hover_since : float
        Time the current hover began (nan when not hovering).
    visit : int
        Number of sensing requests made so far (the projector handles each once).
    regions, observations : tuple of str
        Regions sensed so far (the initial first) and what was observed there.
    events : tuple of (time, kind, detail)
        'takeoff', 'path', 'arrive', 'sense', 'accepted', 'end', 'failure'.
    accepted : bool
    failure : str or None
    attempts : int
        Frames refused so far at the current visit (camera sensing).
    readings : tuple of (region, shown, read, confidence, frames)
        Camera sensing: per visit, what the projector showed, what the camera
        read, the reading's confidence and the frames it took.
    """

    phase: str
    target: str
    plan: FlightPlan
    hover_since: float = math.nan
    attempts: int = 0
    readings: tuple = ()


class Supervisor(LeafSystem):
    """Runs the control automaton: decides when to sense and where to fly next.

    Parameters
    ----------
    env : Environment
    E : networkx.Graph, the environment graph (paths on edge attribute ``path``).
    run : a run of the control automaton (``step``, ``accepted``), stepped here.
    start : str
        The initial region (the control automaton's ``initial_region``).
    altitude : float
        Flight altitude (m).
    cruise_speed, max_acceleration : float
        Profile of the horizontal paths (m/s, m/s^2).
    climb_speed : float
        Vertical speed of take-off and landing (m/s).
    hover_time : float
        Time over a region centre, at rest, before sensing (s).
    tolerance, rest_speed : float
        Arrival test: estimated position within ``tolerance`` (m) of the centre
        at altitude and speed below ``rest_speed`` (m/s).
    land : bool
        Land at the last region after acceptance (else hover there).
    final_hold : float
        Time to hold after landing or at the final hover before ending (s).
    max_time : float
        Simulation time after which the run ends with a timeout failure (s).
    abort_distance : float
        The run is aborted if the estimate is farther than this from the
        setpoint (m).
    rate : float
        Update rate (Hz).
    on_plan : callable, optional
        Called with each new plan as the supervisor adopts it (it hands it to
        Drake's ``TrajectorySource``).
    camera : CameraReader, optional
        Sense with the onboard camera (:mod:`quadlab.simulation.camera`): the
        ``frame`` input is rendered and classified at each sensing; a refused
        reading is sensed again at the next update, up to ``MAX_ATTEMPTS``
        frames.  Without it the supervisor reads the projector's state.
    estimator : PositionKalmanFilter made with ``params``, optional
        Read that filter's state and known-input inputs (inputs ``filter_state`` and
        ``propeller_force_attitude``) instead of ``estimate``, and predict the estimate
        from them inside the update (the exact loop: no Python call for the estimate).

    Input ports
    -----------
    estimate : 6-vector (position, velocity); with ``estimator``, filter_state and
        propeller_force_attitude instead (the filter's state output and input).
    properties : n_regions-vector from the projector.
    acknowledged_visit : 1-vector from the projector.
    frame : ImageRgba8U, the camera's colour image (with ``camera`` only).

    Output ports
    ------------
    plan : abstract FlightPlan (to the trajectory generator).
    sensing : 2-vector ``(region index or -1, visit number)`` (to the projector).
    """

    def __init__(self, env, E, run, *, start: str, altitude: float = 1.0, cruise_speed: float = 0.5,
                 max_acceleration: float = 0.5, climb_speed: float = 0.3, hover_time: float = 1.0,
                 tolerance: float = 0.05, rest_speed: float = 0.05, land: bool = True, final_hold: float = 1.0,
                 max_time: float = 300.0, abort_distance: float = 0.5, rate: float = 50.0, on_plan=None,
                 camera=None, estimator=None):
        super().__init__()
        self._on_plan = on_plan
        self._setpoint = [0.0] * 10  # evaluate()'s buffer (plain floats)
        self.camera = camera
        check_profile(cruise_speed, max_acceleration)
        check_profile(climb_speed, max_acceleration, "climb")
        self.env, self.E, self.run = env, E, run
        self.altitude = altitude
        self.cruise_speed, self.max_acceleration, self.climb_speed = cruise_speed, max_acceleration, climb_speed
        self.hover_time, self.tolerance, self.rest_speed = hover_time, tolerance, rest_speed
        self.land, self.final_hold = land, final_hold
        self.max_time, self.abort_distance = max_time, abort_distance
        self._ids = env.region_ids
        self._props = env.properties
        cx, cy = env.region(start).center
        takeoff = vertical_plan((cx, cy), 0.0, altitude, 0.0, climb_speed, max_acceleration)
        initial = MissionStatus("takeoff", start, takeoff).event(0.0, "takeoff", start)
        self._status = self.DeclareAbstractState(AbstractValue.Make(initial))
        self._status_group = int(self._status)  # a plain int: pydrake's accessors take it faster
        self._estimator, self._estimate = estimator, np.zeros(6)
        if estimator is None:
            self._estimate_port = self.DeclareVectorInputPort("estimate", 6)
        else:
            self._filter_port = self.DeclareVectorInputPort("filter_state", estimator.state_size)
            self._filter_inputs_port = self.DeclareVectorInputPort("propeller_force_attitude", 10)
        self._properties_port = self.DeclareVectorInputPort("properties", len(self._ids))
        self._ack_port = self.DeclareVectorInputPort("acknowledged_visit", 1)
        if camera is not None:
            from pydrake.systems.sensors import ImageRgba8U

            self._frame_port = self.DeclareAbstractInputPort("frame", AbstractValue.Make(ImageRgba8U()))
        ticket = {self.abstract_state_ticket(self._status)}
        self.DeclareAbstractOutputPort("plan", lambda: AbstractValue.Make(takeoff), self._calc_plan, ticket)
        # the sensing request as discrete state, written with the status: the projector reads it
        # at every tick without a Python call
        self._sensing = self.DeclareDiscreteState(np.array(self._sensing_request(initial)))
        self.DeclareStateOutputPort("sensing", self._sensing)
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate, 0.0, self._update)

    # ------------------------------------------------------------------ outputs
    def status(self, context) -> MissionStatus:
        return context.get_abstract_state(self._status_group).get_value()

    def _calc_plan(self, context, output):
        output.set_value(self.status(context).plan)

    def _sensing_request(self, s: MissionStatus) -> tuple[float, float]:
        """``(region index or -1, visit number)`` of status ``s``."""
        return (float(self._ids.index(s.target)) if s.phase == "hover" else -1.0, float(s.visit))

    # ------------------------------------------------------------------ update
    def _update(self, context, state):
        t = context.get_time()
        s = self.status(context)
        est = self._read_estimate(context, t)
        new = self._step(t, s, est, context)
        if new is not s:
            state.get_mutable_abstract_state(self._status).set_value(new)
            state.get_mutable_discrete_state().get_mutable_value(self._sensing)[:] = self._sensing_request(new)
            if self._on_plan is not None and new.plan is not s.plan:
                self._on_plan(new.plan)
        if new.phase == "end":
            return EventStatus.ReachedTermination(self, new.failure or "mission over")
        return EventStatus.Succeeded()

    def _read_estimate(self, context, t: float) -> list:
        if self._estimator is None:
            return self._estimate_port.Eval(context).tolist()
        self._estimator.predict_into(self._filter_port.Eval(context), t, self._filter_inputs_port.Eval(context),
                                     self._estimate)
        return self._estimate.tolist()

    def _distance(self, s: MissionStatus, est) -> float:
        x, y, z = s.plan.target
        return math.sqrt((est[0] - x) ** 2 + (est[1] - y) ** 2 + (est[2] - z) ** 2)

    def _arrived(self, t: float, s: MissionStatus, est) -> bool:
        speed = math.sqrt(est[3] ** 2 + est[4] ** 2 + est[5] ** 2)
        return t >= s.plan.t_end and self._distance(s, est) <= self.tolerance and speed <= self.rest_speed

    def _fail(self, t: float, s: MissionStatus, message: str) -> MissionStatus:
        return replace(s.event(t, "failure", message), phase="end", failure=message)

    def _step(self, t: float, s: MissionStatus, est, context) -> MissionStatus:
        if s.phase == "end":
            return s
        x, y, z = s.plan.evaluate(t, self._setpoint)[:3]
        off = math.sqrt((est[0] - x) ** 2 + (est[1] - y) ** 2 + (est[2] - z) ** 2)
        if off > self.abort_distance:
            return self._fail(t, s, f"aborted: {off:.2f} m from the setpoint at t = {t:.1f} s "
                                    f"(limit {self.abort_distance:.2f} m)")
        if t >= self.max_time:
            if s.accepted:  # landing or final hover cut short: the mission itself is done
                return replace(s.event(t, "end", "max_time"), phase="end")
            return self._fail(t, s, f"timeout: mission not accepted after {self.max_time:g} s")

        if s.phase in ("takeoff", "fly"):
            if self._arrived(t, s, est):
                s = replace(s.event(t, "arrive", s.target), phase="hover", hover_since=t, visit=s.visit + 1)
            return s
        if s.phase == "hover":
            # pushed off: the hover time starts again.  Hysteresis: once arrived, only
            # leaving twice the tolerance counts, so estimate noise does not restart it.
            if self._distance(s, est) > 2.0 * self.tolerance:
                return replace(s, hover_since=t)
            ack = self._ack_port.Eval(context)[0]
            if t - s.hover_since < self.hover_time - 1e-9 or ack < s.visit:
                return s
            return self._sense(t, s, context)
        if s.phase in ("land", "final"):
            if t >= s.plan.t_end + self.final_hold:
                return replace(s.event(t, "end", s.phase), phase="end")
            return s
        raise AssertionError(f"unknown phase {s.phase!r}")

    def _sense(self, t: float, s: MissionStatus, context) -> MissionStatus:
        region = s.target
        shown = self._props[int(round(self._properties_port.Eval(context)[self._ids.index(region)]))]
        prop = shown
        if self.camera is not None:
            from quadlab.simulation.camera import MAX_ATTEMPTS

            reading = self.camera.read(t, region, self._frame_port.Eval(context), s.visit, s.attempts, shown)
            if reading.refused and s.attempts + 1 < MAX_ATTEMPTS:
                return replace(s.event(t, "refused", f"{region}:{reading.prop}:{reading.confidence:.2f}"),
                               attempts=s.attempts + 1)
            prop = reading.prop
            s = replace(s, attempts=0,
                        readings=s.readings + ((region, shown, prop, reading.confidence, s.attempts + 1),))
        nxt = self.run.step(region, prop)
        s = replace(s.event(t, "sense", f"{region}:{prop}"), regions=s.regions + (region,),
                    observations=s.observations + (prop,), hover_since=math.nan)
        if nxt is None and not self.run.accepted:
            # the policy has no move here (acceptance has probability 0 from this
            # state): the flight ends, unaccepted
            return self._fail(t, s, f"the policy has no move from {region} after {prop}: "
                                    "the mission cannot be accepted from here")
        if self.run.accepted:
            s = replace(s.event(t, "accepted", region), accepted=True)
            x, y, z = s.plan.target
            if self.land:
                plan = vertical_plan((x, y), z, 0.0, t, self.climb_speed, self.max_acceleration)
                return replace(s, phase="land", plan=plan)
            return replace(s, phase="final", plan=hold_plan((x, y, z), t))
        if not self.E.has_edge(region, nxt):
            return self._fail(t, s, f"no path from {region} to {nxt} in the environment graph")
        path = edge_path(self.E, region, nxt)
        plan = path_plan(path, self.altitude, t, self.cruise_speed, self.max_acceleration)
        return replace(s.event(t, "path", f"{region}->{nxt}"), phase="fly", target=nxt, plan=plan)
