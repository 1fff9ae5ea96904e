"""Tests for quadlab.spec.automaton: the FSA of Def. III.2 and its construction."""
from __future__ import annotations

import json
import re
from collections import deque
from functools import cache

import numpy as np
import pydot
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadlab.spec.automaton import (
    FSA,
    compare_acceptance,
    distinguishing_word,
    equivalent,
    format_table,
    fsa_from_formula,
    make_tight,
    minimize,
    powerset_letters,
    to_dot,
    to_hoa,
    to_json,
)
from quadlab.spec.scltl import NotCoSafeError, evaluate_lasso, parse, parse_scltl

from conftest import PAPER_FORMULA as PAPER, PAPER_PROPS  # noqa: E402


# ==========================================================================
# Independent helpers (deliberately not using the module's own algorithms)
# ==========================================================================
def product_equivalent(x: FSA, y: FSA, px: int | None = None, py: int | None = None) -> bool:
    """Language equivalence of x (from px) and y (from py) by product BFS."""
    assert x.alphabet == y.alphabet
    start = (x.initial if px is None else px, y.initial if py is None else py)
    seen, queue = {start}, deque([start])
    while queue:
        p, q = queue.popleft()
        if (p in x.accepting) != (q in y.accepting):
            return False
        for j in range(len(x.alphabet)):
            nxt = (int(x.delta[p, j]), int(y.delta[q, j]))
            if nxt not in seen:
                seen.add(nxt)
                queue.append(nxt)
    return True


def equivalent_state_pairs(fsa: FSA) -> list[tuple[int, int]]:
    """Pairs of distinct equivalent states (table-filling algorithm)."""
    n = fsa.number_of_states
    acc = [q in fsa.accepting for q in range(n)]
    dist = [[acc[p] != acc[q] for q in range(n)] for p in range(n)]
    changed = True
    while changed:
        changed = False
        for p in range(n):
            for q in range(p + 1, n):
                if not dist[p][q] and any(dist[int(fsa.delta[p, j])][int(fsa.delta[q, j])]
                                          for j in range(len(fsa.alphabet))):
                    dist[p][q] = dist[q][p] = True
                    changed = True
    return [(p, q) for p in range(n) for q in range(p + 1, n) if not dist[p][q]]


def is_bfs_numbered(fsa: FSA) -> bool:
    order, seen = [fsa.initial], {fsa.initial}
    i = 0
    while i < len(order):
        for t in fsa.delta[order[i]].tolist():
            if t not in seen:
                seen.add(t)
                order.append(t)
        i += 1
    return order == list(range(fsa.number_of_states))


@cache
def build(formula: str, alphabet: str, minimal: bool = True, props=("a", "b", "c")) -> FSA:
    return fsa_from_formula(formula, props=props, alphabet=alphabet, minimal=minimal)


# ==========================================================================
# The paper's mission (Example II.1, formula (1))
# ==========================================================================
@pytest.fixture
def paper(paper_fsa):
    """The paper's automaton (shared by the session)."""
    return paper_fsa


def test_paper_formula_builds_minimal(paper):
    assert paper.props == tuple(PAPER_PROPS)
    assert paper.alphabet == tuple(frozenset({p}) for p in PAPER_PROPS)
    assert paper.delta.shape == (paper.number_of_states, 6) and paper.initial == 0
    # initial, sink, accept, and (reward status x damage status) after the first base:
    # rewards {none, rwd2, rwd3, done} x damages {none, dmg1, dmg2} = 12
    assert paper.number_of_states == 15
    assert equivalent_state_pairs(paper) == []
    assert paper.sink is not None and len(paper.accepting) == 1
    assert is_bfs_numbered(paper)
    unminimised = fsa_from_formula(PAPER, props=PAPER_PROPS, minimal=False)
    assert product_equivalent(paper, unminimised)


