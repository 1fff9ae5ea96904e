"""Probabilistic properties in environment files (issue 9's file format).

A region's ``properties`` may be a mapping property -> probability.  These
tests check the parsing into exact rationals, the region kinds, the
environment's model, and that every bad probability is one error naming the
file, the region and the field.
"""

from __future__ import annotations

import copy
from fractions import Fraction
from pathlib import Path

import pytest
import yaml

from quadlab.environment.definition import EnvironmentFileError, environment_from_dict, load_environment
from quadlab.errors import InputError

from conftest import DATA, SURVEILLANCE  # noqa: E402


def square(x0, y0, side=1.0):
    return [[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side]]


VALID = {
    "name": "small",
    "boundary": [[0, 0], [10, 0], [10, 10], [0, 10]],
    "robot": {"radius": 0.2, "safety_margin": 0.05},
    "initial_region": "r1",
    "regions": [
        {"id": "r1", "polygon": square(1, 1), "properties": ["base"]},
        {"id": "r2", "polygon": square(7, 1), "properties": {"rwd1": 0.7, "dmg1": 0.3}},
        {"id": "r3", "circle": {"center": [5, 8], "radius": 0.5}, "properties": ["rwd2"]},
    ],
}


def doc(r2=None, r3=None):
    d = copy.deepcopy(VALID)
    if r2 is not None:
        d["regions"][1]["properties"] = r2
    if r3 is not None:
        d["regions"][2]["properties"] = r3
    return d


def write(tmp_path, data) -> Path:
    path = tmp_path / "x.yaml"
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def test_mapping_gives_exact_probabilities_in_file_order(tmp_path):
    env = load_environment(write(tmp_path, doc()))
    r2 = env.region("r2")
    assert r2.properties == ("rwd1", "dmg1")
    assert r2.probabilities == (Fraction(7, 10), Fraction(3, 10))
    assert all(isinstance(q, Fraction) for q in r2.probabilities)
    assert r2.kind == "probabilistic"
    assert env.properties == ("base", "rwd1", "dmg1", "rwd2")
    assert env.satisfaction == (("r1", "base"), ("r2", "rwd1"), ("r2", "dmg1"), ("r3", "rwd2"))
    assert env.region("r1").probabilities is None


@pytest.mark.parametrize(
    "text, expected",
    [
        ('{a: "1/3", b: "2/3"}', (Fraction(1, 3), Fraction(2, 3))),
        ('{a: "0.25", b: 0.75}', (Fraction(1, 4), Fraction(3, 4))),
        ("{a: 0.1, b: 0.2, c: 0.7}", (Fraction(1, 10), Fraction(2, 10), Fraction(7, 10))),
        ('{a: 1, b: "0"}', None),  # zero is not a probability
        ('{a: " 1/2 ", b: "5e-1"}', (Fraction(1, 2), Fraction(1, 2))),
        # three thirds written with 12 digits sum to 1 - 1e-12: within the tolerance, and kept as written
        ('{a: "0.333333333333", b: "0.333333333333", c: "0.333333333334"}', None),
    ],
)
def test_probability_forms(tmp_path, text, expected):
    path = write(tmp_path, yaml.safe_dump(doc(), sort_keys=False).replace("properties:\n    rwd1: 0.7\n    dmg1: 0.3", f"properties: {text}"))
    assert "properties: {" in path.read_text()
    if expected is None and '"0"' in text:
        with pytest.raises(EnvironmentFileError, match=r"regions\[1\]\.properties\.b: region 'r2': a probability must be in \(0, 1\]"):
            load_environment(path)
        return
    probs = load_environment(path).region("r2").probabilities
    if expected is None:
        assert probs == (Fraction("0.333333333333"), Fraction("0.333333333333"), Fraction("0.333333333334"))
    else:
        assert probs == expected


def test_fraction_text_is_exact_not_rounded():
    d = doc(r2={"a": "1/3", "b": "1/3", "c": "1/3"})
    r2 = environment_from_dict(d).region("r2")
    assert sum(r2.probabilities) == 1 and r2.probability("c") == Fraction(1, 3)


def test_region_kinds_and_model():
    def env(r2, r3):
        return environment_from_dict(doc(r2, r3))

    e = env(["a"], ["b"])
    assert [r.kind for r in e.regions] == ["deterministic"] * 3 and e.model == "nondeterministic"
    e = env({"a": 1}, {"b": "1"})  # a mapping with one property of probability 1 is deterministic
    assert [r.kind for r in e.regions] == ["deterministic"] * 3 and e.model == "nondeterministic"
    assert e.region("r2").probabilities == (Fraction(1),)
    e = env(["a", "b"], ["c"])
    assert e.region("r2").kind == "adversarial" and e.model == "nondeterministic"
    e = env({"a": 0.5, "b": 0.5}, ["c"])
    assert e.region("r2").kind == "probabilistic" and e.model == "mdp"
    e = env({"a": 0.5, "b": 0.5}, ["c", "d"])  # one file mixes the two forms
    assert (e.region("r2").kind, e.region("r3").kind, e.model) == ("probabilistic", "adversarial", "game")
    e = env({"a": 1}, ["c", "d"])
    assert e.model == "nondeterministic"


