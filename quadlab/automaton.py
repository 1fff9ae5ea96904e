"""The deterministic finite state automaton of an scLTL mission (paper, Def. III.2).

Def. III.2 of Ulusoy et al. (ICRA 2013) is a deterministic FSA
``A = (Q_A, q_A^init, Sigma_A, delta_A, F_A)`` that "recognizes all and only
the finite words that satisfy" the scLTL formula; the paper obtained it from
scheck2.  This module builds the same object in pure Python + numpy with the
standard co-safe construction: the DFA of the **informative good prefixes**
(Kupferman & Vardi, "Model checking of safety properties", 2001).

Construction
------------
1. The formula is put in negation normal form and checked to be
   syntactically co-safe (:mod:`quadlab.scltl`).
2. States are formulas: the obligation left after reading a prefix.  Reading
   a letter *progresses* a formula (``prog(a U b) = prog(b) | prog(a) & (a U
   b)``, ``prog(F a) = prog(a) | F a``, ``prog(X a) = a``, literals become
   ``true``/``false``).  Formulas are kept canonical: a Boolean combination is
   a set of cubes (DNF) over interned temporal obligations and literals, with
   ``true``/``false`` absorption, idempotence, subsumption (``x | x & y =
   x``) and ``p & !p = false``.  This is the canonical form of a monotone
   Boolean function (``p`` and ``!p`` counting as separate variables), so
   the reachable state set is finite.  Progression is memoised and only
   reads the propositions a state actually looks at; for the powerset
   alphabet a state's successor function is built once as a multi-terminal
   BDD over the letter's propositions and expanded into the table row block
   by block, instead of progressing every one of the ``2^|props|`` letters.
3. The state ``true`` is accepting and absorbing, ``false`` is the rejecting
   sink; the result is complete.  It is minimised by Moore partition
   refinement (vectorised with numpy) and renumbered in BFS order from the
   initial state (state 0) over the letters in alphabet order.

Each state's label is its obligation as scLTL text, with redundant parts
dropped for display (e.g. ``F (a & F b) | F b`` is shown as ``F b``).

A finite word is accepted iff it is an informative prefix of the formula;
an infinite word satisfies the formula iff one of its prefixes is accepted.
The ``tight`` acceptance mode additionally accepts as soon as acceptance is
inevitable, whatever letters come next (:func:`make_tight`).

Alphabets
---------
``'singleton'`` (default): one letter ``{p}`` per proposition, which is what
the transition system of Def. III.1 emits (each state satisfies exactly one
property).  ``'powerset'``: all ``2^|props|`` letters, ordered by binary
counting with ``props[0]`` as the lowest bit.  Atoms of the formula that are
not in ``props`` are always false.

Examples
--------
>>> A = fsa_from_formula("F (a & F b)")
>>> A.states, A.props, A.accepting
(3, ('a', 'b'), frozenset({2}))
>>> A.accepts(["b", "a", "a", "b"]), A.accepts(["b", "a"])
(True, False)
>>> print(format_table(A))
FSA for F (a & F b)  [informative acceptance, singleton alphabet, 3 states]
state  a  b   formula
>  0   1  0   F (a & F b)
   1   1  2   F b
 * 2   2  2   true
(> initial, * accepting, x rejecting sink)
"""
from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from . import scltl
from .scltl import Formula

__all__ = [
    "FSA",
    "AcceptanceComparison",
    "fsa_from_formula",
    "minimize",
    "make_tight",
    "distinguishing_word",
    "equivalent",
    "compare_acceptance",
    "powerset_letters",
    "to_dot",
    "to_hoa",
    "to_json",
    "format_table",
]

ALPHABETS = ("singleton", "powerset")
ACCEPTANCE_MODES = ("informative", "tight")
#: Largest number of propositions accepted for the powerset alphabet (2^16 letters).
MAX_POWERSET_PROPS = 16


