"""The fields of an environment file: names, numbers, polygons, probabilities, colours.

:class:`FieldValidator` checks one field at a time for
:func:`quadlab.environment.definition.environment_from_dict`; every failure is an
:class:`EnvironmentFileError`, one line ``FILE: FIELD: message``.  Values from
the file are echoed with :func:`quadlab.io.reading.show`: short, on one line,
control characters escaped.

Examples
--------
>>> v = FieldValidator("x.yaml")
>>> v.number(2, "robot.radius"), v.identifier("r-1", "regions[0].id")
(2.0, 'r-1')
>>> v.number(1e300, "boundary[0][0]")
Traceback (most recent call last):
...
quadlab.errors.EnvironmentFileError: x.yaml: boundary[0][0]: out of range: at most 1e+06 m in size, got 1e+300
"""

from __future__ import annotations

import math
import re
from fractions import Fraction
from typing import NoReturn

import numpy as np
import shapely
from shapely.geometry import Polygon

from quadlab.errors import EnvironmentFileError
from quadlab.io.reading import show, show_kind

__all__ = [
    "CSS_COLORS",
    "MAX_COORDINATE",
    "MAX_NAME_LENGTH",
    "MAX_POLYGON_VERTICES",
    "MAX_TITLE_LENGTH",
    "EnvironmentFileError",
    "FieldValidator",
    "field_key",
    "is_color",
]

PROPERTY_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
ID_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*\Z")
RESERVED = {"true", "false"}
#: Longest id or property name, and longest environment name.
MAX_NAME_LENGTH = 64
MAX_TITLE_LENGTH = 200
#: Largest coordinate or length (m) in absolute value: far beyond any floor a
#: quadrotor flies over, small enough that 1e-9 m tolerances stay meaningful.
MAX_COORDINATE = 1e6
#: Most vertices of one polygon (a circle has 48).
MAX_POLYGON_VERTICES = 100_000
#: How far from 1 the probabilities of one region may sum.
PROBABILITY_SUM_TOLERANCE = Fraction(1, 10**9)
#: A probability written as a string: at most this many digits in each number
#: (mantissa, numerator, denominator) and an exponent of at most this size, so
#: that exact arithmetic on it stays cheap ("1e-99999999" is 11 characters).
MAX_PROBABILITY_DIGITS = 40
MAX_PROBABILITY_EXPONENT = 324
_PROBABILITY_TEXT = re.compile(
    r"\s*(?:(?P<num>\d+)\s*/\s*(?P<den>\d+)"
    r"|(?P<int>\d*)(?:\.(?P<frac>\d*))?(?:[eE](?P<exp>[+-]?\d+))?)\s*\Z")


# --------------------------------------------------------------------------- colours

#: The CSS colour names (as matplotlib knows them), checked without importing matplotlib.
CSS_COLORS = frozenset("""
aliceblue antiquewhite aqua aquamarine azure beige bisque black blanchedalmond blue blueviolet brown burlywood
cadetblue chartreuse chocolate coral cornflowerblue cornsilk crimson cyan darkblue darkcyan darkgoldenrod
darkgray darkgreen darkgrey darkkhaki darkmagenta darkolivegreen darkorange darkorchid darkred darksalmon
darkseagreen darkslateblue darkslategray darkslategrey darkturquoise darkviolet deeppink deepskyblue dimgray
dimgrey dodgerblue firebrick floralwhite forestgreen fuchsia gainsboro ghostwhite gold goldenrod gray green
greenyellow grey honeydew hotpink indianred indigo ivory khaki lavender lavenderblush lawngreen lemonchiffon
lightblue lightcoral lightcyan lightgoldenrodyellow lightgray lightgreen lightgrey lightpink lightsalmon
lightseagreen lightskyblue lightslategray lightslategrey lightsteelblue lightyellow lime limegreen linen
magenta maroon mediumaquamarine mediumblue mediumorchid mediumpurple mediumseagreen mediumslateblue
mediumspringgreen mediumturquoise mediumvioletred midnightblue mintcream mistyrose moccasin navajowhite navy
oldlace olive olivedrab orange orangered orchid palegoldenrod palegreen paleturquoise palevioletred papayawhip
peachpuff peru pink plum powderblue purple rebeccapurple red rosybrown royalblue saddlebrown salmon sandybrown
seagreen seashell sienna silver skyblue slateblue slategray slategrey snow springgreen steelblue tan teal
thistle tomato turquoise violet wheat white whitesmoke yellow yellowgreen
""".split())
_TAB = {"blue", "orange", "green", "red", "purple", "brown", "pink", "gray", "olive", "cyan"}
_HEX = re.compile(r"#(?:[0-9a-fA-F]{3,4}|[0-9a-fA-F]{6}|[0-9a-fA-F]{8})\Z")
_FAST_COLOR = re.compile(r"(?:[bgrcmykw]|C[0-9]+|none)\Z")
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\u2028\u2029]")


