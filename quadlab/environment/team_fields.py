"""The team fields of an environment file: ``team``, ``team_separation``, ``cost``, ``graph``.

* ``team: [{name: q1, initial_region: r5}, ...]``: the vehicles, in order; names
  are ``[a-z][a-z0-9_]*`` (at most 64 characters), distinct, and differ from
  every property name; each starts on a region of its own.  With ``team`` the
  top-level ``initial_region`` may be left out; if present it must be the first
  vehicle's.
* ``team_separation`` (m, >= 0): how far apart two legs of one round, and a leg and
  a holding vehicle's centre, stay; default ``2 * (radius + safety_margin)``.
* ``cost``: ``total-distance`` (default) or ``makespan``.
* ``graph: {neighbours: k}``: ``E`` keeps each region's ``k`` nearest regions by
  path length, made symmetric.

:func:`parse_team_option` reads the command line's ``--team q1@r5,q2@r3`` with the same rules.

Examples
--------
>>> from quadlab import load_environment
>>> env = load_environment("data/surveillance.yaml")
>>> parse_team_option("q1@r5,q2@r3", env)
(Vehicle(name='q1', initial_region='r5'), Vehicle(name='q2', initial_region='r3'))
>>> parse_team_option("q1@r5,q2@r5", env)
Traceback (most recent call last):
...
quadlab.errors.InputError: team: q2@r5: vehicles q1 and q2 both start on region 'r5'
"""

from __future__ import annotations

from dataclasses import dataclass

from quadlab.environment.fields import EnvironmentFileError, FieldValidator
from quadlab.errors import InputError
from quadlab.io.reading import show

__all__ = ["COSTS", "TEAM_KEYS", "Vehicle", "default_separation", "parse_team_option", "split_team_option", "team_settings"]

#: The costs of a team's round: the sum of its legs, or its longest leg.
COSTS = ("total-distance", "makespan")
#: The optional top-level keys this module reads.
TEAM_KEYS = ("team", "team_separation", "cost", "graph")
#: The most vehicles in a team (the joint structure grows as regions ** vehicles).
MAX_VEHICLES = 8


@dataclass(frozen=True)
class Vehicle:
    """A member of the team: its name and the region it starts on."""

    name: str
    initial_region: str


def default_separation(robot) -> float:
    """``2 * (radius + safety_margin)``: two discs of the robot's inflated size do not meet."""
    return 2.0 * robot.inflation


def _check_team(v: FieldValidator, entries, region_ids, properties, where_of) -> tuple[Vehicle, ...]:
    """The vehicles of ``entries`` ``[(name, region), ...]``; ``where_of(k, part)`` names the field."""
    if not entries:
        v.fail(where_of(None, None), "expected a non-empty list of vehicles")
    if len(entries) > MAX_VEHICLES:
        v.fail(where_of(None, None), f"{len(entries)} vehicles, more than the limit of {MAX_VEHICLES}")
    regions, props = set(region_ids), set(properties)
    names: dict[str, int] = {}
    starts: dict[str, str] = {}
    out = []
    for k, (name, region) in enumerate(entries):
        v.vehicle_name(name, where_of(k, "name"))
        if name in props:
            v.fail(where_of(k, "name"), f"vehicle {name!r} has the name of a property")
        if name in names:
            v.fail(where_of(k, "name"), f"vehicle {name!r} named twice")
        names[name] = k
        if not isinstance(region, str) or region not in regions:
            v.fail(where_of(k, "initial_region"), f"unknown region {show(region)}")
        if region in starts:
            v.fail(where_of(k, "initial_region"), f"vehicles {starts[region]} and {name} both start on region {region!r}")
        starts[region] = name
        out.append(Vehicle(name, region))
    return tuple(out)


def team_settings(v: FieldValidator, data: dict, region_ids, properties) -> dict:
    """The team keys of a validated top-level mapping, as Environment's keyword arguments."""
    out: dict = {}
    if data.get("team") is not None:
        raw = data["team"]
        if not isinstance(raw, list):
            v.fail("team", f"expected a list of vehicles {{name, initial_region}}, got {show(raw)}")
        entries = []
        for k, item in enumerate(raw):
            v.mapping(item, f"team[{k}]", ("name", "initial_region"), ())
            entries.append((item["name"], item["initial_region"]))

        def where_of(k, part):
            return "team" if k is None else f"team[{k}].{part}"

        team = _check_team(v, entries, region_ids, properties, where_of)
        if "initial_region" in data and data["initial_region"] != team[0].initial_region:
            v.fail("initial_region", f"{show(data['initial_region'])} is not the first vehicle's initial region {team[0].initial_region!r}")
        out["team"] = team
    if data.get("team_separation") is not None:
        out["team_separation"] = v.number(data["team_separation"], "team_separation", minimum=0.0)
    if data.get("cost") is not None:
        if data["cost"] not in COSTS:
            v.fail("cost", f"expected one of {', '.join(COSTS)}, got {show(data['cost'])}")
        out["cost"] = data["cost"]
    if data.get("graph") is not None:
        g = data["graph"]
        v.mapping(g, "graph", ("neighbours",), ())
        k = g["neighbours"]
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 10**6:
            v.fail("graph.neighbours", f"expected a whole number of neighbours >= 1, got {show(k)}")
        out["graph_neighbours"] = int(k)
    return out


def _option_error(option: str, message: str) -> InputError:
    """``option: message``; a parameter name (``team``) is written as the command's flag by the CLI."""
    if option.isidentifier():
        return InputError.naming("{" + option + "}: {message}", (option,), message=message)
    return InputError(f"{option}: {message}")


def split_team_option(text: str, option: str = "team") -> tuple[list[str], list[tuple[str, str]]]:
    """The items of ``NAME@REGION,NAME@REGION,...`` and their ``(name, region)`` pairs,
    before any environment is read (the form only; the message names the parameter ``option``)."""
    if not isinstance(text, str) or not text.strip():
        raise _option_error(option, f"expected vehicles as NAME@REGION,NAME@REGION,..., got {show(text)}")
    items = [p.strip() for p in text.split(",")]
    entries = []
    for item in items:
        if item.count("@") != 1:
            raise _option_error(option, f"expected NAME@REGION, got {show(item)}")
        name, region = item.split("@")
        entries.append((name, region))
    return items, entries


def parse_team_option(text: str, env, option: str = "team") -> tuple[Vehicle, ...]:
    """``team="q1@r5,q2@r3"`` (the command's ``--team``) for ``env``: the same rules as the
    file's ``team``; the message names the parameter ``option``."""
    items, entries = split_team_option(text, option)
    v = FieldValidator(option)

    def where_of(k, part):
        return "" if k is None else items[k]

    try:
        return _check_team(v, entries, env.region_ids, env.properties, where_of)
    except EnvironmentFileError as exc:
        where = exc.field
        raise _option_error(option, f"{where + ': ' if where else ''}{exc.message}") from None
