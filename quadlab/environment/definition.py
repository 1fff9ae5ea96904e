"""The planar polytopic environment of the paper (Sec. II).

An environment is the tuple ``E = (b, R, O, Pi, ~)`` of Ulusoy et al. (ICRA 2013):
a boundary polygon ``b``, regions of interest ``R``, disjoint obstacles ``O``, a
finite set of properties ``Pi`` and a satisfaction relation ``~`` between regions
and properties.  A region may show any of the properties it is related to; which
one it shows is chosen nondeterministically by the environment, and the quadrotor
senses it when it is over the region's centre.

Environments are read from YAML files (see ``data/surveillance.yaml``) by
:func:`load_environment`, which validates every field and raises
:class:`EnvironmentFileError`, one line naming the file and the field, on bad
input.  The file is read by :mod:`quadlab.io.reading` (a regular UTF-8 file of
at most 16 MiB, strict YAML: no duplicate keys, ``no``/``on`` are strings,
``1e-3`` is a number).  Names:

* region and obstacle ids are ``[A-Za-z_][A-Za-z0-9_-]*``, property names
  ``[a-z][a-z0-9_]*`` (not ``true`` or ``false``), both ASCII and at most
  :data:`MAX_NAME_LENGTH` characters, so they are safe in formulas, file names,
  exported programs and figure titles;
* the environment's ``name`` is any single line of printable text of at most
  :data:`MAX_TITLE_LENGTH` characters (it may hold ``$``: whoever draws it
  escapes matplotlib's mathtext);
* colours are ``#rgb``/``#rrggbb`` (with alpha), CSS colour names, matplotlib's
  one-letter, ``tab:`` and ``C0``... names or a grey level ``"0.5"``; other
  matplotlib colour names are checked with matplotlib, imported only then.

Numbers are finite, and coordinates and lengths are at most
:data:`MAX_COORDINATE` metres in size; a polygon has at most
:data:`MAX_POLYGON_VERTICES` vertices.

Examples
--------
>>> from quadlab import load_environment
>>> env = load_environment("data/surveillance.yaml")
>>> [r.id for r in env.regions]
['r1', 'r2', 'r3', 'r4', 'r5']
>>> env.region("r2").properties
('rwd2', 'rwd3', 'dmg1')
>>> env.satisfaction[:2]
(('r1', 'rwd1'), ('r1', 'rwd2'))
>>> env.model, env.region("r2").kind
('nondeterministic', 'adversarial')
>>> p = load_environment("data/surveillance_probabilistic.yaml")
>>> p.model, p.region("r1").kind, p.region("r1").probabilities
('mdp', 'probabilistic', (Fraction(7, 10), Fraction(3, 10)))
>>> p.region("r1").probability("rwd1"), p.region("r3").kind
(Fraction(7, 10), 'deterministic')
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Literal
from collections.abc import Mapping, Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from quadlab.environment.fields import (
    _CONTROL,
    MAX_COORDINATE,
    MAX_NAME_LENGTH,
    MAX_POLYGON_VERTICES,
    PROPERTY_NAME,
    EnvironmentFileError,
    FieldValidator,
    field_key,
    is_color,
)
from quadlab.environment.team_fields import TEAM_KEYS, Vehicle, team_settings
from quadlab.io.reading import DEFAULT_MAX_INPUT_BYTES, parse_yaml, read_text, show

__all__ = [
    "MAX_COORDINATE",
    "MAX_NAME_LENGTH",
    "MAX_POLYGON_VERTICES",
    "MODELS",
    "REGION_KINDS",
    "Environment",
    "EnvironmentFileError",
    "Obstacle",
    "Region",
    "Robot",
    "circle_polygon",
    "environment_from_dict",
    "is_color",
    "load_environment",
]

#: The kinds of region (:attr:`Region.kind`) and of environment (:attr:`Environment.model`).
REGION_KINDS = ("deterministic", "probabilistic", "adversarial")
MODELS = ("nondeterministic", "mdp", "game")
#: Number of segments of the polygon that stands for a circular region
#: (a regular polygon circumscribing the circle, so it is never smaller).
CIRCLE_SEGMENTS = 48

DEFAULT_COLORS = {
    "rwd1": "green",
    "rwd2": "cyan",
    "rwd3": "blue",
    "dmg1": "red",
    "dmg2": "yellow",
    "base": "gray",
}


@dataclass(frozen=True)
class Robot:
    """The quadrotor seen from above: the radius of the smallest disc that holds
    it in every rotation, and the experimentally chosen safety margin."""

    radius: float
    safety_margin: float

    @property
    def inflation(self) -> float:
        """Half-side ``h`` of the square that encloses every rotation of the
        quadrotor plus the safety margin (Sec. III-A)."""
        return self.radius + self.safety_margin


@dataclass(frozen=True)
class Region:
    """A region of interest ``r`` with the properties it may show (``{pi | r ~ pi}``).

    ``polygon`` is the region's area; a circular region keeps its exact
    ``circle`` (centre, radius) and a circumscribed polygon for geometry.
    ``center`` is where the quadrotor senses the property: the centroid of a
    polygon, the centre of a circle.  ``properties`` is the support, in the
    order written; ``probabilities`` is aligned with it for a region written
    as a mapping, and ``None`` for one written as a list.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> r = Region("r1", box(0, 0, 1, 1), ("a", "b"), (0.5, 0.5), probabilities=(Fraction(1, 3), Fraction(2, 3)))
    >>> r.kind, r.probability("b"), r.probability("c")
    ('probabilistic', Fraction(2, 3), Fraction(0, 1))
    >>> Region("r2", box(0, 0, 1, 1), ("a",), (0.5, 0.5)).probability("a")
    Fraction(1, 1)
    """

    id: str
    polygon: Polygon
    properties: tuple[str, ...]
    center: tuple[float, float]
    circle: tuple[tuple[float, float], float] | None = None
    probabilities: tuple[Fraction, ...] | None = None

    @property
    def kind(self) -> str:
        """``"probabilistic"`` (a mapping of two or more properties),
        ``"adversarial"`` (a list of two or more) or ``"deterministic"``."""
        if len(self.properties) < 2:
            return "deterministic"
        return "adversarial" if self.probabilities is None else "probabilistic"

    def probability(self, prop: str) -> Fraction:
        """The probability that the region shows ``prop`` at a visit.

        0 for a property outside the support; 1 for the one property of a
        deterministic region.  An adversarial region has no probabilities: a
        ``ValueError`` says so.
        """
        if prop not in self.properties:
            return Fraction(0)
        if self.probabilities is None:
            if len(self.properties) == 1:
                return Fraction(1)
            raise ValueError(
                f"region {self.id!r} is adversarial (its properties are a list): it has no probabilities"
            )
        return self.probabilities[self.properties.index(prop)]


@dataclass(frozen=True)
class Obstacle:
    """A polytopic obstacle ``o`` with the height it is drawn with in 3-D."""

    id: str
    polygon: Polygon
    height: float = 0.5


@dataclass(frozen=True)
class Environment:
    """A planar polytopic environment ``E = (b, R, O, Pi, ~)`` (paper, Sec. II).

    Attributes
    ----------
    name : str
    boundary : shapely Polygon, the area ``b``.
    regions : tuple of Region, ``R`` in file order (file order breaks ties).
    obstacles : tuple of Obstacle, ``O``.
    robot : Robot
    initial_region : str, ``r_init``.
    mission : str or None, the default scLTL mission.
    colors : mapping property -> matplotlib colour name.
    source : str, where it was read from (for messages).
    perception : mapping shown -> {read: probability} or None, the onboard
        camera's error model (used by ``synthesize(..., sensing="camera")``;
        a shown property without a row is always read right).
    """

    name: str
    boundary: Polygon
    regions: tuple[Region, ...]
    obstacles: tuple[Obstacle, ...]
    robot: Robot
    initial_region: str
    mission: str | None = None
    colors: Mapping[str, str] = field(default_factory=dict)
    source: str = "<memory>"
    optimise: str | None = None  # pi of a persistent mission (its ``optimise`` field)
    #: the file's team, team_separation, cost and graph.neighbours
    #: (quadlab.environment.team_fields); None where the file does not say
    team: tuple[Vehicle, ...] | None = None
    team_separation: float | None = None
    cost: str | None = None
    graph_neighbours: int | None = None
    perception: Mapping[str, Mapping[str, Fraction]] | None = None

    @property
    def region_ids(self) -> tuple[str, ...]:
        return tuple(r.id for r in self.regions)

    @property
    def properties(self) -> tuple[str, ...]:
        """``Pi``: every property some region may show, in order of first appearance."""
        seen: dict[str, None] = {}
        for r in self.regions:
            for p in r.properties:
                seen.setdefault(p, None)
        return tuple(seen)

    @property
    def satisfaction(self) -> tuple[tuple[str, str], ...]:
        """The relation ``~`` as (region, property) pairs, in file order."""
        return tuple((r.id, p) for r in self.regions for p in r.properties)

    @property
    def model(self) -> Literal["nondeterministic", "mdp", "game"]:
        """What the file describes, whatever the objective: ``"nondeterministic"``
        when no region is probabilistic (an all-deterministic file included),
        ``"mdp"`` when some are and none is adversarial, ``"game"`` otherwise."""
        kinds = {r.kind for r in self.regions}
        if "probabilistic" not in kinds:
            return "nondeterministic"
        return "game" if "adversarial" in kinds else "mdp"

    def region(self, region_id: str) -> Region:
        """The region with this id (``KeyError`` naming the known ids otherwise)."""
        for r in self.regions:
            if r.id == region_id:
                return r
        raise KeyError(f"unknown region {region_id!r}; the environment has {', '.join(self.region_ids)}")

    def color(self, prop: str) -> str:
        """The colour a property is drawn with."""
        return self.colors.get(prop) or DEFAULT_COLORS.get(prop, "lightgray")


# --------------------------------------------------------------------------- loading


def load_environment(path: str | os.PathLike, *, max_bytes: int = DEFAULT_MAX_INPUT_BYTES) -> Environment:
    """Read and validate an environment YAML file.

    Parameters
    ----------
    path : str or os.PathLike
        A regular file of UTF-8 YAML text (a byte-order mark and CRLF line
        endings are fine).
    max_bytes : int
        The largest file read (16 MiB by default; the command's
        ``--max-input-bytes``).  Nothing beyond ``max_bytes + 1`` bytes is read.

    Raises
    ------
    EnvironmentFileError
        For a missing, unreadable, oversized, non-regular or non-UTF-8 file, bad
        YAML, or any invalid field; one line naming the file and the field, e.g.
        ``data/x.yaml: regions[2].polygon: polygon is self-intersecting``.

    Examples
    --------
    >>> load_environment("data/surveillance.yaml").name
    'surveillance'
    >>> load_environment("data/surveillance.yaml", max_bytes=100)
    Traceback (most recent call last):
    ...
    quadlab.errors.EnvironmentFileError: data/surveillance.yaml: the file is larger than 100 bytes, the input limit; raise it with --max-input-bytes
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"load_environment: path must be a str or os.PathLike, got {type(path).__name__}")
    source = os.fsdecode(os.fspath(path))
    text = read_text(path, max_bytes=max_bytes, error=EnvironmentFileError)
    return environment_from_dict(parse_yaml(text, source, error=EnvironmentFileError), source=source)