# ==========================================================================
# The automaton
# ==========================================================================
@dataclass(frozen=True)
class FSA:
    """A complete deterministic finite state automaton (paper, Def. III.2).

    Attributes
    ----------
    states : int
        Number of states; states are ``0 .. states-1``.
    initial : int
        The initial state (0 for automata built here).
    props : tuple of str
        Atomic propositions ``Pi``.
    alphabet : tuple of frozenset of str
        The letters ``Sigma_A`` (sets of true propositions), in column order.
    delta : numpy.ndarray of int, shape (states, len(alphabet))
        ``delta[q, j]`` is the successor of ``q`` on ``alphabet[j]``
        (read-only).
    accepting : frozenset of int
        ``F_A``.
    formula : str
        The formula the automaton was built from.
    acceptance : str
        ``'informative'`` or ``'tight'``.
    labels : tuple of str
        Progressed formula (remaining obligation) of each state, for display.

    Examples
    --------
    >>> A = fsa_from_formula("!b U a", props=["a", "b", "c"])
    >>> A.alphabet
    (frozenset({'a'}), frozenset({'b'}), frozenset({'c'}))
    >>> A.delta.tolist(), A.sink
    ([[1, 2, 0], [1, 1, 1], [2, 2, 2]], 2)
    >>> A.run(["c", "c", "a"]), A.step(0, {"b"}), A.letter_index("c")
    ([0, 0, 0, 1], 2, 2)
    """

    states: int
    initial: int
    props: tuple[str, ...]
    alphabet: tuple[frozenset[str], ...]
    delta: np.ndarray
    accepting: frozenset[int]
    formula: str
    acceptance: str
    labels: tuple[str, ...]

    def __post_init__(self):
        delta = self.delta
        # keep an array only if nobody can write to it (built here, frozen, owning its data)
        if not (isinstance(delta, np.ndarray) and delta.dtype == np.int64
                and not delta.flags.writeable and delta.base is None):
            delta = np.asarray(delta)
            if delta.size and not np.issubdtype(delta.dtype, np.integer):
                raise ValueError(f"delta must be an integer array, got dtype {delta.dtype}")
            delta = np.array(delta, dtype=np.int64)     # private copy, frozen below
        if delta.size == 0:
            delta = delta.reshape(self.states, len(self.alphabet))
        set_ = object.__setattr__
        set_(self, "states", int(self.states))
        set_(self, "initial", int(self.initial))
        set_(self, "props", tuple(self.props))
        set_(self, "alphabet", tuple(frozenset(a) for a in self.alphabet))
        set_(self, "accepting", frozenset(int(q) for q in self.accepting))
        set_(self, "labels", tuple(self.labels))
        if delta.shape != (self.states, len(self.alphabet)):
            raise ValueError(f"delta has shape {delta.shape}, expected "
                             f"{(self.states, len(self.alphabet))}")
        if delta.size and (delta.min() < 0 or delta.max() >= self.states):
            raise ValueError("delta contains a state outside 0..states-1")
        if not 0 <= self.initial < self.states:
            raise ValueError(f"initial state {self.initial} outside 0..{self.states - 1}")
        if any(not 0 <= q < self.states for q in self.accepting):
            raise ValueError("accepting contains a state outside 0..states-1")
        if len(self.labels) != self.states:
            raise ValueError("labels must have one entry per state")
        if self.acceptance not in ACCEPTANCE_MODES:
            raise ValueError(f"acceptance must be one of {ACCEPTANCE_MODES}")
        delta.setflags(write=False)
        set_(self, "delta", delta)

    # dataclass equality would compare the numpy array ambiguously
    def __eq__(self, other):
        if not isinstance(other, FSA):
            return NotImplemented
        return (self.states == other.states and self.initial == other.initial
                and self.props == other.props and self.alphabet == other.alphabet
                and self.accepting == other.accepting and self.formula == other.formula
                and self.acceptance == other.acceptance and self.labels == other.labels
                and np.array_equal(self.delta, other.delta))

    def __hash__(self):
        return hash((self.states, self.initial, self.props, self.alphabet, self.accepting,
                     self.formula, self.acceptance, self.delta.tobytes()))

    def __repr__(self):
        return (f"FSA(formula={self.formula!r}, states={self.states}, "
                f"accepting={sorted(self.accepting)}, props={self.props!r}, "
                f"alphabet={self.alphabet_kind!r} ({len(self.alphabet)} letters), "
                f"acceptance={self.acceptance!r})")

    # -- letters -------------------------------------------------------------
    @cached_property
    def _letter_map(self) -> dict[frozenset[str], int]:
        return {a: j for j, a in enumerate(self.alphabet)}

    @cached_property
    def alphabet_kind(self) -> str:
        """``'singleton'``, ``'powerset'`` or ``'custom'`` (how ``alphabet`` was made)."""
        if self.alphabet == tuple(frozenset((p,)) for p in self.props):
            return "singleton"
        if self.alphabet == powerset_letters(self.props):
            return "powerset"
        return "custom"

    def letter_index(self, letter: str | Iterable[str]) -> int:
        """Column of ``letter`` in ``delta``.

        Parameters
        ----------
        letter : frozenset, set or other collection of str, or str
            The set of true propositions; a single proposition name stands for
            the singleton letter ``{name}``.

        Raises
        ------
        ValueError
            If the letter is not in the alphabet.

        Examples
        --------
        >>> A = fsa_from_formula("F a", props=["a", "b"], alphabet="powerset")
        >>> A.letter_index(set()), A.letter_index("a"), A.letter_index({"a", "b"})
        (0, 1, 3)
        """
        key = _as_letter(letter)
        try:
            return self._letter_map[key]
        except KeyError:
            pass
        shown = "{" + ", ".join(sorted(key)) + "}"
        unknown = sorted(key - set(self.props))
        if unknown:
            why = f"unknown proposition(s) {', '.join(unknown)} (props: {', '.join(self.props)})"
        elif self.alphabet_kind == "singleton":
            why = "the singleton alphabet has exactly one true proposition per letter"
        else:
            why = "not one of the automaton's letters"
        raise ValueError(f"letter {shown} is not in the alphabet: {why}")

    def letter_text(self, j: int) -> str:
        """Short display form of letter ``j`` (``a`` for a singleton, ``{a,b}``)."""
        a = self.alphabet[j]
        if self.alphabet_kind == "singleton":
            return next(iter(a))
        return "{" + ",".join(p for p in self.props if p in a) + "}"

    # -- running -------------------------------------------------------------
    def step(self, q: int, letter: str | Iterable[str]) -> int:
        """``delta_A(q, letter)``."""
        if not 0 <= q < self.states:
            raise ValueError(f"state {q} outside 0..{self.states - 1}")
        return int(self.delta[q, self.letter_index(letter)])

    def run(self, word: Iterable) -> list[int]:
        """The run ``q^0 .. q^{l+1}`` on ``word = w^0 .. w^l`` (starts at ``initial``)."""
        if isinstance(word, str):
            raise TypeError("a word is a sequence of letters, not a string")
        q = self.initial
        run = [q]
        for a in word:
            q = int(self.delta[q, self.letter_index(a)])
            run.append(q)
        return run

    def accepts(self, word: Iterable) -> bool:
        """Whether the run on ``word`` ends in an accepting state."""
        return self.run(word)[-1] in self.accepting

    def is_accepting(self, q: int) -> bool:
        """Whether ``q`` is in ``F_A``."""
        return q in self.accepting

    @cached_property
    def sink(self) -> int | None:
        """The rejecting sink (non-accepting, every letter loops), or ``None``."""
        loops = np.all(self.delta == np.arange(self.states)[:, None], axis=1)
        for q in np.nonzero(loops)[0]:
            if int(q) not in self.accepting:
                return int(q)
        return None


def _as_letter(letter) -> frozenset[str]:
    if isinstance(letter, str):
        return frozenset((letter,))
    if isinstance(letter, frozenset):
        return letter
    try:
        return frozenset(letter)
    except TypeError:
        raise TypeError(f"a letter is a set of propositions or a proposition name, "
                        f"got {letter!r}") from None


def powerset_letters(props: Sequence[str]) -> tuple[frozenset[str], ...]:
    """All ``2^n`` letters over ``props``; letter ``j`` contains ``props[i]`` iff bit ``i`` of ``j``.

    Examples
    --------
    >>> [sorted(a) for a in powerset_letters(["a", "b"])]
    [[], ['a'], ['b'], ['a', 'b']]
    """
    props = tuple(props)
    return tuple(frozenset(p for i, p in enumerate(props) if j >> i & 1)
                 for j in range(1 << len(props)))


# ==========================================================================
# Formula progression over a canonical DNF
# ==========================================================================
# A DNF is a frozenset of cubes; a cube is a frozenset of obligation ids.
_Dnf = frozenset
_TRUE: _Dnf = frozenset({frozenset()})
_FALSE: _Dnf = frozenset()
_LIT, _NEXT, _EVENTUALLY, _UNTIL = "lit", "X", "F", "U"
_LEAF_VAR = 1 << 30           # variable index of MTBDD leaves (below every proposition)


def _absorb(cubes) -> _Dnf:
    """Drop duplicate cubes and cubes that contain a smaller one (``x | x&y = x``)."""
    if len(cubes) <= 1:
        return frozenset(cubes)
    unique = set(cubes)
    if len(unique) == 1 or len({len(c) for c in unique}) == 1:
        return frozenset(unique)                # equal sizes: no proper containment
    kept: list[frozenset] = []
    for c in sorted(unique, key=len):
        n = len(c)
        for k in kept:
            if len(k) >= n:
                kept.append(c)
                break
            if k <= c:
                break
        else:
            kept.append(c)
    return frozenset(kept)


