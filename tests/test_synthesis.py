"""T (Def. III.1), P (Def. III.3), value iteration, the exact solver, and the
control automaton of random missions checked exhaustively (its own tests are in
test_control_automaton.py)."""

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadlab import environment_graph, load_environment, synthesize, transition_system
from quadlab.errors import InputError
from quadlab.spec.automaton import fsa_from_formula
from quadlab.controller.control_automaton import ControlAutomaton, verify
from quadlab.environment.definition import Environment, Region
from quadlab.environment.generate import city, random_environment
from quadlab.objectives.minmax import solve_exact, value_iteration, witness
from quadlab.product import product
from quadlab.objectives.reference import product_networkx, value_iteration_networkx

from conftest import DATA, SURVEILLANCE

PAPER = SURVEILLANCE


@pytest.fixture
def paper(paper_synthesis):
    """The paper's synthesis (shared by the session; do not mutate it)."""
    return paper_synthesis


# --------------------------------------------------------------------------- T


def test_transition_system_follows_def_III_1(paper):
    T = paper.ts
    env = paper.environment
    assert T.states == env.satisfaction
    assert [T.state(k) for k in T.initial] == [("r5", "base")] and T.label(int(T.initial[0])) == "base"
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
    with pytest.raises(InputError, match="not enabled"):
        T.post(("r1", "rwd1"), ("r2", "r3"))
    with pytest.raises(InputError, match="not a state"):
        T.enabled(("r1", "dmg1"))


def test_transition_system_is_a_transition_structure(paper):
    T = paper.ts
    # the shared successor sets expand to exactly what post() gives, slot by slot
    assert T.number_of_slots == sum(len(T.enabled(q)) for q in T.states)
    for k, q in enumerate(T.states):
        for s, a in zip(T.slots(k), T.enabled(q)):
            assert T.action(T.slot_action[s]) == a
            assert T.slot_weight[s] == T.weight(a)
            expect = [T.state_index[q2] for q2 in T.post(q, a)]
            assert T.successors(s).tolist() == expect
            assert T.succ[T.succ_ptr[s] : T.succ_ptr[s + 1]].tolist() == expect
    assert len(T.succ) == T.number_of_transitions == 62
    assert T.model == "nondeterministic" and T.succ_prob is None and T.initial_prob is None


class _Region:
    """A region with the probabilistic fields (duck-typed; ``kind`` derived as the library does)."""

    kind = property(Region.kind.fget)

    def __init__(self, rid, props, probabilities=None):
        self.id, self.properties, self.probabilities = rid, tuple(props), probabilities


class _Env:
    """An environment with the probabilistic fields (duck-typed; ``model`` derived as the library does)."""

    def __init__(self, regions, initial, model=None):
        self.regions, self.initial_region = tuple(regions), initial
        self._model = model
        self.region_ids = tuple(r.id for r in self.regions)
        self.properties = tuple(dict.fromkeys(p for r in self.regions for p in r.properties))
        self.satisfaction = tuple((r.id, p) for r in self.regions for p in r.properties)

    @property
    def model(self):
        """As given, else derived as ``Environment.model`` derives it."""
        return self._model or Environment.model.fget(self)


def _mixed_env(model=None):
    from fractions import Fraction

    regions = [
        _Region("s", ["base"]),
        _Region("a", ["g", "x"], (Fraction(7, 10), Fraction(3, 10))),
        _Region("b", ["g", "x", "y"]),
        _Region("c", ["x", "y"], (Fraction(1, 3), Fraction(2, 3))),
    ]
    E = nx.Graph()
    E.add_weighted_edges_from([("s", "a", 1.0), ("s", "b", 2.0), ("a", "b", 1.5), ("b", "c", 1.0), ("a", "c", 3.0)])
    return _Env(regions, "c", model), E


