"""Loading and validating environment files (paper, Sec. II).

Every error test writes a small YAML file under ``tmp_path`` and checks that the
:class:`EnvironmentFileError` names that file and the offending field, i.e.
its text is ``FILE: FIELD: message``.
"""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from quadlab.environment.definition import Environment, EnvironmentFileError, environment_from_dict, load_environment
from quadlab.environment.generate import city, city_dict, random_environment, random_environment_dict

from conftest import SURVEILLANCE  # noqa: E402


def square(x0, y0, side=1.0):
    return [[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side]]


# A valid environment; each test breaks one thing in a copy of it.
VALID = {
    "name": "small",
    "units": "m",
    "boundary": [[0, 0], [10, 0], [10, 10], [0, 10]],
    "robot": {"radius": 0.2, "safety_margin": 0.05},
    "initial_region": "r1",
    "regions": [
        {"id": "r1", "polygon": square(1, 1), "properties": ["base"]},
        {"id": "r2", "polygon": square(7, 1), "properties": ["rwd1", "dmg1"]},
        {"id": "r3", "circle": {"center": [5, 8], "radius": 0.5}, "properties": ["rwd2"]},
    ],
    "obstacles": [{"id": "o1", "polygon": [[4, 2], [6, 2], [6, 5], [4, 5]], "height": 0.5}],
    "colors": {"base": "gray"},
}


def doc(**changes):
    d = copy.deepcopy(VALID)
    d.update(changes)
    return d


def write(tmp_path, data, name="x.yaml") -> Path:
    path = tmp_path / "data" / name
    path.parent.mkdir(exist_ok=True)
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def load_error(tmp_path, data, field, fragment) -> EnvironmentFileError:
    """Load ``data`` from a file; it must fail naming the file and ``field``."""
    path = write(tmp_path, data)
    with pytest.raises(EnvironmentFileError) as info:
        load_environment(path)
    err = info.value
    assert err.source == str(path)
    assert err.field == field
    assert str(err).startswith(f"{path}: {field}: "), str(err)
    assert fragment in err.message, str(err)
    return err


def test_valid_file_loads(tmp_path):
    env = load_environment(write(tmp_path, VALID))
    assert isinstance(env, Environment)
    assert env.region_ids == ("r1", "r2", "r3")
    assert env.properties == ("base", "rwd1", "dmg1", "rwd2")
    assert env.region("r3").circle == ((5.0, 8.0), 0.5)
    assert env.region("r3").polygon.contains(env.region("r3").polygon.centroid.buffer(0.499))
    assert env.region("r1").center == (1.5, 1.5)
    assert env.source == str(tmp_path / "data" / "x.yaml")


def test_message_format():
    err = EnvironmentFileError("data/x.yaml", "regions[2].polygon", "polygon is self-intersecting")
    assert str(err) == "data/x.yaml: regions[2].polygon: polygon is self-intersecting"
    assert (err.source, err.field, err.message) == ("data/x.yaml", "regions[2].polygon", "polygon is self-intersecting")


# --------------------------------------------------------------------------- keys


@pytest.mark.parametrize("key", ["name", "boundary", "robot", "initial_region", "regions"])
def test_missing_top_level_key(tmp_path, key):
    d = doc()
    del d[key]
    load_error(tmp_path, d, key, "missing required key")


def test_missing_nested_keys(tmp_path):
    d = doc()
    del d["regions"][1]["properties"]
    load_error(tmp_path, d, "regions[1].properties", "missing required key")
    d = doc()
    del d["robot"]["radius"]
    load_error(tmp_path, d, "robot.radius", "missing required key")
    d = doc()
    del d["obstacles"][0]["id"]
    load_error(tmp_path, d, "obstacles[0].id", "missing required key")
    d = doc()
    del d["regions"][2]["circle"]["radius"]
    load_error(tmp_path, d, "regions[2].circle.radius", "missing required key")


def test_region_needs_exactly_one_shape(tmp_path):
    d = doc()
    del d["regions"][0]["polygon"]
    load_error(tmp_path, d, "regions[0]", "exactly one of 'polygon' or 'circle'")
    d = doc()
    d["regions"][0]["circle"] = {"center": [1.5, 1.5], "radius": 0.2}
    load_error(tmp_path, d, "regions[0]", "exactly one of 'polygon' or 'circle'")


