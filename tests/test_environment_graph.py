"""The environment graph of Sec. III-A, against values derived by hand.

Unless said otherwise the robot is inflated by ``h = 0.2 + 0.05 = 0.25`` and
regions are squares of side 0.4 given by their centre.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon, box

from quadlab.environment.definition import environment_from_dict, load_environment
from quadlab.abstraction.environment_graph import (
    configuration_space,
    edge_path,
    environment_graph,
    environment_graph_reference,
    erode_square,
    grow_square,
    path_length,
    visibility_graph,
)
from quadlab.environment.generate import city, random_environment

from conftest import SURVEILLANCE  # noqa: E402


def rect(x0, y0, x1, y1):
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def region(rid, cx, cy, side=0.4, props=("p",)):
    s = side / 2
    return {"id": rid, "polygon": rect(cx - s, cy - s, cx + s, cy + s), "properties": list(props)}


def make_env(boundary, regions, obstacles=(), radius=0.2, margin=0.05):
    return environment_from_dict(
        {
            "name": "hand",
            "boundary": boundary,
            "robot": {"radius": radius, "safety_margin": margin},
            "initial_region": regions[0]["id"],
            "regions": list(regions),
            "obstacles": [{"id": f"o{k + 1}", "polygon": p} for k, p in enumerate(obstacles)],
        }
    )


def vertex_set(geom, nd=9):
    """The corners of a polygon (collinear points that the union leaves on an edge dropped)."""
    return {(round(x, nd) + 0.0, round(y, nd) + 0.0) for x, y in geom.simplify(0).exterior.coords}


def close(path, expected, tol=1e-9):
    """Two polylines with the same vertices, up to rounding."""
    return len(path) == len(expected) and all(math.dist(p, q) <= tol for p, q in zip(path, expected))


def assert_same_graph(E, R, tol=1e-9):
    assert {frozenset(e) for e in E.edges()} == {frozenset(e) for e in R.edges()}
    for a, b in R.edges():
        assert E[a][b]["weight"] == pytest.approx(R[a][b]["weight"], abs=tol), (a, b)
    assert {frozenset(p) for p in E.graph["missing"]} == {frozenset(p) for p in R.graph["missing"]}


# --------------------------------------------------------------------------- Minkowski sums and erosion


def test_grow_box():
    g = grow_square(box(0, 0, 2, 1), 0.5)
    assert g.bounds == (-0.5, -0.5, 2.5, 1.5)
    assert g.area == pytest.approx(3.0 * 2.0)
    assert vertex_set(g) == {(-0.5, -0.5), (2.5, -0.5), (2.5, 1.5), (-0.5, 1.5)}


def test_grow_triangle():
    # hull of the vertex squares: the 3x3 box minus the corner triangle with legs 2
    g = grow_square(Polygon([(0, 0), (2, 0), (0, 2)]), 0.5)
    assert g.area == pytest.approx(9.0 - 2.0)
    assert vertex_set(g) == {(-0.5, -0.5), (2.5, -0.5), (2.5, 0.5), (0.5, 2.5), (-0.5, 2.5)}


def test_grow_zero_is_identity():
    p = Polygon([(0, 0), (2, 0), (0, 2)])
    assert grow_square(p, 0.0).equals(p)


def test_grow_l_shape():
    # L = 2x2 square minus its top-right unit square.  Every edge moves out by h;
    # the reflex corner (1, 1) moves diagonally to (1 + h, 1 + h).
    L = Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    g = grow_square(L, 0.25)
    expected = Polygon([(-0.25, -0.25), (2.25, -0.25), (2.25, 1.25), (1.25, 1.25), (1.25, 2.25), (-0.25, 2.25)])
    # area: 2.5 x 2.5 box minus the 1 x 1 notch; also A + perimeter * h + 4 h^2 = 3 + 2 + 0.25
    assert g.area == pytest.approx(6.25 - 1.0) == 5.25
    assert g.bounds == (-0.25, -0.25, 2.25, 2.25)
    assert vertex_set(g) == vertex_set(expected)
    assert g.symmetric_difference(expected).area < 1e-12
    assert not g.covers(box(1.3, 1.3, 2.2, 2.2))  # the notch stays free


def test_grow_u_shape():
    # U: 3 x 2 with a 1 x 1 notch on top, between x = 1 and 2
    U = Polygon([(0, 0), (3, 0), (3, 2), (2, 2), (2, 1), (1, 1), (1, 2), (0, 2)])
    g = grow_square(U, 0.25)
    expected = [(-0.25, -0.25), (3.25, -0.25), (3.25, 2.25), (1.75, 2.25), (1.75, 1.25), (1.25, 1.25), (1.25, 2.25), (-0.25, 2.25)]
    # 3.5 x 2.5 box minus the narrowed notch 0.5 x 1; Steiner: 5 + 12 * 0.25 + 0.25
    assert g.area == pytest.approx(8.75 - 0.5) == 8.25
    assert vertex_set(g) == set(expected)
    # with h = 0.5 the notch (1 wide) closes exactly and the sum is a rectangle
    g = grow_square(U, 0.5)
    assert g.area == pytest.approx(4.0 * 3.0)
    assert g.symmetric_difference(box(-0.5, -0.5, 3.5, 2.5)).area < 1e-12


def test_grow_non_rectilinear_non_convex():
    # an arrow head with a reflex vertex at (2, 1) between edges of slopes +1 and -1;
    # the offset edges y = x - 1 + 2h and y = -x + 3 + 2h meet at (2, 1 + 2h)
    P = Polygon([(0, 0), (4, 0), (4, 3), (2, 1), (0, 3)])
    g = grow_square(P, 0.5)
    expected = {(-0.5, -0.5), (4.5, -0.5), (4.5, 3.5), (3.5, 3.5), (2.0, 2.0), (0.5, 3.5), (-0.5, 3.5)}
    assert vertex_set(g) == expected
    # 5 x 4 box minus the notch triangle (3.5, 3.5), (2, 2), (0.5, 3.5): base 3, height 1.5
    assert g.area == pytest.approx(20.0 - 2.25)


def test_erode_boundary():
    e = erode_square(box(0, 0, 5, 4), 0.25)
    assert e.bounds == (0.25, 0.25, 4.75, 3.75)
    assert e.area == pytest.approx(4.5 * 3.5)
    # an L-shaped floor: the reflex corner (2, 2) moves to (1.5, 1.5)
    L = Polygon([(0, 0), (4, 0), (4, 2), (2, 2), (2, 4), (0, 4)])
    e = erode_square(L, 0.5)
    expected = {(0.5, 0.5), (3.5, 0.5), (3.5, 1.5), (1.5, 1.5), (1.5, 3.5), (0.5, 3.5)}
    assert vertex_set(e) == expected
    assert e.area == pytest.approx(3.0 * 3.0 - 2.0 * 2.0)
    # nothing is left when the square no longer fits
    assert erode_square(box(0, 0, 1, 1), 0.5).area == pytest.approx(0.0)
    assert erode_square(box(0, 0, 1, 1), 0.6).is_empty


def test_path_length():
    assert path_length([(0, 0), (3, 4), (3, 5)]) == pytest.approx(6.0)
    assert path_length([(1, 1)]) == 0.0


# --------------------------------------------------------------------------- shortest paths by hand


@pytest.fixture(scope="module")
def box_env():
    # grown obstacle [3.75, 6.25] x [1.75, 4.25]; the straight line r1-r2 (slope 0.5)
    # crosses it, so the path bends at its top-left grown corner (3.75, 4.25)
    return make_env(rect(0, 0, 10, 7), [region("r1", 2, 2), region("r2", 8, 5)], [rect(4, 2, 6, 4)])


def test_box_obstacle_path_around_grown_corner(box_env):
    E = environment_graph(box_env)
    legs = math.hypot(1.75, 2.25) + math.hypot(4.25, 0.75)  # 2.8504 + 4.3157
    assert E["r1"]["r2"]["weight"] == pytest.approx(legs, abs=1e-9)
    assert round(legs, 4) == 7.1661
    path = edge_path(E, "r1", "r2")
    assert len(path) == 3
    assert close(path, [(2, 2), (3.75, 4.25), (8, 5)])
    # the other way round (bottom-right corner) is longer
    assert math.hypot(4.25, 0.25) + math.hypot(1.75, 3.25) > legs + 0.7
    assert edge_path(E, "r2", "r1") == tuple(reversed(path))


def test_box_obstacle_visibility_graph(box_env):
    cs = configuration_space(box_env, "r1", "r2")
    assert close((cs.start, cs.goal), [(2, 2), (8, 5)])
    assert cs.regions == ()  # both regions shrink to their centres
    V = visibility_graph(cs)
    # the two centres, the 4 grown corners and the 4 corners of the shrunk boundary
    assert V.number_of_nodes() == 10
    assert not V.has_edge(cs.start, cs.goal)
    node = {(round(x, 9), round(y, 9)): p for p in V.nodes for x, y in [p]}
    corner = node[(3.75, 4.25)]
    assert V.has_edge(cs.start, corner) and V.has_edge(corner, cs.goal)
    assert V.has_edge(corner, node[(6.25, 4.25)])  # sliding along a grown edge is allowed
    assert not V.has_edge(corner, node[(6.25, 1.75)])  # the diagonal crosses the obstacle
    assert V[cs.start][corner]["weight"] == pytest.approx(math.hypot(1.75, 2.25))


def symmetric_wall(gap, radius=0.125, margin=0.125):
    # a wall x in [4, 6] across the floor [0, 10] x [0, 6], with an opening of
    # width `gap` at y in [2.5, 2.5 + gap]; regions at (2, y_mid) and (8, y_mid)
    y = 2.5 + gap / 2
    obstacles = [rect(4, 0, 6, 2.5), rect(4, 2.5 + gap, 6, 6)]
    return make_env(rect(0, 0, 10, 6), [region("a", 2, y), region("b", 8, y)], obstacles, radius, margin)


def test_corridor_exactly_wide_enough():
    # h = 0.25 and the gap is 2 h: the grown walls touch along y = 2.75 and the
    # quadrotor may just slide between them (closed free space)
    env = symmetric_wall(0.5)
    for E in (environment_graph(env), environment_graph_reference(env)):
        assert E["a"]["b"]["weight"] == pytest.approx(6.0, abs=1e-12)
        assert close(edge_path(E, "a", "b"), [(2, 2.75), (8, 2.75)])
        assert E.graph["missing"] == []


def test_corridor_slightly_too_narrow():
    env = symmetric_wall(0.5 - 1e-6)
    for E in (environment_graph(env), environment_graph_reference(env)):
        assert not E.has_edge("a", "b")
        assert E.graph["missing"] == [("a", "b")]


def test_corridor_wider():
    env = symmetric_wall(0.8)
    E = environment_graph(env)
    assert E["a"]["b"]["weight"] == pytest.approx(6.0)
    assert_same_graph(E, environment_graph_reference(env))


def test_gap_to_the_boundary_exactly_wide_enough():
    # a wall [4, 6] x [0.5, 6] leaves 2 h = 0.5 to the bottom of the floor: the
    # grown wall and the shrunk boundary meet along y = 0.25, and the path
    # (2, 2.75) -> (3.75, 0.25) -> (6.25, 0.25) -> (8, 2.75) slides along it
    make = lambda gap: make_env(  # noqa: E731
        rect(0, 0, 10, 6), [region("a", 2, 2.75), region("b", 8, 2.75)], [rect(4, gap, 6, 6)], 0.125, 0.125
    )
    expected = 2 * math.hypot(1.75, 2.5) + 2.5
    for E in (environment_graph(make(0.5)), environment_graph_reference(make(0.5))):
        assert E["a"]["b"]["weight"] == pytest.approx(expected, abs=1e-9)
    for E in (environment_graph(make(0.49)), environment_graph_reference(make(0.49))):
        assert not E.has_edge("a", "b")


def test_u_obstacle():
    # U opening upwards: arms x in [3, 4] and [6, 7] up to y = 5, bottom y in [1, 2].
    # Grown: outer [2.75, 7.25] x [0.75, 5.25], cavity [4.25, 5.75] x [2.25, 5.25+].
    # From inside the cavity (5, 3) to below the U (5, 0.4): up to the inner top
    # corner (4.25, 5.25), over the arm to (2.75, 5.25), down to (2.75, 0.75), across.
    U = [[3, 1], [7, 1], [7, 5], [6, 5], [6, 2], [4, 2], [4, 5], [3, 5]]
    env = make_env(rect(0, 0, 10, 8), [region("in", 5, 3), region("below", 5, 0.4), region("beside", 9, 3)], [U])
    E = environment_graph(env)
    expected = math.hypot(0.75, 2.25) + 1.5 + 4.5 + math.hypot(2.25, 0.35)
    assert E["in"]["below"]["weight"] == pytest.approx(expected, abs=1e-9)
    assert round(expected, 4) == 10.6488
    path = edge_path(E, "in", "below")
    assert max(y for _, y in path) == pytest.approx(5.25)
    assert len(path) == 5
    # out of the cavity to the right: (5, 3) -> (5.75, 5.25) -> (7.25, 5.25) -> (9, 3)
    beside = math.hypot(0.75, 2.25) + 1.5 + math.hypot(1.75, 2.25)
    assert E["in"]["beside"]["weight"] == pytest.approx(beside, abs=1e-9)
    assert_same_graph(E, environment_graph_reference(env))


def test_region_blocks_the_line_between_two_others():
    # r2 sits on the line r1-r3; grown it is [4.55, 5.45] x [2.55, 3.45], so the
    # path r1-r3 goes over it, while r1-r2 and r2-r3 are straight (a region is
    # not an obstacle for its own pairs)
    env = make_env(rect(0, 0, 10, 6), [region("r1", 1, 3), region("r2", 5, 3), region("r3", 9, 3)])
    E = environment_graph(env)
    around = 2 * math.hypot(3.55, 0.45) + 0.9
    assert E["r1"]["r3"]["weight"] == pytest.approx(around, abs=1e-9)
    assert round(around, 4) == 8.0568
    mid = edge_path(E, "r1", "r3")[1:-1]
    assert len(mid) == 2 and all(abs(abs(y - 3) - 0.45) < 1e-9 for _, y in mid)
    assert E["r1"]["r2"]["weight"] == pytest.approx(4.0)
    assert E["r2"]["r3"]["weight"] == pytest.approx(4.0)
    assert close(edge_path(E, "r1", "r2"), [(1, 3), (5, 3)])
    assert [rid for rid, _ in configuration_space(env, "r1", "r3").regions] == ["r2"]
    assert configuration_space(env, "r1", "r2").regions[0][0] == "r3"
    assert_same_graph(E, environment_graph_reference(env))


def test_centre_inside_another_grown_region_is_isolated():
    # r2 (side 0.1) has its centre (2.35, 3) 0.15 from r1's edge, closer than
    # h = 0.25: it lies in r1 grown, so r2 reaches nobody but r1
    env = make_env(rect(0, 0, 10, 6), [region("r1", 2, 3), region("r2", 2.35, 3, side=0.1), region("r3", 8, 3)])
    E = environment_graph(env)
    assert E["r1"]["r2"]["weight"] == pytest.approx(0.35)
    assert E.has_edge("r1", "r3")  # around r2 grown, [2.05, 2.65] x [2.7, 3.3]
    assert E["r1"]["r3"]["weight"] > 6.0
    assert not E.has_edge("r2", "r3")
    assert_same_graph(E, environment_graph_reference(env))


# --------------------------------------------------------------------------- the surveillance case study


@pytest.fixture(scope="module")
def surveillance():
    env = load_environment(SURVEILLANCE)
    return env, environment_graph(env)


def test_surveillance_all_pairs_connected(surveillance):
    env, E = surveillance
    assert set(E.nodes) == {"r1", "r2", "r3", "r4", "r5"}
    assert E.number_of_edges() == 10
    assert E.graph["missing"] == []
    assert E.nodes["r5"]["properties"] == ("base",)


def test_surveillance_weights(surveillance):
    env, E = surveillance
    w = lambda a, b: E[a][b]["weight"]  # noqa: E731
    # r1 (0.6, 2.1) straight down to the base (0.6, 0.6)
    assert w("r1", "r5") == pytest.approx(1.5, abs=1e-12)
    assert f"{w('r1', 'r5'):.4f}" == "1.5000"
    # r1 -> r2 (2.5, 1.95) is straight, between grown o2 (top 1.80) and grown o1 (bottom 2.10)
    assert w("r1", "r2") == pytest.approx(math.hypot(1.9, 0.15), abs=1e-12)
    assert round(w("r1", "r2"), 4) == 1.9059
    tour = w("r5", "r1") + w("r1", "r2") + w("r2", "r3") + w("r3", "r5")
    assert round(tour, 3) == 9.631  # the paper's worst case is 9.632 m
    assert close(edge_path(E, "r5", "r1"), [(0.6, 0.6), (0.6, 2.1)])


def test_surveillance_fast_equals_reference(surveillance):
    env, E = surveillance
    assert_same_graph(E, environment_graph_reference(env))


def test_reference_on_some_pairs(surveillance):
    env, E = surveillance
    R = environment_graph_reference(env, pairs=[("r3", "r1")])
    assert R.number_of_edges() == 1
    assert R["r1"]["r3"]["weight"] == pytest.approx(E["r1"]["r3"]["weight"], abs=1e-9)


def test_small_city_fast_equals_reference():
    env = city(8, n_blocks=(2, 3), seed=5)
    E = environment_graph(env)
    assert E.number_of_edges() == 28  # the streets leave room beside every region
    assert_same_graph(E, environment_graph_reference(env))


# --------------------------------------------------------------------------- properties on random environments


def check_paths(env):
    E = environment_graph(env)
    R = environment_graph_reference(env)
    assert_same_graph(E, R)
    for a, b in itertools.combinations(env.region_ids, 2):
        if not E.has_edge(a, b):
            continue
        path = edge_path(E, a, b)
        assert path[0] == env.region(a).center and path[-1] == env.region(b).center
        assert path_length(path) == pytest.approx(E[a][b]["weight"], abs=1e-9)
        free = configuration_space(env, a, b).free.buffer(1e-7)
        assert free.covers(LineString(path)), (a, b, path)
    return E


# Fixed examples (derandomize) and no example database, so runs are repeatable
# and leave nothing behind; about 5 s for the two tests.
COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True, database=None)


@settings(max_examples=25, **COMMON)
@given(seed=st.integers(0, 2**31 - 1), radius=st.sampled_from([0.05, 0.2, 0.45]))
def test_random_environments(seed, radius):
    check_paths(random_environment(seed, robot_radius=radius))


@settings(max_examples=8, **COMMON)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(3, 7),
    blocks=st.tuples(st.integers(1, 2), st.integers(1, 3)),
    street=st.sampled_from([1.2, 1.6, 2.0]),
)
def test_small_cities(seed, n, blocks, street):
    # street 1.2 is narrower than region + 4 h = 1.4: regions then block streets
    try:
        env = city(n, n_blocks=blocks, seed=seed, size=2.5, street_width=street)
    except ValueError:  # too few slots for n regions in so small a city
        assume(False)
    check_paths(env)


# --------------------------------------------------------------------------- the two searches of environment_graph


def _graph_module():
    import sys

    return sys.modules["quadlab.abstraction.environment_graph"]


def test_clean_regions():
    """Clean: the grown region is convex, inside the shrunk boundary and meets
    no other grown shape; the join of two trees is used only between those."""
    eg = _graph_module()
    env = make_env(
        rect(0, 0, 10, 10),
        [region("a", 1, 1), region("b", 8, 8), region("near_wall", 5, 0.3), region("c", 4.6, 6), region("d", 5.4, 6)],
        obstacles=[rect(7, 1, 8, 3)],
    )
    h = env.robot.inflation
    shapes = [eg._Shape(grow_square(r.polygon, h)) for r in env.regions]
    obstacles = [eg._Shape(grow_square(o.polygon, h)) for o in env.obstacles]
    clean = eg._clean_regions(erode_square(env.boundary, h), obstacles, shapes)
    # near_wall sticks out of the shrunk boundary; the grown c and d overlap
    assert clean.tolist() == [True, True, False, False, False]


@pytest.mark.parametrize("seed", [0, 1])
def test_tree_join_equals_one_search_per_pair(monkeypatch, seed):
    """On a city whose regions are all clean, the join of the per-region trees
    gives the weights of one Dijkstra per pair on exactly the pair's segments
    (forced by declaring every region unclean), on all 780 pairs."""
    eg = _graph_module()
    env = city(40, n_blocks=(4, 5), seed=seed)
    h = env.robot.inflation
    shapes = [eg._Shape(grow_square(r.polygon, h)) for r in env.regions]
    obstacles = [eg._Shape(grow_square(o.polygon, h)) for o in env.obstacles]
    assert eg._clean_regions(erode_square(env.boundary, h), obstacles, shapes).all()
    E = environment_graph(env)
    assert_same_graph(E, environment_graph(env, search="pairs"))
    monkeypatch.setattr(eg, "_clean_regions", lambda boundary, obstacles, regions: np.zeros(len(regions), dtype=bool))
    assert_same_graph(E, environment_graph(env))
    for a, b in E.edges():
        path = edge_path(E, a, b)
        assert path[0] == env.region(a).center and path[-1] == env.region(b).center
        assert path_length(path) == pytest.approx(E[a][b]["weight"], abs=1e-9)


def test_mixed_clean_and_unclean_regions_equal_the_reference():
    # r3 sits by an obstacle (its grown square meets the grown obstacle) and
    # r4 and r5 nearly touch: pairs with them take the per-pair search
    regions = [region("r1", 1, 1), region("r2", 9, 9), region("r3", 4.5, 5.3), region("r4", 7.6, 2), region("r5", 8.2, 2), region("r6", 1, 9)]
    env = make_env(rect(0, 0, 10, 10), regions, obstacles=[rect(3, 2, 6, 5), rect(6.5, 6, 7.5, 9.0)])
    E = check_paths(env)
    assert E.number_of_edges() >= 10


def test_straighten_drops_straight_through_points():
    eg = _graph_module()
    assert eg._straighten(((0, 0), (1, 0), (2, 0), (2, 1))) == ((0, 0), (2, 0), (2, 1))
    assert eg._straighten(((0, 0), (1, 1e-15), (2, 0))) == ((0, 0), (2, 0))
    assert eg._straighten(((0, 0), (1, 0), (0.5, 0))) == ((0, 0), (1, 0), (0.5, 0))  # turning back is a bend
    assert eg._straighten(((0, 0), (1, 1))) == ((0, 0), (1, 1))



def test_environment_graph_arguments():
    env = load_environment(SURVEILLANCE)
    with pytest.raises(TypeError, match="environment_graph: env must be an Environment, got str"):
        environment_graph("data/surveillance.yaml")
    with pytest.raises(ValueError, match="search: expected 'trees' or 'pairs', got 'fast'"):
        environment_graph(env, search="fast")
