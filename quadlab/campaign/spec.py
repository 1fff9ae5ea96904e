"""The campaign file: its axes, their validation and their Cartesian product.

A campaign file (YAML) names the axes of a campaign; the campaign is their
Cartesian product, one flight per combination::

    name: robustness
    environments:
      - data/surveillance.yaml
      - {generate: city, regions: 12, obstacles: 8, seeds: [0, 1, 2]}
    missions: [file]            # the file's mission, or a list of formulas
    objective: worst-case       # one value or a list (an axis)
    budget: [8.0, 10.0]         # with objective budget: one value or a list
    controllers: [pid, lqr]
    fidelity: [exact, fast]     # optional: the closed loop (rows carry it only when given)
    sensing: [projector, camera]  # optional: how the vehicle reads a region
    team: ["q1@r5", "q1@r5,q2@r3"]  # optional: teams, as --team strings
    cycles: [1, 3]              # optional, persistent missions only: as simulate --cycles
    projector: [adversary, {random: 20}]   # 20 replicates; {sample: N} too
    faults:
      noise: [0.0005, 0.002]
      dropout: [0.0, 0.1]
      latency: [0.0, 0.01]
      gust: [none, [28, 1, 0, 0.3]]
    timeout_s: 300              # wall-clock limit per flight

Every axis but ``environments`` is optional, with the default of ``quadlab
simulate``.  Flights are numbered in a fixed order: environments, missions,
objectives, budgets, controllers, fidelities, sensing, teams, cycles,
projectors (with their replicates), then the fault axes in the order written.
A fidelity and a fault value the fast loop cannot model (a dropout or a
latency) are refused, naming both axes.  Paths are relative to the campaign
file.  A generator may add ``graph: {neighbours: k}`` to the environments it
generates (the environment file's key).

``team`` entries are ``--team`` strings; their form is checked here, their
regions against every environment when the campaign is prepared
(:func:`quadlab.campaign.engine.prepare`), before anything runs.  A row of a
team carries ``team`` and ``vehicles``.  ``cycles`` (positive integers) flies
a persistent mission until its optimising proposition has been shown that many
times after the start (``quadlab simulate --cycles``), for one vehicle or a team
of the ``team`` axis; with a co-safe mission
it is an error naming both, and a persistent mission needs it.
Every error is one line naming the file and the field
(:class:`CampaignSpecError`).

Examples
--------
>>> spec = parse_spec({"name": "demo", "environments": ["data/surveillance.yaml"],
...                    "controllers": ["pid", "lqr"], "projector": ["adversary", {"random": 2}],
...                    "faults": {"noise": [0.0005, 0.002]}}, source="demo.yaml", base=".")
>>> rows = spec.flights()
>>> len(rows), spec.count()
(12, 12)
>>> [(r["controller"], r["projector"], r["seed"], r["noise"]) for r in rows[:4]]
[('pid', 'adversary', 0, 0.0005), ('pid', 'adversary', 0, 0.002), ('pid', 'random', 0, 0.0005), ('pid', 'random', 0, 0.002)]
>>> parse_spec({"name": "x", "environments": ["data/surveillance.yaml"], "faults": {"wind": [1]}}, "x.yaml", ".")
Traceback (most recent call last):
...
quadlab.errors.CampaignSpecError: x.yaml: faults.wind: unknown key (known: noise, dropout, latency, gust)
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from quadlab.errors import CampaignSpecError
from quadlab.io.reading import show, show_kind
from quadlab.objectives import objective_class, objective_names

__all__ = ["CampaignSpec", "CampaignSpecError", "EnvironmentAxis", "load_spec", "parse_spec", "FAULT_AXES",
           "GENERATOR_LIMITS", "MAX_FLIGHTS", "MAX_GENERATED_REGIONS", "OPTIONAL_AXES", "ROW_PARAMETERS"]

#: The fault axes and the default of each (that of ``quadlab simulate``).
FAULT_AXES = {"noise": 0.0005, "dropout": 0.0, "latency": 0.0, "gust": None}
#: The columns of a row that are its parameters, in the expansion order.
ROW_PARAMETERS = ("environment", "mission", "objective", "budget", "controller", "projector", "noise", "dropout",
                  "latency", "gust", "seed")
_TOP = ("name", "environments", "missions", "objective", "budget", "controllers", "fidelity", "sensing", "team",
        "cycles", "projector", "faults", "timeout_s")
#: Optional axes: a row carries its value only when the campaign file names the axis.
OPTIONAL_AXES = ("fidelity", "sensing", "team", "cycles")
_GENERATORS = {"city": ("regions", "obstacles", "seeds", "graph"), "random": ("regions", "obstacles", "seeds", "graph")}
#: Most ``cycles`` of one persistent flight (each is at least one visit of the optimising proposition).
MAX_CYCLES = 1_000
#: Most flights one campaign file may expand to (the rows are streamed, never
#: all held in memory; the dataset of this many rows still fits a laptop).
MAX_FLIGHTS = 1_000_000
#: Largest generated environment, (regions, obstacles), per generator: sizes
#: that generate and validate in a few seconds (``random`` places its regions
#: by rejection, so it grows faster than ``city``).
GENERATOR_LIMITS = {"city": (1_000, 500), "random": (50, 10)}
#: Most regions over all the generated environments of one campaign (each seed
#: is one environment, generated before anything runs, ``--dry-run`` included).
MAX_GENERATED_REGIONS = 5_000



@dataclass(frozen=True)
class EnvironmentAxis:
    """One environment of the campaign: a file, or one seed of a generator.

    ``path`` is the file (for a generated one, ``DIR/environments/NAME.yaml``
    once written); ``generate`` holds the generator's arguments or is None;
    ``neighbours`` is the generated file's ``graph: {neighbours: k}`` (None: none).
    """

    name: str
    path: str | None = None
    generate: tuple | None = None  # (kind, regions, obstacles, seed)
    neighbours: int | None = None

    def environment_dict(self) -> dict:
        """The generated environment's plain mapping (generated environments only)."""
        from quadlab.environment import generate

        assert self.generate is not None, "only a generated environment has a generator's mapping"
        kind, regions, obstacles, seed = self.generate
        if kind == "city":
            data = generate.city_dict(regions, n_blocks=obstacles, seed=seed)
        else:
            data = generate.random_environment_dict(seed, n_obstacles=obstacles, n_regions=regions)
        if self.neighbours is not None:
            data["graph"] = {"neighbours": self.neighbours}
        return data


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign file.

    ``flights()`` expands it into rows (dicts with :data:`ROW_PARAMETERS` and
    ``flight``), in the fixed order of the module docstring.
    """

    name: str
    source: str
    environments: tuple[EnvironmentAxis, ...]
    missions: tuple[str, ...]  # "file" or formulas
    objectives: tuple[str, ...]
    budgets: tuple[float, ...] | None
    controllers: tuple[str, ...]
    projectors: tuple[tuple[str, int], ...]  # (mode, replicates)
    faults: tuple[tuple[str, tuple], ...]  # (axis, values) in the order written
    timeout_s: float | None
    data: dict = field(repr=False, compare=False, default_factory=dict)
    options: tuple[tuple[str, tuple], ...] = ()  # (optional axis, values) given in the file

    def axis(self, name: str) -> tuple | None:
        """The values of the optional axis ``name`` (:data:`OPTIONAL_AXES`), or None if not given."""
        return dict(self.options).get(name)

    # ------------------------------------------------------------------ expansion
    def _per_mission(self) -> list[tuple]:
        out = []
        for objective in self.objectives:
            budgets = (self.budgets or (None,)) if objective_class(objective).takes_budget else (None,)
            for budget in budgets:
                out.append((objective, budget))
        return out

    def count(self) -> int:
        """The number of flights, without expanding them."""
        n = len(self.environments) * len(self.missions) * len(self._per_mission()) * len(self.controllers)
        n *= sum(k for _, k in self.projectors)
        for _, values in self.options:
            n *= len(values)
        for _, values in self.faults:
            n *= len(values)
        return n

    def flights(self, environment_paths: dict | None = None, missions_of: dict | None = None) -> list[dict]:
        """Every flight's parameters in the expansion order (a list; see :meth:`iter_flights`).

        ``environment_paths`` maps an environment's name to the path written in
        the rows (default: its file, or ``environments/NAME.yaml``);
        ``missions_of`` maps it to its file's mission (for ``missions: [file]``).
        """
        return list(self.iter_flights(environment_paths, missions_of))

    def iter_flights(self, environment_paths: dict | None = None, missions_of: dict | None = None):
        """The rows of :meth:`flights` one at a time, so that a large campaign is
        never held in memory (``campaign --dry-run``, the engine)."""
        fault_names = [name for name, _ in self.faults]
        option_names = [name for name, _ in self.options]
        defaults = {k: v for k, v in FAULT_AXES.items() if k not in fault_names}
        n = 0
        for env in self.environments:
            path = (environment_paths or {}).get(env.name) or env.path or f"environments/{env.name}.yaml"
            for mission in self.missions:
                formula = (missions_of or {}).get(env.name, "file") if mission == "file" else mission
                for (objective, budget), controller, options in itertools.product(
                        self._per_mission(), self.controllers, itertools.product(*(v for _, v in self.options))):
                    for mode, replicates in self.projectors:
                        for seed in range(replicates):
                            for values in itertools.product(*(v for _, v in self.faults)):
                                row = {"flight": n, "environment": path, "mission": formula,
                                       "objective": objective, "budget": budget, "controller": controller,
                                       "projector": mode, **defaults, **dict(zip(fault_names, values)),
                                       "seed": seed}
                                n += 1
                                row = {k: row[k] for k in ("flight", *ROW_PARAMETERS)}
                                for name, value in zip(option_names, options):
                                    row[name] = value
                                    if name == "team":
                                        row["vehicles"] = value.count(",") + 1
                                yield row

    def digest(self, environment_texts: dict[str, str] | None = None) -> str:
        """SHA-256 of the parsed file and of the environment files it names
        (so ``--resume`` can tell a changed campaign)."""
        doc = {"spec": self.data, "environments": {k: hashlib.sha256(v.encode()).hexdigest()
                                                    for k, v in sorted((environment_texts or {}).items())}}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


# --------------------------------------------------------------------------- loading


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign file (YAML)."""
    source = str(path)
    text = _read(path)
    data = _parse_yaml(text, source)
    return parse_spec(data, source=source, base=Path(path).parent)


