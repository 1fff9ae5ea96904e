"""The environment graph ``E = (Q_E, delta_E, w_E)`` of the paper (Sec. III-A).

For every pair of regions ``(r_i, r_j)`` the quadrotor is a point in the
configuration space ``C_ij``: every obstacle and every region other than ``r_i``
and ``r_j`` is grown by the axis-aligned square of half-side
``h = radius + safety_margin`` (an exact Minkowski sum), the boundary is shrunk by
the same square, and ``r_i``, ``r_j`` shrink to their centres.  The visibility
graph ``V_ij`` joins its nodes (the two centres and the vertices of the grown
shapes that lie in the free space) when they see each other through the closed
free space.  ``(r_i, r_j)`` is an edge of ``E`` iff ``V_ij`` connects the two
centres; its weight is the shortest path length and the edge keeps the path.

Two implementations live here:

* :func:`configuration_space` and :func:`visibility_graph` build ``C_ij`` and the
  full ``V_ij`` of one pair straightforwardly with shapely, for pictures and as
  the reference; :func:`environment_graph_reference` runs them for every pair.
* :func:`environment_graph` computes the same weights for all pairs at once: it
  classifies every candidate segment once against every grown shape (numpy
  clipping for convex shapes, shapely for the others), keeps only segments that
  are tangent at their polygon vertices (a shortest path bends only there, so the
  lengths are those of ``V_ij``), and runs one compiled Dijkstra per region on
  the segments that need nothing or only that region removed, joining two
  regions' trees for each pair (one Dijkstra per pair where the join would not
  be exact).  Its numerical pieces are in :mod:`quadlab.abstraction.visibility_search`.

Examples
--------
>>> from quadlab import load_environment, environment_graph
>>> E = environment_graph(load_environment("data/surveillance.yaml"))
>>> round(E["r1"]["r5"]["weight"], 4)
1.5
>>> E.number_of_edges()
10
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np
import shapely
from shapely.geometry import MultiPoint, Polygon
from shapely.ops import unary_union

from quadlab.environment.definition import Environment
from quadlab.errors import InputError
from quadlab.abstraction.visibility_search import (
    TOLERANCE,  # noqa: F401 - documented here, where the fast build is
    _candidates,
    _chain,
    _clean_regions,
    _group,
    _grouped,
    _is_convex,
    _points_inside,
    _polygons,
    _ring_nodes,
    _SegmentMatrix,
    _segments_enter,
    _Shape,
    _single_convex,
    _straighten,
    _surely_blocked,
    _tangent,
)

__all__ = [
    "ConfigurationSpace",
    "configuration_space",
    "edge_path",
    "environment_graph",
    "environment_graph_reference",
    "erode_square",
    "grow_square",
    "nearest_neighbours",
    "path_length",
    "visibility_graph",
]

# --------------------------------------------------------------------------- geometry


def _corners(h: float) -> np.ndarray:
    return np.array([[-h, -h], [h, -h], [h, h], [-h, h]])


def _swept_edges(poly: Polygon, h: float) -> list:
    """Each edge of every ring of ``poly`` swept by the square of half-side ``h``
    (the convex hull of the edge's ends moved to the four corners)."""
    corners = _corners(h)
    pieces = []
    for ring in [poly.exterior, *poly.interiors]:
        pts = np.asarray(ring.coords)
        for a, b in zip(pts[:-1], pts[1:]):
            pieces.append(MultiPoint(np.vstack([a + corners, b + corners])).convex_hull)
    return pieces


def grow_square(poly: Polygon, h: float):
    """Exact Minkowski sum of ``poly`` with the square ``[-h, h]^2``.

    For a convex polygon this is the convex hull of its vertices moved to the
    four corners; for a non-convex one, the union of the polygon with each edge
    swept by the square.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> grow_square(box(0, 0, 1, 1), 0.5).bounds
    (-0.5, -0.5, 1.5, 1.5)
    """
    if h <= 0:
        return poly
    if _is_convex(poly):
        coords = np.asarray(poly.exterior.coords)[:-1]
        return MultiPoint((coords[:, None, :] + _corners(h)[None]).reshape(-1, 2)).convex_hull
    return shapely.set_precision(unary_union([poly, *_swept_edges(poly, h)]), 0.0).normalize()


def erode_square(poly: Polygon, h: float):
    """The boundary shrunk by the square: points whose square of half-side ``h``
    fits inside ``poly`` (may be empty or have several parts)."""
    if h <= 0:
        return poly
    return poly.difference(unary_union(_swept_edges(poly, h)))


def path_length(path) -> float:
    """Euclidean length of a polyline given as a sequence of points (x, y) or
    (x, y, z): the one path-length helper of quadlab.

    Examples
    --------
    >>> path_length([(0, 0), (3, 4), (3, 5)]), path_length([(1, 1)]), path_length([])
    (6.0, 0.0, 0.0)
    >>> path_length(np.array([[0, 0, 0], [1, 2, 2]]))
    3.0
    """
    p = np.asarray(path, dtype=float)
    if p.size == 0:
        return 0.0
    if p.ndim != 2:
        raise ValueError(f"path_length: expected a sequence of points, got an array of shape {p.shape}")
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


# --------------------------------------------------------------------------- one pair, straightforwardly


@dataclass(frozen=True)
class ConfigurationSpace:
    """The configuration space ``C_ij`` of the pair ``(r_i, r_j)`` (Sec. III-A)."""

    pair: tuple[str, str]
    start: tuple[float, float]
    goal: tuple[float, float]
    inflation: float
    boundary: object  # shrunk boundary (shapely geometry)
    obstacles: tuple  # grown obstacles
    regions: tuple  # grown regions other than r_i, r_j, as (id, geometry)
    free: object  # closed free space

    def nodes(self) -> list[tuple[float, float]]:
        """Nodes of ``V_ij``: the two centres, then every vertex of the grown
        shapes and of the shrunk boundary that lies in the free space."""
        pts: list[tuple[float, float]] = [self.start, self.goal]
        shapes = [*self.obstacles, *(g for _, g in self.regions), self.boundary]
        for shape in shapes:
            for poly in _polygons(shape):
                for ring in [poly.exterior, *poly.interiors]:
                    pts.extend((float(x), float(y)) for x, y in list(ring.coords)[:-1])
        uniq = list(dict.fromkeys(pts))
        keep = self.covers(shapely.points(uniq[2:])) if len(uniq) > 2 else np.zeros(0, dtype=bool)
        return uniq[:2] + [p for p, k in zip(uniq[2:], keep) if k]

    def covers(self, geoms) -> np.ndarray:
        """Which of the points or segments lie in the closed free space: in the
        shrunk boundary and in the interior of no grown shape.

        ``free`` is a regularised polygon difference, which drops the
        zero-width corridors where two grown shapes (or a grown shape and the
        shrunk boundary) touch along an edge, as with a gap of exactly ``2 h``.
        Those are in the closed free space too, and they lie on the seams where
        two of the shapes' boundaries meet, so a geometry that ``free`` does
        not cover but that meets a seam is checked shape by shape.
        """
        geoms = np.asarray(geoms, dtype=object)
        shapely.prepare(self.free)
        ok = shapely.covers(self.free, geoms)
        rest = np.nonzero(~ok)[0]
        seams = self._seams() if len(rest) else None
        if seams is not None:
            rest = rest[shapely.intersects(seams, geoms[rest])]
            shapely.prepare(self.boundary)
            rest = rest[shapely.covers(self.boundary, geoms[rest])]
            shapes = np.asarray([*self.obstacles, *(g for _, g in self.regions)], dtype=object)
            good = np.ones(len(rest), dtype=bool)
            if len(rest) and len(shapes):
                li, si = shapely.STRtree(shapes).query(geoms[rest], predicate="intersects")
                enters = shapely.relate_pattern(shapes[si], geoms[rest][li], "T********")  # interiors meet
                good[li[enters]] = False
            ok[rest] = good
        return ok

    def _seams(self):
        """Where the boundaries of two grown shapes, or of a grown shape and the
        shrunk boundary, meet (prepared), or None if nowhere."""
        shapes = [*self.obstacles, *(g for _, g in self.regions), self.boundary]
        rings = np.asarray([shapely.boundary(g) for g in shapes if not g.is_empty], dtype=object)
        if len(rings) < 2:
            return None
        a, b = shapely.STRtree(rings).query(rings, predicate="intersects")
        keep = a < b
        if not keep.any():
            return None
        seams = shapely.union_all(shapely.intersection(rings[a[keep]], rings[b[keep]]))
        if seams.is_empty:
            return None
        shapely.prepare(seams)
        return seams


def configuration_space(env: Environment, ri: str, rj: str) -> ConfigurationSpace:
    """Build ``C_ij`` for the pair of region ids ``(ri, rj)``.

    Examples
    --------
    >>> from quadlab import load_environment
    >>> cs = configuration_space(load_environment("data/surveillance.yaml"), "r1", "r5")
    >>> cs.start, cs.goal
    ((0.6, 2.1), (0.6, 0.6))
    """
    a, b = env.region(ri), env.region(rj)
    h = env.robot.inflation
    boundary = erode_square(env.boundary, h)
    obstacles = tuple(grow_square(o.polygon, h) for o in env.obstacles)
    regions = tuple((r.id, grow_square(r.polygon, h)) for r in env.regions if r.id not in (ri, rj))
    free = boundary.difference(unary_union([*obstacles, *(g for _, g in regions)])) if (obstacles or regions) else boundary
    return ConfigurationSpace((ri, rj), a.center, b.center, h, boundary, obstacles, regions, free)


def visibility_graph(cspace: ConfigurationSpace) -> nx.Graph:
    """The full visibility graph ``V_ij`` of a configuration space.

    Nodes are (x, y) tuples with a ``pos`` attribute; ``cspace.start`` and
    ``cspace.goal`` are among them.  An edge joins two nodes whose segment lies
    in the closed free space (checked with shapely ``covers``, see
    :meth:`ConfigurationSpace.covers`); its ``weight`` is the Euclidean length.
    """
    nodes = cspace.nodes()
    G = nx.Graph()
    for p in nodes:
        G.add_node(p, pos=p)
    if len(nodes) < 2:
        return G
    pairs = list(itertools.combinations(range(len(nodes)), 2))
    lines = shapely.linestrings([[nodes[u], nodes[v]] for u, v in pairs])
    ok = cspace.covers(lines)
    for (u, v), good in zip(pairs, ok):
        if good:
            pu, pv = nodes[u], nodes[v]
            G.add_edge(pu, pv, weight=float(np.hypot(pu[0] - pv[0], pu[1] - pv[1])))
    return G


def environment_graph_reference(env: Environment, pairs=None) -> nx.Graph:
    """``E`` built pair by pair from :func:`configuration_space` and the full
    :func:`visibility_graph` (the straightforward construction of the paper).

    Slow but plain; the tests compare :func:`environment_graph` against it and
    the benchmark measures both.  ``pairs`` restricts it to some pairs.
    """
    E = _empty_graph(env)
    ids = env.region_ids
    todo = pairs if pairs is not None else list(itertools.combinations(ids, 2))
    missing = []
    for ri, rj in todo:
        cs = configuration_space(env, ri, rj)
        V = visibility_graph(cs)
        try:
            path = nx.dijkstra_path(V, cs.start, cs.goal, weight="weight")
        except nx.NetworkXNoPath:
            missing.append((ri, rj))
            continue
        E.add_edge(ri, rj, weight=path_length(path), path=tuple(path), start=ri)
    E.graph["missing"] = missing
    if env.graph_neighbours is not None:  # the file's graph: {neighbours: k}
        E = nearest_neighbours(E, env.graph_neighbours)
    return E


# --------------------------------------------------------------------------- all pairs, fast


def _empty_graph(env: Environment) -> nx.Graph:
    E = nx.Graph(environment=env.name, inflation=env.robot.inflation, regions=env.region_ids)
    for r in env.regions:
        E.add_node(r.id, center=r.center, properties=r.properties)
    return E


def environment_graph(env: Environment, search: str = "trees") -> nx.Graph:
    """The environment graph ``E`` of the paper, Sec. III-A.

    Parameters
    ----------
    env : Environment
    search : {"trees", "pairs"}
        ``"trees"`` (the default) runs one Dijkstra per region and joins two
        regions' trees for each pair of clean regions (see
        ``_clean_regions``), one Dijkstra per pair for the others; ``"pairs"``
        runs one Dijkstra per pair, on exactly the pair's segments.  Both give
        the same weights; the benchmark compares them.

    Returns
    -------
    networkx.Graph
        Nodes are region ids (attribute ``center``); an edge ``(r_i, r_j)`` exists
        iff the quadrotor can fly between the two centres in ``C_ij``.  Edge
        attributes: ``weight`` (shortest path length, m), ``path`` (the polyline,
        a tuple of (x, y) from ``start`` to the other end) and ``start``.  Graph
        attributes: ``environment``, ``inflation``, ``regions`` (file order) and
        ``missing`` (pairs with no path).

    Examples
    --------
    >>> from quadlab import load_environment
    >>> E = environment_graph(load_environment("data/surveillance.yaml"))
    >>> round(E["r1"]["r2"]["weight"], 3)
    1.906
    """
    if not isinstance(env, Environment):
        raise TypeError(f"environment_graph: env must be an Environment, got {type(env).__name__}")
    if search not in ("trees", "pairs"):
        raise InputError(f"search: expected 'trees' or 'pairs', got {search!r}")
    sc = _scene(env)
    usable, node_in_region = _classify_nodes(sc)
    u, v, a, b = _candidate_segments(sc, usable)
    u, v, a, b, lines = _unblocked(sc, u, v, a, b)
    u, v, counts, first, second = _regions_entered(sc, node_in_region, u, v, a, b, lines)
    w = np.hypot(*(sc.P[v] - sc.P[u]).T)
    # group segments by the set of regions they need removed
    n_regions = sc.n_regions
    one, two = np.nonzero(counts == 1)[0], np.nonzero(counts == 2)[0]
    single = _group(first[one], one, n_regions)
    double = {(int(k) // n_regions, int(k) % n_regions): c for k, c in _grouped(first[two] * n_regions + second[two], two)}
    segments = _SegmentMatrix(u, v, w, sc.n_nodes, counts == 0, sc.node_owner)
    clean, dist, pred = _region_trees(sc, segments, single, search)
    return _pair_paths(env, sc, segments, single, double, (u, v, w), clean, dist, pred)


@dataclass
class _Scene:
    """The shapes of :func:`environment_graph` and its nodes: the region centres
    first (index k is region k), then the vertices of the grown obstacles, grown
    regions and shrunk boundary, with their owner (region index, or -1 for
    obstacles and the boundary; -2 for a centre) and ring neighbours."""

    boundary: Any
    obstacle_shapes: list
    region_shapes: list
    P: np.ndarray
    node_owner: np.ndarray
    prev_at: np.ndarray
    next_at: np.ndarray

    @property
    def n_regions(self) -> int:
        return len(self.region_shapes)

    @property
    def n_nodes(self) -> int:
        return len(self.P)


def _scene(env: Environment) -> _Scene:
    h = env.robot.inflation
    n_regions = len(env.regions)
    boundary = erode_square(env.boundary, h)
    obstacle_shapes = [_Shape(grow_square(o.polygon, h)) for o in env.obstacles]
    region_shapes = [_Shape(grow_square(r.polygon, h)) for r in env.regions]
    coords = [r.center for r in env.regions]
    owner = [-2] * n_regions
    prev_pts = [(np.nan, np.nan)] * n_regions
    next_pts = [(np.nan, np.nan)] * n_regions
    sources = [(s.geom, -1) for s in obstacle_shapes] + [(s.geom, k) for k, s in enumerate(region_shapes)] + [(boundary, -1)]
    for geom, who in sources:
        for p, q, r in _ring_nodes(geom):
            coords.append(tuple(p))
            owner.append(who)
            prev_pts.append(tuple(q))
            next_pts.append(tuple(r))
    return _Scene(boundary, obstacle_shapes, region_shapes, np.asarray(coords, dtype=float), np.asarray(owner),
                  np.asarray(prev_pts, dtype=float), np.asarray(next_pts, dtype=float))


def _classify_nodes(sc: _Scene) -> tuple[np.ndarray, np.ndarray]:
    """``(usable, node_in_region)``: outside the shrunk boundary or inside a grown
    obstacle means never usable; inside grown regions records which ones (a node
    inside more than two is never usable either)."""
    P, n_nodes, n_regions = sc.P, sc.n_nodes, sc.n_regions
    shapely.prepare(sc.boundary)
    usable = shapely.covers(sc.boundary, shapely.points(P)) if not sc.boundary.is_empty else np.zeros(n_nodes, bool)
    for s in sc.obstacle_shapes:
        usable &= ~_points_inside(s, P)
    node_in_region = np.zeros((n_nodes, n_regions), dtype=bool)
    for k, s in enumerate(sc.region_shapes):
        node_in_region[:, k] = _points_inside(s, P)
        node_in_region[sc.node_owner == k, k] = False
    node_in_region[np.arange(n_regions), np.arange(n_regions)] = False  # a centre lies in its own grown region
    usable &= node_in_region.sum(axis=1) <= 2
    return usable, node_in_region


def _candidate_segments(sc: _Scene, usable: np.ndarray):
    """Candidate segments ``(u, v, a, b)`` between usable nodes, tangent at polygon
    vertices, without the zero-length ones (coincident vertices of different shapes)."""
    P = sc.P
    is_vertex = sc.node_owner != -2
    cand = np.nonzero(usable)[0]
    iu, iv = np.triu_indices(len(cand), k=1)
    u, v = cand[iu], cand[iv]
    u, v = _tangent(P, sc.prev_at, sc.next_at, is_vertex, u, v)
    u, v = _tangent(P, sc.prev_at, sc.next_at, is_vertex, v, u)
    a, b = P[u], P[v]
    nonzero = np.hypot(*(b - a).T) > 1e-12
    return u[nonzero], v[nonzero], a[nonzero], b[nonzero]


def _unblocked(sc: _Scene, u, v, a, b):
    """The segments that leave the boundary and enter no obstacle, with their lines.

    Most candidates are long segments that cross an obstacle: a few points along
    them fall inside it (by more than the tolerance).  The others get the exact
    test against the shapes whose envelopes their envelope meets (an STRtree),
    shape by shape."""
    keep = ~_surely_blocked([s.geom for s in sc.obstacle_shapes], a, b)
    u, v, a, b = u[keep], v[keep], a[keep], b[keep]
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    blocked = np.zeros(len(u), dtype=bool)
    if not _single_convex(sc.boundary):
        blocked |= ~shapely.covers(sc.boundary, lines)
    for s, sel in _candidates(sc.obstacle_shapes, lines):
        sel = sel[~blocked[sel]]
        blocked[sel[_segments_enter(s, a[sel], b[sel])]] = True
    keep = ~blocked
    return u[keep], v[keep], a[keep], b[keep], lines[keep]


def _regions_entered(sc: _Scene, node_in_region, u, v, a, b, lines):
    """Per segment, the regions that must be removed for it to be used (those it
    enters, those its end nodes lie in, and a centre's own region): ``(u, v,
    counts, first, second)`` for the segments that need at most two."""
    n_regions, n_nodes = sc.n_regions, sc.n_nodes
    seg_hits, reg_hits = [], []
    for k, sel in _candidates(sc.region_shapes, lines, keys=True):
        hit = sel[_segments_enter(sc.region_shapes[k], a[sel], b[sel])]
        seg_hits.append(hit)
        reg_hits.append(np.full(len(hit), k))
    node_k, region_k = np.nonzero(node_in_region)  # sorted by node
    starts = np.searchsorted(node_k, np.arange(n_nodes + 1))
    for ends in (u, v):
        c = starts[ends + 1] - starts[ends]  # regions the end node lies in
        seg_hits.append(np.repeat(np.arange(len(ends)), c))
        reg_hits.append(region_k[np.repeat(starts[ends], c) + np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)])
        is_center = np.nonzero(ends < n_regions)[0]
        seg_hits.append(is_center)
        reg_hits.append(ends[is_center])
    key = np.unique(np.concatenate(seg_hits).astype(np.int64) * n_regions + np.concatenate(reg_hits))
    seg_of, reg_of = key // n_regions, key % n_regions  # sorted by segment, then region
    counts = np.bincount(seg_of, minlength=len(u))
    first = np.full(len(u), -1)
    second = np.full(len(u), -1)
    segs, at = np.unique(seg_of, return_index=True)
    first[segs] = reg_of[at]
    two_of = segs[counts[segs] >= 2]
    second[two_of] = reg_of[at[counts[segs] >= 2] + 1]
    keep = counts <= 2
    return u[keep], v[keep], counts[keep], first[keep], second[keep]


def _region_trees(sc: _Scene, segments, single, search: str):
    """One Dijkstra per clean region ``k`` (see ``_clean_regions``; none for
    ``search="pairs"``) on the segments that need nothing or only ``r_k`` removed:
    ``(clean, dist, pred)``."""
    n_regions, n_nodes = sc.n_regions, sc.n_nodes
    clean = (_clean_regions(sc.boundary, sc.obstacle_shapes, sc.region_shapes) if search == "trees"
             else np.zeros(n_regions, bool))
    dist = np.full((n_regions, n_nodes), np.inf)
    pred = np.full((n_regions, n_nodes), -9999, dtype=np.int64)
    for k in np.nonzero(clean)[0].tolist():
        segments.allow(single[k])
        dist[k], pred[k] = segments.dijkstra(k)
    return clean, dist, pred


def _pair_paths(env: Environment, sc: _Scene, segments, single, double, uvw, clean, dist, pred) -> nx.Graph:
    """``E`` from the shortest path of every pair.  For a pair of clean regions it is
    the best join of region i's tree and region j's at a node, or through one
    segment that needs both removed; other pairs run their own Dijkstra on
    exactly their segments."""
    u, v, w = uvw
    E = _empty_graph(env)
    missing = []
    ids = env.region_ids
    n_regions = sc.n_regions
    for i in range(n_regions - 1):
        if clean[i]:
            total = dist[i] + dist[i + 1 :]  # row j - i - 1: through each node z
            meet = np.argmin(total, axis=1)
            best = total[np.arange(len(meet)), meet]
        for j in range(i + 1, n_regions):
            if clean[i] and clean[j]:
                d, z = float(best[j - i - 1]), int(meet[j - i - 1])
                chain = _chain(pred[i], i, z)[:-1] + _chain(pred[j], j, z)[::-1] if np.isfinite(d) else []
                both = double.get((i, j))
                if both is not None:  # through one segment that needs both regions removed
                    for a, b in ((u[both], v[both]), (v[both], u[both])):
                        via = dist[i][a] + w[both] + dist[j][b]
                        k = int(np.argmin(via))
                        if via[k] < d:
                            d = float(via[k])
                            chain = _chain(pred[i], i, int(a[k])) + _chain(pred[j], j, int(b[k]))[::-1]
            else:
                segments.allow(single[i], single[j], double.get((i, j)), forbid=(i, j))
                dd, pp = segments.dijkstra(i)
                d = float(dd[j])
                chain = _chain(pp, i, j) if np.isfinite(d) else []
            if not np.isfinite(d):
                missing.append((ids[i], ids[j]))
                continue
            path = _straighten(tuple((float(sc.P[k, 0]), float(sc.P[k, 1])) for k in chain))
            E.add_edge(ids[i], ids[j], weight=d, path=path, start=ids[i])
    E.graph["missing"] = missing
    if env.graph_neighbours is not None:  # the file's graph: {neighbours: k}
        E = nearest_neighbours(E, env.graph_neighbours)
    return E


def nearest_neighbours(E: nx.Graph, k: int) -> nx.Graph:
    """``E`` with, for each region, only the edges to its ``k`` nearest regions by path
    length (ties: the earlier region in file order), made symmetric: an edge stays
    when either end keeps it: the road maps of teams.

    Examples
    --------
    >>> from quadlab import load_environment
    >>> E = environment_graph(load_environment("data/surveillance.yaml"))
    >>> sorted(nearest_neighbours(E, 1).edges)
    [('r1', 'r2'), ('r1', 'r5'), ('r3', 'r4')]
    """
    order = {r: i for i, r in enumerate(E.graph.get("regions", tuple(E.nodes)))}
    keep: set[frozenset] = set()
    for r in E.nodes:
        near = sorted(E.adj[r], key=lambda s: (E.adj[r][s]["weight"], order.get(s, len(order))))[:k]
        keep.update(frozenset((r, s)) for s in near)
    out = E.copy()
    out.remove_edges_from([(a, b) for a, b in E.edges if frozenset((a, b)) not in keep])
    out.graph["neighbours"] = k
    return out


def edge_path(E: nx.Graph, a: str, b: str) -> tuple[tuple[float, float], ...]:
    """The path polyline of edge ``(a, b)`` of ``E``, oriented from ``a`` to ``b``.

    Examples
    --------
    >>> from quadlab import load_environment
    >>> E = environment_graph(load_environment("data/surveillance.yaml"))
    >>> edge_path(E, "r5", "r1")
    ((0.6, 0.6), (0.6, 2.1))
    """
    data = E.edges[a, b]
    path = data["path"]
    return path if data["start"] == a else tuple(reversed(path))
