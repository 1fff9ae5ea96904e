"""The planar polytopic environment of the paper (Sec. II).

An environment is the tuple ``E = (b, R, O, Pi, ~)`` of Ulusoy et al. (ICRA 2013):
a boundary polygon ``b``, regions of interest ``R``, disjoint obstacles ``O``, a
finite set of properties ``Pi`` and a satisfaction relation ``~`` between regions
and properties.  A region may show any of the properties it is related to; which
one it shows is chosen nondeterministically by the environment, and the quadrotor
senses it when it is over the region's centre.

Environments are read from YAML files (see ``data/surveillance.yaml``) by
:func:`load_environment`, which validates every field and raises
:class:`EnvironmentFileError` naming the file and the field on bad input.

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
import re
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping, Sequence

import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.polygon import orient

from .errors import InputError

__all__ = [
    "MODELS",
    "REGION_KINDS",
    "Environment",
    "EnvironmentFileError",
    "Obstacle",
    "Region",
    "Robot",
    "environment_from_dict",
    "load_environment",
]

PROPERTY_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
ID_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*\Z")
RESERVED = {"true", "false"}
#: The kinds of region (:attr:`Region.kind`) and of environment (:attr:`Environment.model`).
REGION_KINDS = ("deterministic", "probabilistic", "adversarial")
MODELS = ("nondeterministic", "mdp", "game")
#: How far from 1 the probabilities of one region may sum.
PROBABILITY_SUM_TOLERANCE = Fraction(1, 10**9)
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


class EnvironmentFileError(InputError):
    """Bad environment input; the one-line message names the file and the field.

    Examples
    --------
    >>> err = EnvironmentFileError("data/x.yaml", "regions[2].polygon", "polygon is self-intersecting")
    >>> str(err)
    'data/x.yaml: regions[2].polygon: polygon is self-intersecting'
    """

    def __init__(self, source: str, field_path: str, message: str):
        self.source = source
        self.field = field_path
        self.message = message
        where = f"{source}: {field_path}" if field_path else source
        super().__init__(f"{where}: {message}")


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
    def model(self) -> str:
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


def load_environment(path: str | Path) -> Environment:
    """Read and validate an environment YAML file.

    Raises
    ------
    EnvironmentFileError
        For a missing or unreadable file, bad YAML, or any invalid field; the
        message names the file and the field, e.g.
        ``data/x.yaml: regions[2].polygon: polygon is self-intersecting``.
    """
    import yaml

    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise EnvironmentFileError(source, "", "no such file") from None
    except OSError as exc:
        raise EnvironmentFileError(source, "", f"cannot read file: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise EnvironmentFileError(source, where, f"invalid YAML: {problem}") from None
    return environment_from_dict(data, source=source)


_TOP_REQUIRED = ("name", "boundary", "robot", "initial_region", "regions")
_TOP_OPTIONAL = ("units", "mission", "obstacles", "colors")


def environment_from_dict(data: Any, source: str = "<memory>") -> Environment:
    """Build an :class:`Environment` from the parsed YAML mapping, validating it."""
    v = _Validator(source)
    v.mapping(data, "", _TOP_REQUIRED, _TOP_OPTIONAL)
    name = v.string(data["name"], "name")
    units = data.get("units", "m")
    if units != "m":
        v.fail("units", f"only metres ('m') are supported, got {units!r}")
    boundary = v.polygon(data["boundary"], "boundary")

    robot_data = data["robot"]
    v.mapping(robot_data, "robot", ("radius",), ("safety_margin",))
    radius = v.number(robot_data["radius"], "robot.radius", minimum=0.0)
    margin = v.number(robot_data.get("safety_margin", 0.0), "robot.safety_margin", minimum=0.0)
    robot = Robot(radius, margin)

    regions_data = data["regions"]
    if not isinstance(regions_data, list) or not regions_data:
        v.fail("regions", "expected a non-empty list of regions")
    regions: list[Region] = []
    ids: dict[str, str] = {}
    for k, rd in enumerate(regions_data):
        where = f"regions[{k}]"
        v.mapping(rd, where, ("id", "properties"), ("polygon", "circle"))
        rid = v.identifier(rd["id"], f"{where}.id")
        if rid in ids:
            v.fail(f"{where}.id", f"duplicate id {rid!r} (already used by {ids[rid]})")
        ids[rid] = where
        has_poly, has_circle = "polygon" in rd, "circle" in rd
        if has_poly == has_circle:
            v.fail(where, "give exactly one of 'polygon' or 'circle'")
        if has_poly:
            poly = v.polygon(rd["polygon"], f"{where}.polygon")
            c = poly.centroid
            center, circle = (float(c.x), float(c.y)), None
        else:
            cd = rd["circle"]
            v.mapping(cd, f"{where}.circle", ("center", "radius"), ())
            center = v.point(cd["center"], f"{where}.circle.center")
            rad = v.number(cd["radius"], f"{where}.circle.radius", minimum=0.0, strict=True)
            poly = circle_polygon(center, rad)
            circle = (center, rad)
        props, probs = v.properties(rd["properties"], f"{where}.properties", rid)
        regions.append(Region(rid, poly, props, center, circle, probs))

    obstacles: list[Obstacle] = []
    obstacles_data = data.get("obstacles") or []
    if not isinstance(obstacles_data, list):
        v.fail("obstacles", "expected a list of obstacles")
    for k, od in enumerate(obstacles_data):
        where = f"obstacles[{k}]"
        v.mapping(od, where, ("id", "polygon"), ("height",))
        oid = v.identifier(od["id"], f"{where}.id")
        if oid in ids:
            v.fail(f"{where}.id", f"duplicate id {oid!r} (already used by {ids[oid]})")
        ids[oid] = where
        poly = v.polygon(od["polygon"], f"{where}.polygon")
        height = v.number(od.get("height", 0.5), f"{where}.height", minimum=0.0, strict=True)
        obstacles.append(Obstacle(oid, poly, height))

    # Relations between shapes: inside the boundary, no overlaps.
    for k, r in enumerate(regions):
        if not boundary.covers(r.polygon):
            v.fail(f"regions[{k}]", f"region {r.id!r} is not inside the boundary")
    for k, o in enumerate(obstacles):
        if not boundary.covers(o.polygon):
            v.fail(f"obstacles[{k}]", f"obstacle {o.id!r} is not inside the boundary")
    for k, o in enumerate(obstacles):
        for m in range(k):
            if _overlap(o.polygon, obstacles[m].polygon):
                v.fail(f"obstacles[{k}]", f"obstacle {o.id!r} overlaps obstacle {obstacles[m].id!r}")
    for k, r in enumerate(regions):
        for m in range(k):
            if _overlap(r.polygon, regions[m].polygon):
                v.fail(f"regions[{k}]", f"region {r.id!r} overlaps region {regions[m].id!r}")
        for o in obstacles:
            if _overlap(r.polygon, o.polygon):
                v.fail(f"regions[{k}]", f"region {r.id!r} overlaps obstacle {o.id!r}")
        if not Point(r.center).within(r.polygon):
            v.fail(f"regions[{k}]", f"the centroid of region {r.id!r} lies outside it (make it convex enough to hover over)")

    initial = data["initial_region"]
    if not isinstance(initial, str) or initial not in {r.id for r in regions}:
        v.fail("initial_region", f"unknown region {initial!r}; regions are {', '.join(r.id for r in regions)}")

    mission = data.get("mission")
    if mission is not None and not isinstance(mission, str):
        v.fail("mission", f"expected a formula string, got {type(mission).__name__}")

    colors_data = data.get("colors") or {}
    if not isinstance(colors_data, dict):
        v.fail("colors", "expected a mapping property -> colour")
    colors: dict[str, str] = {}
    import matplotlib.colors as mcolors

    for p, c in colors_data.items():
        if not isinstance(p, str) or not PROPERTY_NAME.match(p):
            v.fail(f"colors.{p}", "keys are property names")
        if not isinstance(c, str) or not mcolors.is_color_like(c):
            v.fail(f"colors.{p}", f"not a colour: {c!r}")
        colors[p] = c

    return Environment(
        name=name,
        boundary=boundary,
        regions=tuple(regions),
        obstacles=tuple(obstacles),
        robot=robot,
        initial_region=initial,
        mission=mission,
        colors=colors,
        source=source,
    )


def circle_polygon(center: Sequence[float], radius: float, segments: int = CIRCLE_SEGMENTS) -> Polygon:
    """A regular polygon circumscribing the circle (so the circle lies inside it)."""
    r = radius / math.cos(math.pi / segments)
    cx, cy = center
    pts = [
        (cx + r * math.cos(2 * math.pi * (k + 0.5) / segments), cy + r * math.sin(2 * math.pi * (k + 0.5) / segments))
        for k in range(segments)
    ]
    return Polygon(pts)


def _overlap(a: Polygon, b: Polygon) -> bool:
    """Interiors intersect (touching along an edge or at a point is allowed)."""
    return a.intersects(b) and not a.touches(b)


class _Validator:
    def __init__(self, source: str):
        self.source = source

    def fail(self, field_path: str, message: str):
        raise EnvironmentFileError(self.source, field_path, message)

    def mapping(self, data, where, required, optional):
        if not isinstance(data, dict):
            self.fail(where or "(top level)", f"expected a mapping, got {_kind(data)}")
        allowed = set(required) | set(optional)
        for key in data:  # unknown keys first: a misspelt key is named as such
            if key not in allowed:
                self.fail(
                    f"{where}.{key}" if where else str(key),
                    f"unknown key (allowed: {', '.join(sorted(allowed))})",
                )
        for key in required:
            if key not in data:
                self.fail(f"{where}.{key}" if where else key, "missing required key")

    def properties(self, value, where, rid):
        """(support, probabilities or None) of a region's ``properties``."""
        if isinstance(value, dict):
            if not value:
                self.fail(where, f"region {rid!r}: expected property names, as a list or a mapping to probabilities")
            names = []
            probs = []
            for p, q in value.items():
                names.append(self.property_name(p, f"{where}.{p}", names))
                probs.append(self.probability(q, f"{where}.{p}", rid))
            total = sum(probs)
            if abs(total - 1) > PROBABILITY_SUM_TOLERANCE:
                self.fail(where, f"region {rid!r}: the probabilities sum to {float(total):.12g}, not 1")
            return tuple(names), tuple(probs)
        if not isinstance(value, list) or not value:
            self.fail(where, "expected a non-empty list of property names, or a mapping property -> probability")
        names = []
        for m, p in enumerate(value):
            names.append(self.property_name(p, f"{where}[{m}]", names))
        return tuple(names), None

    def property_name(self, p, where, seen):
        if not isinstance(p, str) or not PROPERTY_NAME.match(p):
            self.fail(where, f"property names are [a-z][a-z0-9_]*, got {p!r}")
        if p in RESERVED:
            self.fail(where, f"{p!r} is reserved in formulas and cannot name a property")
        if p in seen:
            self.fail(where, f"property {p!r} listed twice")
        return p

    def probability(self, value, where, rid) -> Fraction:
        """An exact probability in (0, 1] from a number or a decimal/fraction string."""
        q = None
        if isinstance(value, bool):
            q = None
        elif isinstance(value, int):
            q = Fraction(value)
        elif isinstance(value, float):
            # the shortest decimal that reads back as this float: 0.7 -> 7/10
            q = Fraction(repr(value)) if math.isfinite(value) else None
        elif isinstance(value, str) and len(value) <= 1000:
            try:
                q = Fraction(value.strip())
            except (ValueError, ZeroDivisionError):
                q = None
        if q is None:
            self.fail(where, f"region {rid!r}: expected a probability (a number or a string such as \"1/3\"), got {_kind(value)}")
        if not 0 < q <= 1:
            self.fail(where, f"region {rid!r}: a probability must be in (0, 1], got {value}")
        return q

    def string(self, value, where):
        if not isinstance(value, str) or not value.strip():
            self.fail(where, f"expected a non-empty string, got {_kind(value)}")
        return value

    def identifier(self, value, where):
        if not isinstance(value, str) or not ID_NAME.match(value):
            self.fail(where, f"expected an identifier such as r1 or o2, got {value!r}")
        return value

    def number(self, value, where, minimum=None, strict=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(where, f"expected a finite number, got {_kind(value)}")
        if minimum is not None:
            if strict and value <= minimum:
                self.fail(where, f"must be positive, got {value}")
            if value < minimum:
                self.fail(where, f"must not be negative, got {value}")
        return float(value)

    def point(self, value, where):
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            self.fail(where, f"expected a point [x, y], got {_kind(value)}")
        return (self.number(value[0], f"{where}[0]"), self.number(value[1], f"{where}[1]"))

    def polygon(self, value, where) -> Polygon:
        if not isinstance(value, list):
            self.fail(where, f"expected a list of [x, y] vertices, got {_kind(value)}")
        pts = [self.point(p, f"{where}[{k}]") for k, p in enumerate(value)]
        if len(pts) >= 2 and pts[0] == pts[-1]:
            pts = pts[:-1]
        if len(pts) < 3:
            self.fail(where, f"a polygon needs at least 3 vertices, got {len(pts)}")
        if len(set(pts)) != len(pts):
            self.fail(where, "polygon repeats a vertex")
        poly = Polygon(pts)
        if poly.convex_hull.area <= 1e-12:  # collinear vertices; a bow-tie has zero signed area but is self-intersecting
            self.fail(where, "polygon has zero area")
        if not poly.is_valid:
            reason = shapely.is_valid_reason(poly)
            detail = "self-intersecting" if "Self-intersection" in reason or "Ring" in reason else reason
            self.fail(where, f"polygon is {detail}" if detail == "self-intersecting" else f"invalid polygon: {detail}")
        return orient(poly, 1.0)  # counter-clockwise


def _kind(value) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a mapping"
    return f"{type(value).__name__} {value!r}"
