"""Syntactically co-safe LTL (scLTL): parser, negation normal form, co-safety.

The mission of the paper (Ulusoy et al., ICRA 2013, Sec. II) is an scLTL
formula over the environment's properties; Sec. III-B turns it into the
deterministic finite state automaton of Def. III.2 (see
:mod:`quadlab.automaton`, which builds the automaton of the *informative
good prefixes* of Kupferman & Vardi).  This module holds everything about the
formula itself:

* :func:`parse` reads ASCII or Unicode formulas into a :class:`Formula` AST
  whose nodes remember their source span, so errors can point at them;
* :func:`nnf` pushes negations down to the atoms (negation normal form);
* :func:`check_co_safe` / :func:`parse_scltl` reject formulas that are not
  syntactically co-safe after NNF (a ``G`` or a release ``R`` remains) and say
  which part of the source produced it;
* :func:`atoms` and :func:`unknown_atoms` list propositions;
* :func:`evaluate_lasso` is the textbook LTL semantics on an ultimately
  periodic word ``u v^omega``, computed by fixpoints over the lasso positions.
  It is deliberately independent of the automaton construction and serves as
  the oracle in the cross-checks.

Syntax
------
Atoms are ``[a-z][a-z0-9_]*`` (lowercase, so the operator letters are
unambiguous), plus the constants ``true`` and ``false``.

=================  ==============================  ========================
operator           ASCII                           Unicode
=================  ==============================  ========================
negation           ``!``                           ``¬``
conjunction        ``&``                           ``∧``
disjunction        ``|``                           ``∨``
implication        ``->``                          ``→``
next               ``X``                           ``𝐗``
eventually         ``F``                           ``𝐅``
always             ``G``                           ``𝐆``
until              ``U``                           ``𝒰`` (or ``𝐔``)
release            ``R``
=================  ==============================  ========================

Unary operators bind tightest, then ``U``/``R`` (right-associative), then
``&``, then ``|`` (both left-associative), then ``->`` (right-associative).
``G`` and ``R`` parse, but a formula is co-safe only if none survives in its
negation normal form.

Examples
--------
>>> f = parse("base & X(!base U rwd1)")
>>> str(f)
'base & X (!base U rwd1)'
>>> atoms(f)
('base', 'rwd1')
>>> str(nnf("!(a U b)"))
'!a R !b'
>>> parse_scltl("G p")
Traceback (most recent call last):
  ...
quadlab.scltl.NotCoSafeError: formula position 0: 'G p' is not syntactically co-safe: G (always) is not allowed in scLTL
>>> evaluate_lasso("F b", prefix=["a"], loop=["a", "b"])
True
"""
from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from .errors import InputError

__all__ = [
    "Formula",
    "FormulaError",
    "NotCoSafeError",
    "parse",
    "nnf",
    "check_co_safe",
    "parse_scltl",
    "is_co_safe",
    "atoms",
    "unknown_atoms",
    "evaluate_lasso",
    "letter",
    "printable",
    "MAX_DEPTH",
]

# --------------------------------------------------------------------------
# Operators
# --------------------------------------------------------------------------
TRUE, FALSE, ATOM = "true", "false", "atom"
NOT, AND, OR, IMPLIES = "!", "&", "|", "->"
NEXT, EVENTUALLY, ALWAYS, UNTIL, RELEASE = "X", "F", "G", "U", "R"

UNARY = (NOT, NEXT, EVENTUALLY, ALWAYS)
BINARY = (AND, OR, IMPLIES, UNTIL, RELEASE)
#: Operators allowed in the negation normal form of an scLTL formula.
CO_SAFE_OPS = frozenset({TRUE, FALSE, ATOM, NOT, AND, OR, NEXT, EVENTUALLY, UNTIL})

_UNICODE = {NOT: "¬", AND: "∧", OR: "∨", IMPLIES: "→", NEXT: "𝐗", EVENTUALLY: "𝐅",
            ALWAYS: "𝐆", UNTIL: "𝒰", RELEASE: "R"}

# Binding strength used by the printer (higher binds tighter).
_PREC = {IMPLIES: 0, OR: 1, AND: 2, UNTIL: 3, RELEASE: 3,
         NOT: 4, NEXT: 4, EVENTUALLY: 4, ALWAYS: 4, TRUE: 5, FALSE: 5, ATOM: 5}

