"""Comparing automata: a shortest word on which two automata disagree.

Both queries are a breadth-first search of the product of two automata over
the same alphabet, with parent pointers to read the word back
(:func:`shortest_word`): :func:`distinguishing_word` looks for a pair of states
where exactly one accepts, :func:`compare_acceptance` for the first prefix the
tight automaton accepts and the informative one does not (yet).
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from quadlab.errors import InputError
from quadlab.spec.scltl import Formula
from quadlab.spec.automaton.construction import fsa_from_formula
from quadlab.spec.automaton.fsa import FSA
from quadlab.spec.automaton.minimize import make_tight

__all__ = ["shortest_word", "distinguishing_word", "equivalent", "compare_acceptance",
           "AcceptanceComparison"]


def shortest_word(a: FSA, b: FSA, found: Callable[[int, int], bool],
                  expand: Callable[[int, int], bool] | None = None):
    """Breadth-first search of ``a x b`` for a pair of states satisfying ``found``.

    Parameters
    ----------
    a, b : FSA
        Automata over the same alphabet.
    found : callable ``(p, q) -> bool``
        The goal on a pair of states (``p`` of ``a``, ``q`` of ``b``).
    expand : callable ``(p, q) -> bool``, optional
        Whether to search on from a pair that is not a goal (default: always).

    Returns
    -------
    (word, (p, q)) or None
        A shortest word (tuple of letters) leading from the initial pair to a
        goal pair, and that pair; ``None`` if no goal pair is reachable.

    Examples
    --------
    >>> A, B = fsa_from_formula("F a", ["a", "b"]), fsa_from_formula("X a", ["a", "b"])
    >>> shortest_word(A, B, lambda p, q: p in A.accepting and q not in B.accepting)
    ((frozenset({'a'}),), (1, 1))
    """
    if a.alphabet != b.alphabet:
        raise InputError("the automata have different alphabets")
    start = (a.initial, b.initial)
    parent: dict[tuple[int, int], tuple | None] = {start: None}
    queue = deque([start])
    letters = range(len(a.alphabet))
    while queue:
        pair = queue.popleft()
        p, q = pair
        if found(p, q):
            word = []
            node = pair
            step = parent[node]
            while step is not None:
                node, j = step
                word.append(a.alphabet[j])
                step = parent[node]
            return tuple(reversed(word)), pair
        if expand is not None and not expand(p, q):
            continue
        for j in letters:
            nxt = (int(a.delta[p, j]), int(b.delta[q, j]))
            if nxt not in parent:
                parent[nxt] = (pair, j)
                queue.append(nxt)
    return None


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
    hit = shortest_word(a, b, lambda p, q: (p in a.accepting) != (q in b.accepting))
    return None if hit is None else hit[0]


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
    # a tight-accepting pair is a goal unless both accept; both accepting: nothing more to find
    hit = shortest_word(info, tight,
                        found=lambda p, q: q in tight.accepting and p not in info.accepting,
                        expand=lambda p, q: q not in tight.accepting)
    if hit is None:
        return AcceptanceComparison(False, None, None, info, tight)
    word, (p, _) = hit
    return AcceptanceComparison(True, word, info.labels[p], info, tight)
