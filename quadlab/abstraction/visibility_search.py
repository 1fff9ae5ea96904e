"""The numerical pieces of the fast environment graph (Sec. III-A).

:func:`quadlab.abstraction.environment_graph.environment_graph` classifies candidate
segments against grown shapes and searches them; the pieces live here:

* shapes prepared for fast tests (:class:`_Shape`: half-planes when convex),
  points and segments against them, and a sampling filter for the many long
  segments that cross an obstacle;
* one sparse matrix of every segment, built once, whose weights each search
  rewrites (:class:`_SegmentMatrix`);
* the regions whose trees may be joined (:func:`_clean_regions`, with the
  argument why), and the polylines the searches return.

Everything here is internal; the public functions are in
:mod:`quadlab.abstraction.environment_graph`.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Polygon

#: Penetration (m) below which a segment that grazes a grown shape still counts
#: as lying in the closed free space (sliding along a grown edge is allowed).
TOLERANCE = 1e-9


def _is_convex(poly: Polygon) -> bool:
    return not poly.interiors and poly.convex_hull.area - poly.area <= 1e-12 * max(1.0, poly.area)


def _polygons(geom) -> list[Polygon]:
    if geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon) and not g.is_empty]


class _Shape:
    """A grown shape prepared for fast tests: half-planes if convex, else shapely."""

    def __init__(self, geom):
        self.geom = geom
        polys = _polygons(geom)
        self.convex = len(polys) == 1 and _is_convex(polys[0])
        if self.convex:
            poly = shapely.geometry.polygon.orient(polys[0], 1.0)
            pts = np.asarray(poly.exterior.coords)
            a, b = pts[:-1], pts[1:]
            d = b - a
            length = np.hypot(d[:, 0], d[:, 1])
            keep = length > 1e-15
            a, d, length = a[keep], d[keep], length[keep]
            # outward normal of a counter-clockwise ring
            self.normals = np.column_stack([d[:, 1], -d[:, 0]]) / length[:, None]
            self.offsets = np.einsum("ij,ij->i", self.normals, a)
        else:
            shapely.prepare(geom)
        self.bounds = np.asarray(geom.bounds)


def _points_inside(shape: _Shape, pts: np.ndarray) -> np.ndarray:
    """Which points lie in the shape's interior, deeper than the tolerance."""
    if shape.convex:
        return np.all(pts @ shape.normals.T < shape.offsets - TOLERANCE, axis=1)
    return shapely.contains_properly(shape.geom, shapely.points(pts))