@pytest.mark.parametrize("word, accepted", [
    (["base", "rwd1", "base"], True),
    (["base", "rwd1"], False),
    (["base", "rwd2", "dmg1", "rwd3", "base"], True),
    (["base", "rwd2", "dmg1", "rwd2", "dmg2", "base"], False),
    (["base", "rwd2", "rwd3", "base"], True),
    (["base", "rwd3", "rwd3", "rwd2", "base"], True),
    (["base", "rwd2", "base"], False),
    (["base", "rwd2", "rwd2", "base"], False),
    (["base", "rwd1", "dmg1", "dmg1", "base"], True),
    (["base", "dmg2", "rwd1", "dmg2", "base"], True),
    (["base", "rwd1", "dmg1", "dmg2", "base"], False),
    (["base", "base"], False),
    (["rwd1", "base"], False),
    ([], False),
    (["base", "rwd1", "base", "dmg1", "dmg2"], True),          # accepting is absorbing
])
def test_paper_formula_words(paper, word, accepted):
    assert paper.accepts(word) is accepted
    assert paper.accepts([frozenset({x}) for x in word]) is accepted


def test_paper_formula_sink_and_runs(paper):
    run = paper.run(["base", "rwd2", "dmg1", "rwd2", "dmg2"])
    assert len(run) == 6 and run[0] == 0
    assert run[-1] == paper.sink and run[-2] != paper.sink
    assert paper.run(["rwd1"])[-1] == paper.sink
    (acc,) = paper.accepting
    assert (paper.delta[acc] == acc).all() and (paper.delta[paper.sink] == paper.sink).all()


def test_paper_labels_are_the_residual_formulas(paper):
    """Each state's label, as a formula, has exactly the state's residual language."""
    for q in range(paper.number_of_states):
        residual = fsa_from_formula(paper.labels[q], props=PAPER_PROPS)
        assert product_equivalent(paper, residual, px=q), (q, paper.labels[q])


def test_paper_formula_powerset_agrees_on_singleton_letters(paper):
    power = fsa_from_formula(PAPER, props=PAPER_PROPS, alphabet="powerset")
    assert len(power.alphabet) == 64 and power.alphabet == powerset_letters(PAPER_PROPS)
    assert equivalent_state_pairs(power) == []
    cols = [power.letter_index(p) for p in PAPER_PROPS]
    restricted = FSA(power.number_of_states, 0, power.props, paper.alphabet, power.delta[:, cols],
                     power.accepting, PAPER, "informative", power.labels)
    assert product_equivalent(paper, restricted)


# ==========================================================================
# The FSA data structure
# ==========================================================================
def test_fsa_api_basics():
    A = fsa_from_formula("!b U a", props=["a", "b", "c"])
    assert isinstance(A, FSA) and A.formula == "!b U a" and A.acceptance == "informative"
    assert A.delta.dtype.kind == "i" and not A.delta.flags.writeable
    assert A.letter_index("c") == A.letter_index({"c"}) == A.letter_index(frozenset({"c"})) == 2
    assert A.step(0, "a") in A.accepting and A.is_accepting(A.step(0, "a"))
    assert A.step(0, "b") == A.sink and not A.is_accepting(A.sink)
    assert A.run([]) == [0] and not A.accepts([])
    assert A.accepts(["c", "c", "a"]) and not A.accepts(["c", "b", "a"])
    assert A.labels[0] == "!b U a" and A.labels[A.sink] == "false"
    assert A == fsa_from_formula("!b U a", props=["a", "b", "c"])      # deterministic
    assert hash(A) == hash(fsa_from_formula("!b U a", props=["a", "b", "c"]))
    assert "states=3" in repr(A)


@pytest.mark.parametrize("letter, fragment", [
    ({"zzz"}, "unknown proposition(s) zzz"),
    ("zzz", "unknown proposition(s) zzz"),
    (frozenset(), "exactly one true proposition"),
    ({"a", "b"}, "exactly one true proposition"),
])
def test_letter_index_errors(letter, fragment):
    A = fsa_from_formula("F a", props=["a", "b"])
    with pytest.raises(ValueError, match=re.escape(fragment)):
        A.letter_index(letter)
    with pytest.raises(ValueError):
        A.accepts(["a", letter])