def test_probabilities_of_T_and_P_come_from_the_environment():
    env, E = _mixed_env()
    T = transition_system(env, E)
    assert T.model == "game"  # one probabilistic and one adversarial region
    nan = math.nan
    assert np.allclose(T.state_prob, [1.0, 0.7, 0.3, nan, nan, nan, 1 / 3, 2 / 3], equal_nan=True)
    assert np.allclose(T.initial_prob, [1 / 3, 2 / 3]) and [T.state(k) for k in T.initial] == [("c", "x"), ("c", "y")]
    A = fsa_from_formula("F (g & F y)", props=T.props)
    P = product(T, A)
    assert np.allclose(P.initial_prob, T.initial_prob)
    # every product successor carries the probability of its T component; they sum to 1
    assert len(P.succ_prob) == len(P.succ) == P.number_of_transitions
    assert np.allclose(P.succ_prob, T.state_prob[P.state_ts[P.succ]], equal_nan=True)
    for s in range(P.number_of_slots):
        p = P.succ_prob[P.succ_ptr[s] : P.succ_ptr[s + 1]]
        assert np.isnan(p).all() or math.isclose(p.sum(), 1.0)
    # the same product, edge by edge and with probabilities, as the networkx construction
    G = product_networkx(T, A)
    def p(x):
        return None if x is None else "adversary" if math.isnan(x) else round(float(x), 12)

    flat = {(P.state(k), P.action(s), P.state(int(k2)), p(pr))
            for k in range(P.number_of_states) for s in P.slots(k)
            for k2, pr in zip(P.post(s), P.probabilities(s))}
    ref = {(q, d["action"], q2, p(d["prob"])) for q, q2, d in G.edges(data=True)}
    assert flat == ref
    # an MDP when no region is adversarial; nondeterministic when the model says so
    assert transition_system(_Env(env.regions[:2] + env.regions[3:], "c"), E.subgraph(["s", "a", "c"])).model == "mdp"
    assert transition_system(_Env(env.regions, "c", "nondeterministic"), E).succ_prob is None


def test_the_probabilistic_surveillance_map_gives_the_same_product_with_probabilities(paper):
    env = load_environment(DATA / "surveillance_probabilistic.yaml")
    T = transition_system(env, paper.graph)
    assert T.model == "mdp" and T.states == paper.ts.states
    assert np.allclose(T.state_prob, [0.7, 0.3, 0.25, 0.25, 0.5, 1, 0.8, 0.2, 1])
    P, Q = product(T, paper.fsa), paper.product  # the same construction with and without probabilities
    for name in ("slot_ptr", "slot_action", "slot_weight", "slot_set", "set_ptr", "set_succ", "state_ts", "state_fsa", "initial"):
        assert np.array_equal(getattr(P, name), getattr(Q, name)), name
    assert (P.number_of_states, P.number_of_transitions) == (60, 409) and Q.succ_prob is None
    sums = np.add.reduceat(P.succ_prob, P.succ_ptr[:-1])
    assert np.allclose(sums, 1.0) and np.allclose(P.initial_prob, [1.0])
    # the worst case over the supports is the paper's
    assert value_iteration(P).worst_case == paper.policy.worst_case


def _team_of_two(T):
    """Two quadrotors on the same ``T``, moving together: a state is a pair of T
    states, a slot a pair of actions (weight: the total distance), its successor
    set the pairs of successors, its letter the properties both sense."""
    from dataclasses import dataclass

    from quadlab.structure import TransitionStructure

    @dataclass(frozen=True, eq=False, kw_only=True)
    class Team(TransitionStructure):
        states: tuple
        state_letters: tuple
        initial: np.ndarray
        initial_prob: None
        pairs: tuple

        def action(self, a):
            (r1, s1), (r2, s2) = self.pairs[a]
            return (f"{r1}+{r2}", f"{s1}+{s2}")

    n, m = len(T.states), T.number_of_sets
    slot_ptr, acts, weight, sets, pairs = [0], [], [], [], []
    for t1 in range(n):
        for t2 in range(n):
            for s1 in T.slots(t1):
                for s2 in T.slots(t2):
                    acts.append(len(pairs))
                    pairs.append((T.action(T.slot_action[s1]), T.action(T.slot_action[s2])))
                    weight.append(T.slot_weight[s1] + T.slot_weight[s2])
                    sets.append(T.slot_set[s1] * m + T.slot_set[s2])
            slot_ptr.append(len(acts))
    set_ptr, members = [0], []
    for j1 in range(m):
        for j2 in range(m):
            members += [a * n + b for a in T.set_succ[T.set_ptr[j1] : T.set_ptr[j1 + 1]] for b in T.set_succ[T.set_ptr[j2] : T.set_ptr[j2 + 1]]]
            set_ptr.append(len(members))
    init = [a * n + b for a in T.initial for b in T.initial]
    return Team(slot_ptr=np.array(slot_ptr), slot_action=np.array(acts, dtype=np.int32), slot_weight=np.array(weight),
                slot_set=np.array(sets, dtype=np.int32), set_ptr=np.array(set_ptr), set_succ=np.array(members, dtype=np.int32),
                states=tuple((T.states[a], T.states[b]) for a in range(n) for b in range(n)),
                state_letters=tuple(frozenset({T.states[a][1], T.states[b][1]}) for a in range(n) for b in range(n)),
                initial=np.array(init), initial_prob=None, pairs=tuple(pairs))