class _Progression:
    """Interned obligations and memoised progression for one construction.

    Obligations are literals ``p``/``!p`` and the temporal formulas ``X d``,
    ``F d`` and ``d1 U d2`` whose operands ``d`` are themselves canonical
    DNFs; each gets an integer id.  ``support[id]`` is the bitmask of the
    propositions that progressing the obligation reads (``X`` reads none), so
    progression can be memoised on the letter restricted to it.
    """

    def __init__(self, props: Sequence[str]):
        self.bit = {p: 1 << i for i, p in enumerate(props)}
        self.ids: dict[tuple, int] = {}
        self.kind: list[str] = []
        self.data: list = []
        self.support: list[int] = []
        self.unit: list[_Dnf] = []
        self.complement: dict[int, int] = {}
        self._prog: dict[tuple[_Dnf, int], _Dnf] = {}
        self._prog_atom: dict[tuple[int, int], _Dnf] = {}
        self._and: dict[tuple[_Dnf, _Dnf], _Dnf] = {}
        self._dnf_support: dict[_Dnf, int] = {}
        self._order: dict[frozenset, tuple[int, ...]] = {}
        self._init_bdd()
        self._text: dict[int, str] = {}
        self._entail: dict[tuple[int, int], bool] = {}

    # -- building --------------------------------------------------------------
    def obligation(self, key: tuple, kind: str, data, support: int) -> _Dnf:
        aid = self.ids.get(key)
        if aid is None:
            aid = len(self.kind)
            self.ids[key] = aid
            self.kind.append(kind)
            self.data.append(data)
            self.support.append(support)
            self.unit.append(frozenset({frozenset({aid})}))
            if kind == _LIT:
                other = self.ids.get((_LIT, key[1], not key[2]))
                if other is not None:
                    self.complement[aid] = other
                    self.complement[other] = aid
        return self.unit[aid]

    def literal(self, name: str, positive: bool) -> _Dnf:
        bit = self.bit.get(name)
        if bit is None:                       # not a proposition: always false
            return _FALSE if positive else _TRUE
        return self.obligation((_LIT, name, positive), _LIT, (bit, positive), bit)

    def convert(self, f: Formula) -> _Dnf:
        """Canonical DNF of a co-safe NNF formula."""
        op = f.op
        if op == scltl.TRUE:
            return _TRUE
        if op == scltl.FALSE:
            return _FALSE
        if op == scltl.ATOM:
            return self.literal(f.name, True)
        if op == scltl.NOT:
            return self.literal(f.args[0].name, False)
        if op == scltl.AND:
            return self.and_(self.convert(f.args[0]), self.convert(f.args[1]))
        if op == scltl.OR:
            return self.or_(self.convert(f.args[0]), self.convert(f.args[1]))
        if op == scltl.NEXT:
            d = self.convert(f.args[0])
            return d and self.obligation((_NEXT, d), _NEXT, d, 0)
        if op == scltl.EVENTUALLY:
            d = self.convert(f.args[0])
            return d and self.obligation((_EVENTUALLY, d), _EVENTUALLY, d, self.dnf_support(d))
        if op == scltl.UNTIL:
            a, b = self.convert(f.args[0]), self.convert(f.args[1])
            support = self.dnf_support(a) | self.dnf_support(b)
            return b and self.obligation((_UNTIL, a, b), _UNTIL, (a, b), support)
        raise ValueError(f"operator {op!r} is not allowed in a co-safe NNF formula")

    # -- Boolean operations ------------------------------------------------------
    def consistent(self, cube) -> bool:
        comp = self.complement
        return not comp or not any(comp.get(x) in cube for x in cube)

    def or_(self, d1: _Dnf, d2: _Dnf) -> _Dnf:
        if not d1 or d2 == _TRUE:
            return d2
        if not d2 or d1 == _TRUE:
            return d1
        if frozenset() in d1 or frozenset() in d2:
            return _TRUE
        return _absorb(d1 | d2)

    def and_(self, d1: _Dnf, d2: _Dnf) -> _Dnf:
        if not d1 or not d2:
            return _FALSE
        if d1 == _TRUE:
            return d2
        if d2 == _TRUE:
            return d1
        key = (d1, d2)
        r = self._and.get(key)
        if r is None:
            cubes = [c for c1 in d1 for c2 in d2 if self.consistent(c := c1 | c2)]
            r = self._and[key] = _absorb(cubes)
        return r

    def dnf_support(self, d: _Dnf) -> int:
        s = self._dnf_support.get(d)
        if s is None:
            s = 0
            for cube in d:
                for a in cube:
                    s |= self.support[a]
            self._dnf_support[d] = s
        return s

    # -- progression ---------------------------------------------------------------
    def progress(self, d: _Dnf, mask: int) -> _Dnf:
        """Progress ``d`` through the letter whose true propositions are ``mask``."""
        mask &= self.dnf_support(d)
        key = (d, mask)
        r = self._prog.get(key)
        if r is not None:
            return r
        cubes: list[frozenset] = []
        for cube in d:
            part = self._progress_cube(cube, mask)
            if part == _TRUE:
                self._prog[key] = _TRUE
                return _TRUE
            cubes.extend(part)
        r = self._prog[key] = _absorb(cubes)
        return r

    def _progress_cube(self, cube, mask: int) -> _Dnf:
        base: set[int] = set()            # union of the single-cube results
        multi = []
        for a in self._ordered(cube):
            p = self.progress_obligation(a, mask)
            if not p:
                return _FALSE
            if len(p) == 1:
                base.update(next(iter(p)))
            else:
                multi.append(p)
        if not self.consistent(base):
            return _FALSE
        r = frozenset({frozenset(base)})
        for p in multi:
            r = self.and_(r, p)
            if not r:
                break
        return r

    def _ordered(self, cube) -> tuple[int, ...]:
        """The cube's obligations, literals first (they decide ``false`` cheaply)."""
        t = self._order.get(cube)
        if t is None:
            t = self._order[cube] = tuple(sorted(cube, key=lambda a: self.kind[a] != _LIT))
        return t

    def progress_obligation(self, a: int, mask: int) -> _Dnf:
        kind = self.kind[a]
        if kind == _LIT:
            bit, positive = self.data[a]
            return _TRUE if bool(mask & bit) == positive else _FALSE
        if kind == _NEXT:
            return self.data[a]
        mask &= self.support[a]
        key = (a, mask)
        r = self._prog_atom.get(key)
        if r is None:
            if kind == _EVENTUALLY:
                r = self.or_(self.progress(self.data[a], mask), self.unit[a])
            else:
                left, right = self.data[a]
                r = self.or_(self.progress(right, mask),
                             self.and_(self.progress(left, mask), self.unit[a]))
            self._prog_atom[key] = r
        return r

    # -- symbolic step for the powerset alphabet ------------------------------------
    # The successor of a state as a function of the letter is a multi-terminal
    # BDD: internal nodes test proposition ``var`` (index into props, smallest
    # at the root), leaves are successor DNFs.  Node 0 is the ``false`` leaf and
    # node 1 the ``true`` leaf.
    def _init_bdd(self):
        self.b_var: list[int] = []
        self.b_lo: list[int] = []
        self.b_hi: list[int] = []
        self.b_leaf: list[_Dnf | None] = []
        self._b_unique: dict[tuple, int] = {}
        self._b_and: dict[tuple[int, int], int] = {}
        self._b_or: dict[tuple[int, int], int] = {}
        self._b_step: dict[int, int] = {}
        self._b_step_dnf: dict[_Dnf, int] = {}
        self.leaf(_FALSE)
        self.leaf(_TRUE)

    def leaf(self, d: _Dnf) -> int:
        key = ("leaf", d)
        n = self._b_unique.get(key)
        if n is None:
            n = self._b_unique[key] = len(self.b_var)
            self.b_var.append(_LEAF_VAR)
            self.b_lo.append(-1)
            self.b_hi.append(-1)
            self.b_leaf.append(d)
        return n

    def node(self, var: int, lo: int, hi: int) -> int:
        if lo == hi:
            return lo
        key = (var, lo, hi)
        n = self._b_unique.get(key)
        if n is None:
            n = self._b_unique[key] = len(self.b_var)
            self.b_var.append(var)
            self.b_lo.append(lo)
            self.b_hi.append(hi)
            self.b_leaf.append(None)
        return n

    def _apply(self, x: int, y: int, conj: bool) -> int:
        absorbing, neutral = (0, 1) if conj else (1, 0)
        if x == absorbing or y == absorbing:
            return absorbing
        if x == neutral or x == y:
            return y
        if y == neutral:
            return x
        if x > y:
            x, y = y, x
        memo = self._b_and if conj else self._b_or
        r = memo.get((x, y))
        if r is None:
            vx, vy = self.b_var[x], self.b_var[y]
            if vx == _LEAF_VAR and vy == _LEAF_VAR:
                op = self.and_ if conj else self.or_
                r = self.leaf(op(self.b_leaf[x], self.b_leaf[y]))
            else:
                v = min(vx, vy)
                x0, x1 = (self.b_lo[x], self.b_hi[x]) if vx == v else (x, x)
                y0, y1 = (self.b_lo[y], self.b_hi[y]) if vy == v else (y, y)
                r = self.node(v, self._apply(x0, y0, conj), self._apply(x1, y1, conj))
            memo[(x, y)] = r
        return r

    def step(self, d: _Dnf) -> int:
        """MTBDD of ``letter -> progress(d, letter)``."""
        r = self._b_step_dnf.get(d)
        if r is None:
            r = 0
            for cube in d:
                c = 1
                for a in self._ordered(cube):
                    c = self._apply(c, self._step_obligation(a), True)
                    if c == 0:
                        break
                r = self._apply(r, c, False)
                if r == 1:
                    break
            self._b_step_dnf[d] = r
        return r

    def _step_obligation(self, a: int) -> int:
        r = self._b_step.get(a)
        if r is None:
            kind, data = self.kind[a], self.data[a]
            if kind == _LIT:
                bit, positive = data
                var = bit.bit_length() - 1
                r = self.node(var, 0, 1) if positive else self.node(var, 1, 0)
            elif kind == _NEXT:
                r = self.leaf(data)
            elif kind == _EVENTUALLY:
                r = self._apply(self.step(data), self.leaf(self.unit[a]), False)
            else:
                left, right = data
                r = self._apply(self.step(right),
                                self._apply(self.step(left), self.leaf(self.unit[a]), True),
                                False)
            self._b_step[a] = r
        return r

    def powerset_row(self, d: _Dnf, row: np.ndarray, target) -> None:
        """Write the successor of ``d`` on every powerset letter into ``row``.

        Letter ``j`` contains ``props[i]`` iff bit ``i`` of ``j`` is set.  The
        row, viewed as an array of shape ``(2,) * n_props`` (axis 0 is the
        highest bit), is filled block by block while descending the MTBDD.
        """
        n_props = len(self.bit)

        def fill(n: int, view: np.ndarray, axes: list[int]):
            var = self.b_var[n]
            if var == _LEAF_VAR:
                view[...] = target(self.b_leaf[n])
                return
            a = axes.index(var)
            rest = axes[:a] + axes[a + 1:]
            head = (slice(None),) * a
            fill(self.b_lo[n], view[head + (0, ...)], rest)
            fill(self.b_hi[n], view[head + (1, ...)], rest)

        fill(self.step(d), row.reshape((2,) * n_props), list(range(n_props - 1, -1, -1)))

    # -- display ---------------------------------------------------------------------
    def text(self, d: _Dnf, min_prec: int = 0) -> str:
        """scLTL text of a DNF for reading (parses back with :func:`scltl.parse`).

        Redundant parts are dropped first (``F (a & F b) | F b`` is shown as
        ``F b``), then common factors are pulled out.  Only the text is
        simplified, never the state itself.
        """
        text, prec = self._factor(self._display_cubes(d))
        return f"({text})" if prec < min_prec else text

    # -- entailment, for display only ------------------------------------------
    # ``x |= y`` is decided by sufficient syntactic rules that also preserve
    # informative prefixes (every informative prefix of x is one of y):
    #   x |= F e      if x |= e, or x = F d / X d with d |= F e, or x = a U b with b |= F e
    #   x |= a U b    if x |= b, or x = a1 U b1 with a1 |= a and b1 |= b
    #   X d |= X e    if d |= e
    def _entails(self, x: int, y: int) -> bool:
        if x == y:
            return True
        key = (x, y)
        r = self._entail.get(key)
        if r is None:
            kx, ky = self.kind[x], self.kind[y]
            if ky == _EVENTUALLY:
                r = (self._dnf_entails(self.unit[x], self.data[y])
                     or (kx in (_EVENTUALLY, _NEXT) and self._dnf_entails(self.data[x], self.unit[y]))
                     or (kx == _UNTIL and self._dnf_entails(self.data[x][1], self.unit[y])))
            elif ky == _UNTIL:
                a, b = self.data[y]
                r = (self._dnf_entails(self.unit[x], b)
                     or (kx == _UNTIL and self._dnf_entails(self.data[x][0], a)
                         and self._dnf_entails(self.data[x][1], b)))
            elif ky == _NEXT:
                r = kx == _NEXT and self._dnf_entails(self.data[x], self.data[y])
            else:
                r = False
            self._entail[key] = r
        return r

    def _cube_entails(self, c1, c2) -> bool:
        return all(any(self._entails(x, y) for x in c1) for y in c2)

    def _dnf_entails(self, d: _Dnf, e: _Dnf) -> bool:
        if not d or e == _TRUE:
            return True
        if not e or d == _TRUE:
            return False
        return all(any(self._cube_entails(c, c2) for c2 in e) for c in d)

    def _display_cubes(self, d: _Dnf) -> list[frozenset]:
        """Cubes of ``d`` without entailed conjuncts and without entailing disjuncts."""
        akey = lambda a: (self.kind[a] != _LIT, self.obligation_text(a))  # noqa: E731

        def reduce(c: frozenset) -> frozenset:
            if len(c) < 2:
                return c
            return frozenset(y for y in c if not any(
                x != y and self._entails(x, y) and (not self._entails(y, x) or akey(x) < akey(y))
                for x in c))

        cubes = list(_absorb([reduce(c) for c in d]))
        if len(cubes) < 2:
            return cubes
        ckey = {c: (len(c), sorted(akey(a) for a in c)) for c in cubes}
        return [c for c in cubes if not any(
            o != c and self._cube_entails(c, o) and (not self._cube_entails(o, c) or ckey[o] < ckey[c])
            for o in cubes)]

    def _factor(self, cubes: list[frozenset]) -> tuple[str, int]:
        """Quick algebraic factoring of a set of cubes: ``(text, precedence)``."""
        if not cubes:
            return "false", 5
        if frozenset() in cubes:
            return "true", 5
        order = lambda a: (self.kind[a] != _LIT, self.obligation_text(a))  # noqa: E731
        if len(cubes) == 1:
            (cube,) = cubes
            parts = [self.obligation_text(a) for a in sorted(cube, key=order)]
            if len(parts) > 1:
                return " & ".join(parts), 2
            return parts[0], (3 if self.kind[next(iter(cube))] == _UNTIL else 4)
        common = frozenset.intersection(*cubes)
        if common:
            rest, _ = self._factor(_absorb([c - common for c in cubes]))
            parts = [self.obligation_text(a) for a in sorted(common, key=order)]
            return " & ".join(parts + [f"({rest})"]), 2
        counts: dict[int, int] = {}
        for c in cubes:
            for a in c:
                counts[a] = counts.get(a, 0) + 1
        best = min(counts, key=lambda a: (-counts[a], order(a)))
        if counts[best] < 2:
            texts = sorted(self._factor([c])[0] for c in cubes)
            return " | ".join(texts), 1
        inner = [c for c in cubes if best in c]
        others = [c for c in cubes if best not in c]
        with_best, _ = self._factor([c for c in inner])
        texts = [with_best] + ([self._factor(others)[0]] if others else [])
        return " | ".join(texts), 1

    def obligation_text(self, a: int) -> str:
        s = self._text.get(a)
        if s is None:
            kind, data = self.kind[a], self.data[a]
            if kind == _LIT:
                name = next(p for p, b in self.bit.items() if b == data[0])
                s = name if data[1] else "!" + name
            elif kind in (_NEXT, _EVENTUALLY):
                s = f"{kind} {self.text(data, 4)}"
            else:
                s = f"{self.text(data[0], 4)} U {self.text(data[1], 3)}"
            self._text[a] = s
        return s


