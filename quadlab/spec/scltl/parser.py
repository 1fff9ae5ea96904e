"""Reading formulas: the tokenizer and an operator-precedence parser with explicit stacks."""
from __future__ import annotations

from quadlab.spec.scltl.formula import (
    ATOM,
    ATOM_RE,
    FALSE,
    IMPLIES,
    NOT,
    OR,
    RELEASE,
    TRUE,
    UNARY,
    UNTIL,
    AND,
    Formula,
    FormulaError,
)
from quadlab.spec.scltl.formula import ALWAYS, EVENTUALLY, NEXT

__all__ = ["parse", "MAX_DEPTH"]


# --------------------------------------------------------------------------
# Lexer and parser
# --------------------------------------------------------------------------
_SYMBOLS = {
    "!": NOT, "¬": NOT, "&": AND, "∧": AND, "|": OR, "∨": OR, "→": IMPLIES,
    "X": NEXT, "𝐗": NEXT, "F": EVENTUALLY, "𝐅": EVENTUALLY, "G": ALWAYS, "𝐆": ALWAYS,
    "U": UNTIL, "𝒰": UNTIL, "𝐔": UNTIL, "R": RELEASE, "(": "(", ")": ")",
}
_END = "end"
#: What separates tokens: the space, the tab and the line breaks, nothing else (a
#: control character such as ``\x1c``, which ``str.isspace`` accepts, is an error).
WHITESPACE = frozenset(" \t\n\r")


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    """Split ``text`` into ``(kind, lexeme, position)`` tokens."""
    tokens = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in WHITESPACE:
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


def _coerce(formula: Formula | str) -> Formula:
    if isinstance(formula, Formula):
        return formula
    if isinstance(formula, str):
        return parse(formula)
    raise TypeError(f"expected a formula or a string, got {type(formula).__name__}")