def test_a_team_of_two_is_another_use_of_the_same_product(paper):
    team = _team_of_two(paper.ts)
    A = fsa_from_formula("F rwd3 & (!dmg1 U rwd3) & F (rwd1 | rwd2)", props=paper.ts.props, alphabet="powerset")
    P = product(team, A)
    # the product, searched breadth first straight from the team's definition
    start = [(q, A.step(A.initial, team.state_letters[q])) for q in team.initial.tolist()]
    seen, todo, edges = set(start), list(start), set()
    while todo:
        q, qa = todo.pop()
        for s in team.slots(q):
            for q2 in team.successors(s).tolist():
                nxt = (q2, A.step(qa, team.state_letters[q2]))
                edges.add(((q, qa), int(team.slot_action[s]), nxt))
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
    flat = {((int(P.state_ts[k]), int(P.state_fsa[k])), int(P.slot_action[s]), (int(P.state_ts[k2]), int(P.state_fsa[k2])))
            for k in range(P.number_of_states) for s in P.slots(k) for k2 in P.post(s)}
    assert flat == edges and P.number_of_states == len(seen)
    vi, ex = value_iteration(P), solve_exact(P)
    _assert_same_values(vi.values, ex.values)
    assert vi.realizable and P.action(int(vi.slot[P.initial[0]]))[0] == "r5+r5"


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda E: E.add_edge("r1", "elsewhere", weight=1.0), "node 'elsewhere' that is not a region"),
        (lambda E: E.edges["r1", "r2"].pop("weight"), r"edge \('r1', 'r2'\) of E has no numeric 'weight'"),
        (lambda E: E.add_edge("r1", "r2", weight="far"), "no numeric 'weight'"),
        (lambda E: E.add_edge("r1", "r2", weight=-1.0), "weights must be positive and finite"),
        (lambda E: E.add_edge("r1", "r2", weight=math.nan), "weights must be positive and finite"),
        (lambda E: E.add_edge("r1", "r1", weight=1.0), "self-loop at 'r1'"),
    ],
)
def test_a_graph_that_does_not_fit_the_environment_is_refused(paper, edit, message):
    E = paper.graph.copy()
    edit(E)
    with pytest.raises(InputError, match=message):
        transition_system(paper.environment, E)
    with pytest.raises(InputError, match="must be a networkx graph"):
        transition_system(paper.environment, {"r1": ["r2"]})


@pytest.mark.parametrize("kwargs", [{"thr": math.nan}, {"thr": -1.0}, {"thr": math.inf}, {"thr": "0"},
                                    {"max_iterations": 0}, {"max_iterations": 2.5}, {"max_iterations": True}])
def test_value_iteration_checks_its_arguments(paper, kwargs):
    with pytest.raises(InputError, match=next(iter(kwargs))):
        value_iteration(paper.product, **kwargs)
    if "thr" in kwargs:
        with pytest.raises(InputError, match="thr"):
            synthesize(PAPER, **kwargs)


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


def _grid_instance(side, complete, seed=0):
    """A side x side grid of regions (2 or 3 properties each, goals g1, g2 at one
    region each), with E the 4-neighbour grid or complete (Euclidean weights)."""
    from shapely.geometry import box

    from quadlab.environment.definition import Environment, Region, Robot

    rng = np.random.default_rng(seed)
    regions = []
    for k in range(side * side):
        x, y = k % side, k // side
        props = ("base",) if k == 0 else ("g1",) if k == side * side - 1 else ("g2",) if k == side else tuple(
            rng.choice(["a", "d", "g1", "g2"], size=int(rng.integers(2, 4)), replace=False).tolist())
        regions.append(Region(f"c{k}", box(x + 0.3, y + 0.3, x + 0.7, y + 0.7), props, (x + 0.5, y + 0.5)))
    env = Environment("grid", box(0, 0, side, side), tuple(regions), (), Robot(0.05, 0.0), "c0")
    E = nx.Graph()
    for i, a in enumerate(regions):
        for _j, b in enumerate(regions[i + 1 :], i + 1):
            near = abs(a.center[0] - b.center[0]) + abs(a.center[1] - b.center[1]) == 1
            if complete or near:
                E.add_edge(a.id, b.id, weight=float(np.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1])))
    return env, E