def test_letter_index_powerset_and_type_errors():
    A = fsa_from_formula("F a", props=["a", "b"], alphabet="powerset")
    assert [A.letter_index(x) for x in (set(), "a", {"b"}, ("a", "b"))] == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="unknown proposition"):
        A.letter_index({"a", "q"})
    with pytest.raises(TypeError):
        A.letter_index(3)
    with pytest.raises(TypeError):
        A.run("ab")
    with pytest.raises(ValueError):
        A.step(7, "a")


def test_default_props_and_formula_objects():
    A = fsa_from_formula("F (b & X a) U c")
    assert A.props == ("b", "a", "c")
    assert A == fsa_from_formula("F (b & X a) U c", props=["b", "a", "c"])
    assert fsa_from_formula(parse("F a & F b")).formula == "F a & F b"
    assert equivalent(fsa_from_formula(parse_scltl("!G !a"), props=["a"]),
                      fsa_from_formula("F a", props=["a"]))


def test_atoms_outside_props_are_false():
    A = fsa_from_formula("F a | F z", props=["a", "b"])
    assert equivalent(A, fsa_from_formula("F a", props=["a", "b"]))
    B = fsa_from_formula("!z U a", props=["a", "b"])
    assert equivalent(B, fsa_from_formula("F a", props=["a", "b"]))
    C = fsa_from_formula("F z", props=["a"])
    assert C.number_of_states == 1 and C.sink == 0 and not C.accepting


def test_bad_arguments():
    with pytest.raises(NotCoSafeError):
        fsa_from_formula("G a")
    with pytest.raises(ValueError, match="alphabet"):
        fsa_from_formula("F a", alphabet="letters")
    with pytest.raises(ValueError, match="acceptance"):
        fsa_from_formula("F a", acceptance="eager")
    with pytest.raises(ValueError, match="distinct"):
        fsa_from_formula("F a", props=["a", "a"])
    with pytest.raises(ValueError, match="powerset"):
        fsa_from_formula("F a", props=[f"p{i}" for i in range(17)], alphabet="powerset")
    with pytest.raises(ValueError):
        FSA(2, 0, ("a",), (frozenset("a"),), np.array([[0], [5]]), frozenset(), "", "informative",
            ("x", "y"))


def test_constants_and_degenerate_alphabets():
    T = fsa_from_formula("true")
    assert T.number_of_states == 1 and T.accepting == {0} and T.delta.shape == (1, 0) and T.accepts([])
    F = fsa_from_formula("false", props=["a"])
    assert F.number_of_states == 1 and F.sink == 0
    P = fsa_from_formula("X true", alphabet="powerset")          # no atoms: no props
    assert P.alphabet == (frozenset(),) and P.number_of_states == 2 and P.accepts([set()])


def test_families_have_the_expected_sizes():
    for n in range(1, 6):
        seq = "F (" + " & F (".join(f"p{i}" for i in range(1, n + 1)) + ")" * n
        conj = " & ".join(f"F p{i}" for i in range(1, n + 1))
        for alphabet in ("singleton", "powerset"):
            assert fsa_from_formula(seq, alphabet=alphabet).number_of_states == n + 1
            assert fsa_from_formula(conj, alphabet=alphabet).number_of_states == 2 ** n


# ==========================================================================
# Cross-check against the direct semantics (the key test)
# ==========================================================================
PROPS = ("a", "b", "c")


