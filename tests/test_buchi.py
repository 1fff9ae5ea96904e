"""Persistent missions: the fragment's classifier and the deterministic Büchi automaton.

Cross-checks: on random formulas of the fragment and random lasso words the
automaton accepts exactly when the direct LTL evaluation on the lasso
(``evaluate_lasso``, independent of the construction) holds; an independent HOA
parser written here reads the HOA output and gives the same verdicts.
"""

from __future__ import annotations

import json
import random
import re

import pytest

from quadlab.cli import main
from quadlab.spec.buchi import buchi_from_formula, classify, format_table, to_dot, to_hoa, to_json
from quadlab.spec.scltl import FormulaError, evaluate_lasso

PROPS = ["a", "b", "c"]


def _prop(rng: random.Random, depth: int = 2) -> str:
    if depth == 0 or rng.random() < 0.4:
        return rng.choice(PROPS + ["true"] if rng.random() < 0.1 else PROPS)
    op = rng.choice(["!", "&", "|", "->"])
    if op == "!":
        return f"!({_prop(rng, depth - 1)})"
    return f"({_prop(rng, depth - 1)} {op} {_prop(rng, depth - 1)})"


def _safety(rng: random.Random, depth: int = 2) -> str:
    if depth == 0 or rng.random() < 0.3:
        return _prop(rng, 1)
    op = rng.choice(["X", "&", "|", "->", "!"])
    if op == "X":
        return f"X ({_safety(rng, depth - 1)})"
    if op == "!":
        return f"!({_safety(rng, depth - 1)})"
    return f"({_safety(rng, depth - 1)} {op} {_safety(rng, depth - 1)})"


def _co_safe(rng: random.Random) -> str:
    return rng.choice([f"F {_prop(rng, 1)}", f"({_prop(rng, 1)} U {_prop(rng, 1)})", f"X {_prop(rng, 1)}", _prop(rng, 1),
                       f"F ({_prop(rng, 0)} & X F {_prop(rng, 0)})"])


def random_mission(rng: random.Random) -> str:
    kinds = [lambda: f"G F {_prop(rng)}", lambda: f"G ({_prop(rng, 1)} -> F {_prop(rng, 1)})",
             lambda: f"G ({_safety(rng)})", lambda: _co_safe(rng)]
    parts = [rng.choice(kinds[:3])()] + [rng.choice(kinds)() for _ in range(rng.randrange(3))]
    rng.shuffle(parts)
    return " & ".join(parts)


def random_lasso(rng: random.Random, alphabet):
    prefix = [rng.choice(alphabet) for _ in range(rng.randrange(4))]
    loop = [rng.choice(alphabet) for _ in range(1 + rng.randrange(4))]
    return prefix, loop


# ---------------------------------------------------------------- an independent HOA reader


def parse_hoa(text: str) -> dict:
    """A literal reader of the HOA v1 subset: header, states with state-based marks, explicit labels."""
    header, body = text.split("--BODY--")
    assert body.strip().endswith("--END--")
    h = {}
    for line in header.strip().splitlines():
        key, _, value = line.partition(":")
        h[key.strip()] = value.strip()
    assert h["HOA"] == "v1"
    aps = re.findall(r'"([^"]*)"', h["AP"])
    assert int(h["AP"].split()[0]) == len(aps)
    acc = h["Acceptance"].split(None, 1)
    n_sets = int(acc[0])
    assert acc[1] == "&".join(f"Inf({i})" for i in range(n_sets))
    name = h["acc-name"]
    assert name == ("Buchi" if n_sets == 1 else f"generalized-Buchi {n_sets}")
    states: dict[int, dict] = {}
    cur = None
    for line in body.strip().splitlines()[:-1]:
        m = re.match(r'State: (\d+)(?: "[^"]*")?(?: \{([\d ]*)\})?$', line)
        if m:
            cur = int(m.group(1))
            states[cur] = {"marks": {int(x) for x in (m.group(2) or "").split()}, "edges": []}
            continue
        m = re.match(r"\[([^\]]*)\] (\d+)$", line)
        assert m, line
        states[cur]["edges"].append((m.group(1), int(m.group(2))))
    assert len(states) == int(h["States"])
    return {"aps": aps, "start": int(h["Start"]), "sets": n_sets, "states": states}


def _label_holds(label: str, aps, letter) -> bool:
    if label == "t":
        return True
    for lit in label.split("&"):
        neg = lit.startswith("!")
        holds = aps[int(lit.lstrip("!"))] in letter
        if holds == neg:
            return False
    return True


def hoa_accepts(h: dict, prefix, loop) -> bool:
    def step(q, a):
        (t,) = [t for lab, t in h["states"][q]["edges"] if _label_holds(lab, h["aps"], frozenset([a]))]
        return t

    q = h["start"]
    for a in prefix:
        q = step(q, a)
    seen, trace, i = {}, [], 0
    while (q, i) not in seen:
        seen[(q, i)] = len(trace)
        q = step(q, loop[i])
        trace.append(q)
        i = (i + 1) % len(loop)
    marks = set().union(*(h["states"][s]["marks"] for s in trace[seen[(q, i)]:]))
    return marks >= set(range(h["sets"]))