def _read(path) -> str:
    from quadlab.io.reading import read_text  # bounded, regular files only, strict UTF-8

    return read_text(path, error=_error)


def _parse_yaml(text: str, source: str):
    from quadlab.io.reading import parse_yaml  # no duplicate keys, YAML 1.2 scalars, a depth limit

    return parse_yaml(text, source, error=_error)


def _error(source: str, where: str, message: str) -> CampaignSpecError:
    return CampaignSpecError(f"{source}: {where + ': ' if where else ''}{message}")


def parse_spec(data, source: str = "<memory>", base: str | Path = ".") -> CampaignSpec:
    """Validate the parsed campaign mapping (see the module docstring)."""
    v = _Checker(source)
    if not isinstance(data, dict):
        v.fail("", f"expected a mapping with at least 'name' and 'environments', got {show_kind(data)}")
    v.known(data, "", _TOP)
    if "name" not in data:
        v.fail("name", "missing (the campaign's name)")
    name = data["name"]
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", name):
        v.fail("name", f"expected a name of letters, digits, '_', '.', '-' (at most 64), got {show(name)}")
    if "environments" not in data:
        v.fail("environments", "missing (a list of environment files or generators)")
    envs = _environments(v, data["environments"], Path(base))

    missions = v.list_of(data.get("missions", ["file"]), "missions", _string)
    objectives = v.list_of(data.get("objective", "worst-case"), "objective", _string, scalar=True)
    known_objectives = objective_names()
    for k, o in enumerate(objectives):
        if o not in known_objectives:
            v.fail(f"objective[{k}]" if isinstance(data.get("objective"), list) else "objective",
                   f"unknown objective {show(o)} (choose from {', '.join(known_objectives)})")
    takes_budget = any(objective_class(o).takes_budget for o in objectives)
    budgets = None
    if "budget" in data:
        if not takes_budget:
            v.fail("budget", "is only used with objective: budget")
        budgets = tuple(v.number(b, w, minimum=0.0, strict=True)
                        for b, w in v.items(data["budget"], "budget", scalar=True))
        if len(set(budgets)) != len(budgets):
            v.fail("budget", "a value is repeated")
    elif takes_budget:
        v.fail("budget", "missing: objective 'budget' needs a budget (metres), one value or a list")

    from quadlab.simulation.flight_config import CONTROLLERS

    controllers = v.list_of(data.get("controllers", ["pid"]), "controllers", _string)
    for k, c in enumerate(controllers):
        if c not in CONTROLLERS:
            v.fail(f"controllers[{k}]", f"unknown controller {show(c)} (choose from {', '.join(CONTROLLERS)})")
    projectors = _projectors(v, data.get("projector", ["adversary"]))
    faults = _faults(v, data.get("faults", {}))
    options = _options(v, data, faults)
    timeout = data.get("timeout_s", 300)
    timeout = None if timeout is None else v.number(timeout, "timeout_s", minimum=0.0, strict=True)

    spec = CampaignSpec(name=name, source=source, environments=envs, missions=missions, objectives=objectives,
                        budgets=budgets, controllers=controllers, projectors=projectors, faults=faults,
                        timeout_s=timeout, data=json.loads(json.dumps(data, default=str)), options=options)
    n = spec.count()
    if n == 0:
        v.fail("", "the campaign has no flights (an axis is an empty list)")
    if n > MAX_FLIGHTS:
        v.fail("", f"{n} flights is more than the limit of {MAX_FLIGHTS}")
    return spec