def co_safe_formulas():
    """Random formula text whose negation normal form is syntactically co-safe.

    A random co-safe tree (literals, ``&``, ``|``, ``U``, ``X``, ``F``) is
    rendered with random disguises that only negation normal form removes:
    double negations, ``->``, and negated duals written with ``G`` and ``R``
    (e.g. ``F a`` may come out as ``!(G !a)``).
    """
    leaf = st.sampled_from([("lit", p, True) for p in PROPS] * 2
                           + [("lit", p, False) for p in PROPS] + [("true",), ("false",)])
    tree = st.recursive(
        leaf,
        lambda ch: st.one_of(st.tuples(st.sampled_from(["&", "|", "U"]), ch, ch),
                             st.tuples(st.sampled_from(["X", "F"]), ch)),
        max_leaves=12,
    )

    def render(args) -> str:
        node, rnd = args

        def pos(n) -> str:
            if rnd.random() < 0.15:
                return f"!({neg(n)})"
            op = n[0]
            if op == "lit":
                return n[1] if n[2] else f"!{n[1]}"
            if op in ("true", "false"):
                return op
            if op in ("X", "F"):
                return f"{op} ({pos(n[1])})"
            if op == "|" and rnd.random() < 0.3:
                return f"(({neg(n[1])}) -> {pos(n[2])})"
            return f"({pos(n[1])}) {op} ({pos(n[2])})"

        def neg(n) -> str:                      # a formula equivalent to !n
            if rnd.random() < 0.15:
                return f"!({pos(n)})"
            op = n[0]
            if op == "lit":
                return f"!{n[1]}" if n[2] else n[1]
            if op in ("true", "false"):
                return "false" if op == "true" else "true"
            if op == "X":
                return f"X ({neg(n[1])})"
            if op == "F":
                return f"G ({neg(n[1])})"
            if op == "U":
                return f"({neg(n[1])}) R ({neg(n[2])})"
            if op == "&" and rnd.random() < 0.3:
                return f"(({pos(n[1])}) -> {neg(n[2])})"
            dual = "|" if op == "&" else "&"
            return f"({neg(n[1])}) {dual} ({neg(n[2])})"

        return pos(node)

    return st.tuples(tree, st.randoms(use_true_random=False)).map(render)


def lasso_words(alphabet: str):
    if alphabet == "powerset":
        letter = st.frozensets(st.sampled_from(PROPS))
    else:
        letter = st.sampled_from(PROPS).map(lambda p: frozenset({p}))
    return st.tuples(st.lists(letter, max_size=4), st.lists(letter, min_size=1, max_size=4))


SETTINGS = settings(max_examples=400, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.large_base_example])


@pytest.mark.parametrize("alphabet", ["singleton", "powerset"])
def test_cross_check_with_lasso_semantics(alphabet):
    @SETTINGS
    @given(co_safe_formulas(), lasso_words(alphabet))
    def check(text, lasso):
        prefix, loop = lasso
        A = build(text, alphabet)
        T = make_tight(A)
        k = A.number_of_states + 1                       # enough loop copies to reach acceptance
        word = list(prefix) + list(loop) * k
        expected = evaluate_lasso(text, prefix, loop)
        assert (A.run(word)[-1] in A.accepting) is expected, (text, prefix, loop)
        # tight: same verdict on the infinite word, and it accepts a superset of prefixes
        assert (T.run(word)[-1] in T.accepting) is expected
        run_a, run_t = A.run(word), T.run(word)
        for qa, qt in zip(run_a, run_t):
            assert qa not in A.accepting or qt in T.accepting

    check()


@pytest.mark.parametrize("alphabet", ["singleton", "powerset"])
def test_minimisation(alphabet):
    @settings(max_examples=120, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.large_base_example])
    @given(co_safe_formulas())
    def check(text):
        full = build(text, alphabet, minimal=False)
        small = build(text, alphabet)
        assert product_equivalent(full, small)
        assert distinguishing_word(full, small) is None
        assert equivalent_state_pairs(small) == []
        assert small.number_of_states <= full.number_of_states
        assert is_bfs_numbered(small) and is_bfs_numbered(full)
        assert minimize(full) == small
        # complete, accepting states absorbing, at most one rejecting sink
        for q in small.accepting:
            assert (small.delta[q] == q).all()
        sinks = [q for q in range(small.number_of_states) if q not in small.accepting
                 and (small.delta[q] == q).all()]
        assert sinks == ([] if small.sink is None else [small.sink])

    check()


def test_distinguishing_word():
    a = fsa_from_formula("F a", props=["a", "b"])
    b = fsa_from_formula("X a", props=["a", "b"])
    w = distinguishing_word(a, b)
    assert w == (frozenset({"a"}),) and a.accepts(w) != b.accepts(w)
    with pytest.raises(ValueError):
        distinguishing_word(a, fsa_from_formula("F a", props=["a"]))