def _segments_enter(shape: _Shape, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Which segments a->b enter the shape's interior (deeper than the tolerance)."""
    out = np.zeros(len(a), dtype=bool)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    bx = shape.bounds
    cand = np.nonzero(
        (hi[:, 0] > bx[0] + TOLERANCE) & (lo[:, 0] < bx[2] - TOLERANCE) & (hi[:, 1] > bx[1] + TOLERANCE) & (lo[:, 1] < bx[3] - TOLERANCE)
    )[0]
    if not len(cand):
        return out
    ca, cb = a[cand], b[cand]
    if not shape.convex:
        lines = shapely.linestrings(np.stack([ca, cb], axis=1))
        out[cand] = shapely.crosses(shape.geom, lines) | shapely.contains(shape.geom, lines)
        return out
    d = cb - ca
    den = d @ shape.normals.T  # (m, e)
    num = shape.offsets - TOLERANCE - ca @ shape.normals.T  # need t * den < num
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = num / den
    t_hi = np.min(np.where(den > 1e-15, ratio, np.inf), axis=1, initial=1.0)
    t_lo = np.max(np.where(den < -1e-15, ratio, -np.inf), axis=1, initial=0.0)
    parallel_out = np.any((np.abs(den) <= 1e-15) & (num <= 0), axis=1)
    out[cand] = (t_lo < t_hi) & ~parallel_out
    return out


def _ring_nodes(geom):
    """Vertices of every ring of a geometry with their ring neighbours."""
    for poly in _polygons(geom):
        for ring in [poly.exterior, *poly.interiors]:
            pts = np.asarray(ring.coords)[:-1]
            n = len(pts)
            for k in range(n):
                yield pts[k], pts[k - 1], pts[(k + 1) % n]


def _surely_blocked(shapes, a: np.ndarray, b: np.ndarray, samples: int = 7) -> np.ndarray:
    """Segments a->b with one of ``samples`` evenly spread points inside a
    shape shrunk by 1e-6 m: they certainly enter its interior deeper than the
    tolerance.  (A cheap filter; the others are tested exactly.)"""
    blocked = np.zeros(len(a), dtype=bool)
    if not shapes or not len(a):
        return blocked
    inner = shapely.union_all([shapely.buffer(g, -1e-6, join_style="mitre") for g in shapes])
    if inner.is_empty:
        return blocked
    shapely.prepare(inner)
    for t in (np.arange(samples) + 0.5) / samples:
        live = np.nonzero(~blocked)[0]
        pts = a[live] + t * (b[live] - a[live])
        blocked[live[shapely.contains_xy(inner, pts[:, 0], pts[:, 1])]] = True
    return blocked


def _candidates(shapes, lines, keys=False):
    """(shape, indices of the segments whose envelope meets the shape's), for
    every shape that some segment may enter."""
    if not len(shapes) or not len(lines):
        return []
    li, si = shapely.STRtree([s.geom for s in shapes]).query(lines)
    return [(k if keys else shapes[k], sel) for k, sel in _grouped(si, li)]


def _grouped(keys: np.ndarray, items: np.ndarray):
    """(key, items with that key) for each distinct key, in key order."""
    if not len(keys):
        return []
    order = np.argsort(keys, kind="stable")
    uniq, starts = np.unique(keys[order], return_index=True)
    return list(zip(uniq.tolist(), np.split(items[order], starts[1:])))


def _group(keys: np.ndarray, items: np.ndarray, n: int) -> list[np.ndarray]:
    """``out[k]``: the items whose key is ``k`` (``0 <= k < n``)."""
    out = [np.zeros(0, dtype=int)] * n
    for k, chunk in _grouped(keys, items):
        out[k] = chunk
    return out


class _SegmentMatrix:
    """Every kept segment in one sparse matrix, both directions, built once.

    A search rewrites only the weights (``allow``): a segment it may not use
    weighs ``inf``, instead of a matrix being built for each search.  The
    matrix is kept as plain CSR arrays (``indptr``, ``indices``, ``data``);
    :meth:`dijkstra` searches it with scipy's compiled Dijkstra on large maps
    and with a heap in Python on small ones, where importing
    ``scipy.sparse.csgraph`` (about 0.3 s) would cost more than the search.
    """

    #: Stored entries (two per segment) up to which the search runs in Python.
    SMALL = 4_000

    def __init__(self, u, v, w, n_nodes, base, owner):
        m = len(u)
        seg = np.concatenate([np.arange(m), np.arange(m)])
        rows, cols = np.concatenate([u, v]), np.concatenate([v, u])
        order = np.lexsort((cols, rows))
        seg, rows, cols = seg[order], rows[order], cols[order]
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n_nodes))]).astype(np.int32)
        self.weight = w[seg]  # the weight at each stored position
        self.at = np.argsort(seg, kind="stable").reshape(m, 2)  # the two positions of each segment
        self.template = np.where(base[seg], self.weight, np.inf)
        self.n_nodes = n_nodes
        self.indptr, self.indices, self.data = indptr, cols.astype(np.int32), self.template.copy()
        self._csr = None  # the scipy matrix over the same arrays, made on first large search
        # positions of the segments that touch a vertex of grown region k
        ko = np.concatenate([owner[u][seg], owner[v][seg]])
        pos = np.concatenate([np.arange(2 * m), np.arange(2 * m)])
        self.owned = _group(ko[ko >= 0], pos[ko >= 0], int(owner.max()) + 1 if len(owner) else 0)

    def allow(self, *groups, forbid=()):
        """Weights for a search that may use the base segments and ``groups``
        (arrays of segment indices, or None), but no vertex of the grown
        regions in ``forbid``."""
        data = self.data
        data[:] = self.template
        for g in groups:
            if g is not None and len(g):
                pos = self.at[g].ravel()
                data[pos] = self.weight[pos]
        for k in forbid:
            if k < len(self.owned):
                data[self.owned[k]] = np.inf

    def dijkstra(self, source: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances from ``source`` under the current weights, and each node's
        predecessor on a shortest path (``-9999`` for the source and unreachable
        nodes), as ``scipy.sparse.csgraph.dijkstra`` returns them."""
        if len(self.data) > self.SMALL:
            from scipy.sparse import csr_matrix
            from scipy.sparse.csgraph import dijkstra

            if self._csr is None:
                self._csr = csr_matrix((self.data, self.indices, self.indptr), shape=(self.n_nodes, self.n_nodes), copy=False)
            return dijkstra(self._csr, directed=True, indices=source, return_predecessors=True)
        return _heap_dijkstra(self.indptr, self.indices, self.data, self.n_nodes, source)


def _heap_dijkstra(indptr, indices, data, n_nodes, source):
    """Dijkstra with a binary heap on CSR arrays (``inf`` weights are absent edges)."""
    import heapq

    dist = [float("inf")] * n_nodes
    pred = [-9999] * n_nodes
    done = [False] * n_nodes
    ptr, col, wt = indptr.tolist(), indices.tolist(), data.tolist()
    dist[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        d, x = heapq.heappop(heap)
        if done[x]:
            continue
        done[x] = True
        for e in range(ptr[x], ptr[x + 1]):
            nd = d + wt[e]
            y = col[e]
            if nd < dist[y]:
                dist[y] = nd
                pred[y] = x
                heapq.heappush(heap, (nd, y))
    return np.asarray(dist), np.asarray(pred, dtype=np.int32)


def _clean_regions(boundary, obstacle_shapes, region_shapes) -> np.ndarray:
    """Regions whose grown shape is convex, inside the shrunk boundary, and
    meets the interior of no other grown shape.

    Take a pair (r_i, r_j) with r_j clean.  The free space of the pair holds
    the grown r_j whole, so the segment from any of its points to r_j's centre
    is free.  A shortest path of the pair that reaches into the grown r_j
    therefore goes straight to the centre and never again touches the grown
    r_i (which lies outside it): every segment that needs r_i removed comes
    before every one that needs r_j removed.  So the path is a path of r_i's
    tree (base segments and r_i's) up to a node, then one of r_j's tree, or it
    crosses from one to the other by one segment that needs both removed.
    With r_i clean too, that is what ``environment_graph`` searches.
    """
    n = len(region_shapes)
    if not n:
        return np.zeros(0, dtype=bool)
    grown = np.array([s.geom for s in region_shapes], dtype=object)
    shapely.prepare(boundary)
    ok = np.array([s.convex for s in region_shapes]) & shapely.covers(boundary, grown)
    shapes = np.concatenate([grown, np.array([s.geom for s in obstacle_shapes], dtype=object)])
    a, b = shapely.STRtree(shapes).query(grown, predicate="intersects")
    meets = (a != b) & shapely.relate_pattern(grown[a], shapes[b], "T********")
    ok[a[meets]] = False
    return ok


def _chain(pred: np.ndarray, source: int, node: int) -> list[int]:
    """Nodes of the search tree's path from ``source`` to ``node``."""
    chain = [node]
    while chain[-1] != source:
        chain.append(int(pred[chain[-1]]))
    return chain[::-1]


def _straighten(path: tuple) -> tuple:
    """The polyline without the points where it goes straight on."""
    if len(path) < 3:
        return path
    keep = [path[0]]
    for b, c in zip(path[1:-1], path[2:]):
        a = keep[-1]
        d1 = (b[0] - a[0], b[1] - a[1])
        d2 = (c[0] - b[0], c[1] - b[1])
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        if abs(cross) > 1e-12 * math.hypot(*d1) * math.hypot(*d2) or d1[0] * d2[0] + d1[1] * d2[1] <= 0:
            keep.append(b)
    keep.append(path[-1])
    return tuple(keep)


def _single_convex(geom) -> bool:
    polys = _polygons(geom)
    return len(polys) == 1 and _is_convex(polys[0])


def _tangent(P, prev_pts, next_pts, is_vertex, u, v):
    """Keep segments u->v that are tangent at u when u is a polygon vertex: the
    two ring neighbours of u are not strictly on opposite sides of the line uv."""
    d = P[v] - P[u]
    e1 = prev_pts[u] - P[u]
    e2 = next_pts[u] - P[u]
    c1 = d[:, 0] * e1[:, 1] - d[:, 1] * e1[:, 0]
    c2 = d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]
    scale = np.hypot(d[:, 0], d[:, 1]) * 1e-12
    opposite = ((c1 > scale) & (c2 < -scale)) | ((c1 < -scale) & (c2 > scale))
    keep = ~(is_vertex[u] & opposite)
    return u[keep], v[keep]
