"""A team of quadrotors as one labelled transition structure.

The team moves in synchronous *rounds*: in each, every vehicle flies one edge of
``E`` or holds, and at least one flies.  A vehicle that arrives observes its
region's property (chosen by the environment, as in ``T``); one that holds
observes nothing new; at time 0 every vehicle observes its initial region.  The
mission reads one letter per round: the set of its atoms that hold, where ``p``
holds when some vehicle observed ``p`` and ``p@q1`` when vehicle ``q1`` did.

Safety between vehicles (a joint move breaking one is not an action):

1. no two vehicles share a region at the start or at the end of a round;
2. no two vehicles fly one edge in opposite directions;
3. no two legs of the round come closer than ``team_separation`` metres along
   their paths in ``E``, and no leg comes closer than that to the centre of a
   vehicle that holds (conservative: independent of timing; ``0`` turns rule 3 off).

All three are a property of a *pair of options* (an option is "hold at r" or
"fly the edge (r, s)"), so they are one boolean matrix over options, computed
once (:func:`option_clashes`: shapely's STRtree and exact distances), and a joint
move is safe iff no pair of its options clashes.

The structure (a :class:`quadlab.structure.TransitionStructure`):

* a *state* is ``(positions, letter)``: where each vehicle is and the letter
  (a bit mask over the mission's atoms, bit ``i`` = ``atoms[i]``, which is the
  powerset alphabet's order) observed in the round that led there.  The letter
  is all the product needs of the observations: what comes next depends only on
  the positions and the automaton state, so states that show the same letter
  are lumped (exactly: a bisimulation, probabilities summed);
* the slot class of a state is its positions; its slots are the safe joint
  moves, with weight the sum of the legs (``total-distance``) or the longest
  leg (``makespan``);
* a successor set is named by the target positions and which vehicles moved;
  its members are the letters the environment can show, with, on an mdp file,
  their probabilities (independent per visit).

**Game files** (some regions adversarial, some probabilistic).  For the worst
case every set is the adversary's, as above.  For the stochastic objectives
(``chance=True``) a round is *chance first, then the adversary*: chance draws
the probabilistic arrivals' observations (independently per vehicle), then the
adversary, seeing them, picks the adversarial arrivals' (the conservative order
for the controller: the guarantee holds whatever the adversary learns).  A
round whose arrivals are all of one kind is one set of that kind; a round with
both leads by chance to *intermediate* states, one per chance draw, each with
one slot of weight 0 and no joint move whose set is the adversary's choice of
the round's letter.  They carry no letter (``silent``): the product keeps the
automaton state there, so the generic solvers read ``E_chance[min_adversary]``
(or ``max``) with no second solver.  The initial observations are such a round too.

**Symmetry.**  When the mission names no vehicle (only anonymous atoms), the
vehicles are interchangeable: the robot, the costs, the safety rules and the
letters do not depend on which vehicle is where.  Positions are then kept as a
sorted tuple (a multiset: vehicle ``i`` of a state is the one on its ``i``-th
region in file order), which divides the joint positions by ``n!``; the team
control automaton (:mod:`quadlab.controller.team_control`) tracks which real
vehicle stands on which sorted place.  Values are those of the full structure
(the quotient by the permutation group is a bisimulation); the tests check it.

Examples
--------
>>> from quadlab import load_environment, environment_graph
>>> from quadlab.environment.team_fields import Vehicle
>>> env = load_environment("data/surveillance.yaml")
>>> S = team_structure(env, environment_graph(env), (Vehicle("q1", "r5"), Vehicle("q2", "r3")), ("rwd1", "rwd3", "base"))
>>> S.symmetric, S.number_of_classes, S.number_of_states
(True, 10, 29)
>>> S.action(int(S.slot_action[0]))  # place 0 is the vehicle on r3 (file order), place 1 the one on r5
(('r3', None), ('r5', 'r1'))
>>> S.initial.tolist(), S.positions(int(S.initial[0])), S.label(int(S.initial[0]))  # the initial observations
([2], ('r3', 'r5'), 'rwd3 & base')
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import networkx as nx
import numpy as np
import shapely

from quadlab.abstraction.environment_graph import edge_path
from quadlab.environment.team_fields import COSTS, Vehicle, default_separation
from quadlab.errors import InputError
from quadlab.product import _KeyIndex
from quadlab.structure import INDEX, TransitionStructure, ranges

__all__ = ["MAX_TEAM_SLOTS", "TeamStructure", "TeamTooLarge", "option_clashes", "team_options", "team_structure"]

#: Refuse, before building, a team whose joint moves (positions x moves, estimated
#: from the graph's degrees) exceed this; the estimate is an upper bound.
MAX_TEAM_SLOTS = 200_000_000


class TeamTooLarge(InputError):
    """The team's joint structure would exceed :data:`MAX_TEAM_SLOTS` (one line, before any work)."""