# ==========================================================================
# Tight acceptance
# ==========================================================================
def test_tight_accepts_inevitable_prefixes():
    r = compare_acceptance("a & X (a | b)")
    assert r.differ and r.word == (frozenset({"a"}),) and r.pending == "a | b"
    assert r.tight.accepts(["a"]) and not r.informative.accepts(["a"])
    assert r.informative.accepts(["a", "b"])
    assert r.tight.acceptance == "tight" and r.tight.number_of_states == 3
    # with the powerset alphabet the empty letter can still come: no difference
    p = compare_acceptance("a & X (a | b)", alphabet="powerset")
    assert not p.differ and p.word is None and equivalent(p.informative, p.tight)
    # a formula that is satisfied by every singleton word is accepted at once
    assert fsa_from_formula("X (a | b)", acceptance="tight").accepts([])


@pytest.mark.parametrize("formula, props, alphabet", [
    ("F a", None, "singleton"),
    ("a U b", None, "singleton"),
    (PAPER, PAPER_PROPS, "singleton"),
    ("F (a & X (b | c))", ["a", "b", "c"], "singleton"),
    ("X (a | !a)", ["a", "b"], "powerset"),
    ("X X (a | b | c)", ["a", "b", "c"], "singleton"),
])
def test_compare_acceptance_word_is_shortest(formula, props, alphabet):
    r = compare_acceptance(formula, props, alphabet)
    assert make_tight(r.tight) == r.tight                       # idempotent
    assert fsa_from_formula(formula, props, alphabet, "tight") == r.tight
    if not r.differ:
        assert equivalent(r.informative, r.tight)
        return
    w = r.word
    assert r.tight.accepts(w) and not r.informative.accepts(w)
    assert not any(r.tight.accepts(w[:i]) and not r.informative.accepts(w[:i])
                   for i in range(len(w)))
    assert r.pending == r.informative.labels[r.informative.run(w)[-1]]


def test_tight_differs_on_examples():
    assert compare_acceptance("F (a & X (a | b | c))", ["a", "b", "c"]).word == (frozenset("a"),)
    assert not compare_acceptance("F (a & X (b | c))", ["a", "b", "c"]).differ
    assert compare_acceptance("X X (a | b | c)", ["a", "b", "c"]).word == ()
    assert compare_acceptance("X (a | !a)", ["a", "b"], "powerset").word == ()
    assert not compare_acceptance("a U b").differ
    assert not compare_acceptance(PAPER, PAPER_PROPS).differ


# ==========================================================================
# Exports
# ==========================================================================
def test_to_json_shape(paper):
    data = to_json(paper)
    assert list(data) == ["states", "initial", "accepting", "props", "transitions"]
    assert data["states"] == 15 and data["initial"] == 0
    assert data["accepting"] == sorted(paper.accepting) and data["props"] == PAPER_PROPS
    assert len(data["transitions"]) == 15 * 6
    for t in data["transitions"]:
        assert set(t) == {"from", "letter", "to"}
        assert paper.delta[t["from"], paper.letter_index(set(t["letter"]))] == t["to"]
    assert json.loads(json.dumps(data)) == data
    power = to_json(fsa_from_formula("a U b", alphabet="powerset"))
    assert [t["letter"] for t in power["transitions"][:4]] == [[], ["a"], ["b"], ["a", "b"]]


def _check_dot(fsa: FSA):
    (graph,) = pydot.graph_from_dot_data(to_dot(fsa))
    nodes = {n.get_name(): n for n in graph.get_nodes() if n.get_name().startswith("q")}
    assert set(nodes) == {f"q{q}" for q in range(fsa.number_of_states)}
    for q in fsa.accepting:
        assert nodes[f"q{q}"].get_shape() == "doublecircle"
    edges = [e for e in graph.get_edges() if e.get_source() != "__start"]
    pairs = {(q, int(t)) for q in range(fsa.number_of_states) for t in fsa.delta[q]}
    assert len(edges) == len(pairs)
    for e in edges:
        q, t = int(e.get_source()[1:]), int(e.get_destination()[1:])
        guard = e.get_label().strip('"')
        for j, letter in enumerate(fsa.alphabet):
            # a guard is a propositional formula: evaluate it on the single letter
            holds = evaluate_lasso(guard, [], [letter])
            assert holds == (fsa.delta[q, j] == t), (guard, letter)
    start = [e for e in graph.get_edges() if e.get_source() == "__start"]
    assert len(start) == 1 and start[0].get_destination() == f"q{fsa.initial}"