ATOM_RE = re.compile(r"[a-z][a-z0-9_]*")


# --------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------
def printable(text: str) -> str:
    """``text`` with every non-printable character escaped (``\\x1b``, ``\\n``, ...).

    Formulas and names echoed back to a terminal go through this, so an
    escape sequence or a line break in the input cannot act on the terminal.

    Examples
    --------
    >>> print(printable("F a\x1b[2J & b"))
    F a\\x1b[2J & b
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)


class FormulaError(InputError):
    """A formula that cannot be used, with the offending source position.

    Parameters
    ----------
    formula : str
        The formula text.
    position : int
        0-based offset (column) into ``formula``.
    message : str
        What is wrong, without the position.
    length : int, optional
        How many characters the offending part spans (for :meth:`pretty`).

    Examples
    --------
    >>> try:
    ...     parse("(a & b c")
    ... except FormulaError as err:
    ...     print(err)
    ...     print(err.pretty())
    formula position 7: expected ')'
    formula position 7: expected ')'
        (a & b c
               ^
    """

    def __init__(self, formula: str, position: int, message: str, length: int = 1):
        self.formula = formula
        self.position = position
        self.message = message
        self.length = max(1, length)
        super().__init__(f"formula position {position}: {printable(message)}")

    def pretty(self) -> str:
        """The message, the formula line and a caret under the position.

        Control characters in the line are shown escaped (``\\x1b``), and the
        caret moves with them so that it stays under the offending part.

        Examples
        --------
        >>> print(FormulaError("F a\x1b[2J #", 8, "unexpected character '#'").pretty())
        formula position 8: unexpected character '#'
            F a\\x1b[2J #
                       ^
        """
        text = self.formula
        start = text.rfind("\n", 0, self.position) + 1
        end = text.find("\n", self.position)
        end = len(text) if end < 0 else end
        raw = text[start:end].replace("\t", " ")
        col = max(0, self.position - start)
        width = max(1, min(self.length, len(raw) - col))
        line, before = printable(raw), len(printable(raw[:col]))
        width = max(1, len(printable(raw[col:col + width])))
        marker = " " * before + "^" + "~" * (width - 1)
        return f"{self}\n    {line}\n    {marker}"


class NotCoSafeError(FormulaError):
    """A formula that is not syntactically co-safe after negation normal form.

    Besides the :class:`FormulaError` attributes it has

    * ``subformula``: the source text of the subformula that becomes a ``G``
      or ``R`` in negation normal form (``position`` is where it starts);
    * ``operator``: ``'G'`` or ``'R'``, what it becomes;
    * ``negation``: position of the ``!`` or ``->`` whose negation turned an
      ``F``/``U`` into ``G``/``R`` (``None`` when it was written as ``G``).
    """

    def __init__(self, formula: str, position: int, message: str, *, subformula: str,
                 operator: str, negation: int | None):
        super().__init__(formula, position, message, length=len(subformula))
        self.subformula = subformula
        self.operator = operator
        self.negation = negation


# --------------------------------------------------------------------------
# AST
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Formula:
    """A node of an LTL formula.

    Equality and hashing are structural: the source bookkeeping fields
    (``span``, ``source``, ``op_pos``, ``negated_at``) do not take part.

    Attributes
    ----------
    op : str
        ``'true'``, ``'false'``, ``'atom'``, ``'!'``, ``'&'``, ``'|'``, ``'->'``,
        ``'X'``, ``'F'``, ``'G'``, ``'U'`` or ``'R'``.
    args : tuple of Formula
        Operands (empty for constants and atoms).
    name : str or None
        Proposition name of an atom.
    span : (int, int) or None
        ``(start, end)`` offsets of the node in ``source`` (parentheses
        around the node excluded); NNF nodes keep the span of the source node
        they were derived from.
    source : str or None
        The formula text the node was parsed from.
    op_pos : int or None
        Offset of the operator token (for atoms/constants: of the token).
    negated_at : int or None
        NNF nodes only: offset of the ``!``/``->`` whose negation was pushed
        into this node, ``None`` under positive polarity.

    Examples
    --------
    >>> f = parse("a & F b")
    >>> f.op, f.right.op, f.right.pos, f.right.text
    ('&', 'F', 4, 'F b')
    >>> f == parse("(a) & (F (b))")
    True
    """

    op: str
    args: tuple[Formula, ...] = ()
    name: str | None = None
    span: tuple[int, int] | None = field(default=None, compare=False, repr=False)
    source: str | None = field(default=None, compare=False, repr=False)
    op_pos: int | None = field(default=None, compare=False, repr=False)
    negated_at: int | None = field(default=None, compare=False, repr=False)

    # Structural hashing, equality and repr without recursion: the operands'
    # hashes are computed when they are built, so a node's is one step away.
    def __post_init__(self):
        object.__setattr__(self, "_hash", hash((self.op, self.name,
                                                tuple(a._hash for a in self.args))))

    def __hash__(self) -> int:
        return self._hash

    def __reduce__(self):                 # the hash is recomputed where it is unpickled
        return (Formula, (self.op, self.args, self.name, self.span, self.source, self.op_pos,
                          self.negated_at))

    def __eq__(self, other) -> bool:
        if not isinstance(other, Formula):
            return NotImplemented
        stack = [(self, other)]
        while stack:
            x, y = stack.pop()
            if x is y:
                continue
            if (x._hash != y._hash or x.op != y.op or x.name != y.name
                    or len(x.args) != len(y.args)):
                return False
            stack.extend(zip(x.args, y.args))
        return True

    def __repr__(self) -> str:
        out: list[str] = []
        stack: list = [self]
        while stack:
            item = stack.pop()
            if isinstance(item, str):
                out.append(item)
                continue
            out.append(f"Formula(op={item.op!r}, args=(")
            tail = [")" if len(item.args) != 1 else ",)", f", name={item.name!r})"]
            parts: list = []
            for k, a in enumerate(item.args):
                if k:
                    parts.append(", ")
                parts.append(a)
            stack.extend(reversed(parts + tail))
        return "".join(out)

    # -- accessors ---------------------------------------------------------
    @property
    def pos(self) -> int | None:
        """0-based source column where the node starts (``None`` if built by hand)."""
        return None if self.span is None else self.span[0]

    @property
    def end(self) -> int | None:
        """Source offset just past the node."""
        return None if self.span is None else self.span[1]

    @property
    def text(self) -> str:
        """The node's original source text, or its printed form without a source."""
        if self.source is not None and self.span is not None:
            return self.source[self.span[0]:self.span[1]]
        return str(self)

    @property
    def operand(self) -> Formula:
        """The operand of a unary node."""
        return self.args[0]

    @property
    def left(self) -> Formula:
        """The left operand of a binary node."""
        return self.args[0]

    @property
    def right(self) -> Formula:
        """The right operand of a binary node."""
        return self.args[1]

    def walk(self):
        """Yield the nodes in pre-order (node, then operands left to right)."""
        stack = [self]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(reversed(node.args))

    # -- printing ------------------------------------------------------------
    def to_string(self, unicode: bool = False) -> str:
        """Print with the minimal parentheses that parse back to the same tree.

        Examples
        --------
        >>> parse("(a U b) U c").to_string()
        '(a U b) U c'
        >>> parse("!a -> X(b | c)").to_string(unicode=True)
        '¬a → 𝐗 (b ∨ c)'
        """
        sym = _UNICODE if unicode else {op: op for op in _UNICODE}
        out: list[str] = []
        stack: list = [(self, 0)]          # pieces to emit, last first
        while stack:
            item = stack.pop()
            if isinstance(item, str):
                out.append(item)
                continue
            node, min_prec = item
            op = node.op
            if op in (TRUE, FALSE):
                out.append(op)
                continue
            if op == ATOM:
                out.append(node.name)
                continue
            parens = _PREC[op] < min_prec
            if parens:
                out.append("(")
                stack.append(")")
            if op in UNARY:
                out.append(sym[op] if op == NOT else sym[op] + " ")
                stack.append((node.args[0], _PREC[NOT]))
                continue
            a, b = node.args
            if op in (UNTIL, RELEASE, IMPLIES):        # right-associative
                left, right = _PREC[op] + 1, _PREC[op]
            else:                                       # left-associative
                left, right = _PREC[op], _PREC[op] + 1
            stack.extend(((b, right), f" {sym[op]} ", (a, left)))
        return "".join(out)

    def __str__(self) -> str:
        return self.to_string()


def _coerce(formula: Formula | str) -> Formula:
    if isinstance(formula, Formula):
        return formula
    if isinstance(formula, str):
        return parse(formula)
    raise TypeError(f"expected a formula or a string, got {type(formula).__name__}")


# --------------------------------------------------------------------------
# Lexer and parser
# --------------------------------------------------------------------------
_SYMBOLS = {
    "!": NOT, "¬": NOT, "&": AND, "∧": AND, "|": OR, "∨": OR, "→": IMPLIES,
    "X": NEXT, "𝐗": NEXT, "F": EVENTUALLY, "𝐅": EVENTUALLY, "G": ALWAYS, "𝐆": ALWAYS,
    "U": UNTIL, "𝒰": UNTIL, "𝐔": UNTIL, "R": RELEASE, "(": "(", ")": ")",
}
_END = "end"


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    """Split ``text`` into ``(kind, lexeme, position)`` tokens."""
    tokens = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c.isspace():
            i += 1
        elif c in _SYMBOLS:
            tokens.append((_SYMBOLS[c], c, i))
            i += 1
        elif c == "-":
            if text.startswith("->", i):
                tokens.append((IMPLIES, "->", i))
                i += 2
            else:
                raise FormulaError(text, i, "expected '->'")
        else:
            m = ATOM_RE.match(text, i)
            if m is None:
                hint = " (atoms are lowercase: [a-z][a-z0-9_]*)" if c.isalpha() else ""
                raise FormulaError(text, i, f"unexpected character {c!r}{hint}")
            word = m.group()
            tokens.append((word if word in (TRUE, FALSE) else ATOM, word, i))
            i = m.end()
    tokens.append((_END, "", n))
    return tokens


#: Deepest operator nesting accepted (the height of the formula tree).  Every
#: stage is iterative, so this only bounds the cost: the automaton of ``X X ...
#: X a`` has one state per ``X`` and labels whose total length is quadratic.
MAX_DEPTH = 10_000

# binding strength and associativity of the binary operators in the parser
_BINARY_PREC = {IMPLIES: 0, OR: 1, AND: 2, UNTIL: 3, RELEASE: 3}
_RIGHT_ASSOC = frozenset({IMPLIES, UNTIL, RELEASE})


class _Parser:
    """Operator-precedence parser with explicit stacks (no recursion on depth).

    The grammar, from loosest to tightest binding::

        implication := disjunction ['->' implication]
        disjunction := conjunction {'|' conjunction}
        conjunction := until {'&' until}
        until       := unary [('U' | 'R') until]
        unary       := ('!' | 'X' | 'F' | 'G') unary | primary
        primary     := atom | 'true' | 'false' | '(' implication ')'

    Operands are kept as ``(node, outer_start, outer_end, depth)``; the outer
    extent includes parentheses around the node, so a parent's span covers
    its operands' parentheses while each node's own span is tight.
    """

    def __init__(self, text: str):
        self.text = text
        self.tokens = _tokenize(text)

    def error(self, message: str, tok) -> FormulaError:
        kind, lexeme, pos = tok
        return FormulaError(self.text, pos, message, length=max(1, len(lexeme)))

    def node(self, op, args, start, end, op_pos, depth, name=None):
        if depth > MAX_DEPTH:
            raise FormulaError(self.text, op_pos, f"the formula nests operators deeper than "
                               f"{MAX_DEPTH} levels (the limit)")
        return Formula(op, tuple(args), name, (start, end), self.text, op_pos), start, end, depth

    def parse(self) -> Formula:
        tokens = self.tokens
        if tokens[0][0] == _END:
            raise self.error("empty formula", tokens[0])
        operands: list[tuple] = []
        # pending operators: ('(', pos), ('unary', op, pos) or ('binary', op, pos)
        ops: list[tuple] = []

        def reduce_binary():
            _, op, op_pos = ops.pop()
            right = operands.pop()
            left = operands.pop()
            operands.append(self.node(op, (left[0], right[0]), left[1], right[2], op_pos,
                                      1 + max(left[3], right[3])))

        def finish_operand(item):
            # apply the unary operators written directly in front of the operand
            while ops and ops[-1][0] == "unary":
                _, op, pos = ops.pop()
                item = self.node(op, (item[0],), pos, item[2], pos, item[3] + 1)
            operands.append(item)

        i = 0
        expect_operand = True
        while True:
            tok = tokens[i]
            kind, lexeme, pos = tok
            i += 1
            if expect_operand:
                if kind in UNARY:
                    ops.append(("unary", kind, pos))
                elif kind in (ATOM, TRUE, FALSE):
                    end = pos + len(lexeme)
                    finish_operand(self.node(kind, (), pos, end, pos, 1,
                                             lexeme if kind == ATOM else None))
                    expect_operand = False
                elif kind == "(":
                    ops.append(("(", pos))
                elif kind == _END:
                    raise self.error("unexpected end of formula, expected a formula", tok)
                elif kind == ")":
                    raise self.error("expected a formula before ')'", tok)
                else:
                    raise self.error(f"expected a formula, found {lexeme!r}", tok)
                continue
            if kind in _BINARY_PREC:
                prec = _BINARY_PREC[kind]
                while ops and ops[-1][0] == "binary":
                    top = _BINARY_PREC[ops[-1][1]]
                    if top > prec or (top == prec and kind not in _RIGHT_ASSOC):
                        reduce_binary()
                    else:
                        break
                ops.append(("binary", kind, pos))
                expect_operand = True
            elif kind == ")":
                while ops and ops[-1][0] == "binary":
                    reduce_binary()
                if not ops:
                    raise self.error("unmatched ')'", tok)
                _, open_pos = ops.pop()
                inner = operands.pop()
                finish_operand((inner[0], open_pos, pos + 1, inner[3]))
            else:
                while ops and ops[-1][0] == "binary":
                    reduce_binary()
                if ops:                                   # an open parenthesis
                    raise self.error("expected ')'", tok)
                if kind != _END:
                    raise self.error(f"expected an operator or the end of the formula, "
                                     f"found {lexeme!r}", tok)
                return operands[0][0]


def parse(text: str) -> Formula:
    """Parse an LTL formula (ASCII or Unicode operators).

    Parameters
    ----------
    text : str
        The formula.

    Returns
    -------
    Formula
        The AST; every node has ``span``/``pos`` into ``text``.

    Raises
    ------
    FormulaError
        On a syntax error, with the position of the offending token.

    Examples
    --------
    >>> str(parse("((a U b) U c) & d | e"))
    '(a U b) U c & d | e'
    >>> str(parse("¬a ∧ 𝐗 (b 𝒰 c) → 𝐅 d"))
    '!a & X (b U c) -> F d'
    """
    if not isinstance(text, str):
        raise TypeError(f"expected a string, got {type(text).__name__}")
    return _Parser(text).parse()


# --------------------------------------------------------------------------
# Negation normal form and co-safety
# --------------------------------------------------------------------------
_DUAL = {AND: OR, OR: AND, TRUE: FALSE, FALSE: TRUE,
         EVENTUALLY: ALWAYS, ALWAYS: EVENTUALLY, UNTIL: RELEASE, RELEASE: UNTIL}


def nnf(formula: Formula | str) -> Formula:
    """Negation normal form: ``->`` removed, ``!`` only in front of atoms.

    Nodes keep the span of the source node they come from; ``negated_at``
    records the ``!``/``->`` responsible for a flipped polarity.

    Examples
    --------
    >>> str(nnf("!(a & X F b)"))
    '!a | X G !b'
    >>> str(nnf("F a -> b"))
    'G !a | b'
    >>> str(nnf("!!(a U b)"))
    'a U b'
    """
    f = _coerce(formula)
    done: list[Formula] = []            # results, in post-order
    # work items: (node, neg) to transform, or (node, neg, new_op, k) to rebuild
    # from the last k results
    todo: list[tuple] = [(f, None)]
    while todo:
        item = todo.pop()
        if len(item) == 4:
            node, neg, new_op, k = item
            args = tuple(done[-k:])
            del done[-k:]
            done.append(Formula(new_op, args, node.name, node.span, node.source, node.op_pos,
                                neg))
            continue
        node, neg = item
        while node.op == NOT:                   # !x under neg is x under the flipped neg
            node, neg = node.args[0], (None if neg is not None else node.op_pos)
        op = node.op
        if op in (TRUE, FALSE):
            done.append(Formula(_DUAL[op] if neg is not None else op, (), node.name,
                                node.span, node.source, node.op_pos, neg))
        elif op == ATOM:
            done.append(node if neg is None else
                        Formula(NOT, (node,), None, node.span, node.source, neg, neg))
        elif op == IMPLIES:                     # a -> b  ==  !a | b
            a, b = node.args
            if neg is None:
                todo.extend(((node, None, OR, 2), (b, None), (a, node.op_pos)))
            else:
                todo.extend(((node, neg, AND, 2), (b, neg), (a, None)))
        else:                                   # X is self-dual on infinite words
            new_op = _DUAL[op] if neg is not None and op != NEXT else op
            todo.append((node, neg, new_op, len(node.args)))
            todo.extend((a, neg) for a in reversed(node.args))
    return done[0]


def _violation(f: Formula, root: Formula) -> NotCoSafeError | None:
    """The first (pre-order) ``G``/``R`` node of an NNF formula, as an error."""
    for node in f.walk():
        if node.op not in (ALWAYS, RELEASE):
            continue
        source = node.source if node.source is not None else str(root)
        if node.span is not None and node.source is not None:
            pos, sub = node.span[0], node.text
        else:                                   # hand-built formula: no positions
            pos, sub = 0, str(node)
        what = "G (always)" if node.op == ALWAYS else "a release (R)"
        neg = node.negated_at
        if neg is None:
            message = f"{sub!r} is not syntactically co-safe: {what} is not allowed in scLTL"
        else:
            how = ("on the left of '->'" if source[neg] in "-→"
                   else "under the negation")
            message = (f"{sub!r} is not syntactically co-safe: {how} at position {neg} "
                       f"it becomes {what} in negation normal form")
        return NotCoSafeError(source, pos, message, subformula=sub, operator=node.op,
                              negation=neg)
    return None


def check_co_safe(formula: Formula | str) -> Formula:
    """Return the negation normal form if it is syntactically co-safe.

    After NNF only ``true``, ``false``, literals, ``&``, ``|``, ``X``, ``F``
    and ``U`` may remain.

    Raises
    ------
    NotCoSafeError
        Naming the source subformula that turns into ``G`` or ``R``.

    Examples
    --------
    >>> str(check_co_safe("!G !a"))
    'F a'
    >>> check_co_safe("!(a U b)")
    Traceback (most recent call last):
      ...
    quadlab.scltl.NotCoSafeError: formula position 2: 'a U b' is not syntactically co-safe: under the negation at position 0 it becomes a release (R) in negation normal form
    """
    f = _coerce(formula)
    normal = nnf(f)
    error = _violation(normal, f)
    if error is not None:
        raise error
    return normal


def parse_scltl(text: str) -> Formula:
    """Parse ``text`` and return its co-safe negation normal form.

    Raises
    ------
    FormulaError
        On a syntax error.
    NotCoSafeError
        If the formula is not syntactically co-safe.
    """
    return check_co_safe(parse(text))


def is_co_safe(formula: Formula | str) -> bool:
    """Whether the (parsed) formula is syntactically co-safe after NNF."""
    return _violation(nnf(formula), _coerce(formula)) is None


# --------------------------------------------------------------------------
# Propositions
# --------------------------------------------------------------------------
def atoms(formula: Formula | str) -> tuple[str, ...]:
    """Atomic propositions in order of first appearance.

    Examples
    --------
    >>> atoms("F (b & X a) U b")
    ('b', 'a')
    """
    seen: dict[str, None] = {}
    for node in _coerce(formula).walk():
        if node.op == ATOM:
            seen.setdefault(node.name, None)
    return tuple(seen)


def unknown_atoms(formula: Formula | str, props: Iterable[str]) -> tuple[str, ...]:
    """Atoms of ``formula`` that are not among ``props`` (first-appearance order).

    The caller decides whether this is a warning or, e.g. under ``--strict``,
    an error; the automaton treats such atoms as always false.

    Examples
    --------
    >>> unknown_atoms("F rwd1 & F rwd9", ["rwd1", "base"])
    ('rwd9',)
    """
    known = set(props)
    return tuple(a for a in atoms(formula) if a not in known)


# --------------------------------------------------------------------------
# Direct semantics on lasso words
# --------------------------------------------------------------------------
def letter(value: str | Iterable[str]) -> frozenset[str]:
    """Normalise a letter: a proposition name or a collection of true propositions.

    Raises
    ------
    TypeError
        For anything else (a number, ``None``).

    Examples
    --------
    >>> sorted(letter("a")), sorted(letter({"a", "b"})), letter([])
    (['a'], ['a', 'b'], frozenset())
    """
    if isinstance(value, frozenset):
        return value
    if isinstance(value, str):
        return frozenset((value,))
    try:
        return frozenset(value)
    except TypeError:
        raise TypeError(f"a letter is a set of propositions or a proposition name, "
                        f"got {value!r}") from None


def evaluate_lasso(formula: Formula | str, prefix: Sequence, loop: Sequence) -> bool:
    """Whether the infinite word ``prefix · loop^omega`` satisfies ``formula``.

    Standard LTL semantics, computed for every subformula as the set of lasso
    positions where it holds (a bitset over ``prefix + loop``; the successor
    of the last position is the first loop position).  ``U`` and ``F`` are
    least fixpoints, ``R`` and ``G`` greatest fixpoints.  Works for full LTL,
    not only scLTL, and does not use negation normal form or progression.

    Parameters
    ----------
    formula : Formula or str
    prefix, loop : sequences of letters
        A letter is a proposition name or a collection (e.g. frozenset) of the
        propositions that are true; ``loop`` must not be empty.

    Examples
    --------
    >>> evaluate_lasso("a U b", ["a", "a"], ["b"])
    True
    >>> evaluate_lasso("G F b", [], ["a", "b"]), evaluate_lasso("F G b", [], ["a", "b"])
    (True, False)
    """
    f = _coerce(formula)
    word = [letter(x) for x in prefix] + [letter(x) for x in loop]
    if len(word) == len(prefix):
        raise InputError("the loop of a lasso word must not be empty")
    n, start = len(word), len(prefix)
    full = (1 << n) - 1

    def nxt(s: int) -> int:
        """Positions whose successor is in ``s``."""
        return (s >> 1) | (((s >> start) & 1) << (n - 1))

    def lfp_until(a: int, b: int) -> int:
        z = 0
        while True:
            z2 = b | (a & nxt(z))
            if z2 == z:
                return z
            z = z2

    def gfp_release(a: int, b: int) -> int:
        z = full
        while True:
            z2 = b & (a | nxt(z))
            if z2 == z:
                return z
            z = z2

    sat: dict[int, int] = {}              # id(node) -> positions where it holds
    stack = [(f, False)]                  # post-order: operands before the node
    while stack:
        node, ready = stack.pop()
        if id(node) in sat:
            continue
        if not ready:
            stack.append((node, True))
            stack.extend((a, False) for a in node.args if id(a) not in sat)
            continue
        op = node.op
        x = sat[id(node.args[0])] if node.args else 0
        y = sat[id(node.args[1])] if len(node.args) > 1 else 0
        if op == TRUE:
            s = full
        elif op == FALSE:
            s = 0
        elif op == ATOM:
            s = sum(1 << i for i, w in enumerate(word) if node.name in w)
        elif op == NOT:
            s = full & ~x
        elif op == AND:
            s = x & y
        elif op == OR:
            s = x | y
        elif op == IMPLIES:
            s = (full & ~x) | y
        elif op == NEXT:
            s = nxt(x)
        elif op == EVENTUALLY:
            s = lfp_until(full, x)
        elif op == ALWAYS:
            s = gfp_release(0, x)
        elif op == UNTIL:
            s = lfp_until(x, y)
        elif op == RELEASE:
            s = gfp_release(x, y)
        else:  # pragma: no cover - the parser creates no other nodes
            raise ValueError(f"unknown operator {op!r}")
        sat[id(node)] = s
    return bool(sat[id(f)] & 1)