_TOP_REQUIRED = ("name", "boundary", "robot", "initial_region", "regions")
_TOP_OPTIONAL = ("units", "mission", "obstacles", "colors", "optimise", "perception", *TEAM_KEYS)


def environment_from_dict(data: Any, source: str = "<memory>") -> Environment:
    """Build an :class:`Environment` from the parsed YAML mapping, validating it.

    ``source`` names the data in messages.  Fields are checked first, region by
    region in file order; then the shapes' relations (inside the boundary, no
    overlaps) with a spatial index, in O(n log n) for n shapes.

    Examples
    --------
    >>> d = {"name": "one", "boundary": [[0, 0], [4, 0], [4, 4], [0, 4]], "robot": {"radius": 0.2},
    ...      "initial_region": "a", "regions": [{"id": "a", "circle": {"center": [2, 2], "radius": 1}, "properties": ["p"]}]}
    >>> env = environment_from_dict(d)
    >>> env.region_ids, env.obstacles, env.model
    (('a',), (), 'nondeterministic')
    """
    if not isinstance(source, str):
        raise TypeError(f"environment_from_dict: source must be a str, got {type(source).__name__}")
    v = FieldValidator(source)
    with_team = isinstance(data, dict) and data.get("team") is not None  # the team gives the initial region
    v.mapping(data, "", tuple(k for k in _TOP_REQUIRED if k != "initial_region" or not with_team),
              _TOP_OPTIONAL + (("initial_region",) if with_team else ()))
    name = v.title(data["name"], "name")
    units = data.get("units", "m")
    if units != "m":
        v.fail("units", f"only metres ('m') are supported, got {show(units)}")
    boundary = v.polygon(data["boundary"], "boundary")
    robot = _robot(v, data["robot"])
    ids: dict[str, str] = {}  # every region's and obstacle's id -> where it was declared
    regions = _regions(v, data["regions"], ids)
    obstacles = _obstacles(v, data.get("obstacles"), ids)
    team = team_settings(v, data, [r.id for r in regions], {p for r in regions for p in r.properties})
    initial = data["initial_region"] if "initial_region" in data else team["team"][0].initial_region
    if not isinstance(initial, str) or initial not in {r.id for r in regions}:
        known = ", ".join(r.id for r in regions[:20]) + (f", ... ({len(regions)} regions)" if len(regions) > 20 else "")
        v.fail("initial_region", f"unknown region {show(initial)}; regions are {known}")
    mission, optimise = _mission(v, data)
    colors = _colors(v, data.get("colors"))
    perception = None
    if data.get("perception") is not None:
        seen_props = tuple(dict.fromkeys(p for r in regions for p in r.properties))
        perception = v.perception(data["perception"], seen_props)
    _check_relations(v, boundary, regions, obstacles)
    return Environment(perception=perception, name=name, boundary=boundary, regions=tuple(regions),
                       obstacles=tuple(obstacles), robot=robot, initial_region=initial, mission=mission,
                       colors=colors, source=source, optimise=optimise, **team)


