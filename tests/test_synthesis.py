"""T (Def. III.1), P (Def. III.3), value iteration, the exact solver, and the
control automaton of random missions checked exhaustively (its own tests are in
test_control_automaton.py)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadlab import environment_graph, synthesize, transition_system
from quadlab.automaton import fsa_from_formula
from quadlab.control_automaton import ControlAutomaton, verify
from quadlab.generate import city, random_environment
from quadlab.policy import solve_exact, value_iteration, witness
from quadlab.product import product
from quadlab.reference import product_networkx, value_iteration_networkx

PAPER = "data/surveillance.yaml"


@pytest.fixture(scope="module")
def paper():
    return synthesize(PAPER)


# --------------------------------------------------------------------------- T


def test_transition_system_follows_def_III_1(paper):
    T = paper.ts
    env = paper.environment
    assert T.states == env.satisfaction
    assert T.initial == (("r5", "base"),)
    assert len(T.actions) == 2 * paper.graph.number_of_edges() == 20
    # an action (ri, rj) is enabled at every state over ri and leads to every state over rj
    assert T.enabled(("r2", "dmg1")) == (("r2", "r1"), ("r2", "r3"), ("r2", "r4"), ("r2", "r5"))
    assert T.post(("r1", "rwd2"), ("r1", "r2")) == (("r2", "rwd2"), ("r2", "rwd3"), ("r2", "dmg1"))
    assert T.weight(("r1", "r2")) == pytest.approx(paper.graph["r1"]["r2"]["weight"])
    G = T.to_networkx()
    assert G.number_of_edges() == T.number_of_transitions
    sizes = {r.id: len(r.properties) for r in env.regions}
    expected = sum(sizes[a] * sizes[b] * 2 for a, b in paper.graph.edges())
    assert T.number_of_transitions == expected
    with pytest.raises(ValueError, match="not enabled"):
        T.post(("r1", "rwd1"), ("r2", "r3"))


# --------------------------------------------------------------------------- P


def _edge_set_flat(P):
    out = set()
    for k in range(P.number_of_states):
        for s in P.slots(k):
            for k2 in P.post(s):
                out.add((P.state(k), P.action(s), P.state(int(k2))))
    return out


def _edge_set_nx(G):
    return {(q, d["action"], q2) for q, q2, d in G.edges(data=True)}


def test_product_matches_the_networkx_construction(paper):
    P, G = paper.product, product_networkx(paper.ts, paper.fsa)
    assert {P.state(k) for k in range(P.number_of_states)} == set(G.nodes)
    assert [P.state(int(k)) for k in P.initial] == G.graph["initial"]
    assert {P.state(k) for k in np.flatnonzero(P.final)} == G.graph["final"]
    assert _edge_set_flat(P) == _edge_set_nx(G)
    assert P.number_of_transitions == G.number_of_edges()


# --------------------------------------------------------------------------- value iteration


def _assert_same_values(a, b):
    fa, fb = np.isfinite(a), np.isfinite(b)
    assert (fa == fb).all()
    assert np.allclose(a[fa], b[fb], atol=1e-9, rtol=0)


def test_value_iteration_equals_exact_and_networkx(paper):
    P = paper.product
    vi = paper.policy
    ex = solve_exact(P)
    _assert_same_values(vi.values, ex.values)
    V, mu, _ = value_iteration_networkx(product_networkx(paper.ts, paper.fsa))
    nxv = np.array([V[P.state(k)] for k in range(P.number_of_states)])
    _assert_same_values(vi.values, nxv)


def test_the_papers_worst_case(paper):
    # paper: 9.632 m; this reconstruction of the map: 9.631 m
    assert paper.policy.realizable
    assert round(paper.policy.worst_case, 3) == 9.631
    assert paper.first_action == ("r5", "r1")
    assert paper.policy.iterations >= 2
    # from the start r5 -> r1 and r5 -> r3 tie exactly: the file order picks r1
    P, J = paper.product, paper.policy
    q0 = int(P.initial[0])
    costs = {}
    for s in P.slots(q0):
        worst = max(J.values[k] for k in P.post(s))
        costs[P.action(s)] = P.slot_weight[s] + worst
    assert costs[("r5", "r1")] == pytest.approx(costs[("r5", "r3")], abs=1e-9)
    assert min(costs.values()) == pytest.approx(J.worst_case)


def test_unrealizable_mission_gives_a_witness():
    s = synthesize(PAPER, "F rwd1")  # r1 may always show rwd2 instead
    assert not s.policy.realizable
    assert s.summary()["worst_case_distance"] is None
    w = s.witness()
    text = w.describe()
    assert "r5 shows base" in text and "rwd2" in text
    run = w.play(lambda q: int(s.policy.slot[q]), max_steps=20)
    assert not any(s.product.final[s.product.index(q)] for q in run)


def test_tight_acceptance_never_costs_more(paper):
    tight = synthesize(PAPER, acceptance="tight")
    assert tight.policy.worst_case <= paper.policy.worst_case + 1e-9


# --------------------------------------------------------------------------- random cross-checks


def _formulas(props):
    atom = st.sampled_from(props)
    lit = st.one_of(atom, atom.map(lambda p: f"!{p}"))

    def extend(children):
        return st.one_of(
            st.tuples(children, children).map(lambda t: f"({t[0]} & {t[1]})"),
            st.tuples(children, children).map(lambda t: f"({t[0]} | {t[1]})"),
            st.tuples(children, children).map(lambda t: f"({t[0]} U {t[1]})"),
            children.map(lambda f: f"F {f}"),
            children.map(lambda f: f"X {f}"),
        )

    return st.recursive(lit, extend, max_leaves=5).map(lambda f: f"F ({f})" if "F" not in f and "U" not in f else f)


ENVS = [random_environment(seed) for seed in range(6)] + [city(6, n_blocks=(2, 2), seed=s) for s in range(2)]
GRAPHS = [environment_graph(e) for e in ENVS]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_value_iteration_exact_and_exhaustive_agree_on_random_missions(data):
    k = data.draw(st.integers(0, len(ENVS) - 1))
    env, E = ENVS[k], GRAPHS[k]
    formula = data.draw(_formulas(list(env.properties)))
    T = transition_system(env, E)
    A = fsa_from_formula(formula, props=env.properties)
    P = product(T, A)
    vi, ex = value_iteration(P), solve_exact(P)
    _assert_same_values(vi.values, ex.values)
    C = ControlAutomaton(vi)
    if vi.realizable:
        v = verify(C)
        assert v.ok, (formula, v.failures)
        assert v.worst_distance == pytest.approx(vi.worst_case, abs=1e-7)
    else:
        w = witness(vi)
        assert w.losing[P.initial].any()
        # the counter-strategy keeps every run of the policy out of the final states
        run = w.play(lambda q: int(vi.slot[q]), max_steps=3 * P.number_of_states)
        assert not any(P.final[P.index(q)] for q in run)