def is_color(text: str) -> bool:
    """Whether matplotlib would draw ``text`` as a colour; matplotlib is
    imported only for names outside the table (``xkcd:...``, odd spellings).

    Examples
    --------
    >>> [is_color(c) for c in ["green", "#00ff0080", "tab:red", "0.5", "C3", "notacolour", "1.5"]]
    [True, True, True, True, True, False, False]
    """
    if not isinstance(text, str) or len(text) > 100:
        return False
    low = text.lower()
    if low in CSS_COLORS or _HEX.match(text) or _FAST_COLOR.match(text) or (low.startswith("tab:") and low[4:] in _TAB):
        return True
    try:
        return 0.0 <= float(text) <= 1.0  # a grey level
    except ValueError:
        pass
    try:
        import matplotlib.colors as mcolors
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        return False
    return bool(mcolors.is_color_like(text))


# --------------------------------------------------------------------------- fields


def field_key(key) -> str:
    """A mapping key as a safe part of a field path."""
    return key if isinstance(key, str) and _SIMPLE_KEY.match(key) else show(key, 40)


_PLAIN = (int, float)  # exactly these types: not bool, not an out-of-range number
_SIMPLE_KEY = re.compile(r"[A-Za-z0-9_\-]{1,64}\Z")


class FieldValidator:
    """Checks one field at a time; a failure is an :class:`EnvironmentFileError` naming it."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field_path: str, message: str) -> NoReturn:
        raise EnvironmentFileError(self.source, field_path, message)

    def mapping(self, data, where, required, optional):
        if not isinstance(data, dict):
            # at the top level, a file that is not a mapping may be anything
            # (/etc/passwd): say what it is, not what it holds
            self.fail(where or "(top level)", f"expected a mapping, got {show(data) if where else show_kind(data)}")
        allowed = set(required) | set(optional)
        for key in data:  # unknown keys first: a misspelt key is named as such
            if key not in allowed:
                self.fail(
                    f"{where}.{field_key(key)}" if where else field_key(key),
                    f"unknown key (allowed: {', '.join(sorted(allowed))})",
                )
        for key in required:
            if key not in data:
                self.fail(f"{where}.{key}" if where else key, "missing required key")

    def title(self, value, where):
        if not isinstance(value, str) or not value.strip():
            self.fail(where, f"expected a non-empty string, got {show(value)}")
        if len(value) > MAX_TITLE_LENGTH:
            self.fail(where, f"longer than {MAX_TITLE_LENGTH} characters ({len(value)})")
        bad = _CONTROL.search(value) or re.search(r"[\t\r\n]", value)
        if bad:
            self.fail(where, f"a name is one line of printable text, found {bad.group()!r}")
        return value

    def identifier(self, value, where):
        if not isinstance(value, str) or not ID_NAME.match(value) or len(value) > MAX_NAME_LENGTH:
            self.fail(where, f"expected an identifier such as r1 or o2 ([A-Za-z_][A-Za-z0-9_-]*, at most "
                             f"{MAX_NAME_LENGTH} characters), got {show(value)}")
        return value

    def number(self, value, where, minimum=None, strict=False):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            self.fail(where, f"expected a finite number, got {_kind(value)}")
        if isinstance(value, (np.integer, np.floating)):
            value = value.item()  # numpy scalars from a program's own dict
        if isinstance(value, float) and math.isnan(value):
            self.fail(where, "expected a finite number, got nan")
        if not -MAX_COORDINATE <= value <= MAX_COORDINATE:
            written = getattr(value, "text", None) or isinstance(value, int) or math.isfinite(value)
            what = f"out of range: at most {MAX_COORDINATE:g} m in size" if written else "expected a finite number"
            self.fail(where, f"{what}, got {show(value)}")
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

    def vertices(self, value, where) -> np.ndarray:
        """The vertices of a polygon field as an (n, 3+)x2 array (closing vertex
        dropped), after the checks that need no geometry."""
        if not isinstance(value, (list, tuple)):
            self.fail(where, f"expected a list of [x, y] vertices, got {_kind(value)}")
        if len(value) > MAX_POLYGON_VERTICES:
            self.fail(where, f"{len(value)} vertices, more than the limit of {MAX_POLYGON_VERTICES} per polygon")
        arr = None
        if all(type(p) is list and len(p) == 2 and type(p[0]) in _PLAIN and type(p[1]) in _PLAIN for p in value):
            try:  # the common case, checked in bulk
                arr = np.array(value, dtype=float).reshape(-1, 2)
            except OverflowError:  # an int beyond float range
                arr = None
            if arr is not None and not (np.abs(arr) <= MAX_COORDINATE).all():  # NaN fails too
                arr = None
        if arr is None:  # find the culprit, with its field
            arr = np.array([self.point(p, f"{where}[{k}]") for k, p in enumerate(value)], dtype=float).reshape(-1, 2)
        if len(arr) >= 2 and (arr[0] == arr[-1]).all():
            arr = arr[:-1]
        if len(arr) < 3:
            self.fail(where, f"a polygon needs at least 3 vertices, got {len(arr)}")
        if len(set(map(tuple, arr.tolist()))) != len(arr):
            self.fail(where, "polygon repeats a vertex")
        return arr

    def polygons(self, fields) -> list[Polygon]:
        """Counter-clockwise polygons of ``[(where, vertices), ...]``, built and
        checked in bulk (zero area, self-intersection); the first bad one in
        order is reported."""
        if not fields:
            return []
        coords = np.concatenate([c for _, c in fields])
        index = np.repeat(np.arange(len(fields)), [len(c) for _, c in fields])
        polys = shapely.polygons(shapely.linearrings(coords, indices=index))
        # collinear vertices; a bow-tie has zero signed area but is self-intersecting
        flat = shapely.area(shapely.convex_hull(polys)) <= 1e-12
        bad = flat | ~shapely.is_valid(polys)
        if bad.any():
            k = int(np.argmax(bad))
            where = fields[k][0]
            if flat[k]:
                self.fail(where, "polygon has zero area")
            reason = shapely.is_valid_reason(polys[k])
            detail = "self-intersecting" if "Self-intersection" in reason or "Ring" in reason else reason
            self.fail(where, f"polygon is {detail}" if detail == "self-intersecting" else f"invalid polygon: {detail}")
        return list(shapely.orient_polygons(polys, exterior_cw=False))

    def polygon(self, value, where) -> Polygon:
        return self.polygons([(where, self.vertices(value, where))])[0]

    def properties(self, value, where, rid):
        """(support, probabilities or None) of a region's ``properties``."""
        if isinstance(value, dict):
            if not value:
                self.fail(where, f"region {rid!r}: expected property names, as a list or a mapping to probabilities")
            names: list[str] = []
            probs = []
            for p, q in value.items():
                names.append(self.property_name(p, f"{where}.{field_key(p)}", names))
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
        if not isinstance(p, str) or not PROPERTY_NAME.match(p) or len(p) > MAX_NAME_LENGTH:
            self.fail(where, f"property names are [a-z][a-z0-9_]*, at most {MAX_NAME_LENGTH} characters, got {show(p)}")
        if p in RESERVED:
            self.fail(where, f"{p!r} is reserved in formulas and cannot name a property")
        if p in seen:
            self.fail(where, f"property {p!r} listed twice")
        return p

    def vehicle_name(self, value, where):
        """A team member's name: ``[a-z][a-z0-9_]*``, at most 64 characters."""
        if not isinstance(value, str) or not PROPERTY_NAME.match(value) or len(value) > MAX_NAME_LENGTH:
            self.fail(where, f"vehicle names are [a-z][a-z0-9_]*, at most {MAX_NAME_LENGTH} characters, got {show(value)}")
        return value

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
            q = self._probability_text(value, where, rid)
        whose = f"region {rid!r}: " if rid is not None else ""
        if q is None:
            self.fail(where, f"{whose}expected a probability (a number or a string such as \"1/3\"), got {_kind(value)}")
        if not 0 < q <= 1:
            self.fail(where, f"{whose}a probability must be in (0, 1], got {show(value)}")
        return q

    def perception(self, value, properties) -> dict[str, dict[str, Fraction]]:
        """The ``perception`` table ``{shown: {read: probability}}`` over the file's properties."""
        if not isinstance(value, dict) or not value:
            self.fail("perception", f"expected a mapping shown property -> {{read property: probability}}, got {show(value)}")
        table: dict[str, dict[str, Fraction]] = {}
        for shown, row in value.items():
            where = f"perception.{field_key(shown)}"
            if shown not in properties:
                self.fail(where, f"{show(shown)} is not a property of the file's regions ({', '.join(properties)})")
            if not isinstance(row, dict) or not row:
                self.fail(where, f"expected a mapping read property -> probability, got {show(row)}")
            reads: dict[str, Fraction] = {}
            for read, q in row.items():
                here = f"{where}.{field_key(read)}"
                if read not in properties:
                    self.fail(here, f"{show(read)} is not a property of the file's regions ({', '.join(properties)})")
                reads[read] = self.probability(q, here, None)
            total = sum(reads.values(), Fraction(0))
            if abs(total - 1) > PROBABILITY_SUM_TOLERANCE:
                self.fail(where, f"the probabilities sum to {float(total):.12g}, not 1")
            table[shown] = reads
        return table


    def _probability_text(self, text: str, where, rid) -> Fraction | None:
        """A decimal (``0.25``, ``2.5e-1``) or a fraction (``1/4``) read exactly,
        refusing before any arithmetic more digits or a larger exponent than the
        limits (:data:`MAX_PROBABILITY_DIGITS`, :data:`MAX_PROBABILITY_EXPONENT`)."""
        m = _PROBABILITY_TEXT.match(text)
        if m is None or (m["num"] is None and not (m["int"] or m["frac"])):
            return None
        digits = max(len(m["num"] or ""), len(m["den"] or ""), len((m["int"] or "") + (m["frac"] or "")))
        exponent = m["exp"]
        if digits > MAX_PROBABILITY_DIGITS or (exponent is not None and (
                len(exponent.lstrip("+-").lstrip("0")) > 4 or abs(int(exponent)) > MAX_PROBABILITY_EXPONENT)):
            whose = f"region {rid!r}: " if rid is not None else ""
            self.fail(where, f"{whose}a probability of at most {MAX_PROBABILITY_DIGITS} digits and an "
                             f"exponent of at most {MAX_PROBABILITY_EXPONENT}, got {show(text)}")
        if m["num"] is not None:
            return None if int(m["den"]) == 0 else Fraction(int(m["num"]), int(m["den"]))
        return Fraction(f"{m['int'] or '0'}.{m['frac'] or '0'}e{exponent or '0'}")


def _kind(value) -> str:
    if value is None or isinstance(value, (list, tuple, dict)):
        return show(value)
    return f"{type(value).__name__} {show(value)}"