def test_probability_method():
    e = environment_from_dict(doc({"a": "1/4", "b": "3/4"}, ["c", "d"]))
    r2, r3 = e.region("r2"), e.region("r3")
    assert (r2.probability("a"), r2.probability("b"), r2.probability("zzz")) == (Fraction(1, 4), Fraction(3, 4), 0)
    assert e.region("r1").probability("base") == 1 and e.region("r1").probability("a") == 0
    assert r3.probability("zzz") == 0
    with pytest.raises(ValueError, match="'r3' is adversarial"):
        r3.probability("c")


@pytest.mark.parametrize(
    "props, field, fragment",
    [
        ({"a": 0.7, "b": 0.2}, "regions[1].properties", "region 'r2': the probabilities sum to 0.9, not 1"),
        ({"a": 0.7, "b": 0.4}, "regions[1].properties", "sum to 1.1, not 1"),
        ({"a": "2/3", "b": "2/3"}, "regions[1].properties", "not 1"),
        ({"a": 0.5, "b": 0.5 + 2e-9}, "regions[1].properties", "not 1"),
        ({"a": 1.5, "b": -0.5}, "regions[1].properties.a", "must be in (0, 1], got 1.5"),
        ({"a": 1, "b": 0}, "regions[1].properties.b", "must be in (0, 1], got 0"),
        ({"a": "x", "b": 1}, "regions[1].properties.a", "expected a probability"),
        ({"a": "1/0", "b": 1}, "regions[1].properties.a", "expected a probability"),
        ({"a": "nan", "b": 1}, "regions[1].properties.a", "expected a probability"),
        ({"a": float("nan"), "b": 1}, "regions[1].properties.a", "expected a probability"),
        ({"a": float("inf")}, "regions[1].properties.a", "expected a probability"),
        ({"a": True}, "regions[1].properties.a", "expected a probability"),
        ({"a": None}, "regions[1].properties.a", "got nothing"),
        ({"a": [0.5]}, "regions[1].properties.a", "expected a probability"),
        ({"a": "1" * 2000}, "regions[1].properties.a", "expected a probability"),
        ({}, "regions[1].properties", "region 'r2': expected property names"),
        ({"Bad": 1}, "regions[1].properties.Bad", "property names are [a-z][a-z0-9_]*"),
        ({"true": 1}, "regions[1].properties.true", "reserved"),
        ({5: 1}, "regions[1].properties.5", "property names"),
    ],
)
def test_bad_probabilities_name_region_and_field(tmp_path, props, field, fragment):
    with pytest.raises(EnvironmentFileError) as info:
        environment_from_dict(doc(r2=props), source="made-up.yaml")
    err = info.value
    assert isinstance(err, InputError)
    assert err.field == field, str(err)
    assert str(err).startswith(f"made-up.yaml: {field}: ")
    assert fragment in err.message, str(err)
    assert "\n" not in str(err)


def test_bad_probability_from_a_file(tmp_path):
    path = write(tmp_path, yaml.safe_dump(doc(), sort_keys=False).replace("dmg1: 0.3", "dmg1: 0.4"))
    with pytest.raises(EnvironmentFileError, match=rf"^{path}: regions\[1\]\.properties: region 'r2': the probabilities sum to 1\.1"):
        load_environment(path)


def test_surveillance_probabilistic_file():
    env = load_environment(DATA / "surveillance_probabilistic.yaml")
    plain = load_environment(SURVEILLANCE)
    assert env.model == "mdp"
    # the same map, robot, mission and supports as the paper's file
    assert env.region_ids == plain.region_ids and env.satisfaction == plain.satisfaction
    assert env.mission == plain.mission and env.initial_region == plain.initial_region
    assert all(r.polygon.equals(s.polygon) for r, s in zip(env.regions, plain.regions))
    for r in env.regions:
        assert r.probabilities is None or sum(r.probabilities) == 1
    assert env.region("r1").probabilities == (Fraction(7, 10), Fraction(3, 10))
    assert [r.kind for r in env.regions] == ["probabilistic", "probabilistic", "deterministic", "probabilistic", "deterministic"]
    assert plain.model == "nondeterministic"
    assert "illustrative" in (DATA / "surveillance_probabilistic.yaml").read_text().lower()
