"""Tests for quadlab.spec.scltl: parser, NNF, co-safety check, lasso semantics."""
from __future__ import annotations


import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadlab.spec.scltl import (
    Formula,
    FormulaError,
    NotCoSafeError,
    atoms,
    check_co_safe,
    evaluate_lasso,
    is_co_safe,
    nnf,
    parse,
    parse_scltl,
    unknown_atoms,
)


# -- tiny AST builders (structural equality ignores positions) ----------------
def A(name):
    return Formula("atom", (), name)


def N(f):
    return Formula("!", (f,))


def B(op, a, b):
    return Formula(op, (a, b))


def U1(op, f):
    return Formula(op, (f,))


a, b, c, d = A("a"), A("b"), A("c"), A("d")
TRUE, FALSE = Formula("true"), Formula("false")


# ==========================================================================
# Parser
# ==========================================================================
@pytest.mark.parametrize("text, expected", [
    ("a", a),
    ("true & false", B("&", TRUE, FALSE)),
    ("!a & b", B("&", N(a), b)),
    ("a | b & c", B("|", a, B("&", b, c))),
    ("a & b | c", B("|", B("&", a, b), c)),
    ("a & b & c", B("&", B("&", a, b), c)),                 # & left-associative
    ("a | b | c", B("|", B("|", a, b), c)),
    ("a -> b -> c", B("->", a, B("->", b, c))),            # -> right-associative
    ("a | b -> c & d", B("->", B("|", a, b), B("&", c, d))),
    ("a U b U c", B("U", a, B("U", b, c))),                # U right-associative
    ("(a U b) U c", B("U", B("U", a, b), c)),
    ("a & b U c", B("&", a, B("U", b, c))),                # U binds tighter than &
    ("a U b | c", B("|", B("U", a, b), c)),
    ("!a U b", B("U", N(a), b)),                           # unary binds tighter than U
    ("F a U b", B("U", U1("F", a), b)),
    ("X F !a", U1("X", U1("F", N(a)))),
    ("G a -> F b", B("->", U1("G", a), U1("F", b))),
    ("a R b U c", B("R", a, B("U", b, c))),
    ("!!a", N(N(a))),
    ("Fa", U1("F", a)),                                    # atoms are lowercase
    ("X(a)&Xb", B("&", U1("X", a), U1("X", b))),
    ("rwd1 & dmg_2", B("&", A("rwd1"), A("dmg_2"))),
    ("trueish | falsey", B("|", A("trueish"), A("falsey"))),
])
def test_precedence_and_associativity(text, expected):
    assert parse(text) == expected


@pytest.mark.parametrize("uni, ascii_", [
    ("¬a ∧ 𝐗 (b 𝒰 c) → 𝐅 d ∨ a", "!a & X (b U c) -> F d | a"),
    ("𝐆 a ∨ b 𝐔 c", "G a | b U c"),
    ("¬(a∧b)→𝐅a", "!(a & b) -> F a"),
    ("X a & F b U c", "X a & F b U c"),
])
def test_unicode_operators(uni, ascii_):
    assert parse(uni) == parse(ascii_)


def test_to_string_unicode_roundtrip():
    f = parse("!a & X (b U c) -> F d | G a")
    u = f.to_string(unicode=True)
    assert u == "¬a ∧ 𝐗 (b 𝒰 c) → 𝐅 d ∨ 𝐆 a"
    assert parse(u) == f


def test_positions():
    f = parse("a & F b")
    assert (f.pos, f.end, f.op_pos) == (0, 7, 2)
    assert (f.left.pos, f.right.pos, f.right.operand.pos) == (0, 4, 6)
    assert f.right.text == "F b"
    g = parse("!(a U b) | c")
    neg = g.left
    assert neg.span == (0, 8) and neg.text == "!(a U b)"
    until = neg.operand
    assert until.span == (2, 7) and until.text == "a U b" and until.op_pos == 4
    assert g.right.pos == 11
    # parenthesised operands are included in the parent's span
    h = parse("(a) U (b)")
    assert h.span == (0, 9) and h.left.span == (1, 2) and h.right.span == (7, 8)
    # positions are offsets in code points, also for non-BMP operator symbols
    k = parse("𝐅 (a 𝒰 b)")
    assert k.operand.text == "a 𝒰 b" and k.operand.pos == 3 and k.operand.right.pos == 7
    for node in parse("base & X((!base U rwd1) | F (rwd2 & X rwd3))").walk():
        assert parse(node.text) == node            # each node's source text re-parses to it