def _plain_value_iteration(P):
    """The paper's sweeps as written, over the transitions expanded per slot: every
    state every sweep, V^k = min_a (w + max V^{k-1}[Post]), mu^k = the first slot
    within TIE of that minimum."""
    from quadlab.objectives.minmax import TIE

    V = np.where(P.final, 0.0, np.inf)
    owner = np.repeat(np.arange(P.number_of_states), np.diff(P.slot_ptr))
    for k in range(1, P.number_of_states + 2):  # noqa: B007 (k is returned)
        J = P.slot_weight + np.maximum.reduceat(V[P.succ], P.succ_ptr[:-1])
        best = np.full(P.number_of_states, np.inf)
        np.minimum.at(best, owner, J)
        best[P.final] = 0.0
        done = np.array_equal(best, V)
        V = best
        if done:
            break
    mu = np.full(P.number_of_states, -1)
    for q in range(P.number_of_states):
        if not P.final[q] and P.slot_ptr[q + 1] > P.slot_ptr[q]:
            mu[q] = P.slot_ptr[q] + np.flatnonzero(J[P.slots(q)] <= V[q] + TIE)[0]
    return V, mu, k


def _arrays(P):
    return [P.slot_ptr, P.slot_action, P.slot_weight, P.slot_set, P.set_ptr, P.set_succ, P.state_ts, P.state_fsa,
            P.initial, P.final, P.slot_class]


@pytest.mark.parametrize("complete", [False, True], ids=["grid E", "complete E"])
def test_every_path_of_the_product_and_value_iteration_gives_the_plain_algorithms_answer(monkeypatch, complete):
    import importlib

    policy_module = importlib.import_module("quadlab.objectives.minmax")
    product_module = importlib.import_module("quadlab.product")  # (quadlab.product is also the function)

    env, E = _grid_instance(5, complete)
    T = transition_system(env, E)
    A = fsa_from_formula("F (g1 & F g2) & (!d U g2)", props=T.props)
    P = product(T, A)
    # the successor sets expand to the networkx construction, edge by edge
    G = product_networkx(T, A)
    assert _edge_set_flat(P) == _edge_set_nx(G) and P.number_of_transitions == G.number_of_edges()
    # states of one slot class have the same slots (as blocks), and the class is (T class, q_A)
    reps, of = P.class_representatives
    for k in range(P.number_of_states):
        r = reps[of[k]]
        assert P.slot_class[k] == P.slot_class[r] and P.state_fsa[k] == P.state_fsa[r]
        assert T.state_region[P.state_ts[k]] == T.state_region[P.state_ts[r]]
        for a in (P.slot_action, P.slot_weight, P.slot_set):
            assert (a[P.slot_ptr[k] : P.slot_ptr[k + 1]] == a[P.slot_ptr[r] : P.slot_ptr[r + 1]]).all()
    # block copies, slot-by-slot gathers, tiny chunks and the sorted (not dense) index build the same arrays
    for block, chunk, dense in [(0, 1 << 19, 10**8), (10**9, 1 << 19, 10**8), (10**9, 7, 0), (0, 7, 0)]:
        monkeypatch.setattr(product_module, "BLOCK_DEGREE", block)
        monkeypatch.setattr(product_module, "CHUNK_SLOTS", chunk)
        monkeypatch.setattr(product_module, "DENSE_KEYS", dense)
        Q = product(T, A)
        assert all((x == y).all() for x, y in zip(_arrays(P), _arrays(Q)))
    # value iteration on each of its paths equals the plain algorithm (values, policy, sweeps)
    V, _, _ = value_iteration_networkx(G)
    _assert_same_values(np.array([V[P.state(k)] for k in range(P.number_of_states)]), solve_exact(P).values)
    plain, mu, iters = _plain_value_iteration(P)
    for index_after, chunk in [(None, 1 << 19), (1, 1 << 19), (1, 5), (10**9, 5)]:
        monkeypatch.setattr(policy_module, "INDEX_AFTER", index_after)
        monkeypatch.setattr(policy_module, "CHUNK_SLOTS", chunk)
        vi = value_iteration(P)
        assert np.array_equal(vi.values, plain)  # the same floating-point numbers
        assert vi.iterations == iters
        assert np.array_equal(vi.slot, mu)
    assert vi.realizable and vi.iterations >= (3 if complete else 8)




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
    plain, mu, sweeps = _plain_value_iteration(P)
    assert np.array_equal(vi.values, plain) and np.array_equal(vi.slot, mu) and vi.iterations == sweeps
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