@dataclass(frozen=True)
class Options:
    """Per region, its options: first "hold", then the edges of ``E`` by target in file order."""

    ptr: np.ndarray  # the options of region r are ptr[r] .. ptr[r+1]-1
    src: np.ndarray
    tgt: np.ndarray  # = src for "hold"
    length: np.ndarray  # 0 for "hold"

    @property
    def hold(self) -> np.ndarray:
        return self.src == self.tgt


def team_options(E: nx.Graph, regions: tuple[str, ...]) -> Options:
    """The options of every region of ``E`` (see :class:`Options`)."""
    index = {r: k for k, r in enumerate(regions)}
    src, tgt, length, ptr = [], [], [], [0]
    for k, r in enumerate(regions):
        nbrs = sorted(index[s] for s in E.adj[r]) if r in E else []
        src += [k] * (len(nbrs) + 1)
        tgt += [k, *nbrs]
        length += [0.0, *(float(E.adj[r][regions[s]]["weight"]) for s in nbrs)]
        ptr.append(len(src))
    return Options(np.array(ptr, np.int64), np.array(src, np.int64), np.array(tgt, np.int64), np.array(length))


def option_clashes(env, E: nx.Graph, regions: tuple[str, ...], opts: Options, separation: float) -> np.ndarray:
    """``clash[a, b]``: options ``a`` and ``b`` of two vehicles (on different regions)
    cannot be taken in one round: same end region (rule 1), an edge flown both ways
    (rule 2), or, with ``separation > 0``, two legs, or a leg and a holding
    vehicle's centre, closer than ``separation`` (rule 3)."""
    same_end = opts.tgt[:, None] == opts.tgt[None, :]
    swap = (opts.tgt[:, None] == opts.src[None, :]) & (opts.src[:, None] == opts.tgt[None, :]) & ~opts.hold[:, None]
    clash = same_end | swap
    if separation > 0:
        centres = {r.id: r.center for r in env.regions}
        geoms = np.array([shapely.Point(centres[regions[s]]) if s == t else shapely.LineString(edge_path(E, regions[s], regions[t]))
                          for s, t in zip(opts.src.tolist(), opts.tgt.tolist())], dtype=object)
        a, b = shapely.STRtree(geoms).query(geoms, predicate="dwithin", distance=separation)
        close = shapely.distance(geoms[a], geoms[b]) < separation
        a, b = a[close], b[close]
        legs = ~(opts.hold[a] & opts.hold[b])  # two holding vehicles stand on their own regions
        clash[a[legs], b[legs]] = True
    return clash