def test_unknown_keys(tmp_path):
    load_error(tmp_path, doc(colour={"base": "gray"}), "colour", "unknown key")
    d = doc()
    d["regions"][1]["label"] = "x"
    err = load_error(tmp_path, d, "regions[1].label", "unknown key")
    assert "circle, id, polygon, properties" in err.message  # the allowed keys are listed
    d = doc()
    d["robot"]["mass"] = 1.0
    load_error(tmp_path, d, "robot.mass", "unknown key")


# --------------------------------------------------------------------------- types


def test_wrong_types(tmp_path):
    load_error(tmp_path, "- just\n- a list\n", "(top level)", "expected a mapping")
    load_error(tmp_path, "", "(top level)", "expected a mapping, got nothing")
    load_error(tmp_path, doc(name=3), "name", "expected a non-empty string")
    load_error(tmp_path, doc(boundary="square"), "boundary", "expected a list of [x, y] vertices")
    load_error(tmp_path, doc(robot=[0.2, 0.05]), "robot", "expected a mapping")
    load_error(tmp_path, doc(regions={"r1": 1}), "regions", "expected a non-empty list")
    load_error(tmp_path, doc(regions=[]), "regions", "expected a non-empty list")
    load_error(tmp_path, doc(obstacles={"o1": 1}), "obstacles", "expected a list")
    load_error(tmp_path, doc(mission=5), "mission", "expected a formula string")
    load_error(tmp_path, doc(colors=["gray"]), "colors", "expected a mapping")
    load_error(tmp_path, doc(colors={"base": "notacolour"}), "colors.base", "not a colour")
    d = doc()
    d["robot"]["radius"] = "big"
    load_error(tmp_path, d, "robot.radius", "expected a finite number")
    d = doc()
    d["robot"]["radius"] = True  # a bool is not a number here
    load_error(tmp_path, d, "robot.radius", "expected a finite number")
    d = doc()
    d["regions"][0]["id"] = 5
    load_error(tmp_path, d, "regions[0].id", "expected an identifier")
    d = doc()
    d["regions"][1]["polygon"][2] = [8, "y"]
    load_error(tmp_path, d, "regions[1].polygon[2][1]", "expected a finite number")
    d = doc()
    d["obstacles"][0]["polygon"][0] = [4, 2, 0]
    load_error(tmp_path, d, "obstacles[0].polygon[0]", "expected a point [x, y]")
    d = doc()
    d["regions"][2]["circle"]["radius"] = 0
    load_error(tmp_path, d, "regions[2].circle.radius", "must be positive")
    load_error(tmp_path, doc(units="ft"), "units", "only metres")


# --------------------------------------------------------------------------- polygons


def test_fewer_than_three_vertices(tmp_path):
    d = doc()
    d["regions"][1]["polygon"] = [[7, 1], [8, 1]]
    load_error(tmp_path, d, "regions[1].polygon", "at least 3 vertices, got 2")
    d = doc()
    d["obstacles"][0]["polygon"] = [[4, 2], [6, 2], [4, 2]]  # closed ring of two distinct points
    load_error(tmp_path, d, "obstacles[0].polygon", "at least 3 vertices, got 2")
    load_error(tmp_path, doc(boundary=[]), "boundary", "at least 3 vertices, got 0")


def test_closing_vertex_is_allowed(tmp_path):
    d = doc()
    d["regions"][1]["polygon"] = square(7, 1) + [[7, 1]]
    assert len(load_environment(write(tmp_path, d)).region("r2").polygon.exterior.coords) == 5


def test_self_intersecting_polygon(tmp_path):
    d = doc()
    # a bow tie: its signed area is zero, yet it is self-intersecting, not flat
    d["regions"][2] = {"id": "r3", "polygon": [[5, 7], [6, 8], [6, 7], [5, 8]], "properties": ["rwd2"]}
    err = load_error(tmp_path, d, "regions[2].polygon", "polygon is self-intersecting")
    assert str(err) == f"{tmp_path / 'data' / 'x.yaml'}: regions[2].polygon: polygon is self-intersecting"
    d = doc()
    d["obstacles"][0]["polygon"] = [[4, 2], [6, 4], [6, 2], [4, 3]]  # lopsided bow tie
    load_error(tmp_path, d, "obstacles[0].polygon", "polygon is self-intersecting")


def test_zero_area_polygon(tmp_path):
    d = doc()
    d["regions"][1]["polygon"] = [[7, 1], [8, 1], [9, 1]]
    load_error(tmp_path, d, "regions[1].polygon", "polygon has zero area")
    load_error(tmp_path, doc(boundary=[[0, 0], [5, 5], [10, 10], [2, 2]]), "boundary", "polygon has zero area")