# ==========================================================================
# Syntax errors
# ==========================================================================
@pytest.mark.parametrize("text, position, message", [
    ("(a & b c", 7, "expected ')'"),
    ("(a | b", 6, "expected ')'"),
    ("a &", 3, "unexpected end of formula"),
    ("F", 1, "unexpected end of formula"),
    ("a U", 3, "unexpected end of formula"),
    ("", 0, "empty formula"),
    ("   ", 3, "empty formula"),
    ("a b", 2, "expected an operator"),
    ("a)", 1, "unmatched ')'"),
    ("()", 1, "expected a formula before ')'"),
    ("a & & b", 4, "expected a formula, found '&'"),
    ("aBc", 1, "unexpected character 'B'"),
    ("a - b", 2, "expected '->'"),
    ("a & #", 4, "unexpected character '#'"),
    ("𝐅 (a ∧ )", 7, "expected a formula before ')'"),
])
def test_syntax_errors(text, position, message):
    with pytest.raises(FormulaError) as info:
        parse(text)
    err = info.value
    assert isinstance(err, ValueError) and not isinstance(err, NotCoSafeError)
    assert err.position == position and err.formula == text
    assert message in err.message
    assert str(err) == f"formula position {position}: {err.message}"
    assert "\n" not in str(err)
    lines = err.pretty().split("\n")
    assert lines[0] == str(err)
    assert lines[1] == "    " + text
    assert lines[2].index("^") == 4 + position


def test_error_example_from_issue():
    with pytest.raises(FormulaError) as info:
        parse("(a & b c")
    assert str(info.value) == "formula position 7: expected ')'"
    assert info.value.pretty() == ("formula position 7: expected ')'\n"
                                   "    (a & b c\n"
                                   "           ^")


def test_pretty_multiline_formula():
    text = "F a &\n  (b |"
    with pytest.raises(FormulaError) as info:
        parse(text)
    assert info.value.position == len(text)
    lines = info.value.pretty().split("\n")
    assert lines[1] == "      (b |" and lines[2] == " " * 10 + "^"


# ==========================================================================
# NNF and co-safety
# ==========================================================================
@pytest.mark.parametrize("text, expected", [
    ("!(a & X F b)", "!a | X G !b"),
    ("F a -> b", "G !a | b"),
    ("!!(a U b)", "a U b"),
    ("!(a U b)", "!a R !b"),
    ("!(a R b)", "!a U !b"),
    ("!G !a", "F a"),
    ("!X a", "X !a"),
    ("!true | false", "false | false"),
    ("!(a -> b)", "a & !b"),
    ("(F a -> b) -> c", "F a & !b | c"),
])
def test_nnf(text, expected):
    assert str(nnf(text)) == expected


@pytest.mark.parametrize("text, position, subformula, operator, negation", [
    ("G p", 0, "G p", "G", None),
    ("!(a U b)", 2, "a U b", "R", 0),
    ("!F a", 1, "F a", "G", 0),
    ("F a -> b", 0, "F a", "G", 4),
    ("a R b", 0, "a R b", "R", None),
    ("b & X !(c | F (a & b))", 12, "F (a & b)", "G", 6),
    ("F a & X G b", 8, "G b", "G", None),
    ("¬𝐅 a", 1, "𝐅 a", "G", 0),
    ("(a -> F b) & (a -> !(b U c))", 21, "b U c", "R", 19),
])
def test_not_co_safe(text, position, subformula, operator, negation):
    assert not is_co_safe(text)
    for check in (parse_scltl, check_co_safe):
        with pytest.raises(NotCoSafeError) as info:
            check(text)
        err = info.value
        assert isinstance(err, FormulaError) and isinstance(err, ValueError)
        assert (err.position, err.subformula, err.operator, err.negation) == \
            (position, subformula, operator, negation)
        assert text[position:position + len(subformula)] == subformula
        assert str(err).startswith(f"formula position {position}: {subformula!r}")
        assert "co-safe" in str(err)
        caret = err.pretty().split("\n")[2]
        assert caret.strip() == "^" + "~" * (len(subformula) - 1)
        assert caret.index("^") == 4 + position


@pytest.mark.parametrize("text", [
    "!G !a", "!(a R b)", "(F a -> b) -> c", "!X G !a", "G a -> F b", "true", "a U (b & X c)",
    "base & X(((!base U rwd1) | ((!base U rwd2) & (!base U rwd3))) & "
    "((!dmg1 U base) | (!dmg2 U base)))",
])
def test_co_safe_after_nnf(text):
    assert is_co_safe(text)
    f = parse_scltl(text)
    for node in f.walk():
        assert node.op in {"true", "false", "atom", "!", "&", "|", "X", "F", "U"}
        if node.op == "!":
            assert node.operand.op == "atom"


def test_hand_built_formula_without_positions():
    with pytest.raises(NotCoSafeError) as info:
        check_co_safe(B("&", a, U1("G", b)))
    assert info.value.position == 0 and info.value.subformula == "G b"


