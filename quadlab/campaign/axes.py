"""The ``team`` and ``cycles`` axes against the campaign's environments and
missions: checked by :func:`quadlab.campaign.engine.prepare`, before anything
runs or is written (``--dry-run`` included); every error is one line naming
the campaign file, the field and the entry (:class:`CampaignSpecError`).

* :func:`check_teams`: each team's names and regions on every environment
  (:func:`quadlab.environment.team_fields.parse_team_option`), and a team of two
  or more with each fidelity and sensing of the campaign (the team flight's
  rule, :func:`quadlab.simulation.team_loop.check_team_config`);
* :func:`check_cycles`: ``cycles`` flies persistent missions only, and a
  persistent mission needs it.
"""

from __future__ import annotations

import itertools

from quadlab.campaign.spec import CampaignSpec, CampaignSpecError

__all__ = ["check_cycles", "check_teams"]


def _where(spec: CampaignSpec, axis: str, k: int) -> str:
    """The field of the ``k``-th value of ``axis`` as the campaign file wrote it."""
    return f"{axis}[{k}]" if isinstance(spec.data.get(axis), list) else axis


def check_teams(spec: CampaignSpec, envs: dict) -> None:
    """Every team of the ``team`` axis on every environment: names and regions."""
    from quadlab.environment.team_fields import parse_team_option
    from quadlab.errors import InputError

    for k, team in enumerate(spec.axis("team") or ()):
        for name, env in envs.items():
            try:
                parse_team_option(team, env, option=_where(spec, "team", k))
            except InputError as exc:
                raise CampaignSpecError(f"{spec.source}: {exc} (in environment {name})") from None
        if team.count(",") and (spec.axis("fidelity") or spec.axis("sensing")):
            _check_team_flight(spec, k, team)


def _check_team_flight(spec: CampaignSpec, k: int, team: str) -> None:
    """A team of two or more with every fidelity and sensing of the campaign: the team
    flight's own rule (:func:`quadlab.simulation.team_loop.check_team_config`)."""
    from quadlab.simulation.config import FlightConfigError
    from quadlab.simulation.flight_config import FlightConfig
    from quadlab.simulation.team_loop import check_team_config

    given = [axis for axis in ("fidelity", "sensing") if spec.axis(axis)]
    for values in itertools.product(*(spec.axis(axis) for axis in given)):
        try:
            check_team_config(FlightConfig.from_parameters(**dict(zip(given, values))))
        except FlightConfigError as exc:
            with_ = " and ".join(f"{axis} {value}" for axis, value in zip(given, values))
            raise CampaignSpecError(f"{spec.source}: {_where(spec, 'team', k)}: {team} with {with_}: {exc}") from None


def check_cycles(spec: CampaignSpec, missions: dict) -> None:
    """``cycles`` flies persistent missions only, and a persistent mission needs it
    (its flights never end otherwise).  A formula in neither class is left to its
    rows' synthesis, as without the axis."""
    from quadlab.spec.buchi.fragment import classify
    from quadlab.spec.scltl import FormulaError

    cycles = spec.axis("cycles")
    for k, mission in enumerate(spec.missions):
        where = _where(spec, "missions", k)
        texts = ({f"{where} (file: environment {n}'s mission {m!r})": m for n, m in missions.items()}
                 if mission == "file" else {f"{where} {mission!r}": mission})
        for named, formula in texts.items():
            try:
                persistent = classify(formula).persistent
            except FormulaError:
                continue
            if cycles is not None and not persistent:
                raise CampaignSpecError(f"{spec.source}: cycles: {named} is co-safe (its flights end when it is "
                                        "accepted); cycles applies to persistent missions only")
            if cycles is None and persistent:
                raise CampaignSpecError(f"{spec.source}: {named} is persistent (its flights never end): give cycles, "
                                        "e.g. cycles: [3] (how many times its optimising proposition is shown)")