def test_repeated_vertex(tmp_path):
    d = doc()
    d["obstacles"][0]["polygon"] = [[4, 2], [6, 2], [6, 5], [6, 2], [4, 5]]
    load_error(tmp_path, d, "obstacles[0].polygon", "repeats a vertex")


def test_polygons_are_counter_clockwise(tmp_path):
    d = doc()
    d["obstacles"][0]["polygon"] = [[4, 5], [6, 5], [6, 2], [4, 2]]  # clockwise in the file
    env = load_environment(write(tmp_path, d))
    assert env.obstacles[0].polygon.exterior.is_ccw


# --------------------------------------------------------------------------- ids and relations


def test_duplicate_ids(tmp_path):
    d = doc()
    d["regions"][2]["id"] = "r1"
    err = load_error(tmp_path, d, "regions[2].id", "duplicate id 'r1'")
    assert "regions[0]" in err.message
    d = doc()
    d["obstacles"][0]["id"] = "r2"  # ids are shared between regions and obstacles
    load_error(tmp_path, d, "obstacles[0].id", "duplicate id 'r2'")


def test_region_outside_boundary(tmp_path):
    d = doc()
    d["regions"][1]["polygon"] = square(9.5, 1)
    load_error(tmp_path, d, "regions[1]", "region 'r2' is not inside the boundary")
    d = doc()
    d["regions"][2]["circle"]["center"] = [5, 9.6]
    load_error(tmp_path, d, "regions[2]", "region 'r3' is not inside the boundary")


def test_obstacle_outside_boundary(tmp_path):
    d = doc()
    d["obstacles"][0]["polygon"] = [[4, -1], [6, -1], [6, 5], [4, 5]]
    load_error(tmp_path, d, "obstacles[0]", "obstacle 'o1' is not inside the boundary")


def test_regions_overlapping_each_other(tmp_path):
    d = doc()
    d["regions"][1]["polygon"] = square(1.5, 1.5)
    load_error(tmp_path, d, "regions[1]", "region 'r2' overlaps region 'r1'")


def test_region_overlapping_obstacle(tmp_path):
    d = doc()
    d["regions"][1]["polygon"] = square(5.5, 4.5)
    load_error(tmp_path, d, "regions[1]", "region 'r2' overlaps obstacle 'o1'")
    d = doc()
    d["regions"][1]["polygon"] = square(4.5, 3)  # wholly inside the obstacle
    load_error(tmp_path, d, "regions[1]", "region 'r2' overlaps obstacle 'o1'")


def test_obstacles_overlapping(tmp_path):
    d = doc()
    d["obstacles"].append({"id": "o2", "polygon": square(5, 4)})
    load_error(tmp_path, d, "obstacles[1]", "obstacle 'o2' overlaps obstacle 'o1'")


def test_touching_is_allowed(tmp_path):
    d = doc()
    d["regions"][1]["polygon"] = square(6, 2)  # shares an edge with o1
    d["obstacles"].append({"id": "o2", "polygon": square(6, 5)})  # a corner with o1
    d["regions"][0]["polygon"] = square(0, 0)  # on the boundary
    env = load_environment(write(tmp_path, d))
    assert len(env.obstacles) == 2


def test_unknown_initial_region(tmp_path):
    err = load_error(tmp_path, doc(initial_region="r9"), "initial_region", "unknown region 'r9'")
    assert "r1, r2, r3" in err.message
    load_error(tmp_path, doc(initial_region=1), "initial_region", "unknown region 1")


# --------------------------------------------------------------------------- properties


def test_empty_properties(tmp_path):
    d = doc()
    d["regions"][1]["properties"] = []
    load_error(tmp_path, d, "regions[1].properties", "non-empty list of property names")
    d = doc()
    d["regions"][1]["properties"] = "rwd1"
    load_error(tmp_path, d, "regions[1].properties", "non-empty list of property names")


@pytest.mark.parametrize("bad", ["Rwd1", "1rwd", "rwd-1", "rwd 1", "", "_rwd", 5])
def test_bad_property_names(tmp_path, bad):
    d = doc()
    d["regions"][1]["properties"] = ["rwd1", bad]
    load_error(tmp_path, d, "regions[1].properties[1]", "property names are [a-z][a-z0-9_]*")


