"""Every synthesis carries its mission class as a value (``mission_class``): the
command line and the campaigns branch on it, not on the synthesis' type."""

from __future__ import annotations

import json

import pytest
from conftest import SURVEILLANCE

from quadlab import synthesize
from quadlab.objectives import CO_SAFE, PERSISTENT
from quadlab.spec.buchi import classify

CASES = [  # (formula or None for the file's mission, team)
    (None, None),
    ("F rwd1 & F base", "q1@r5"),
    ("F rwd1 & F rwd3", "q1@r5,q2@r3"),
    ("G F rwd3 & G F base", None),
    ("G F rwd3 & G F base", "q1@r5"),
    ("G F rwd3 & G F base", "q1@r5,q2@r3"),
]


@pytest.mark.parametrize("formula, team", CASES)
def test_every_synthesis_carries_the_class_of_its_mission(formula, team):
    s = synthesize(SURVEILLANCE, formula, **({"team": team} if team else {}))
    expected = classify(s.formula).kind  # the classifier of the formula alone
    assert s.mission_class == expected and s.mission_class in (CO_SAFE, PERSISTENT)
    # the persistent pipeline says so in its JSON, as before; a co-safe team's JSON gains nothing
    d = s.summary()
    if s.mission_class == PERSISTENT or team is None:
        assert d["mission_class"] == expected
    elif "," in team:
        assert "mission_class" not in d


def test_the_commands_follow_the_class(cli):
    persistent = cli("synthesize", SURVEILLANCE, "--formula", "G F rwd3 & G F base")
    assert persistent.code == 0 and "mission class: persistent" in persistent.out
    co_safe = cli("synthesize", SURVEILLANCE, "--team", "q1@r5,q2@r3", "--formula", "F rwd1 & F rwd3")
    assert co_safe.code == 0 and "mission class" not in co_safe.out and "team:" in co_safe.out
    run = cli("run", SURVEILLANCE, "--formula", "G F rwd3 & G F base", "--adversary", "--visits", "4", "--json")
    assert run.code == 0 and len(json.loads(run.out)["observations"]) == 4 and json.loads(run.out)["accepted"] is None
    res = cli("run", SURVEILLANCE, "--formula", "F rwd1", "--visits", "3", "--observe", "base,rwd1")
    assert res.code == 2 and "--visits: applies to persistent missions" in res.err
