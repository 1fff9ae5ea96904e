"""The finite state automaton of Def. III.2 and its queries.

:class:`FSA` is the complete deterministic automaton ``(Q_A, q_A^init,
Sigma_A, delta_A, F_A)``: an integer transition table over an ordered
alphabet of letters (sets of true propositions).  It answers the questions
the product and the controller ask of it: the successor of a state on a
letter, the run on a word, acceptance, and the rejecting sink.
"""
from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from quadlab.spec import scltl
from quadlab.errors import InputError
from quadlab.spec.scltl import printable

__all__ = ["FSA", "powerset_letters", "frozen_table", "ALPHABETS", "ACCEPTANCE_MODES"]

ALPHABETS = ("singleton", "powerset")
ACCEPTANCE_MODES = ("informative", "tight")


# ==========================================================================
# The automaton
# ==========================================================================
@dataclass(frozen=True)
class FSA:
    """A complete deterministic finite state automaton (paper, Def. III.2).

    Attributes
    ----------
    number_of_states : int
        ``|Q_A|``; the states are ``0 .. number_of_states-1``
        (``number_of_transitions`` is ``number_of_states * len(alphabet)``).
        ``states`` is its deprecated old name (a ``DeprecationWarning``).
    initial : int
        The initial state (0 for automata built here).
    props : tuple of str
        Atomic propositions ``Pi``.
    alphabet : tuple of frozenset of str
        The letters ``Sigma_A`` (sets of true propositions), in column order.
    delta : numpy.ndarray of int, shape (number_of_states, len(alphabet))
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
    >>> from quadlab.spec.automaton import fsa_from_formula
    >>> A = fsa_from_formula("!b U a", props=["a", "b", "c"])
    >>> A.alphabet
    (frozenset({'a'}), frozenset({'b'}), frozenset({'c'}))
    >>> A.delta.tolist(), A.sink
    ([[1, 2, 0], [1, 1, 1], [2, 2, 2]], 2)
    >>> A.run(["c", "c", "a"]), A.step(0, {"b"}), A.letter_index("c")
    ([0, 0, 0, 1], 2, 2)
    """

    number_of_states: int  # |Q_A|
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
            delta = delta.reshape(self.number_of_states, len(self.alphabet))
        set_ = object.__setattr__
        set_(self, "number_of_states", int(self.number_of_states))
        set_(self, "initial", int(self.initial))
        set_(self, "props", tuple(self.props))
        set_(self, "alphabet", tuple(frozenset(a) for a in self.alphabet))
        set_(self, "accepting", frozenset(int(q) for q in self.accepting))
        set_(self, "labels", tuple(self.labels))
        if delta.shape != (self.number_of_states, len(self.alphabet)):
            raise ValueError(f"delta has shape {delta.shape}, expected "
                             f"{(self.number_of_states, len(self.alphabet))}")
        if delta.size and (delta.min() < 0 or delta.max() >= self.number_of_states):
            raise ValueError("delta contains a state outside 0..states-1")
        if not 0 <= self.initial < self.number_of_states:
            raise ValueError(f"initial state {self.initial} outside 0..{self.number_of_states - 1}")
        if any(not 0 <= q < self.number_of_states for q in self.accepting):
            raise ValueError("accepting contains a state outside 0..states-1")
        if len(self.labels) != self.number_of_states:
            raise ValueError("labels must have one entry per state")
        if self.acceptance not in ACCEPTANCE_MODES:
            raise ValueError(f"acceptance must be one of {ACCEPTANCE_MODES}")
        delta.setflags(write=False)
        set_(self, "delta", delta)

    # dataclass equality would compare the numpy array ambiguously
    def __eq__(self, other):
        if not isinstance(other, FSA):
            return NotImplemented
        return (self.number_of_states == other.number_of_states and self.initial == other.initial
                and self.props == other.props and self.alphabet == other.alphabet
                and self.accepting == other.accepting and self.formula == other.formula
                and self.acceptance == other.acceptance and self.labels == other.labels
                and np.array_equal(self.delta, other.delta))

    def __hash__(self):
        return hash((self.number_of_states, self.initial, self.props, self.alphabet, self.accepting,
                     self.formula, self.acceptance, self.delta.tobytes()))

    def __repr__(self):
        return (f"FSA(formula={self.formula!r}, states={self.number_of_states}, "
                f"accepting={sorted(self.accepting)}, props={self.props!r}, "
                f"alphabet={self.alphabet_kind!r} ({len(self.alphabet)} letters), "
                f"acceptance={self.acceptance!r})")

    # -- the vocabulary of T, P and C ------------------------------------------
    @property
    def states(self) -> int:
        """Deprecated: :attr:`number_of_states`, the one name of ``|Q_A|`` (as on ``T``, ``P`` and ``C``)."""
        return _deprecated_states(self)

    @property
    def number_of_transitions(self) -> int:
        """``|Q_A| x |Sigma_A|``: the automaton is complete, one transition per state and letter."""
        return self.number_of_states * len(self.alphabet)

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
        InputError
            If the letter is not in the alphabet.

        Examples
        --------
        >>> from quadlab.spec.automaton import fsa_from_formula
        >>> A = fsa_from_formula("F a", props=["a", "b"], alphabet="powerset")
        >>> A.letter_index(set()), A.letter_index("a"), A.letter_index({"a", "b"})
        (0, 1, 3)
        """
        key = scltl.letter(letter)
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
        raise InputError(f"letter {printable(shown)} is not in the alphabet: {why}")

    def letter_text(self, j: int) -> str:
        """Short display form of letter ``j`` (``a`` for a singleton, ``{a,b}``)."""
        a = self.alphabet[j]
        if self.alphabet_kind == "singleton":
            return next(iter(a))
        return "{" + ",".join(p for p in self.props if p in a) + "}"

    # -- running -------------------------------------------------------------
    def step(self, q: int, letter: str | Iterable[str]) -> int:
        """``delta_A(q, letter)``."""
        if not 0 <= q < self.number_of_states:
            raise ValueError(f"state {q} outside 0..{self.number_of_states - 1}")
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
        loops = np.all(self.delta == np.arange(self.number_of_states)[:, None], axis=1)
        for q in np.nonzero(loops)[0]:
            if int(q) not in self.accepting:
                return int(q)
        return None


def _deprecated_states(automaton) -> int:
    """``automaton.states``, the old name of ``number_of_states`` (the FSA's and the Büchi automaton's)."""
    kind = type(automaton).__name__
    warnings.warn(f"{kind}.states is deprecated; use {kind}.number_of_states", DeprecationWarning, stacklevel=3)
    return automaton.number_of_states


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


def frozen_table(a: np.ndarray) -> np.ndarray:
    """Mark a freshly computed int64 array read-only so :class:`FSA` can keep it uncopied."""
    if a.base is not None or a.dtype != np.int64 or not a.flags.c_contiguous:
        a = np.array(a, dtype=np.int64)
    a.setflags(write=False)
    return a