def _explore(prog: _Progression, init: _Dnf, masks: list[int], powerset: bool):
    """Reachable progression DFA: (states as DNFs, delta), initial state 0."""
    index = {init: 0}
    states = [init]
    delta = np.empty((16, len(masks)), dtype=np.int64)    # grown by doubling

    def target(nd: _Dnf) -> int:
        t = index.get(nd)
        if t is None:
            t = index[nd] = len(states)
            states.append(nd)
        return t

    i = 0
    while i < len(states):
        if i == len(delta):
            delta = np.concatenate([delta, np.empty_like(delta)])
        d = states[i]
        if powerset:
            prog.powerset_row(d, delta[i], target)
        else:
            # the successor depends only on the letter restricted to the support
            support = prog.dnf_support(d)
            cache: dict[int, int] = {}
            for j, m in enumerate(masks):
                k = m & support
                t = cache.get(k)
                if t is None:
                    t = cache[k] = target(prog.progress(d, k))
                delta[i, j] = t
        i += 1
    return states, delta[:len(states)]


# ==========================================================================
# Builder, minimisation, tight acceptance
# ==========================================================================
def fsa_from_formula(formula: str | Formula, props: Iterable[str] | None = None,
                     alphabet: str = "singleton", acceptance: str = "informative", *,
                     minimal: bool = True) -> FSA:
    """Build the deterministic FSA of an scLTL formula (Def. III.2).

    Parameters
    ----------
    formula : str or Formula
        The mission; it must be syntactically co-safe after negation normal
        form.
    props : iterable of str, optional
        The propositions ``Pi`` (e.g. the environment's properties).  Default:
        the formula's atoms in order of first appearance.  Atoms not in
        ``props`` are always false.
    alphabet : {'singleton', 'powerset'}
        One letter ``{p}`` per proposition (what the transition system emits),
        or all subsets of ``props``.
    acceptance : {'informative', 'tight'}
        Accept the informative good prefixes, or also accept as soon as
        acceptance is inevitable (see :func:`make_tight`).
    minimal : bool
        Minimise (default).  ``False`` returns the reachable progression
        automaton itself, one state per distinct progressed formula (tight
        automata are always minimised).

    Returns
    -------
    FSA
        Complete, with initial state 0 and states in BFS order.

    Raises
    ------
    FormulaError, NotCoSafeError
        For a malformed or not co-safe formula.
    ValueError
        For bad ``props``/``alphabet``/``acceptance``.

    Examples
    --------
    >>> A = fsa_from_formula("X (a | b)", alphabet="powerset")
    >>> A.states, [sorted(a) for a in A.alphabet], A.sink
    (4, [[], ['a'], ['b'], ['a', 'b']], 2)
    >>> fsa_from_formula("X (a | b)", acceptance="tight").states   # singleton: any word satisfies it
    1
    """
    if alphabet not in ALPHABETS:
        raise ValueError(f"alphabet must be one of {ALPHABETS}, got {alphabet!r}")
    if acceptance not in ACCEPTANCE_MODES:
        raise ValueError(f"acceptance must be one of {ACCEPTANCE_MODES}, got {acceptance!r}")
    text = formula if isinstance(formula, str) else str(formula)
    normal = scltl.check_co_safe(formula)
    props = scltl.atoms(normal) if props is None else tuple(props)
    if len(set(props)) != len(props) or not all(isinstance(p, str) and p for p in props):
        raise ValueError(f"props must be distinct non-empty strings, got {props!r}")

    if alphabet == "powerset":
        if len(props) > MAX_POWERSET_PROPS:
            raise ValueError(f"the powerset alphabet over {len(props)} propositions has "
                             f"2^{len(props)} letters (limit 2^{MAX_POWERSET_PROPS}); "
                             f"use the singleton alphabet")
        letters = powerset_letters(props)
        masks = list(range(len(letters)))
    else:
        letters = tuple(frozenset((p,)) for p in props)
        masks = [1 << i for i in range(len(props))]

    prog = _Progression(props)
    states, delta = _explore(prog, prog.convert(normal), masks, alphabet == "powerset")
    accepting = frozenset(q for q, d in enumerate(states) if d == _TRUE)
    labels = tuple(prog.text(d) for d in states)
    del prog, states                        # free the progression tables before minimising
    fsa = FSA(len(labels), 0, props, letters, _frozen(delta), accepting, text, "informative",
              labels)
    del delta
    if acceptance == "tight":
        return make_tight(fsa)
    return _minimize(fsa) if minimal else _renumber(fsa)    # all states are reachable