@dataclass(frozen=True, eq=False, kw_only=True)
class TeamStructure(TransitionStructure):
    """The team's labelled structure (see the module's docstring).

    Attributes
    ----------
    vehicles : the team's names, in order.
    regions : region ids in file order.
    atoms : the mission's atoms; bit ``i`` of a letter is ``atoms[i]``.
    cost : ``"total-distance"`` or ``"makespan"``.
    symmetric : whether positions are sorted (the vehicles are interchangeable).
    class_pos : per slot class, the region of each (sorted) place.
    state_letter : per state, its letter as a bit mask.
    move_opt : per action, the option of each (sorted) place.
    options : :class:`Options`.

    From :class:`~quadlab.structure.TransitionStructure`: ``initial`` (the states of
    the initial observations, indices) and ``initial_prob`` (on an mdp file, the
    probability of each); ``state(k)`` is ``(positions, letter)``, ``label(k)`` the letter.
    """

    vehicles: tuple[str, ...]
    regions: tuple[str, ...]
    atoms: tuple[str, ...]
    cost: str
    separation: float
    symmetric: bool
    model: str
    class_pos: np.ndarray = field(repr=False)
    state_letter: np.ndarray = field(repr=False)
    move_opt: np.ndarray = field(repr=False)
    options: Options = field(repr=False)
    #: per vehicle (file order), its place in the initial state's sorted positions
    initial_place: tuple[int, ...] = ()
    #: per region id, the properties it may show
    region_properties: dict = field(default_factory=dict, repr=False)
    #: per letter mask, the mask kept for it (letters the automaton cannot tell apart are one), or None
    letter_class: np.ndarray | None = field(default=None, repr=False)
    #: per state, whether it is a round's intermediate node (chance has drawn, the adversary picks next; it
    #: carries no letter: the product keeps the automaton state), or None: there is none
    silent: np.ndarray | None = field(default=None, repr=False)
    #: the regions whose property the adversary picks when chance is kept (:func:`_game_structure`)
    adversarial_regions: frozenset = frozenset()

    @property
    def number_of_classes(self) -> int:
        """The number of joint positions (intermediate nodes have their own slot classes, not counted)."""
        return len(self.class_pos) - (0 if self.silent is None else int(self.silent.sum()))

    def letter(self, mask: int) -> frozenset:
        """The atoms of a letter's bit mask."""
        return frozenset(a for i, a in enumerate(self.atoms) if mask >> i & 1)

    @cached_property
    def state_letters(self) -> tuple[frozenset, ...]:
        masks, inverse = np.unique(self.state_letter, return_inverse=True)
        letters = [self.letter(int(m)) for m in masks]
        return tuple(letters[i] for i in inverse.reshape(-1).tolist())

    def representative(self, mask: int) -> int:
        """The letter the structure keeps for the letter ``mask`` (see ``letter_class``)."""
        classes = self.letter_class
        return mask if classes is None else int(classes[mask])

    def positions(self, k: int) -> tuple[str, ...]:
        """The regions of state ``k``'s (sorted) places."""
        cls = self.slot_class
        assert cls is not None  # (a team structure always has its classes: the positions)
        return tuple(self.regions[r] for r in self.class_pos[cls[k]].tolist())

    @property
    def states(self):
        """Lazily, state ``k`` as ``(positions, letter)`` (for ``ProductAutomaton.state``)."""
        return _States(self)

    def state(self, k: int) -> tuple[tuple[str, ...], frozenset]:
        """State ``k`` as ``(positions, letter)``: the regions of its (sorted) places and the atoms that hold."""
        return self.positions(int(k)), self.state_letters[int(k)]

    def label(self, k: int) -> str:
        """The letter shown in state ``k``: its atoms in the mission's order, ``&``-joined (``""``: none)."""
        shown = self.state_letters[int(k)]
        return " & ".join(a for a in self.atoms if a in shown)

    def action(self, a: int) -> tuple[tuple[str, str | None], ...]:
        """Joint move ``a``: per (sorted) place, ``(from, to)`` or ``(from, None)`` for hold;
        ``()`` for -1, the slot of an intermediate node (no move)."""
        if a < 0:
            return ()
        o = self.options
        out = []
        for k in self.move_opt[a].tolist():
            s, t = int(o.src[k]), int(o.tgt[k])
            out.append((self.regions[s], None if s == t else self.regions[t]))
        return tuple(out)


class _States:
    def __init__(self, S: TeamStructure):
        self.S = S

    def __len__(self) -> int:
        return self.S.number_of_states

    def __getitem__(self, k):
        return self.S.state(k)


def _contributions(env, regions, vehicles, atoms):
    """Per region: its properties' probabilities (NaN: adversarial) and, per vehicle,
    the letter bits each property sets."""
    index = {a: i for i, a in enumerate(atoms)}
    ptr, prob, bits = [0], [], []
    for r in env.regions:
        n = len(r.properties)
        probs = r.probabilities if r.probabilities is not None else ([1] if n == 1 else [np.nan] * n)
        prob += [float(p) for p in probs]
        for p in r.properties:
            row = []
            for v in vehicles:
                b = (1 << index[p]) if p in index else 0
                b |= (1 << index[f"{p}@{v}"]) if f"{p}@{v}" in index else 0
                row.append(b)
            bits.append(row)
        ptr.append(ptr[-1] + n)
    return np.array(ptr, np.int64), np.array(prob), np.array(bits, np.int64).reshape(-1, len(vehicles))