@pytest.mark.parametrize("word", ["true", "false"])
def test_reserved_property_names(tmp_path, word):
    d = doc()
    d["regions"][0]["properties"] = [word]  # yaml.safe_dump quotes them, so they stay strings
    load_error(tmp_path, d, "regions[0].properties[0]", "reserved")


def test_unquoted_true_is_not_a_property(tmp_path):
    text = yaml.safe_dump(doc(), sort_keys=False).replace("- base", "- true", 1)
    load_error(tmp_path, text, "regions[0].properties[0]", "got True")


def test_property_listed_twice(tmp_path):
    d = doc()
    d["regions"][1]["properties"] = ["rwd1", "rwd1"]
    load_error(tmp_path, d, "regions[1].properties[1]", "listed twice")


def test_good_property_names(tmp_path):
    d = doc()
    d["regions"][1]["properties"] = ["a", "rwd_2", "x9_y", "truex"]
    assert load_environment(write(tmp_path, d)).region("r2").properties == ("a", "rwd_2", "x9_y", "truex")


# --------------------------------------------------------------------------- robot


def test_negative_radius(tmp_path):
    d = doc()
    d["robot"]["radius"] = -0.2
    load_error(tmp_path, d, "robot.radius", "must not be negative")


def test_negative_margin(tmp_path):
    d = doc()
    d["robot"]["safety_margin"] = -0.01
    load_error(tmp_path, d, "robot.safety_margin", "must not be negative")


def test_margin_defaults_to_zero(tmp_path):
    d = doc()
    del d["robot"]["safety_margin"]
    env = load_environment(write(tmp_path, d))
    assert env.robot.safety_margin == 0.0 and env.robot.inflation == 0.2


# --------------------------------------------------------------------------- files


def test_bad_yaml(tmp_path):
    path = write(tmp_path, "name: x\nboundary: [[0, 0], [1, 0]\nrobot: {radius: 1}\n")
    with pytest.raises(EnvironmentFileError) as info:
        load_environment(path)
    err = info.value
    assert err.source == str(path)
    assert err.field.startswith("line ") and ", column " in err.field
    assert str(err).startswith(f"{path}: line ")
    assert "invalid YAML" in err.message


def test_missing_file(tmp_path):
    path = tmp_path / "data" / "nowhere.yaml"
    with pytest.raises(EnvironmentFileError) as info:
        load_environment(path)
    assert str(info.value) == f"{path}: no such file"
    assert info.value.source == str(path)


def test_directory_is_not_a_file(tmp_path):
    with pytest.raises(EnvironmentFileError) as info:
        load_environment(tmp_path)
    assert str(info.value).startswith(f"{tmp_path}: cannot read file")


def test_from_dict_names_its_source():
    d = doc()
    d["regions"][0]["properties"] = []
    with pytest.raises(EnvironmentFileError, match=r"^<memory>: regions\[0\]\.properties: "):
        environment_from_dict(d)
    with pytest.raises(EnvironmentFileError, match=r"^made-up: regions\[0\]\.properties: "):
        environment_from_dict(d, source="made-up")


# --------------------------------------------------------------------------- the surveillance case study


@pytest.fixture(scope="module")
def surveillance():
    return load_environment(SURVEILLANCE)


def test_surveillance_properties(surveillance):
    env = surveillance
    assert env.name == "surveillance"
    assert env.region_ids == ("r1", "r2", "r3", "r4", "r5")
    assert set(env.properties) == {"rwd1", "rwd2", "rwd3", "dmg1", "dmg2", "base"}
    assert env.properties == ("rwd1", "rwd2", "rwd3", "dmg1", "dmg2", "base")
    assert env.initial_region == "r5"
    assert [o.id for o in env.obstacles] == ["o1", "o2"]
    assert env.robot.inflation == pytest.approx(0.25)


def test_surveillance_satisfaction_relation(surveillance):
    expected = {
        "r1": {"rwd1", "rwd2"},
        "r2": {"rwd2", "rwd3", "dmg1"},
        "r3": {"rwd3"},
        "r4": {"rwd2", "dmg2"},
        "r5": {"base"},
    }
    assert {r.id: set(r.properties) for r in surveillance.regions} == expected
    assert set(surveillance.satisfaction) == {(r, p) for r, ps in expected.items() for p in ps}
    assert len(surveillance.satisfaction) == 9