# ---------------------------------------------------------------- tests


def test_random_missions_agree_with_the_lasso_semantics_and_the_hoa_reader():
    rng = random.Random(16)
    checked = accepted = 0
    for _ in range(150):
        text = random_mission(rng)
        assert classify(text).kind == "persistent", text
        B = buchi_from_formula(text, props=PROPS)
        h = parse_hoa(to_hoa(B))
        for _ in range(25):
            prefix, loop = random_lasso(rng, PROPS)
            want = evaluate_lasso(text, prefix, loop)
            assert B.accepts_lasso(prefix, loop) == want, (text, prefix, loop)
            assert hoa_accepts(h, prefix, loop) == want, (text, prefix, loop)
            checked += 1
            accepted += want
    assert 0.1 * checked < accepted < 0.9 * checked  # both verdicts are exercised


def test_powerset_alphabet_agrees_with_the_lasso_semantics():
    from quadlab.spec.automaton import powerset_letters

    rng = random.Random(3)
    letters = powerset_letters(PROPS)
    for _ in range(40):
        text = random_mission(rng)
        B = buchi_from_formula(text, props=PROPS, alphabet="powerset")
        for _ in range(15):
            prefix, loop = random_lasso(rng, letters)
            assert B.accepts_lasso(prefix, loop) == evaluate_lasso(text, prefix, loop), (text, prefix, loop)


def test_classifier_kinds_and_conjuncts():
    m = classify("G F rwd1 & G (dmg1 -> F base) & G !(dmg1 & X dmg2) & (base & F rwd2)")
    assert m.kind == "persistent"
    assert [str(g) for g in m.recurrences] == ["rwd1"]
    assert [(str(p), str(q)) for p, q in m.responses] == [("dmg1", "base")]
    assert [str(s) for s in m.invariants] == ["!(dmg1 & X dmg2)"]
    assert [str(c) for c in m.co_safe] == ["base", "F rwd2"]
    assert classify("base & X F rwd1").kind == "co-safe"
    assert classify("!G !a").kind == "co-safe"  # F a after NNF


@pytest.mark.parametrize("text, position, what", [
    ("G (a U b)", 5, "U (until)"),
    ("G F (a U b)", 7, "U (until)"),
    ("a -> G F b", 5, "G (always)"),
    ("F G a", 2, "G (always)"),
    ("G (a -> F (b U c))", 13, "U (until)"),
    ("G (F a -> F b)", 3, "F (eventually)"),
    ("G F a & !(a U b)", 8, "release"),
])
def test_formulas_outside_both_fragments_name_the_fragment_and_the_operator(text, position, what):
    with pytest.raises(FormulaError) as exc:
        classify(text)
    assert exc.value.position == position
    msg = str(exc.value)
    assert "outside both scLTL and the persistent fragment" in msg and "G F g" in msg and what in msg


def test_vocabulary_and_formats():
    B = buchi_from_formula("G F a & G F b & G !c", props=["a", "b", "c"])
    assert B.number_of_states == len(B.labels) == B.delta.shape[0] and B.number_of_transitions == B.number_of_states * 3 and B.initial == 0
    assert B.acceptance_name == "generalized-Buchi 2" and B.accepting == frozenset()
    assert B.sink is not None and B.labels[B.sink] == "false"
    data = to_json(B)
    assert data["acceptance"] == "generalized-Buchi 2" and len(data["transitions"]) == B.number_of_transitions
    assert json.loads(json.dumps(data)) == data
    dot = to_dot(B)
    assert dot.startswith("digraph Buchi {") and "style=dashed" in dot and dot.count(" -> q") >= B.number_of_states
    table = format_table(B)
    assert "generalized-Buchi 2 acceptance" in table and "0: G F a; 1: G F b" in table
    one = parse_hoa(to_hoa(buchi_from_formula("G F a", ["a", "b"])))
    assert one["sets"] == 1


def test_hostile_formula_text_is_escaped_in_every_format():
    B = buchi_from_formula('G F a & G F b', props=["a", "b"])
    object.__setattr__(B, "formula", 'G F a "\n\x1b[2J')
    assert "\x1b" not in to_hoa(B) and "\x1b" not in to_dot(B) and "\x1b" not in format_table(B)
    parse_hoa(to_hoa(B))


def test_cli_automaton_prints_the_buchi_automaton(capsys):
    assert main(["automaton", "G F a & G (b -> F a)", "--format", "hoa"]) == 0
    h = parse_hoa(capsys.readouterr().out)
    assert h["sets"] == 2
    assert main(["automaton", "G F a & G (b -> F a)", "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["acceptance"] == "generalized-Buchi 2"
    assert main(["automaton", "G F a", "--format", "dot"]) == 0
    assert capsys.readouterr().out.startswith("digraph Buchi")
    assert main(["automaton", "G F a"]) == 0
    assert "Buchi acceptance" in capsys.readouterr().out
    assert main(["automaton", "G (a U b)"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quadlab: formula position 5:") and "persistent fragment" in err
    assert main(["automaton", "G F a", "--acceptance", "tight"]) == 2
    assert "tight" in capsys.readouterr().err