def _check_size(opts: Options, n_regions: int, n: int, symmetric: bool) -> None:
    from math import comb, perm

    places = comb(n_regions, n) if symmetric else perm(n_regions, n)
    moves = float(np.mean(np.diff(opts.ptr))) ** n if n_regions else 0.0
    if places * moves > MAX_TEAM_SLOTS:
        raise TeamTooLarge(f"a team of {n} on {n_regions} regions has about {places * moves:.3g} joint moves "
                           f"(limit {MAX_TEAM_SLOTS:g}); keep fewer neighbours with graph: {{neighbours: k}}")


def _expand(F: np.ndarray, opts: Options, clash: np.ndarray):
    """For positions ``F`` (m x n): the safe joint moves, as (row of F, options m' x n)."""
    m, n = F.shape
    row = np.arange(m)
    choice = np.zeros((m, 0), np.int64)
    nopt = np.diff(opts.ptr)
    for i in range(n):
        reg = F[row, i]
        cnt = nopt[reg]
        new = ranges(opts.ptr[reg], cnt)
        row = np.repeat(row, cnt)
        choice = np.concatenate([np.repeat(choice, cnt, axis=0), new[:, None]], axis=1)
        ok = np.ones(len(row), bool)
        for j in range(i):
            ok &= ~clash[choice[:, j], new]
        row, choice = row[ok], choice[ok]
    flies = ~opts.hold[choice].all(axis=1)
    return row[flies], choice[flies]