# ==========================================================================
# Atoms
# ==========================================================================
def test_atoms_and_unknown():
    assert atoms("F (b & X a) U b") == ("b", "a")
    assert atoms(parse("true")) == ()
    phi = "base & X((!base U rwd1) | F rwd9)"
    assert atoms(phi) == ("base", "rwd1", "rwd9")
    assert unknown_atoms(phi, ["rwd1", "base", "dmg1"]) == ("rwd9",)
    assert unknown_atoms(phi, {"rwd1", "base", "rwd9"}) == ()


# ==========================================================================
# Lasso semantics
# ==========================================================================
@pytest.mark.parametrize("formula, prefix, loop, expected", [
    ("a U b", ["a", "a"], ["b"], True),
    ("a U b", [], ["a"], False),
    ("a U b", ["a", "c"], ["b"], False),
    ("G F b", [], ["a", "b"], True),
    ("F G b", [], ["a", "b"], False),
    ("F G b", ["a"], ["b"], True),
    ("X X a", ["b"], ["b", "a"], True),
    ("X X X a", ["b"], ["b", "a"], False),
    ("G a", [], ["a"], True),
    ("false R a", ["a"], ["a", "b"], False),
    ("a R b", ["b", {"a", "b"}], ["c"], True),
    ("a & b", [{"a", "b"}], [frozenset()], True),
    ("!a", [], [set()], True),
    ("F a -> b", [], ["c"], True),
    ("X true", [], ["c"], True),
])
def test_evaluate_lasso(formula, prefix, loop, expected):
    assert evaluate_lasso(formula, prefix, loop) is expected


def test_evaluate_lasso_needs_loop():
    with pytest.raises(ValueError):
        evaluate_lasso("F a", ["a"], [])


# ==========================================================================
# Properties
# ==========================================================================
PROPS = ("a", "b", "c")


def _formulas():
    """Random full-LTL formula text (every operator, both polarities)."""
    leaf = st.sampled_from(list(PROPS) + ["true", "false"])

    def extend(children):
        unary = st.tuples(st.sampled_from(["!", "X ", "F ", "G ", "¬", "𝐅 "]), children)
        binary = st.tuples(children, st.sampled_from([" & ", " | ", " -> ", " U ", " R ",
                                                       " ∧ ", " 𝒰 "]), children)
        return st.one_of(unary.map(lambda t: f"{t[0]}({t[1]})"),
                         binary.map(lambda t: f"({t[0]}){t[1]}({t[2]})"))

    return st.recursive(leaf, extend, max_leaves=8)


letters = st.frozensets(st.sampled_from(PROPS))
lassos = st.tuples(st.lists(letters, max_size=4), st.lists(letters, min_size=1, max_size=4))


def _naive_holds(f: Formula, prefix, loop) -> bool:
    """Independent oracle: unroll the lasso and scan ahead len(u)+len(v) steps."""
    word = list(prefix) + list(loop)
    n, start = len(word), len(prefix)

    def at(t: int) -> int:
        return t if t < n else start + (t - start) % len(loop)

    def h(g: Formula, t: int) -> bool:
        i = at(t)
        op = g.op
        if op == "true":
            return True
        if op == "false":
            return False
        if op == "atom":
            return g.name in word[i]
        if op == "!":
            return not h(g.args[0], i)
        if op == "&":
            return h(g.args[0], i) and h(g.args[1], i)
        if op == "|":
            return h(g.args[0], i) or h(g.args[1], i)
        if op == "->":
            return (not h(g.args[0], i)) or h(g.args[1], i)
        if op == "X":
            return h(g.args[0], i + 1)
        horizon = range(i, i + n + 1)       # beyond this the positions repeat
        if op == "F":
            return any(h(g.args[0], s) for s in horizon)
        if op == "G":
            return all(h(g.args[0], s) for s in horizon)
        left, right = g.args
        if op == "U":
            for s in horizon:
                if h(right, s):
                    return True
                if not h(left, s):
                    return False
            return False
        if op == "R":                        # b holds until and including a position with a
            for s in horizon:
                if not h(right, s):
                    return False
                if h(left, s):
                    return True
            return True
        raise AssertionError(op)

    return h(f, 0)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_formulas(), lassos)
def test_lasso_semantics_against_unrolled_oracle_and_nnf(text, lasso):
    f = parse(text)
    prefix, loop = lasso
    expected = _naive_holds(f, prefix, loop)
    assert evaluate_lasso(f, prefix, loop) is expected
    assert evaluate_lasso(nnf(f), prefix, loop) is expected      # NNF preserves meaning
    assert _naive_holds(nnf(f), prefix, loop) is expected