def test_surveillance_colours(surveillance):
    expected = {"rwd1": "green", "rwd2": "cyan", "rwd3": "blue", "dmg1": "red", "dmg2": "yellow", "base": "gray"}
    assert {p: surveillance.color(p) for p in surveillance.properties} == expected
    assert surveillance.color("unknown") == "lightgray"


def test_surveillance_base_is_a_circle(surveillance):
    base = surveillance.region("r5")
    assert base.circle == ((0.6, 0.6), 0.28)
    assert base.center == (0.6, 0.6)
    assert base.polygon.area > 3.14159 * 0.28**2  # circumscribed, so never smaller
    assert surveillance.mission.startswith("base & X(")


# --------------------------------------------------------------------------- generated environments are valid files


def test_generated_city_round_trips_through_yaml(tmp_path):
    d = city_dict(15, n_blocks=(3, 4), seed=2)
    env = load_environment(write(tmp_path, d, "city.yaml"))
    assert len(env.regions) == 15 and len(env.obstacles) == 12
    assert env.region("r1").properties == ("base",) and env.initial_region == "r1"
    assert all(1 <= len(r.properties) <= 3 for r in env.regions)
    assert set(env.properties) <= {"base", "p0", "p1", "p2", "p3", "p4", "p5"}
    ref = city(15, n_blocks=(3, 4), seed=2)
    assert [r.polygon.equals(s.polygon) for r, s in zip(env.regions, ref.regions)] == [True] * 15


def test_generated_city_sizes_and_determinism():
    for n, blocks in [(10, 20), (25, 30), (50, 20), (50, 40), (100, 60), (20, 23)]:
        env = city(n, n_blocks=blocks, seed=4)
        assert (len(env.regions), len(env.obstacles)) == (n, blocks)
    assert city(30, seed=9) == city(30, seed=9)
    assert city(30, seed=9) != city(30, seed=10)
    with pytest.raises(ValueError, match="room for"):
        city(500, n_blocks=(1, 1))


def test_generated_random_environments():
    shapes = set()
    for seed in range(20):
        d = random_environment_dict(seed)
        env = random_environment(seed)
        assert env == environment_from_dict(d, source=f"<random-{seed}>")
        assert 2 <= len(env.regions) <= 5
        for o in env.obstacles:
            shapes.add("convex" if o.polygon.equals(o.polygon.convex_hull) else "non-convex")
    assert shapes == {"convex", "non-convex"}


def test_generators_are_thin_wrappers_of_their_dict_twins():
    import inspect

    from quadlab.environment import generate

    for wrapper, twin in [(generate.city, generate.city_dict), (generate.random_environment, generate.random_environment_dict)]:
        assert list(inspect.signature(wrapper).parameters) == list(inspect.signature(twin).parameters)
        assert inspect.signature(wrapper).return_annotation is Environment
    assert city(12, n_blocks=(2, 3), seed=1) == environment_from_dict(city_dict(12, n_blocks=(2, 3), seed=1), source="<city-12r-6b-seed1>")
    assert random_environment(3, n_regions=3) == environment_from_dict(random_environment_dict(3, n_regions=3), source="<random-3>")


@pytest.mark.parametrize(
    "call, fragment",
    [
        (lambda: city(0), "n_regions: expected a whole number of at least 1, got 0"),
        (lambda: city(2.5), "n_regions: expected a whole number"),
        (lambda: city(True), "n_regions: expected a whole number"),
        (lambda: city(5, seed=-1), "seed: expected a whole number of at least 0"),
        (lambda: city(5, size=float("nan")), "size: expected a positive finite number, got nan"),
        (lambda: city(5, robot_radius=-0.1), "robot_radius: expected a non-negative finite number"),
        (lambda: city(5, properties="abc"), "properties: expected a non-empty sequence of property names, got 'abc'"),
        (lambda: city(5, properties=[]), "properties: expected a non-empty sequence"),
        (lambda: city(5, jitter=1.0), "jitter must be in [0, 1)"),
        (lambda: city(5, n_blocks=(0, 2)), "n_blocks must be positive"),
        (lambda: city(500, n_blocks=(1, 1)), "room for"),
        (lambda: random_environment(-3), "seed: expected a whole number"),
        (lambda: random_environment(1, n_regions=1), "n_regions: expected a whole number of at least 2"),
        (lambda: random_environment(1, extent=0), "extent: expected a positive finite number"),
    ],
)
def test_generator_arguments_are_checked(call, fragment):
    from quadlab.errors import InputError

    with pytest.raises(InputError) as info:
        call()
    assert fragment in str(info.value)
