"""Generated environments for tests and benchmarks.

Two generators, both deterministic for a seed and both built through
:func:`quadlab.environment.definition.environment_from_dict`, so a generated environment
passes exactly the validation a YAML file does:

* :func:`city` (and :func:`city_dict`, its plain-dict form that can be written
  as YAML): a grid of rectangular blocks (the obstacles) separated by streets,
  with square regions of interest placed in the streets and at crossings.  The
  streets are wide enough that the quadrotor can pass beside a region, so with
  the default sizes every pair of regions is connected.
* :func:`random_environment` (and :func:`random_environment_dict`): a few random
  convex and non-convex (L-, U- and T-shaped) obstacles and two to five regions
  in a square, for property-based tests.

Examples
--------
>>> from quadlab.environment.generate import city, random_environment
>>> env = city(12, n_blocks=(2, 3), seed=1)
>>> len(env.regions), len(env.obstacles), env.initial_region
(12, 6, 'r1')
>>> env.region("r1").properties
('base',)
>>> len(random_environment(3).regions) in range(2, 6)
True
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from shapely import affinity
from shapely.geometry import Polygon, box

from quadlab.environment.definition import Environment, circle_polygon, environment_from_dict
from quadlab.errors import InputError

__all__ = [
    "DEFAULT_PROPERTIES",
    "city",
    "city_dict",
    "random_environment",
    "random_environment_dict",
]

#: The property pool the generators draw from (the base region gets ``base``).
DEFAULT_PROPERTIES: tuple[str, ...] = ("p0", "p1", "p2", "p3", "p4", "p5")


def _r(x: float) -> float:
    """Round a coordinate so generated files are short and exact in YAML."""
    return round(float(x), 6)


def _ring(poly: Polygon) -> list[list[float]]:
    return [[_r(x), _r(y)] for x, y in list(poly.exterior.coords)[:-1]]


def _grid_shape(n_blocks) -> tuple[int, int, int]:
    """(rows, cols, count): a near-square grid holding ``count`` blocks."""
    if isinstance(n_blocks, (tuple, list)):
        rows, cols = (int(v) for v in n_blocks)
        if rows < 1 or cols < 1:
            raise InputError(f"n_blocks must be positive (rows, cols), got {n_blocks!r}")
        return rows, cols, rows * cols
    count = int(n_blocks)
    if count < 1:
        raise InputError(f"n_blocks must be positive, got {n_blocks!r}")
    best = max(r for r in range(1, int(math.isqrt(count)) + 1) if count % r == 0)
    if count // best <= 3 * best:
        return best, count // best, count
    # awkward counts (primes, ...): a near-square grid with the last row partly empty
    rows = max(1, round(math.sqrt(count)))
    cols = math.ceil(count / rows)
    return rows, cols, count


def _whole(name: str, value, least: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise InputError(f"{name}: expected a whole number of at least {least}, got {value!r}")


def _length(name: str, value, positive: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise InputError(f"{name}: expected a {'positive' if positive else 'non-negative'} finite number, got {value!r}")


def _pool(properties) -> tuple[str, ...]:
    if isinstance(properties, str) or not all(isinstance(p, str) for p in properties) or not properties:
        raise InputError(f"properties: expected a non-empty sequence of property names, got {properties!r}")
    return tuple(properties)


def _properties(rng: np.random.Generator, pool: Sequence[str]) -> list[str]:
    k = int(rng.integers(1, min(3, len(pool)) + 1))
    picks = rng.choice(len(pool), size=k, replace=False)
    return [pool[i] for i in sorted(picks)]


def city_dict(
    n_regions: int,
    n_blocks: int | tuple[int, int] | None = None,
    seed: int = 0,
    size: float = 3.0,
    street_width: float = 2.0,
    robot_radius: float = 0.2,
    safety_margin: float = 0.05,
    properties: Sequence[str] = DEFAULT_PROPERTIES,
    region_size: float = 0.4,
    jitter: float = 0.25,
) -> dict:
    """The plain mapping of a city-like environment (see :func:`city`).

    The result uses only lists, strings and floats, so ``yaml.safe_dump`` writes
    it as an environment file that :func:`quadlab.load_environment` reads back.

    Examples
    --------
    >>> d = city_dict(5, n_blocks=(1, 2), seed=0)
    >>> d["initial_region"], d["regions"][0]["properties"], len(d["obstacles"])
    ('r1', ['base'], 2)
    >>> import yaml
    >>> from quadlab.environment.definition import environment_from_dict
    >>> len(environment_from_dict(yaml.safe_load(yaml.safe_dump(d))).regions)
    5
    """
    _whole("n_regions", n_regions, 1)
    _whole("seed", seed, 0)
    for name, value in [("size", size), ("street_width", street_width), ("region_size", region_size)]:
        _length(name, value, positive=True)
    _length("robot_radius", robot_radius)
    _length("safety_margin", safety_margin)
    _length("jitter", jitter)
    properties = _pool(properties)
    if not 0.0 <= jitter < 1.0:
        raise InputError(f"jitter must be in [0, 1), got {jitter}")
    if not 0.0 < region_size < street_width:
        raise InputError(f"region_size must be positive and less than street_width, got {region_size} and {street_width}")
    if n_blocks is None:
        n_blocks = int(np.clip(round(0.6 * n_regions), 20, 60))
    rows, cols, count = _grid_shape(n_blocks)
    rng = np.random.default_rng(seed)
    W, s = float(street_width), float(region_size)
    h = robot_radius + safety_margin

    # Block sizes vary by column and row so the city is not perfectly regular.
    widths = size * (1.0 + jitter * rng.uniform(-1.0, 1.0, cols))
    heights = size * (1.0 + jitter * rng.uniform(-1.0, 1.0, rows))
    xs = W + np.concatenate([[0.0], np.cumsum(widths + W)])  # left edge of column c is xs[c]
    ys = W + np.concatenate([[0.0], np.cumsum(heights + W)])
    total_w = xs[-1]
    total_h = ys[-1]

    obstacles = []
    for k in range(count):
        r, c = divmod(k, cols)
        b = box(xs[c], ys[r], xs[c] + widths[c], ys[r] + heights[r])
        obstacles.append({"id": f"o{k + 1}", "polygon": _ring(b), "height": _r(0.5 + 1.5 * rng.random())})

    # Slots for regions: every crossing, and evenly spaced points along every
    # street segment between two crossings, on the street's centre line.
    pitch = max(2.0 * s, s + 2.0 * h + 0.1)  # grown neighbours never overlap
    cx = xs[:-1] - W / 2.0  # centre lines of the vertical streets
    cx = np.append(cx, total_w - W / 2.0)
    cy = np.append(ys[:-1] - W / 2.0, total_h - W / 2.0)
    crossings = [(x, y) for y in cy for x in cx]
    along: list[tuple[float, float]] = []
    for ci in range(cols):  # horizontal streets: between crossing ci and ci + 1
        lo, hi = xs[ci], xs[ci] + widths[ci]
        m = int((hi - lo - pitch) // pitch)
        for t in range(m):
            x = lo + pitch * (t + 1) + (hi - lo - pitch * (m + 1)) / 2.0
            along.extend((x, y) for y in cy)
    for ri in range(rows):
        lo, hi = ys[ri], ys[ri] + heights[ri]
        m = int((hi - lo - pitch) // pitch)
        for t in range(m):
            y = lo + pitch * (t + 1) + (hi - lo - pitch * (m + 1)) / 2.0
            along.extend((x, y) for x in cx)
    slots = crossings + along
    if n_regions > len(slots):
        raise InputError(
            f"a {rows}x{cols} city has room for {len(slots)} regions, asked for {n_regions}; use more blocks or a larger size"
        )
    # the base sits at the bottom-left crossing, the others at random slots
    order = [0] + [1 + int(i) for i in rng.permutation(len(slots) - 1)[: n_regions - 1]]
    regions = []
    for k, slot in enumerate(order):
        x, y = slots[slot]
        # a little slack along the street keeps the geometry from being too regular
        dx, dy = (rng.uniform(-0.05, 0.05, 2) * s) if k else (0.0, 0.0)
        sq = box(x + dx - s / 2, y + dy - s / 2, x + dx + s / 2, y + dy + s / 2)
        props = ["base"] if k == 0 else _properties(rng, properties)
        regions.append({"id": f"r{k + 1}", "polygon": _ring(sq), "properties": props})

    boundary = [[0.0, 0.0], [_r(total_w), 0.0], [_r(total_w), _r(total_h)], [0.0, _r(total_h)]]
    return {
        "name": f"city-{n_regions}r-{count}b-seed{seed}",
        "units": "m",
        "boundary": boundary,
        "robot": {"radius": float(robot_radius), "safety_margin": float(safety_margin)},
        "initial_region": "r1",
        "regions": regions,
        "obstacles": obstacles,
    }


def city(*args, **kwargs) -> Environment:
    """A city-like environment: blocks as obstacles, regions in the streets.

    Parameters
    ----------
    n_regions : int
        Number of regions, the base included.  ``r1`` is the base (property
        ``base``, the initial region) at the bottom-left crossing; ``r2`` ...
        get one to three properties drawn from ``properties``.
    n_blocks : int or (rows, cols), optional
        The blocks (obstacles).  An int is laid out as a near-square grid (the
        last row partly empty when it does not factor well); by default
        ``clip(0.6 * n_regions, 20, 60)``.
    seed : int
        Everything random (block sizes, slots, properties) derives from it.
    size : float
        Nominal block side (m); each column and row varies by ``+-jitter``.
    street_width : float
        Width of the streets between blocks and around the city (m).
    robot_radius, safety_margin : float
        The robot; ``h = robot_radius + safety_margin``.
    properties : sequence of str
        The property pool.
    region_size : float
        Side of the square regions (m).  Regions sit on street centre lines,
        so the quadrotor passes beside one when
        ``street_width > region_size + 4 h``, as with the defaults (2.0 > 1.4).
    jitter : float
        Relative variation of the block sizes.

    Returns
    -------
    Environment
        Validated by :func:`quadlab.environment.definition.environment_from_dict`.

    Raises
    ------
    quadlab.errors.InputError
        If the streets have fewer slots than ``n_regions``, or for arguments
        that make no sense (not a whole number of regions, negative or
        non-finite sizes, ``jitter`` outside [0, 1), regions wider than
        streets, a string as the property pool); the message names the
        argument.

    Examples
    --------
    >>> env = city(50, n_blocks=20, seed=0)
    >>> len(env.regions), len(env.obstacles)
    (50, 20)
    >>> city(50, n_blocks=20, seed=0) == env  # deterministic
    True
    """
    return _validated(city_dict(*args, **kwargs))


# --------------------------------------------------------------------------- random


def _random_obstacle(rng: np.random.Generator, kind: str, scale: float) -> Polygon:
    """An obstacle of the given kind around the origin, about ``scale`` across."""
    a = scale * rng.uniform(0.5, 1.0)
    b = scale * rng.uniform(0.5, 1.0)
    t = min(a, b) * rng.uniform(0.25, 0.45)  # arm thickness of L, U, T
    if kind == "box":
        poly = box(-a / 2, -b / 2, a / 2, b / 2)
    elif kind == "convex":
        angles = np.sort(rng.uniform(0, 2 * np.pi, int(rng.integers(3, 8))))
        radii = scale / 2 * rng.uniform(0.6, 1.0, len(angles))
        poly = Polygon(np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])).convex_hull
        if not isinstance(poly, Polygon) or poly.area < 0.05 * scale * scale:
            poly = box(-a / 2, -b / 2, a / 2, b / 2)
    elif kind == "L":
        poly = Polygon([(0, 0), (a, 0), (a, t), (t, t), (t, b), (0, b)])
    elif kind == "U":
        poly = Polygon([(0, 0), (a, 0), (a, b), (a - t, b), (a - t, t), (t, t), (t, b), (0, b)])
    elif kind == "T":
        poly = Polygon([(0, b - t), (a, b - t), (a, b), (0, b)]).union(
            box(a / 2 - t / 2, 0, a / 2 + t / 2, b - t)
        )
        poly = Polygon(poly.exterior.coords)
    else:  # pragma: no cover - internal
        raise AssertionError(kind)
    angle = float(rng.choice([0.0, 90.0, 180.0, 270.0])) if rng.random() < 0.7 else float(rng.uniform(0, 360))
    poly = affinity.rotate(poly, angle, origin=(0, 0))
    c = poly.centroid
    return affinity.translate(poly, -c.x, -c.y)


def _random_region(rng: np.random.Generator, scale: float):
    """(polygon, circle or None) of a convex region around the origin."""
    roll = rng.random()
    s = scale * rng.uniform(0.5, 1.0)
    if roll < 0.15:
        return circle_polygon((0.0, 0.0), s / 2), s / 2
    if roll < 0.35:
        return affinity.rotate(box(-s / 2, -s / 2, s / 2, s / 2), float(rng.uniform(0, 90)), origin=(0, 0)), None
    w = s * rng.uniform(0.5, 1.0)
    return box(-s / 2, -w / 2, s / 2, w / 2), None


def random_environment_dict(
    seed: int,
    n_obstacles: int | None = None,
    n_regions: int | None = None,
    extent: float = 10.0,
    robot_radius: float = 0.2,
    safety_margin: float = 0.05,
    properties: Sequence[str] = DEFAULT_PROPERTIES,
    nonconvex_boundary: bool | None = None,
    gap: float = 0.05,
) -> dict:
    """The plain mapping of a random environment (see :func:`random_environment`).

    Examples
    --------
    >>> d = random_environment_dict(0, n_obstacles=3, n_regions=2)
    >>> len(d["obstacles"]), len(d["regions"]), d["initial_region"]
    (3, 2, 'r1')
    """
    _whole("seed", seed, 0)
    for name, value, least in [("n_obstacles", n_obstacles, 0), ("n_regions", n_regions, 2)]:
        if value is not None:
            _whole(name, value, least)
    _length("extent", extent, positive=True)
    _length("robot_radius", robot_radius)
    _length("safety_margin", safety_margin)
    _length("gap", gap)
    properties = _pool(properties)
    rng = np.random.default_rng(seed)
    if n_obstacles is None:
        n_obstacles = int(rng.integers(1, 6))
    if n_regions is None:
        n_regions = int(rng.integers(2, 6))
    if nonconvex_boundary is None:
        nonconvex_boundary = bool(rng.random() < 0.25)
    L = float(extent)
    if nonconvex_boundary:  # an L-shaped floor: the top-right quarter is missing
        boundary = Polygon([(0, 0), (L, 0), (L, L / 2), (L / 2, L / 2), (L / 2, L), (0, L)])
    else:
        boundary = box(0, 0, L, L)
    h = robot_radius + safety_margin
    placed: list[Polygon] = []

    def place(shape: Polygon) -> Polygon | None:
        for _ in range(60):
            bx = shape.bounds
            lo_x, hi_x = -bx[0] + h / 2, L - bx[2] - h / 2
            lo_y, hi_y = -bx[1] + h / 2, L - bx[3] - h / 2
            if lo_x >= hi_x or lo_y >= hi_y:
                return None
            cand = affinity.translate(shape, rng.uniform(lo_x, hi_x), rng.uniform(lo_y, hi_y))
            if not boundary.covers(cand):
                continue
            if any(cand.distance(p) < max(gap, 1e-4) for p in placed):  # rounding to 1e-6 keeps them apart
                continue
            placed.append(cand)
            return cand
        return None

    kinds = ["box", "convex", "L", "U", "T"]
    obstacles: list[dict[str, Any]] = []
    for k in range(n_obstacles):
        # the first two are non-convex, so every environment has some
        kind = ["L", "U"][k] if k < 2 else kinds[int(rng.integers(len(kinds)))]
        poly = None
        for _ in range(5):
            poly = place(_random_obstacle(rng, kind, L * rng.uniform(0.15, 0.35)))
            if poly is not None:
                break
        if poly is None:
            continue
        obstacles.append({"id": f"o{len(obstacles) + 1}", "polygon": _ring(poly)})

    regions: list[dict[str, Any]] = []
    for k in range(n_regions):
        for _ in range(20):
            shape, radius = _random_region(rng, L * rng.uniform(0.04, 0.1))
            poly = place(shape)
            if poly is not None:
                break
        else:
            if len(regions) >= 2:
                break
            raise InputError(f"random_environment({seed}): no room for two regions")
        props = ["base"] if k == 0 else _properties(rng, properties)
        entry: dict = {"id": f"r{k + 1}"}
        if radius is not None:
            c = poly.centroid
            entry["circle"] = {"center": [_r(c.x), _r(c.y)], "radius": _r(radius)}
        else:
            entry["polygon"] = _ring(poly)
        entry["properties"] = props
        regions.append(entry)

    return {
        "name": f"random-{seed}",
        "units": "m",
        "boundary": _ring(boundary),
        "robot": {"radius": float(robot_radius), "safety_margin": float(safety_margin)},
        "initial_region": "r1",
        "regions": regions,
        "obstacles": obstacles,
    }


def random_environment(*args, **kwargs) -> Environment:
    """A small random environment for property tests.

    Parameters
    ----------
    seed : int
        Everything derives from it.
    n_obstacles : int, optional
        Obstacles to try to place (default 1 to 5, drawn from the seed).  The
        first two are an L and a U shape; the rest are boxes, random convex
        polygons, L, U or T shapes, axis-aligned or rotated.  An obstacle that
        finds no room is skipped.
    n_regions : int, optional
        Regions to try to place (default 2 to 5): rectangles, rotated squares
        and circles; ``r1`` is the base and the initial region.  Regions that
        find no room are skipped once two are placed.
    extent : float
        The floor is ``[0, extent]^2`` (or an L-shaped part of it).
    robot_radius, safety_margin : float
        The robot.
    properties : sequence of str
        The property pool for ``r2`` ...
    nonconvex_boundary : bool, optional
        Use an L-shaped floor; by default drawn from the seed (1 in 4).
    gap : float
        Least distance between any two shapes (at least 1e-4, so they never
        overlap even after coordinates are rounded to 1e-6; the grown shapes
        may overlap).

    Examples
    --------
    >>> env = random_environment(7)
    >>> env == random_environment(7)
    True
    >>> any(not o.polygon.equals(o.polygon.convex_hull) for o in env.obstacles)
    True
    """
    return _validated(random_environment_dict(*args, **kwargs))


def _validated(d: dict) -> Environment:
    return environment_from_dict(d, source=f"<{d['name']}>")


# the wrappers take exactly their twins' arguments
city.__signature__ = inspect.signature(city_dict).replace(return_annotation=Environment)  # type: ignore[attr-defined]
random_environment.__signature__ = inspect.signature(random_environment_dict).replace(  # type: ignore[attr-defined]
    return_annotation=Environment)