@settings(max_examples=200, deadline=None)
@given(_formulas())
def test_print_parse_roundtrip_and_nnf_shape(text):
    f = parse(text)
    assert parse(str(f)) == f
    assert parse(f.to_string(unicode=True)) == f
    g = nnf(f)
    for node in g.walk():
        assert node.op != "->"
        if node.op == "!":
            assert node.operand.op == "atom"
    assert is_co_safe(f) == all(n.op not in ("G", "R") for n in g.walk())



# ==========================================================================
# Hostile input: depth, control characters
# ==========================================================================
def _deep(shape: str, n: int) -> str:
    return {
        "parens": "(" * n + "a" + ")" * n,
        "next": "X " * n + "a",
        "chain": "F (a & " * n + "b" + ")" * n,
        "conj": " & ".join(["a"] * n),
        "until": " U ".join(["a"] * n) + " U b",
        "neg": "!" * n + "a",
    }[shape]


@pytest.mark.parametrize("n", [1000, 4000])
@pytest.mark.parametrize("shape", ["parens", "next", "chain", "conj", "until", "neg"])
def test_deep_formulas_need_no_recursion(shape, n):
    f = parse(_deep(shape, n))
    assert parse(str(f)) == f and hash(parse(str(f))) == hash(f)
    assert repr(f).startswith("Formula(op=")
    assert atoms(f) == (("a",) if shape in ("parens", "next", "conj", "neg") else ("a", "b"))
    assert unknown_atoms(f, ["a"]) == (() if len(atoms(f)) == 1 else ("b",))
    g = check_co_safe(f)
    assert all(n.op != "!" or n.operand.op == "atom" for n in g.walk())
    # the direct semantics on words that decide each shape
    a, b = frozenset({"a"}), frozenset({"b"})
    if shape == "next":
        assert evaluate_lasso(f, [b] * n + [a], [b]) and not evaluate_lasso(f, [b] * (n + 1), [b])
    elif shape == "chain":
        assert evaluate_lasso(f, [b], [a | b]) and not evaluate_lasso(f, [], [a, b])
    elif shape == "until":
        assert evaluate_lasso(f, [a] * 3, [b]) and not evaluate_lasso(f, [a, frozenset()], [b])
    elif shape == "neg":
        assert evaluate_lasso(f, [], [a]) == (n % 2 == 0)
    else:
        assert evaluate_lasso(f, [a], [b]) and not evaluate_lasso(f, [b], [a])


def test_nesting_beyond_the_limit_is_one_line():
    from quadlab.errors import InputError
    from quadlab.spec.scltl import MAX_DEPTH

    parse(_deep("next", MAX_DEPTH - 1))
    for text in (_deep("next", MAX_DEPTH), _deep("chain", MAX_DEPTH // 2 + 1),
                 _deep("conj", MAX_DEPTH + 1)):
        with pytest.raises(FormulaError) as info:
            parse(text)
        assert isinstance(info.value, InputError)
        message = str(info.value)
        assert f"deeper than {MAX_DEPTH} levels" in message and "\n" not in message
    assert parse(_deep("parens", 3 * MAX_DEPTH)) == parse("a")    # parentheses nest freely


@pytest.mark.parametrize("text, position, shown, caret", [
    ("F a\x1b[2J #", 3, "F a\\x1b[2J #", 3),           # ESC: refused where it stands
    ("F a\x1c\x1c& #", 3, "F a\\x1c\\x1c& #", 3),       # a separator control is no space: refused there
    ("a & b\x9b c", 5, "a & b\\x9b c", 5),             # a C1 control (CSI)
    ("X (a \u202e b", 5, "X (a \\u202e b", 5),         # a bidi override
    ("(a\x0b& b", 2, "(a\\x0b& b", 2),                # a vertical tab is no space either
    ("G\x1c a", 1, "G\\x1c a", 1),                    # refused before the co-safety check
])
def test_control_characters_are_escaped_and_the_caret_stays(text, position, shown, caret):
    from quadlab.errors import InputError

    with pytest.raises(FormulaError) as info:
        parse_scltl(text)
    err = info.value
    assert isinstance(err, InputError) and err.position == position
    lines = err.pretty().split("\n")
    assert len(lines) == 3 and all(c.isprintable() for line in lines for c in line)
    assert lines[0] == str(err) and lines[1] == "    " + shown
    assert lines[2].index("^") == 4 + caret


def test_letter_normalisation():
    from quadlab.spec.scltl import letter

    assert letter("a") == letter(["a"]) == frozenset({"a"})
    s = frozenset({"a", "b"})
    assert letter(s) is s
    with pytest.raises(TypeError, match="a letter is"):
        letter(3)


def test_formulas_pickle_with_their_hash_recomputed():
    import pickle

    f = parse("base & X (!base U rwd1)")
    g = pickle.loads(pickle.dumps(f))
    assert g == f and hash(g) == hash(f) and g.span == f.span and {f: 1}[g] == 1