def _environments(v, value, base: Path) -> tuple[EnvironmentAxis, ...]:
    out: list[EnvironmentAxis] = []
    names: dict[str, str] = {}
    generated = 0
    for item, where in v.items(value, "environments"):
        if isinstance(item, str):
            if not item.strip():
                v.fail(where, "expected an environment file name, got an empty string")
            p = Path(item)
            path = str(p if p.is_absolute() else base / p)
            if not Path(path).is_file():
                v.fail(where, f"no such environment file {show(item)}")
            stem = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(item).stem) or "environment"
            axes = [EnvironmentAxis(stem, path=path)]
        elif isinstance(item, dict):
            kind = item.get("generate")
            if kind not in _GENERATORS:
                v.fail(f"{where}.generate", f"expected one of {', '.join(_GENERATORS)}, got {show(kind)}")
            v.known(item, where, ("generate", *_GENERATORS[kind]))
            most_regions, most_obstacles = GENERATOR_LIMITS[kind]
            regions = v.integer(item.get("regions", 12), f"{where}.regions", minimum=1, maximum=most_regions)
            obstacles = v.integer(item.get("obstacles", 8), f"{where}.obstacles", minimum=0, maximum=most_obstacles)
            neighbours = _neighbours(v, item.get("graph"), f"{where}.graph")
            seed_items = v.items(item.get("seeds", [0]), f"{where}.seeds", scalar=True)
            generated += regions * len(seed_items)
            if generated > MAX_GENERATED_REGIONS:
                v.fail(f"{where}.seeds", f"the generated environments would have {generated} regions in all, more "
                                         f"than the limit of {MAX_GENERATED_REGIONS} (fewer seeds or regions)")
            seeds = [v.integer(s, w, minimum=0, maximum=2 ** 32 - 1) for s, w in seed_items]
            tail = "" if neighbours is None else f"-n{neighbours}"
            axes = [EnvironmentAxis(f"{kind}-r{regions}-o{obstacles}-s{s}{tail}", generate=(kind, regions, obstacles, s),
                                    neighbours=neighbours) for s in seeds]
        else:
            v.fail(where, f"expected a file name or a {{generate: ...}} mapping, got {show(item)}")
        for a in axes:
            if a.name in names:
                v.fail(where, f"environment {a.name!r} is already {names[a.name]}")
            names[a.name] = where
            out.append(a)
    return tuple(out)