def _robot(v: FieldValidator, robot_data: Any) -> Robot:
    v.mapping(robot_data, "robot", ("radius",), ("safety_margin",))
    radius = v.number(robot_data["radius"], "robot.radius", minimum=0.0)
    margin = v.number(robot_data.get("safety_margin", 0.0), "robot.safety_margin", minimum=0.0)
    return Robot(radius, margin)


def _regions(v: FieldValidator, regions_data: Any, ids: dict[str, str]) -> list[Region]:
    """The regions in file order: every field checked first, then the polygons built together."""
    if not isinstance(regions_data, list) or not regions_data:
        v.fail("regions", f"expected a non-empty list of regions, got {show(regions_data)}")
    shapes: list = []  # per region: (where, vertices) of a polygon, or (center, radius) of a circle
    supports: list[tuple[str, tuple[str, ...], tuple[Fraction, ...] | None]] = []
    for k, rd in enumerate(regions_data):
        where = f"regions[{k}]"
        v.mapping(rd, where, ("id", "properties"), ("polygon", "circle"))
        rid = _new_id(v, rd["id"], f"{where}.id", ids, where)
        has_poly, has_circle = "polygon" in rd, "circle" in rd
        if has_poly == has_circle:
            v.fail(where, "give exactly one of 'polygon' or 'circle'")
        if has_poly:
            shapes.append((f"{where}.polygon", v.vertices(rd["polygon"], f"{where}.polygon")))
        else:
            cd = rd["circle"]
            v.mapping(cd, f"{where}.circle", ("center", "radius"), ())
            center = v.point(cd["center"], f"{where}.circle.center")
            shapes.append((center, v.number(cd["radius"], f"{where}.circle.radius", minimum=0.0, strict=True)))
        props, probs = v.properties(rd["properties"], f"{where}.properties", rid)
        supports.append((rid, props, probs))
    drawn = iter(v.polygons([s for s in shapes if isinstance(s[0], str)]))
    regions: list[Region] = []
    for (rid, props, probs), shape in zip(supports, shapes):
        if isinstance(shape[0], str):
            poly = next(drawn)
            c = poly.centroid
            regions.append(Region(rid, poly, props, (float(c.x), float(c.y)), None, probs))
        else:
            regions.append(Region(rid, circle_polygon(*shape), props, shape[0], shape, probs))
    return regions