def _frozen(a: np.ndarray) -> np.ndarray:
    """Mark a freshly computed int64 array read-only so :class:`FSA` can keep it uncopied."""
    if a.base is not None or a.dtype != np.int64 or not a.flags.c_contiguous:
        a = np.array(a, dtype=np.int64)
    a.setflags(write=False)
    return a


def _bfs_order(delta: np.ndarray, initial: int) -> tuple[np.ndarray, np.ndarray]:
    """States reachable from ``initial`` in BFS order, and old -> new index (-1: unreachable).

    BFS visits successors in letter order; it is computed level by level (a
    level's new states appear in the order of their first occurrence among
    the successors of the previous level, which is exactly queue order).
    """
    new = np.full(delta.shape[0], -1, dtype=np.int64)
    new[initial] = 0
    frontier = np.array([initial], dtype=np.int64)
    levels = [frontier]
    count = 1
    while True:
        succ = delta[frontier].ravel()
        succ = succ[new[succ] < 0]
        if not succ.size:
            break
        _, first = np.unique(succ, return_index=True)
        frontier = succ[np.sort(first)]
        new[frontier] = np.arange(count, count + frontier.size)
        count += frontier.size
        levels.append(frontier)
    return np.concatenate(levels), new


def _moore(delta: np.ndarray, accepting: np.ndarray) -> np.ndarray:
    """Moore partition refinement: class of each state of a complete DFA.

    Each round splits classes by the signature ``(class, class of each
    successor)``; rows are compared exactly through their bytes.
    """
    cls = accepting.astype(np.int32)
    count = len(np.unique(cls))
    while True:
        signature = np.empty((delta.shape[0], delta.shape[1] + 1), dtype=np.int32)
        signature[:, 0] = cls
        np.take(cls, delta, out=signature[:, 1:], mode="clip")
        ids: dict[bytes, int] = {}
        refined = np.fromiter((ids.setdefault(row.tobytes(), len(ids)) for row in signature),
                              dtype=np.int32, count=len(signature))
        if len(ids) == count:
            return refined.astype(np.int64)
        cls, count = refined, len(ids)