def _neighbours(v, value, where: str) -> int | None:
    """A generator's ``graph: {neighbours: k}`` (None when absent)."""
    if value is None:
        return None
    if not isinstance(value, dict):
        v.fail(where, f"expected {{neighbours: k}}, got {show(value)}")
    v.known(value, where, ("neighbours",))
    if "neighbours" not in value:
        v.fail(f"{where}.neighbours", "missing (how many nearest regions E keeps per region)")
    return v.integer(value["neighbours"], f"{where}.neighbours", minimum=1, maximum=10**6)


def _projectors(v, value) -> tuple[tuple[str, int], ...]:
    out = []
    for item, where in v.items(value, "projector", scalar=True):
        if item in ("adversary",):
            out.append(("adversary", 1))
        elif isinstance(item, dict) and len(item) == 1 and next(iter(item)) in ("random", "sample"):
            mode, n = next(iter(item.items()))
            out.append((mode, v.integer(n, f"{where}.{mode}", minimum=1, maximum=1_000_000)))
        elif item in ("random", "sample"):
            out.append((item, 1))
        else:
            v.fail(where, f"expected adversary, {{random: N}} or {{sample: N}}, got {show(item)}")
        if out[-1][0] in (mode for mode, _ in out[:-1]):
            v.fail(where, f"projector {out[-1][0]} is already given (its replicates would fly the same seeds again)")
    return tuple(out)