def team_structure(env, E: nx.Graph, vehicles: tuple[Vehicle, ...], atoms: tuple[str, ...], *,
                   separation: float | None = None, cost: str = "total-distance",
                   symmetric: bool | None = None, fsa=None, chance: bool = False) -> TeamStructure:
    """The team's structure for a mission over ``atoms`` (see the module's docstring).

    ``symmetric``: sort positions (default: whenever no atom names a vehicle).
    ``fsa``: the mission's automaton over the powerset of ``atoms``; letters it
    cannot tell apart (equal columns of its table) are then kept as one, the
    smallest (exact: the product's successors depend only on the automaton's step).
    ``chance``: on a game file, keep the probabilistic regions' probabilities
    (for the stochastic objectives): a round is chance first, then the adversary
    (:func:`_game_sets`); without it a game file's sets are all the adversary's.
    Refuses (:class:`TeamTooLarge`) from the graph's degrees before building.
    """
    if cost not in COSTS:
        raise InputError(f"cost: expected one of {', '.join(COSTS)}, got {cost!r}")
    regions = env.region_ids
    names = tuple(v.name for v in vehicles)
    n, R = len(vehicles), len(regions)
    if symmetric is None:
        symmetric = not any("@" in a for a in atoms)
    sep = default_separation(env.robot) if separation is None else float(separation)
    opts = team_options(E, regions)
    _check_size(opts, R, n, symmetric)
    clash = option_clashes(env, E, regions, opts, sep)
    rindex = {r: k for k, r in enumerate(regions)}
    start = np.array([rindex[v.initial_region] for v in vehicles], np.int64)
    place = np.argsort(np.argsort(start)) if symmetric else np.arange(n)  # vehicle -> its sorted place
    base = R ** np.arange(n, dtype=np.int64)

    classes = _KeyIndex(R**n)
    init_pos = np.sort(start) if symmetric else start
    classes.add_new(np.array([init_pos @ base]))
    frontier = init_pos[None, :]
    deg, moves, weights, set_keys = [], [], [], []
    while len(frontier):
        row, choice = _expand(frontier, opts, clash)
        deg.append(np.bincount(row, minlength=len(frontier)))
        moves.append(choice)
        leg = opts.length[choice]
        weights.append(leg.sum(axis=1) if cost == "total-distance" else leg.max(axis=1))
        tgt = opts.tgt[choice]
        moved = ~opts.hold[choice]
        if symmetric:
            order = np.argsort(tgt, axis=1, kind="stable")
            tgt = np.take_along_axis(tgt, order, 1)
            moved = np.take_along_axis(moved, order, 1)
        code = tgt @ base
        set_keys.append(code * (1 << n) + moved @ (1 << np.arange(n, dtype=np.int64)))
        before = classes.size
        ids = classes.add_new(code)
        new = np.flatnonzero(ids >= before)
        firsts = new[np.unique(ids[new], return_index=True)[1]]
        frontier = tgt[firsts]
    class_codes = np.zeros(classes.size, np.int64)
    all_keys = np.concatenate(set_keys)
    class_deg = np.concatenate(deg)
    move_opt = np.concatenate(moves)
    move_w = np.concatenate(weights)
    # codes of the classes, in id order
    known = np.unique(np.concatenate([[init_pos @ base], all_keys >> n]))
    class_codes[classes.lookup(known)] = known
    class_pos = (class_codes[:, None] // base) % R

    uniq, move_set = np.unique(all_keys, return_inverse=True)
    cptr, cprob, cbits = _contributions(env, regions, names, atoms)
    nbits = max(len(atoms), 1)
    set_class = classes.lookup(uniq >> n).astype(np.int64)
    set_moved = (uniq[:, None] >> np.arange(n)) & 1
    columns = np.zeros(n, np.int64) if symmetric else np.arange(n)  # whose letter bits place i sets
    L = 1 << nbits
    letter_class = _letter_classes(fsa, atoms)
    probabilistic = env.model == "mdp"
    common = dict(vehicles=names, regions=regions, atoms=tuple(atoms), cost=cost, separation=sep, symmetric=symmetric,
                  model=env.model, move_opt=move_opt, options=opts, initial_place=tuple(int(p) for p in place),
                  region_properties={r.id: r.properties for r in env.regions}, letter_class=letter_class)
    if chance and env.model == "game":
        return _game_structure(class_pos, class_deg, move_w, move_set.reshape(-1), set_class,
                               set_moved.astype(bool), (cptr, cprob, cbits, columns), L, common)
    mem_set, mem_letter, mem_prob = _letters(class_pos[set_class], set_moved.astype(bool), cptr, cprob, cbits, columns)
    # the initial observations: every vehicle observes its initial region
    _, i_letter, i_prob = _letters(class_pos[[0]], np.ones((1, n), bool), cptr, cprob, cbits, columns)
    if letter_class is not None:
        mem_letter, i_letter = letter_class[mem_letter], letter_class[i_letter]
        mem_set, mem_letter, mem_prob = _merge(mem_set, mem_letter, mem_prob)
        _, i_letter, i_prob = _merge(np.zeros(len(i_letter), np.int64), i_letter, i_prob)
    state_keys = np.unique(np.concatenate([set_class[mem_set] * L + mem_letter, i_letter]))
    state_class = (state_keys // L).astype(INDEX)
    slot_ptr, slot_action = _state_slots(class_deg, state_class)
    set_ptr = np.zeros(len(uniq) + 1, np.int64)
    np.cumsum(np.bincount(mem_set, minlength=len(uniq)), out=set_ptr[1:])
    set_succ = np.searchsorted(state_keys, set_class[mem_set] * L + mem_letter).astype(INDEX)
    init_index = np.searchsorted(state_keys, i_letter).astype(INDEX)
    return TeamStructure(
        slot_ptr=slot_ptr,
        slot_action=slot_action,
        slot_weight=move_w[slot_action],
        slot_set=move_set.reshape(-1).astype(INDEX)[slot_action],
        set_ptr=set_ptr,
        set_succ=set_succ,
        set_prob=mem_prob if probabilistic else None,
        slot_class=state_class,
        class_pos=class_pos,
        state_letter=state_keys % L,
        initial=init_index,
        initial_prob=i_prob if probabilistic else None,
        **common,
    )


@dataclass(frozen=True)
class _Outcomes:
    """Per row (a round: its positions and which places moved), chance first, then the adversary:
    the direct members (``d_*``: rows of one kind) and, for rows of both kinds, the chance draws
    ``inter`` (entries of ``c_*``: one intermediate state each) with the adversary's letters ``i_*``."""

    mixed: np.ndarray  # per row: both kinds
    c_row: np.ndarray  # the chance draws: their row, raw letter bits and probability
    c_bits: np.ndarray
    c_prob: np.ndarray
    d_row: np.ndarray  # the direct members: row, letter, probability (NaN: the adversary's)
    d_letter: np.ndarray
    d_prob: np.ndarray
    inter: np.ndarray  # the chance draws of mixed rows
    i_id: np.ndarray  # the adversary's letters after each: its intermediate, the letter
    i_letter: np.ndarray


def _chance_then_adversary(pos, moved, contrib, adv_region, letter_class) -> _Outcomes:
    """The outcomes of each round (see :class:`_Outcomes`); letters merged by ``letter_class``."""
    cptr, cprob, cbits, columns = contrib
    rows = len(pos)
    adv = moved & adv_region[pos]
    c_row, c_bits, c_prob = _letters(pos, moved & ~adv, cptr, cprob, cbits, columns)
    a_row, a_bits, _ = _letters(pos, adv, cptr, cprob, cbits, columns)
    n_c, n_a = np.bincount(c_row, minlength=rows), np.bincount(a_row, minlength=rows)
    a_ptr = np.zeros(rows + 1, np.int64)
    np.cumsum(n_a, out=a_ptr[1:])
    mixed = (n_c > 1) & (n_a > 1)
    ce = np.repeat(np.arange(len(c_row)), n_a[c_row])  # every (chance draw, answer) pair of every row
    letter = c_bits[ce] | a_bits[ranges(a_ptr[c_row], n_a[c_row])]
    if letter_class is not None:
        letter = letter_class[letter]
    row = c_row[ce]
    d = ~mixed[row]
    d_row, d_letter, d_prob = _merge(row[d], letter[d], np.where(n_a[row[d]] > 1, np.nan, c_prob[ce[d]]))
    inter = np.flatnonzero(mixed[c_row])
    i_of = np.full(len(c_row), -1, np.int64)
    i_of[inter] = np.arange(len(inter))
    i_id, i_letter, _ = _merge(i_of[ce[~d]], letter[~d], np.full(int((~d).sum()), np.nan))
    return _Outcomes(mixed, c_row, c_bits, c_prob, d_row, d_letter, d_prob, inter, i_id, i_letter)


def _game_structure(class_pos, class_deg, move_w, move_set, set_class, set_moved, contrib, L: int,
                    common: dict) -> TeamStructure:
    """A game file's team structure with chance kept.  In a round, chance draws the
    probabilistic arrivals' observations first (independently per vehicle), then
    the adversary, seeing them, picks the adversarial arrivals'.  A round with one
    kind only is one successor set of that kind, as on a single vehicle's ``T``; a
    round with both leads by chance to *intermediate* states (``silent``: no
    letter, one slot of weight 0, no joint move: ``slot_action`` -1) whose set is
    the adversary's choice of the round's letter.  The initial observations are
    one more such round (row ``m`` below), which is not a set: its members are
    the initial states."""
    cptr, cprob = contrib[0], contrib[1]
    m, n = set_moved.shape
    row_class = np.concatenate([set_class, [0]])
    adv_region = np.isnan(cprob[cptr[:-1]]) & (np.diff(cptr) > 1)
    o = _chance_then_adversary(np.vstack([class_pos[set_class], class_pos[[0]]]),
                               np.vstack([set_moved, np.ones((1, n), bool)]), contrib, adv_region, common["letter_class"])
    i_row = o.c_row[o.inter]
    keys_d, keys_i = row_class[o.d_row] * L + o.d_letter, row_class[i_row][o.i_id] * L + o.i_letter
    state_keys = np.unique(np.concatenate([keys_d, keys_i]))
    n_reg, n_int = len(state_keys), len(o.inter)
    # successor sets: rows 0 .. m-1 (direct members, or their intermediates), then one per intermediate
    d_sel, i_sel = o.d_row < m, i_row < m
    set_of = np.concatenate([o.d_row[d_sel], i_row[i_sel], m + o.i_id])
    succ = np.concatenate([np.searchsorted(state_keys, keys_d[d_sel]), n_reg + np.flatnonzero(i_sel),
                           np.searchsorted(state_keys, keys_i)])
    drawn = o.c_prob[o.inter]
    prob = np.concatenate([o.d_prob[d_sel], drawn[i_sel], np.full(len(keys_i), np.nan)])
    order = np.argsort(set_of, kind="stable")
    set_ptr = np.zeros(m + n_int + 1, np.int64)
    np.cumsum(np.bincount(set_of, minlength=m + n_int), out=set_ptr[1:])
    if o.mixed[m]:
        initial, initial_prob = n_reg + np.flatnonzero(~i_sel), drawn[~i_sel]
    else:
        initial, initial_prob = np.searchsorted(state_keys, keys_d[~d_sel]), o.d_prob[~d_sel]
    reg_class = state_keys // L
    slot_ptr, slot_action = _state_slots(class_deg, reg_class)
    return TeamStructure(
        slot_ptr=np.concatenate([slot_ptr, slot_ptr[-1] + 1 + np.arange(n_int)]),
        slot_action=np.concatenate([slot_action, np.full(n_int, -1)]).astype(INDEX),
        slot_weight=np.concatenate([move_w[slot_action], np.zeros(n_int)]),
        slot_set=np.concatenate([move_set[slot_action], m + np.arange(n_int)]).astype(INDEX),
        set_ptr=set_ptr,
        set_succ=succ[order].astype(INDEX),
        set_prob=prob[order],
        slot_class=np.concatenate([reg_class, len(class_pos) + np.arange(n_int)]).astype(INDEX),
        class_pos=np.vstack([class_pos, class_pos[row_class[i_row]]]),
        state_letter=np.concatenate([state_keys % L, o.c_bits[o.inter]]),
        initial=initial.astype(INDEX),
        initial_prob=initial_prob,
        silent=np.arange(n_reg + n_int) >= n_reg,
        adversarial_regions=frozenset(r for r, a in zip(common["regions"], adv_region.tolist()) if a),
        **common,
    )


def _state_slots(class_deg: np.ndarray, state_class: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(slot_ptr, slot_action)`` of states whose slots are their position class's joint moves."""
    sdeg = class_deg[state_class]
    cslot_ptr = np.zeros(len(class_deg) + 1, np.int64)
    np.cumsum(class_deg, out=cslot_ptr[1:])
    slot_ptr = np.zeros(len(state_class) + 1, np.int64)
    np.cumsum(sdeg, out=slot_ptr[1:])
    return slot_ptr, ranges(cslot_ptr[state_class], sdeg, dtype=INDEX)


def _letter_classes(fsa, atoms) -> np.ndarray | None:
    """Per letter mask, the smallest mask with the same column of ``fsa``'s table (None: no fsa)."""
    if fsa is None:
        return None
    if tuple(fsa.props) != tuple(atoms) or len(fsa.alphabet) != 1 << len(atoms):
        raise InputError("team_structure: the automaton must have the powerset alphabet over the atoms")
    _, first, inverse = np.unique(np.asarray(fsa.delta).T, axis=0, return_index=True, return_inverse=True)
    return first[inverse.reshape(-1)].astype(np.int64)


def _merge(row, bits, prob):
    """Sum the probabilities of equal (row, letter) entries, sorted."""
    order = np.lexsort((bits, row))
    row, bits, prob = row[order], bits[order], prob[order]
    first = np.ones(len(row), bool)
    first[1:] = (row[1:] != row[:-1]) | (bits[1:] != bits[:-1])
    starts = np.flatnonzero(first)
    return row[starts], bits[starts], np.add.reduceat(prob, starts) if len(prob) else prob


def _letters(pos, moved, cptr, cprob, cbits, columns):
    """Per successor set (its positions ``pos`` and which places ``moved``): the
    letters the environment can show, with their probabilities summed (independent
    per vehicle), sorted by (set, letter).  Place ``i`` sets the bits of vehicle
    ``columns[i]`` (under symmetry every vehicle sets the same bits).  Returns the
    (set, letter, probability) arrays."""
    m, n = pos.shape
    row = np.arange(m)
    bits = np.zeros(m, np.int64)
    prob = np.ones(m)
    nprops = np.diff(cptr)
    for i in range(n):
        reg = pos[row, i]
        mv = moved[row, i]
        cnt = np.where(mv, nprops[reg], 1)
        which = ranges(cptr[reg], cnt)
        mv2 = np.repeat(mv, cnt)
        bits = np.repeat(bits, cnt) | np.where(mv2, cbits[which, columns[i]], 0)
        prob = np.repeat(prob, cnt) * np.where(mv2, cprob[which], 1.0)
        row = np.repeat(row, cnt)
    return _merge(row, bits, prob)
