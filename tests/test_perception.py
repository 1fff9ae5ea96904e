"""The camera's error model in synthesis (issue 18): the environment file's
``perception`` table, its composition with the regions, and policies that plan
against what the camera reports (checked against Storm and Monte Carlo runs of
the control automaton with the shown property and the reading drawn apart)."""

from __future__ import annotations

import math
import warnings
from fractions import Fraction

import numpy as np
import pytest
import yaml

from conftest import DATA, SURVEILLANCE

from quadlab import synthesize
from quadlab.environment.definition import environment_from_dict
from quadlab.environment.perception import perceived_environment
from quadlab.errors import InputError
from quadlab.synthesis import PerceptionIgnoredWarning

PROB = DATA / "surveillance_probabilistic.yaml"
#: r3 (always rwd3) is read as base one time in five; rwd1 as rwd2 one time in ten
TABLE = {"rwd3": {"rwd3": 0.8, "base": 0.2}, "rwd1": {"rwd1": "9/10", "rwd2": "1/10"}}
#: dmg1 read as dmg2 one time in ten (the paper's mission stays realizable)
DMG = {"dmg1": {"dmg1": 0.9, "dmg2": 0.1}}


def with_table(path, table=TABLE):
    data = yaml.safe_load(path.read_text())
    data["perception"] = table
    return environment_from_dict(data, source="camera.yaml")


@pytest.mark.parametrize("table, message", [
    ({"rwd1": {"rwd1": 0.5, "rwd2": 0.4}}, "camera.yaml: perception.rwd1: the probabilities sum to 0.9, not 1"),
    ({"rwd1": {"rwd9": 1}}, "camera.yaml: perception.rwd1.rwd9: 'rwd9' is not a property of the file's regions"),
    ({"wet": {"rwd1": 1}}, "camera.yaml: perception.wet: 'wet' is not a property of the file's regions"),
    ({"rwd1": {"rwd1": 1.5}}, "camera.yaml: perception.rwd1.rwd1: a probability must be in (0, 1], got 1.5"),
    ({"rwd1": [0.5]}, "camera.yaml: perception.rwd1: expected a mapping read property -> probability"),
    ([1], "camera.yaml: perception: expected a mapping shown property"),
])
def test_bad_perception_tables_name_the_field(table, message):
    with pytest.raises(InputError) as info:
        with_table(SURVEILLANCE, table)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_rows_may_miss_the_last_digit_within_1e9():
    env = with_table(SURVEILLANCE, {"rwd1": {"rwd1": "0.9999999995", "rwd2": "0.0000000004"}})
    assert env.perception["rwd1"]["rwd1"] == Fraction("0.9999999995")


def test_composition_of_regions_with_the_table():
    seen = perceived_environment(with_table(PROB))
    # r1 {rwd1: 0.7, rwd2: 0.3}: rwd1 read rwd2 one time in ten
    assert seen.region("r1").properties == ("rwd1", "rwd2")
    assert seen.region("r1").probabilities == (Fraction(63, 100), Fraction(37, 100))
    # r3 always rwd3, read base one time in five: a probabilistic region of readings
    assert seen.region("r3").properties == ("rwd3", "base")
    assert seen.region("r3").probabilities == (Fraction(4, 5), Fraction(1, 5))
    assert seen.region("r5").kind == "deterministic" and seen.perception is None
    for r in seen.regions:  # every row of readings sums to one, exactly
        assert r.probabilities is None or sum(r.probabilities) == 1
    # the nondeterministic map: an adversarial region may be read as anything of positive probability
    adv = perceived_environment(with_table(SURVEILLANCE))
    assert adv.region("r1").properties == ("rwd1", "rwd2") and adv.region("r1").probabilities is None
    assert adv.region("r2").properties == ("rwd2", "rwd3", "dmg1", "base")