def _faults(v, value) -> tuple[tuple[str, tuple], ...]:
    if not isinstance(value, dict):
        v.fail("faults", f"expected a mapping of fault axes ({', '.join(FAULT_AXES)}), got {show(value)}")
    v.known(value, "faults", tuple(FAULT_AXES))
    bounds = {"noise": (0.0, 0.5), "dropout": (0.0, 0.99), "latency": (0.0, 1.0)}
    out = []
    for axis, values in value.items():
        checked = []
        for item, where in v.items(values, f"faults.{axis}", scalar=(axis != "gust")):
            if axis == "gust":
                checked.append(_gust(v, item, where))
            else:
                lo, hi = bounds[axis]
                checked.append(v.number(item, where, minimum=lo, maximum=hi))
        if len(set(map(repr, checked))) != len(checked):
            v.fail(f"faults.{axis}", "a value is repeated (each would fly the same flights again)")
        out.append((axis, tuple(checked)))
    return tuple(out)


def _options(v, data: dict, faults) -> tuple[tuple[str, tuple], ...]:
    """The optional axes given (fidelity, sensing, team, cycles), checked; a fidelity
    with a fault value it cannot model is refused, naming both."""
    from quadlab.simulation.flight_config import FIDELITIES, SENSING

    out = []
    for axis, choices in (("fidelity", FIDELITIES), ("sensing", SENSING)):
        if axis not in data:
            continue
        values = v.list_of(data[axis], axis, _string, scalar=True)
        for k, value in enumerate(values):
            if value not in choices:
                where = f"{axis}[{k}]" if isinstance(data[axis], list) else axis
                v.fail(where, f"unknown {axis} {show(value)} (choose from {', '.join(choices)})")
        out.append((axis, values))
    fidelities = dict(out).get("fidelity", ())
    if "fast" in fidelities:
        where = f"fidelity[{fidelities.index('fast')}]" if isinstance(data["fidelity"], list) else "fidelity"
        for axis, what in (("dropout", "motion-capture dropouts"), ("latency", "motion-capture latency")):
            for j, value in enumerate(dict(faults).get(axis, ())):
                if value:
                    v.fail(where, f"fast with faults.{axis}[{j}] = {value:g}: fidelity fast cannot model {what} "
                                  "(fly it with fidelity exact)")
    if "team" in data:
        out.append(("team", _teams(v, data["team"])))
    if "cycles" in data:
        cycles = tuple(v.integer(c, w, minimum=1, maximum=MAX_CYCLES)
                       for c, w in v.items(data["cycles"], "cycles", scalar=True))
        if len(set(cycles)) != len(cycles):
            v.fail("cycles", "a value is repeated")
        out.append(("cycles", cycles))
    return tuple(out)