def minimize(fsa: FSA) -> FSA:
    """The minimal equivalent complete DFA, states renumbered in BFS order.

    Unreachable states are dropped, equivalent ones merged (Moore partition
    refinement); a merged state keeps the shortest label of its members
    (the earliest in BFS order among equally short ones).

    Examples
    --------
    >>> A = fsa_from_formula("F a | X F a", props=["a", "b"], minimal=False)
    >>> A.states, A.labels           # labels are simplified for display: X F a |= F a
    (3, ('F a', 'true', 'F a'))
    >>> minimize(A).labels
    ('F a', 'true')
    """
    return _minimize(_renumber(fsa))


def _minimize(fsa: FSA) -> FSA:
    """:func:`minimize` for an automaton whose states are all reachable."""
    acc = np.zeros(fsa.states, dtype=bool)
    acc[list(fsa.accepting)] = True
    cls = _moore(fsa.delta, acc)
    n = int(cls.max()) + 1
    if n == fsa.states:                                   # already minimal
        return _renumber(fsa)
    first = np.full(n, -1, dtype=np.int64)                # earliest member of each class
    label = [""] * n                                      # shortest label in each class
    for q in range(fsa.states - 1, -1, -1):
        c = int(cls[q])
        first[c] = q
        text = fsa.labels[q]
        if not label[c] or len(text) <= len(label[c]):
            label[c] = text
    quotient = replace(fsa, states=n, initial=int(cls[fsa.initial]),
                       delta=_frozen(cls[fsa.delta[first]]),
                       accepting=frozenset(c for c in range(n) if acc[first[c]]),
                       labels=tuple(label))
    return _renumber(quotient)


def _renumber(fsa: FSA) -> FSA:
    """The reachable part of ``fsa`` with states in BFS order (initial state 0)."""
    order, new = _bfs_order(fsa.delta, fsa.initial)
    if len(order) == fsa.states and np.array_equal(order, np.arange(fsa.states)):
        return fsa                                        # already in BFS order
    return replace(
        fsa,
        states=len(order),
        initial=0,
        delta=_frozen(new[fsa.delta[order]]),
        accepting=frozenset(int(new[q]) for q in fsa.accepting if new[q] >= 0),
        labels=tuple(fsa.labels[q] for q in order.tolist()),
    )


def make_tight(fsa: FSA) -> FSA:
    """Also accept as soon as acceptance is inevitable.

    A state is *inevitable* if every infinite path from it over the alphabet
    meets an accepting state: the complement of the greatest set of
    non-accepting states each having a successor in the set.  Inevitable
    states become absorbing and accepting, then the automaton is minimised.
    Infinite words are accepted exactly as before; finite prefixes possibly
    earlier.

    Examples
    --------
    >>> A = fsa_from_formula("X (a | b)")          # singleton letters {a}, {b}
    >>> A.accepts(["a"]), make_tight(A).accepts(["a"])
    (False, True)
    """
    n = fsa.states
    acc = np.zeros(n, dtype=bool)
    acc[list(fsa.accepting)] = True
    if fsa.delta.shape[1] == 0:                        # no letters, no infinite paths
        inevitable = acc
    else:
        avoid = ~acc
        while True:
            keep = avoid & avoid[fsa.delta].any(axis=1)
            if np.array_equal(keep, avoid):
                break
            avoid = keep
        inevitable = ~avoid
    idx = np.nonzero(inevitable)[0]
    delta = fsa.delta.copy()
    delta[idx] = idx[:, None]
    labels = tuple("true" if inevitable[q] else s for q, s in enumerate(fsa.labels))
    return minimize(replace(fsa, delta=_frozen(delta), accepting=frozenset(idx.tolist()),
                           acceptance="tight", labels=labels))


