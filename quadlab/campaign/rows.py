"""The flown columns of a campaign row, from a flight's result.

A single vehicle's flight gives the columns of ``quadlab simulate --json``, as
before.  A row of the ``team`` axis adds the team's columns:
``min_vehicle_separation`` (m; None for a team of one), ``makespan_s`` (the
simulated seconds from take-off to the mission's acceptance),
``vehicle_flown_distance`` and ``vehicle_regions`` (each vehicle's, in team
order).  A team of two or more fills the single flight's columns with the
team's totals: ``planned_distance`` and ``flown_distance`` summed over the
vehicles (the total-distance cost), ``max_tracking_error`` the largest, the
clearances the least, ``entered_other_regions`` as ``VEHICLE:REGION``;
``regions`` and ``observations`` (one vehicle's visits) are None there, and
``vehicle_regions`` holds each vehicle's as ``r5,r1,...``.  The team an
environment file declares (flown by a campaign without the axis) gets its
``team`` and ``vehicles`` columns from the flight.
"""

from __future__ import annotations

import math

__all__ = ["flight_columns"]


def flight_columns(result, team: bool) -> dict:
    """The flown columns of a row: ``result`` of :func:`quadlab.simulation.simulate`,
    ``team`` whether the row belongs to a campaign's team axis."""
    from quadlab.simulation.team_flight import TeamSimulationResult

    if isinstance(result, TeamSimulationResult):
        out = _team_columns(result)
        if not team:  # the team an environment file declares, named in the rows as the axis would
            out.update(team=_team_text(result.to_dict()["vehicles"]), vehicles=len(result.vehicles))
        return out
    out = result.to_dict()
    if team:
        out.update(min_vehicle_separation=None, makespan_s=_accepted_at(result.events),
                   vehicle_flown_distance=[out["flown_distance"]], vehicle_regions=[",".join(out["regions"])])
    return out


def _team_columns(result) -> dict:
    d = result.to_dict()
    per = d["vehicles"]
    flown = [per[v]["flown_distance"] for v in per]
    errors = [e for e in (per[v]["max_tracking_error"] for v in per) if e is not None]
    return {
        "regions": None, "observations": None, "accepted": d["accepted"], "success": d["success"],
        "planned_distance": math.fsum(per[v]["planned_distance"] or 0.0 for v in per),
        "flown_distance": math.fsum(f for f in flown if f is not None),  # a vehicle that never flew: 0 m
        "max_tracking_error": max(errors) if errors else None,
        "min_obstacle_clearance": d["min_obstacle_clearance"], "min_boundary_clearance": d["min_boundary_clearance"],
        "entered_other_regions": [f"{v}:{r}" for v, r_ in result.vehicles.items() for r in r_.entered_other_regions],
        "sim_time": d["sim_time"], "wall_time": d["wall_time"], "failures": d["failures"],
        "min_vehicle_separation": d["min_vehicle_separation"], "makespan_s": d["makespan_s"],
        "vehicle_flown_distance": flown, "vehicle_regions": [",".join(per[v]["regions"]) for v in per],
    }


def _team_text(per: dict) -> str | None:
    """``q1@r5,q2@r3`` from each vehicle's sensed regions, the initial first (None if one has none)."""
    if not all(per[v]["regions"] for v in per):
        return None
    return ",".join(f"{v}@{per[v]['regions'][0]}" for v in per)


def _accepted_at(events) -> float | None:
    """The simulated time of the supervisor's first ``accepted`` event (None: never accepted)."""
    return next((float(t) for t, kind, _ in events if kind == "accepted"), None)