def _new_id(v: FieldValidator, value: Any, field: str, ids: dict[str, str], where: str) -> str:
    """An identifier not used by an earlier region or obstacle, recorded in ``ids``."""
    new = v.identifier(value, field)
    if new in ids:
        v.fail(field, f"duplicate id {new!r} (already used by {ids[new]})")
    ids[new] = where
    return new


def _obstacles(v: FieldValidator, obstacles_data: Any, ids: dict[str, str]) -> list[Obstacle]:
    obstacles_data = [] if obstacles_data is None else obstacles_data
    if not isinstance(obstacles_data, list):
        v.fail("obstacles", f"expected a list of obstacles, got {show(obstacles_data)}")
    fields, heights = [], []
    for k, od in enumerate(obstacles_data):
        where = f"obstacles[{k}]"
        v.mapping(od, where, ("id", "polygon"), ("height",))
        oid = _new_id(v, od["id"], f"{where}.id", ids, where)
        fields.append((f"{where}.polygon", v.vertices(od["polygon"], f"{where}.polygon")))
        heights.append((oid, v.number(od.get("height", 0.5), f"{where}.height", minimum=0.0, strict=True)))
    return [Obstacle(oid, poly, height) for (oid, height), poly in zip(heights, v.polygons(fields))]


def _mission(v: FieldValidator, data: dict) -> tuple[str | None, str | None]:
    """The file's ``mission`` (a formula string; an unquoted YAML boolean read as
    the formula ``true``/``false``) and ``optimise``."""
    mission = data.get("mission")
    if isinstance(mission, bool):  # `mission: true` unquoted: the formula true
        mission = "true" if mission else "false"
    if mission is not None:
        if not isinstance(mission, str):
            v.fail("mission", f"expected a formula string, got {show(mission)}")
        bad = _CONTROL.search(mission)
        if bad:
            v.fail("mission", f"control character {bad.group()!r} in the formula")
    optimise = data.get("optimise")
    if optimise is not None and (not isinstance(optimise, str) or _CONTROL.search(optimise)):
        v.fail("optimise", f"expected the g of a recurrence conjunct G F g of the mission, got {show(optimise)}")
    return mission, optimise