@pytest.mark.filterwarnings("ignore::DeprecationWarning")   # pydot's use of pyparsing
def test_to_dot_parses(paper):
    _check_dot(paper)
    _check_dot(fsa_from_formula(PAPER, props=PAPER_PROPS, alphabet="powerset"))
    _check_dot(fsa_from_formula("F a & (!b U c)", alphabet="powerset"))
    _check_dot(fsa_from_formula("a U b", acceptance="tight"))


def _check_hoa(fsa: FSA):
    text = to_hoa(fsa)
    head, body = text.split("--BODY--\n")
    assert body.endswith("--END--")
    header = dict(line.split(": ", 1) for line in head.strip().split("\n"))
    assert header["HOA"] == "v1"
    assert header["States"] == str(fsa.number_of_states) and header["Start"] == str(fsa.initial)
    assert header["acc-name"] == "Buchi" and header["Acceptance"] == "1 Inf(0)"
    assert header["AP"] == f"{len(fsa.props)} " + " ".join(f'"{p}"' for p in fsa.props)
    assert {"trans-labels", "explicit-labels", "state-acc", "deterministic"} <= \
        set(header["properties"].split())
    states = re.findall(r"^State: (\d+) \"[^\"]*\"( \{0\})?$", body, re.M)
    assert [int(q) for q, _ in states] == list(range(fsa.number_of_states))
    assert {int(q) for q, mark in states if mark} == set(fsa.accepting)
    edges = re.findall(r"^\[([^\]]*)\] (\d+)$", body, re.M)
    assert len(edges) == fsa.number_of_states * len(fsa.alphabet)
    k = len(fsa.props)
    for i, (label, target) in enumerate(edges):
        q, j = divmod(i, len(fsa.alphabet))
        lits = label.split("&")
        assert len(lits) == k and int(target) == fsa.delta[q, j]
        true_props = {fsa.props[int(x)] for x in lits if not x.startswith("!")}
        assert true_props == fsa.alphabet[j]
        if q in fsa.accepting:
            assert int(target) == q                             # absorbing


def test_to_hoa_structure(paper):
    _check_hoa(paper)
    _check_hoa(fsa_from_formula("a U b", alphabet="powerset"))
    assert "complete" in to_hoa(fsa_from_formula("a U b", alphabet="powerset"))
    assert "complete" not in to_hoa(paper)


def test_to_hoa_needs_absorbing_accepting_states():
    A = FSA(2, 0, ("a",), (frozenset("a"),), np.array([[1], [0]]), frozenset({1}), "x",
            "informative", ("x", "y"))
    with pytest.raises(ValueError, match="absorbing"):
        to_hoa(A)


def test_format_table(paper):
    table = format_table(paper)
    lines = table.split("\n")
    assert len(lines) == 15 + 3
    assert "rwd1" in lines[1] and lines[2].startswith(">")
    assert any(line.lstrip().startswith(f"* {q}") for q in paper.accepting for line in lines)
    assert any(line.lstrip().startswith(f"x {paper.sink}") for line in lines)
    big = format_table(fsa_from_formula(PAPER, props=PAPER_PROPS, alphabet="powerset"))
    assert "->" in big and "{" not in big.split("\n")[1]


# ==========================================================================
# Hostile input: depth, size, propositions, control characters
# ==========================================================================
def _chain(n: int, letters: str) -> str:
    """F (x1 & F (x2 & ... F (xn & c))) with x cycling through ``letters``."""
    return "".join(f"F ({letters[i % len(letters)]} & " for i in range(n)) + "c" + ")" * n


@pytest.mark.parametrize("n", [1000, 4000])
def test_deep_next_chain(n):
    A = fsa_from_formula("X " * n + "a", props=["a", "b"])
    assert A.number_of_states == n + 3                       # n X-levels, a, true, false
    assert A.accepts(["b"] * n + ["a"]) and not A.accepts(["b"] * (n + 1))
    assert A.accepts(["a"] * n + ["a", "b"]) and not A.accepts(["a"] * n)
    assert A.labels[0].startswith("X X ") and A.labels[n] == "a"
    if n == 1000:
        P = fsa_from_formula("X " * n + "a", props=["a", "b"], alphabet="powerset")
        assert P.number_of_states == n + 3 and P.accepts([set()] * n + [{"a", "b"}])
        for export in (to_dot, to_hoa, format_table):
            assert export(P)