def distinguishing_word(a: FSA, b: FSA) -> tuple[frozenset[str], ...] | None:
    """A shortest word accepted by exactly one of ``a`` and ``b`` (``None``: equivalent).

    Breadth-first search of the product automaton; both must have the same
    alphabet.

    Examples
    --------
    >>> distinguishing_word(fsa_from_formula("F a"), fsa_from_formula("F a", minimal=False))
    >>> distinguishing_word(fsa_from_formula("F a", ["a", "b"]), fsa_from_formula("X a", ["a", "b"]))
    (frozenset({'a'}),)
    """
    if a.alphabet != b.alphabet:
        raise ValueError("the automata have different alphabets")
    start = (a.initial, b.initial)
    parent: dict[tuple[int, int], tuple | None] = {start: None}
    queue = deque([start])
    while queue:
        p, q = pair = queue.popleft()
        if (p in a.accepting) != (q in b.accepting):
            word = []
            while parent[pair] is not None:
                pair, j = parent[pair]
                word.append(a.alphabet[j])
            return tuple(reversed(word))
        for j in range(len(a.alphabet)):
            nxt = (int(a.delta[p, j]), int(b.delta[q, j]))
            if nxt not in parent:
                parent[nxt] = (pair, j)
                queue.append(nxt)
    return None


def equivalent(a: FSA, b: FSA) -> bool:
    """Whether ``a`` and ``b`` accept the same finite words."""
    return distinguishing_word(a, b) is None


@dataclass(frozen=True)
class AcceptanceComparison:
    """Result of :func:`compare_acceptance`.

    Attributes
    ----------
    differ : bool
        Whether tight acceptance accepts some prefix earlier.
    word : tuple of frozenset or None
        A shortest word accepted by the tight automaton but not (yet) by the
        informative one.
    pending : str or None
        The informative automaton's remaining obligation after ``word``.
    informative, tight : FSA
        The two automata.
    """

    differ: bool
    word: tuple[frozenset[str], ...] | None
    pending: str | None
    informative: FSA
    tight: FSA

    def summary(self) -> str:
        """One line for humans.

        Examples
        --------
        >>> print(compare_acceptance("a & X (a | b)").summary())
        tight acceptance accepts earlier: after a it has accepted, while the informative automaton still waits for a | b
        """
        if not self.differ:
            return "informative and tight acceptance coincide for this alphabet"
        fsa = self.informative
        if self.word:
            letters = ", ".join(fsa.letter_text(fsa.letter_index(a)) for a in self.word)
            after = f"after {letters}"
        else:
            after = "on the empty word"
        return (f"tight acceptance accepts earlier: {after} it has accepted, "
                f"while the informative automaton still waits for {self.pending}")


def compare_acceptance(formula: str | Formula, props: Iterable[str] | None = None,
                          alphabet: str = "singleton") -> AcceptanceComparison:
    """Compare informative and tight acceptance for a formula and alphabet.

    Examples
    --------
    >>> r = compare_acceptance("a & X (a | b)")   # singleton: some letter a or b comes next
    >>> r.differ, r.word, r.pending
    (True, (frozenset({'a'}),), 'a | b')
    >>> compare_acceptance("a & X (a | b)", alphabet="powerset").differ   # the empty letter may
    False
    """
    info = fsa_from_formula(formula, props, alphabet, "informative")
    tight = make_tight(info)
    start = (info.initial, tight.initial)
    parent: dict[tuple[int, int], tuple | None] = {start: None}
    queue = deque([start])
    while queue:
        p, q = pair = queue.popleft()
        if q in tight.accepting:
            if p in info.accepting:
                continue                              # both accept from here on
            word = []
            while parent[pair] is not None:
                pair, j = parent[pair]
                word.append(info.alphabet[j])
            return AcceptanceComparison(True, tuple(reversed(word)), info.labels[p], info, tight)
        for j in range(len(info.alphabet)):
            nxt = (int(info.delta[p, j]), int(tight.delta[q, j]))
            if nxt not in parent:
                parent[nxt] = (pair, j)
                queue.append(nxt)
    return AcceptanceComparison(False, None, None, info, tight)


# ==========================================================================
# Exports
# ==========================================================================
def _guard(fsa: FSA, letters: Sequence[int]) -> str:
    """Boolean guard over ``props`` that holds exactly on the given letters."""
    k = len(fsa.alphabet)
    if len(letters) == k:
        return "true"
    kind = fsa.alphabet_kind
    if kind == "singleton":                  # letters are mutually exclusive
        names = [fsa.letter_text(j) for j in letters]
        missing = [fsa.letter_text(j) for j in range(k) if j not in set(letters)]
        if len(missing) < len(names) and len(missing) == 1:
            return "!" + missing[0]
        if len(missing) < len(names) - 1:
            return "!(" + " | ".join(missing) + ")"
        return " | ".join(names)
    if kind == "powerset":
        cubes = _cover(frozenset(letters), list(range(len(fsa.props))))
        return " | ".join(" & ".join((fsa.props[v] if val else "!" + fsa.props[v])
                                     for v, val in c) or "true" for c in cubes)
    return " | ".join(fsa.letter_text(j) for j in letters)


def _cover(masks: frozenset[int], bits: list[int]) -> list[list[tuple[int, bool]]]:
    """Cubes covering a set of full assignments (Shannon expansion, merging don't-cares)."""
    if not masks:
        return []
    if len(masks) == 1 << len(bits):
        return [[]]
    v, rest = bits[0], bits[1:]
    b = 1 << v
    ones = frozenset(m & ~b for m in masks if m & b)
    zeros = frozenset(m for m in masks if not m & b)
    if ones == zeros:
        return _cover(zeros, rest)
    return ([[(v, True)] + c for c in _cover(ones, rest)]
            + [[(v, False)] + c for c in _cover(zeros, rest)])


def _edges(fsa: FSA, q: int) -> list[tuple[int, list[int]]]:
    """Edges leaving ``q`` as ``(target, [letter indices])``, in letter order."""
    groups: dict[int, list[int]] = {}
    for j, t in enumerate(fsa.delta[q].tolist()):
        groups.setdefault(t, []).append(j)
    return list(groups.items())


def _escape(s: str) -> str:
    return s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ")


def _quote(s: str) -> str:
    return '"' + _escape(s) + '"'


