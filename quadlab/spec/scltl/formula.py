"""scLTL formulas: the operators, the AST (:class:`Formula`) and the errors.

Nodes remember their source span so that errors can point at them; hashing,
equality, printing and ``repr`` work without recursion on the formula's depth.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from quadlab.errors import FormulaError, NotCoSafeError

__all__ = ["Formula", "FormulaError", "NotCoSafeError", "printable"]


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

#: An atom: a property name, or ``prop@vehicle`` (the property observed by one vehicle of a team).
ATOM_RE = re.compile(r"[a-z][a-z0-9_]*(?:@[a-z][a-z0-9_]*)?")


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
    >>> from quadlab.spec.scltl import parse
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
    _hash: int = field(init=False, compare=False, repr=False)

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
        >>> from quadlab.spec.scltl import parse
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