@pytest.mark.parametrize("n", [1000, 4000])
def test_deep_eventually_chains(n):
    # F (a & F (b & ... F (x & c))): in order, but several may be met at one letter
    # over singleton letters the last level a & c (or b & c) is unsatisfiable
    S = fsa_from_formula(_chain(n, "ab"), props=["a", "b", "c"])
    assert S.number_of_states == 1 and not S.accepting
    if n > 1000:
        return                                     # the powerset labels grow as n^2
    A = fsa_from_formula(_chain(n, "ab"), props=["a", "b", "c"], alphabet="powerset")
    assert A.number_of_states == n + 1                       # F (a & ...), F (b & ...), ..., true
    last = "ab"[(n - 1) % 2]
    word = [{"a"} if i % 2 == 0 else {"b"} for i in range(n - 1)] + [{last, "c"}]
    assert A.accepts(word) and not A.accepts(word[1:]) and not A.accepts(word[:-1] + [{"c"}])
    assert A.accepts([{"a", "b"}, {last, "c"}]) and not A.accepts([{"a", "b"}, {"c"}])
    if n == 1000:                                  # the direct semantics agree
        for w in (word, word[1:], [{"a", "b"}, {last, "c"}], [{"a", "b"}, {"c"}]):
            assert evaluate_lasso(_chain(n, "ab"), [frozenset(x) for x in w], [frozenset()]) \
                == A.accepts(w)


def test_deep_eventually_chain_of_distinct_propositions():
    n = 300
    text = "".join(f"F (p{i} & " for i in range(n)) + "X p0" + ")" * n
    A = fsa_from_formula(text)
    assert A.number_of_states == n + 2                       # F (p0 & ...), ..., F (p299 & X p0), p0 | ..., true
    word = [f"p{i}" for i in range(n)]
    for w in (word + ["p0"], word, word[1:] + ["p0"], word[:100] + word[50:] + ["p0"],
              word + ["p1", "p0"], word + ["p1", "p299", "p0"]):
        assert A.accepts(w) == evaluate_lasso(text, w, [frozenset()])
    assert A.accepts(word + ["p0"]) and not A.accepts(word) and not A.accepts(word + ["p1", "p0"])


@pytest.mark.parametrize("n", [1000, 5000])
def test_deep_conjunctions_and_parentheses(n):
    for text, expected in ((" & ".join(["a"] * n), "a"), (" & ".join(["F a"] * n), "F a"),
                           ("(" * n + "F a" + ")" * n, "F a"),
                           (" U ".join(["a"] * n) + " U b", None)):
        A = fsa_from_formula(text, props=["a", "b"])
        if expected is None:                       # a U (a U ... (a U b)) = a U b
            assert equivalent(A, fsa_from_formula("a U b", props=["a", "b"]))
        else:
            assert equivalent(A, fsa_from_formula(expected, props=["a", "b"]))
            assert A.labels[0] == expected