def _teams(v, value) -> tuple[str, ...]:
    """The ``team`` axis: ``--team`` strings of the right form (``NAME@REGION,...``),
    each written the same way in the rows (no spaces); names and regions are
    checked in :func:`quadlab.campaign.engine.prepare`, against every environment."""
    from quadlab.environment.team_fields import split_team_option
    from quadlab.errors import InputError

    out: list[str] = []
    for item, where in v.items(value, "team", scalar=True):
        try:
            items, _ = split_team_option(item, option=where)
        except InputError as exc:
            v.fail("", str(exc))
        text = ",".join(items)
        if text in out:
            v.fail(where, f"team {text!r} is already team[{out.index(text)}]")
        out.append(text)
    return tuple(out)


def _gust(v, item, where) -> str | None:
    from quadlab.simulation.config import FlightConfigError, Gust

    if item is None or item == "none":
        return None
    if isinstance(item, list) and len(item) == 4:
        nums = [v.number(x, f"{where}[{k}]") for k, x in enumerate(item)]
        try:
            return Gust(nums[0], nums[1], (nums[2], nums[3])).label()
        except FlightConfigError as exc:
            v.fail(where, str(exc))
    v.fail(where, f"expected none or [start, duration, fx, fy], got {show(item)}")


# --------------------------------------------------------------------------- checks


def _string(v, item, where):
    if not isinstance(item, str) or not item.strip():
        v.fail(where, f"expected a non-empty string, got {show(item)}")
    return item


class _Checker:
    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, message: str):
        raise CampaignSpecError(f"{self.source}: {where + ': ' if where else ''}{message}")

    def known(self, data: dict, where: str, keys) -> None:
        for key in data:
            if key not in keys:
                self.fail(f"{where}.{key}" if where else str(key), f"unknown key (known: {', '.join(keys)})")

    def items(self, value, where: str, scalar: bool = False):
        """(item, field) pairs of a list; a single scalar counts as a list of one when allowed."""
        if scalar and not isinstance(value, (list, dict)):
            return [(value, where)]
        if isinstance(value, dict) and scalar:
            return [(value, where)]
        if not isinstance(value, list):
            self.fail(where, f"expected a list, got {show(value)}")
        if not value:
            self.fail(where, "expected a non-empty list")
        return [(x, f"{where}[{k}]") for k, x in enumerate(value)]

    def list_of(self, value, where: str, check, scalar: bool = False) -> tuple:
        out = tuple(check(self, x, w) for x, w in self.items(value, where, scalar=scalar))
        if len(set(map(repr, out))) != len(out):
            self.fail(where, "a value is repeated")
        return out

    def number(self, value, where, minimum=None, maximum=None, strict=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected a number, got {show(value)}")
        x = float(value) if abs(value) < 1e300 else math.inf
        if not math.isfinite(x):
            self.fail(where, f"expected a finite number, got {show(value)}")
        if minimum is not None and (x <= minimum if strict else x < minimum):
            self.fail(where, f"must be {'>' if strict else '>='} {minimum:g}, got {x:g}")
        if maximum is not None and x > maximum:
            self.fail(where, f"must be <= {maximum:g}, got {x:g}")
        return x

    def integer(self, value, where, minimum=0, maximum=None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(where, f"expected an integer, got {show(value)}")
        if value < minimum or (maximum is not None and value > maximum):
            self.fail(where, f"must be between {minimum} and {maximum}, got {value}")
        return int(value)