def _colors(v: FieldValidator, colors_data: Any) -> dict[str, str]:
    colors_data = {} if colors_data is None else colors_data
    if not isinstance(colors_data, dict):
        v.fail("colors", f"expected a mapping property -> colour, got {show(colors_data)}")
    colors: dict[str, str] = {}
    for p, c in colors_data.items():
        if not isinstance(p, str) or not PROPERTY_NAME.match(p) or len(p) > MAX_NAME_LENGTH:
            v.fail(f"colors.{field_key(p)}", "keys are property names")
        if not isinstance(c, str) or not is_color(c):
            v.fail(f"colors.{p}", f"not a colour: {show(c)}")
        colors[p] = c
    return colors


def _check_relations(v, boundary: Polygon, regions, obstacles) -> None:
    """Shapes inside the boundary, obstacles and regions disjoint (touching is
    fine), each region's centre inside it.  Candidate pairs come from an
    STRtree; the error reported is the first in file order (obstacles, then
    each region against earlier regions, then against obstacles)."""
    rp = np.array([r.polygon for r in regions], dtype=object)
    op = np.array([o.polygon for o in obstacles], dtype=object)
    shapely.prepare(boundary)
    for polys, items, what in ((rp, regions, "region"), (op, obstacles, "obstacle")):
        if len(polys):
            out = np.nonzero(~shapely.covers(boundary, polys))[0]
            if len(out):
                k = int(out[0])
                v.fail(f"{what}s[{k}]", f"{what} {items[k].id!r} is not inside the boundary")
    n_o = len(op)
    shapes = np.concatenate([op, rp]) if n_o else rp  # obstacles first: index < n_o is an obstacle
    a, b = shapely.STRtree(shapes).query(shapes, predicate="intersects")
    keep = a > b
    a, b = a[keep], b[keep]
    overlap = shapely.relate_pattern(shapes[a], shapes[b], "T********")  # the interiors meet
    a, b = a[overlap], b[overlap]
    oo = (a < n_o) & (b < n_o)
    if oo.any():
        k = int(a[oo].min())
        m = int(b[oo & (a == k)].min())
        v.fail(f"obstacles[{k}]", f"obstacle {obstacles[k].id!r} overlaps obstacle {obstacles[m].id!r}")
    # region k's problems, in the order reported: an earlier region, an obstacle, its centre
    rr = b >= n_o
    ro = (a >= n_o) & (b < n_o)
    centres = shapely.points(np.array([r.center for r in regions], dtype=float))
    off = np.nonzero(~shapely.within(centres, rp))[0]
    worst = [int(a[rr].min()) - n_o if rr.any() else None, int(a[ro].min()) - n_o if ro.any() else None,
             int(off[0]) if len(off) else None]
    k = min(x for x in worst + [len(regions)] if x is not None)
    if k == len(regions):
        return
    r = regions[k]
    if worst[0] == k:
        m = int(b[rr & (a == k + n_o)].min()) - n_o
        v.fail(f"regions[{k}]", f"region {r.id!r} overlaps region {regions[m].id!r}")
    if worst[1] == k:
        m = int(b[ro & (a == k + n_o)].min())
        v.fail(f"regions[{k}]", f"region {r.id!r} overlaps obstacle {obstacles[m].id!r}")
    v.fail(f"regions[{k}]", f"the centroid of region {r.id!r} lies outside it (make it convex enough to hover over)")


def circle_polygon(center: Sequence[float], radius: float, segments: int = CIRCLE_SEGMENTS) -> Polygon:
    """A regular polygon circumscribing the circle (so the circle lies inside it).

    Examples
    --------
    >>> p = circle_polygon((0, 0), 1.0)
    >>> len(p.exterior.coords) - 1, p.area > math.pi
    (48, True)
    """
    r = radius / math.cos(math.pi / segments)
    cx, cy = center
    pts = [
        (cx + r * math.cos(2 * math.pi * (k + 0.5) / segments), cy + r * math.sin(2 * math.pi * (k + 0.5) / segments))
        for k in range(segments)
    ]
    return Polygon(pts)