def test_too_deep_for_the_automaton_is_one_line():
    from quadlab.spec.scltl import MAX_DEPTH, FormulaError

    with pytest.raises(FormulaError, match=f"deeper than {MAX_DEPTH} levels"):
        fsa_from_formula(_chain(MAX_DEPTH // 2 + 1, "ab"), props=["a", "b", "c"])


def test_reducing_by_entailment_keeps_the_language(monkeypatch):
    """The construction with and without the entailment reduction: the same minimal DFA."""
    import quadlab.spec.automaton.entailment as entailment

    @settings(max_examples=60, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.large_base_example])
    @given(co_safe_formulas(), st.sampled_from(["singleton", "powerset"]))
    def check(text, alphabet):
        monkeypatch.setattr(entailment, "REDUCE_ABOVE", 10**9)
        plain = build(text, alphabet)
        plain_full = build(text, alphabet, minimal=False)
        monkeypatch.setattr(entailment, "REDUCE_ABOVE", 1)
        reduced = build(text, alphabet)
        assert reduced.number_of_states <= plain_full.number_of_states
        assert np.array_equal(reduced.delta, plain.delta) and reduced.accepting == plain.accepting

    check()


def test_state_limit_fails_fast_and_names_the_option():
    import time

    from quadlab.spec.automaton import DEFAULT_MAX_STATES, AutomatonTooLarge
    from quadlab.errors import InputError

    text = " & ".join(f"F p{i}" for i in range(20))           # 2^20 states
    start = time.perf_counter()
    with pytest.raises(AutomatonTooLarge) as info:
        fsa_from_formula(text, max_states=20_000)
    assert time.perf_counter() - start < 10
    assert isinstance(info.value, InputError)
    message = str(info.value)
    assert "exceeds 20000 states" in message and "max_states" in message and "\n" not in message
    assert info.value.parameter == "max_states" and "--max-states" in info.value.message_with({"max_states": "--max-states"})
    assert DEFAULT_MAX_STATES == 100_000
    with pytest.raises(AutomatonTooLarge, match="exceeds 7 states"):
        fsa_from_formula("F a & F b & F c", max_states=7)
    assert fsa_from_formula("F a & F b & F c", max_states=8).number_of_states == 8
    with pytest.raises(AutomatonTooLarge, match="exceeds 3 states"):
        fsa_from_formula("F a & F b", alphabet="powerset", max_states=3)
    with pytest.raises(AutomatonTooLarge, match="2\\^17 letters"):
        fsa_from_formula("F a", props=[f"p{i}" for i in range(17)], alphabet="powerset")
    for bad in (0, -1, True, 2.5, "10"):
        with pytest.raises(InputError, match="max_states"):
            fsa_from_formula("F a", max_states=bad)


@pytest.mark.parametrize("props, fragment", [
    ("ab", "not the str 'ab'"),
    ([], "at least one"),
    (["A", "b"], "props[0]: property names are"),
    (["a", "1x"], "got '1x'"),
    (["a b"], "got 'a b'"),
    (["true", "a"], "props[0]: 'true' is reserved"),
    (["a", "false"], "props[1]: 'false' is reserved"),
    (["a", "b", "a"], "props[2]: property 'a' listed twice"),
    (["a\x1b[2J"], "got 'a\\x1b[2J'"),
    ([3], "got 3"),
    (5, "got int"),
])
def test_props_are_checked_like_region_properties(props, fragment):
    from quadlab.errors import InputError

    with pytest.raises(InputError) as info:
        fsa_from_formula("F a", props=props)
    message = str(info.value)
    assert fragment in message and message.isprintable()


def test_control_characters_never_reach_the_exports():
    """Only space, tab and line breaks separate tokens: a control character that
    Python counts as a space is refused at its position, so no formula text with
    one reaches an automaton, and the exports of a formula are printable."""
    from quadlab.spec.scltl import FormulaError

    for text, pos in (("F a\x1c& F b", 3), ("F a &\x0bF b", 5), ("F a & F b\x85", 9)):
        with pytest.raises(FormulaError) as exc:
            fsa_from_formula(text)
        assert exc.value.position == pos
    A = fsa_from_formula("F a &\tF b")
    assert A.number_of_states == 4
    for out in (to_dot(A), to_hoa(A), format_table(A)):
        assert all(c.isprintable() or c == "\n" for c in out)


def test_states_is_the_deprecated_name_of_number_of_states():
    """One name for |Q_A| (as on T, P and C): ``number_of_states``; the old ``states``,
    shown in the notebooks of 0.4, still reads it, with a DeprecationWarning."""
    from quadlab.spec.buchi import buchi_from_formula

    for aut in (fsa_from_formula("F a & F b", props=["a", "b"]), buchi_from_formula("G F a", props=["a", "b"])):
        kind = type(aut).__name__
        with pytest.warns(DeprecationWarning, match=f"{kind}.states is deprecated; use {kind}.number_of_states"):
            old = aut.states
        assert old == aut.number_of_states == aut.delta.shape[0] == len(aut.labels)