def test_without_camera_sensing_the_table_is_ignored_with_one_warning():
    env = with_table(SURVEILLANCE)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = synthesize(env)
    ignored = [w for w in caught if issubclass(w.category, PerceptionIgnoredWarning)]
    assert len(ignored) == 1 and "perception" in str(ignored[0].message)
    assert s.policy.worst_case == pytest.approx(synthesize(SURVEILLANCE).policy.worst_case)
    with pytest.raises(InputError, match="sensing must be projector or camera"):
        synthesize(env, sensing="lidar")


def test_worst_case_plans_against_every_possible_reading():
    env = with_table(SURVEILLANCE)
    plain = synthesize(SURVEILLANCE).policy.worst_case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        camera = synthesize(env, sensing="camera")
    assert camera.policy.worst_case >= plain - 1e-9
    # r3 read as base: then no region is sure to give rwd3 after rwd2, and nothing is guaranteed
    assert math.isinf(camera.policy.worst_case) and math.isfinite(plain)
    dmg = synthesize(with_table(SURVEILLANCE, DMG), sensing="camera")
    assert dmg.policy.worst_case == pytest.approx(plain)  # dmg1 read dmg2: the mission treats them alike
    # a reading the projector alone could never give at r3 is one the automaton handles
    C = camera.control_automaton
    run = C.start()
    assert run.step("r5", "base") is not None
    assert "base" in camera.environment.region("r3").properties


def test_expected_distance_with_the_camera_agrees_with_storm_and_with_two_stage_runs(tmp_path):
    """The expected distance on the perceived model equals Storm's on the same
    product, and Monte Carlo runs of the control automaton in which each visit
    draws the shown property from the region and then the reading from the table
    (never the composed distribution) fly that distance on average, within 4
    standard errors."""
    pytest.importorskip("stormpy")
    from quadlab.objectives.stochastic.storm import storm_value

    env = with_table(PROB)
    s = synthesize(env, objective="expected-distance", sensing="camera")
    value = s.summary()["expected_distance"]
    assert s.summary()["probability"] == 1.0
    assert value == pytest.approx(storm_value(s.product, tmp_path / "p.prism", "expected-distance"), rel=1e-6)
    plain = synthesize(PROB, objective="expected-distance").summary()["expected_distance"]
    assert abs(value - plain) > 0.01  # the table changes the plan's cost

    rng = np.random.default_rng(5)
    flown = []
    for _ in range(3000):
        run = s.control_automaton.start()
        region, distance = s.control_automaton.initial_region, 0.0
        for _ in range(60):
            r = env.region(region)
            probs = np.array([float(r.probability(p)) for p in r.properties])
            shown = r.properties[rng.choice(len(probs), p=probs / probs.sum())]
            row = env.perception.get(shown, {shown: 1})
            read = list(row)[rng.choice(len(row), p=np.array([float(Fraction(q)) for q in row.values()]))]
            nxt = run.step(region, read)
            if run.accepted or nxt is None:
                break
            distance += s.graph.edges[region, nxt]["weight"]
            region = nxt
        assert run.accepted
        flown.append(distance)
    assert abs(np.mean(flown) - value) <= 4 * np.std(flown) / np.sqrt(len(flown))


def test_commands_with_a_perception_table(cli, tmp_path):
    """``synthesize`` says once that the table is ignored; ``simulate --sensing camera``
    plans against the camera and flies the file's floor."""
    pytest.importorskip("pydrake")
    data = yaml.safe_load(SURVEILLANCE.read_text())
    data["perception"] = DMG
    path = tmp_path / "camera.yaml"
    path.write_text(yaml.safe_dump(data))
    code, out, err = cli("synthesize", path)
    assert code == 0 and err.count("perception") == 1 and "ignored without sensing camera" in err
    code, out, err = cli("simulate", path, "--sensing", "camera", "--fidelity", "fast",
                         "--observe", "base,rwd2,dmg1,rwd3,base", "--json")
    import json

    result = json.loads(out)
    assert code == 0, err
    assert "perception" not in err
    assert result["sensing"] == "camera" and result["misreads"] == 0
    assert result["regions"] == ["r5", "r1", "r2", "r3", "r5"]