def to_dot(fsa: FSA) -> str:
    """Graphviz DOT text: double circles accept, the sink is dashed, edges carry guards.

    Examples
    --------
    >>> print(to_dot(fsa_from_formula("F a", ["a", "b"])))
    digraph FSA {
      rankdir=LR;
      label="F a  (informative)";
      labelloc=t;
      node [shape=circle];
      __start [shape=point, label=""];
      __start -> q0;
      q0 [label="0\\nF a"];
      q1 [label="1\\ntrue", shape=doublecircle];
      q0 -> q1 [label="a"];
      q0 -> q0 [label="b"];
      q1 -> q1 [label="true"];
    }
    """
    lines = ["digraph FSA {", "  rankdir=LR;",
             f"  label={_quote(f'{fsa.formula}  ({fsa.acceptance})')};", "  labelloc=t;",
             "  node [shape=circle];", '  __start [shape=point, label=""];',
             f"  __start -> q{fsa.initial};"]
    sink = fsa.sink
    for q in range(fsa.states):
        attrs = [f'label="{q}\\n{_escape(fsa.labels[q])}"']
        if q in fsa.accepting:
            attrs.append("shape=doublecircle")
        if q == sink:
            attrs.append("style=dashed")
        lines.append(f"  q{q} [{', '.join(attrs)}];")
    for q in range(fsa.states):
        for t, js in _edges(fsa, q):
            lines.append(f"  q{q} -> q{t} [label={_quote(_guard(fsa, js))}];")
    lines.append("}")
    return "\n".join(lines)


def to_hoa(fsa: FSA) -> str:
    """Hanoi Omega-Automata (v1) text, readable by Spot and Owl.

    Finite-word acceptance follows the usual convention for co-safe
    automata: Büchi acceptance (``Inf(0)``) with the accepting states marked
    ``{0}``; they are absorbing (self-loops), so an infinite word is accepted
    iff one of its prefixes is.  There is one explicit edge per state and
    letter, labelled by the letter's full minterm over the AP indices
    (``props`` order).  With the singleton alphabet the automaton is
    incomplete over ``2^AP`` (only singleton letters have edges).

    Raises
    ------
    ValueError
        If an accepting state is not absorbing (never for automata built here).

    Examples
    --------
    >>> print(to_hoa(fsa_from_formula("F a", ["a", "b"])))
    HOA: v1
    name: "F a"
    tool: "quadlab"
    States: 2
    Start: 0
    AP: 2 "a" "b"
    acc-name: Buchi
    Acceptance: 1 Inf(0)
    properties: trans-labels explicit-labels state-acc deterministic
    --BODY--
    State: 0 "F a"
    [0&!1] 1
    [!0&1] 0
    State: 1 "true" {0}
    [0&!1] 1
    [!0&1] 1
    --END--
    """
    for q in fsa.accepting:
        if not (fsa.delta[q] == q).all():
            raise ValueError(f"accepting state {q} is not absorbing: the Büchi reading of "
                             f"the HOA output would not match finite-word acceptance")
    n_ap = len(fsa.props)
    index = {p: i for i, p in enumerate(fsa.props)}
    labels = []
    for a in fsa.alphabet:
        if n_ap == 0:
            labels.append("t")
        else:
            labels.append("&".join(str(i) if p in a else f"!{i}" for p, i in index.items()))
    props = ["trans-labels", "explicit-labels", "state-acc", "deterministic"]
    if fsa.alphabet_kind == "powerset":
        props.append("complete")
    out = ["HOA: v1", f"name: {_quote(fsa.formula)}", 'tool: "quadlab"',
           f"States: {fsa.states}", f"Start: {fsa.initial}",
           f"AP: {n_ap}" + "".join(" " + _quote(p) for p in fsa.props),
           "acc-name: Buchi", "Acceptance: 1 Inf(0)",
           "properties: " + " ".join(props), "--BODY--"]
    for q in range(fsa.states):
        mark = " {0}" if q in fsa.accepting else ""
        out.append(f"State: {q} {_quote(fsa.labels[q])}{mark}")
        for j, t in enumerate(fsa.delta[q].tolist()):
            out.append(f"[{labels[j]}] {t}")
    out.append("--END--")
    return "\n".join(out)


def to_json(fsa: FSA) -> dict:
    """Plain-data form: one transition per state and letter of the alphabet.

    Examples
    --------
    >>> to_json(fsa_from_formula("F a"))
    {'states': 2, 'initial': 0, 'accepting': [1], 'props': ['a'], 'transitions': [{'from': 0, 'letter': ['a'], 'to': 1}, {'from': 1, 'letter': ['a'], 'to': 1}]}
    """
    letters = [[p for p in fsa.props if p in a] for a in fsa.alphabet]
    return {
        "states": fsa.states,
        "initial": fsa.initial,
        "accepting": sorted(fsa.accepting),
        "props": list(fsa.props),
        "transitions": [{"from": q, "letter": list(letters[j]), "to": int(t)}
                        for q in range(fsa.states)
                        for j, t in enumerate(fsa.delta[q].tolist())],
    }


def format_table(fsa: FSA, max_columns: int = 16) -> str:
    """A transition table for the terminal.

    One column per letter when there are at most ``max_columns`` letters,
    otherwise one line per state listing ``guard -> target``.  Markers:
    ``>`` initial, ``*`` accepting, ``x`` rejecting sink.
    """
    kind = fsa.alphabet_kind
    head = (f"FSA for {fsa.formula}  [{fsa.acceptance} acceptance, {kind} alphabet, "
            f"{fsa.states} state{'s' if fsa.states != 1 else ''}]")
    sink = fsa.sink

    def name(q: int) -> str:
        mark = ">" if q == fsa.initial else " "
        mark += "*" if q in fsa.accepting else ("x" if q == sink else " ")
        return f"{mark} {q}"

    names = [name(q) for q in range(fsa.states)]
    w0 = max([len("state")] + [len(s) for s in names])
    lines = [head]
    if len(fsa.alphabet) <= max_columns:
        cols = [fsa.letter_text(j) for j in range(len(fsa.alphabet))]
        width = [max(len(c), len(str(fsa.states - 1))) for c in cols]
        lines.append("  ".join(["state".ljust(w0)] + [c.rjust(w) for c, w in zip(cols, width)]
                               + [" formula"]))
        for q in range(fsa.states):
            cells = [str(t).rjust(w) for t, w in zip(fsa.delta[q].tolist(), width)]
            lines.append("  ".join([names[q].ljust(w0)] + cells + [" " + fsa.labels[q]]))
    else:
        lines.append(f"{'state'.ljust(w0)}  formula, then one line per successor: guard -> state")
        for q in range(fsa.states):
            lines.append(f"{names[q].ljust(w0)}  {fsa.labels[q]}")
            for t, js in _edges(fsa, q):
                lines.append(f"{'':{w0}}    {_guard(fsa, js)} -> {t}")
    lines.append("(> initial, * accepting, x rejecting sink)")
    return "\n".join(lines)
