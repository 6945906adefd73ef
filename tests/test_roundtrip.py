"""Printer/parser round trips, property-tested with Hypothesis.

(a) Strings generated from the grammar itself (``hypothesis.extra.lark.from_lark`` on the
    parser's own Lark object, start symbol ``formula_only``): whatever parses must survive
    ``parse(to_text(f)) == f`` and ``to_text(parse(to_text(f))) == to_text(f)``, in ASCII
    and in Unicode.
(b) ASTs built directly from the syntax dataclasses (including comparisons of arithmetic
    terms): ``parse(to_text(f)) == f``.
"""

from __future__ import annotations

import string

from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.lark import from_lark
from lark import Lark

from tltlc import parse_formula, to_text
from tltlc.errors import SpecError
from tltlc.logic import syntax as S
from tltlc.logic.parse import KEYWORDS, _lark

SETTINGS = settings(max_examples=300, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def _grammar() -> Lark:
    """The parser's Lark object. ``from_lark`` needs its ``.grammar``, which a Lark loaded
    from Lark's on-disk cache does not have; then rebuild it from the same grammar text
    and options (without the cache)."""
    parser = _lark()
    if hasattr(parser, "grammar"):
        return parser
    return Lark(parser.source_grammar, parser="lalr", start=list(parser.options.start),
                propagate_positions=True, maybe_placeholders=False)


# ------------------------------------------------------------------ shared strategies

_NAME_CHARS = string.ascii_letters + string.digits + "_"
# names that look like operators or keywords but are not
TRICKY_NAMES = ["Fuel", "Goal", "Xpos", "Until_x", "notify", "specs", "Tx", "aUb", "Ga", "F1",
                "X_", "truex", "false_", "nota", "andy", "oracle", "iffy", "nextt", "then_",
                "alwaysG", "inf", "nan", "e5", "E", "_", "go", "dist"]


def _is_name(s: str) -> bool:
    return s not in KEYWORDS


names = st.one_of(
    st.sampled_from(["a", "b", "c", "x", "y", "r1", "s3", *TRICKY_NAMES]),
    st.builds(lambda first, rest: first + rest,
              st.sampled_from(string.ascii_letters + "_"),
              st.text(alphabet=_NAME_CHARS, max_size=6)),
).filter(_is_name)


# ------------------------------------------------- (a) strings from the grammar itself


def _word(*spellings: str) -> st.SearchStrategy[str]:
    """A token that is a word (or may be): always preceded by whitespace."""
    return st.sampled_from(spellings).map(lambda s: " " + s)


def _symbol(*spellings: str) -> st.SearchStrategy[str]:
    """A punctuation token: whitespace before it is optional."""
    return st.tuples(st.sampled_from(["", " "]), st.sampled_from(spellings)).map("".join)


# from_lark concatenates tokens without separators, so every word-like token carries its
# own leading space (otherwise `X a` would come out as the name `Xa`).
EXPLICIT = {
    "NAME": names.map(lambda s: " " + s),
    "NUMBER": st.one_of(
        st.from_regex(r"(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", fullmatch=True,
                      alphabet=st.characters(codec="ascii")),
        st.sampled_from(["0", "1", "2", "0.5", "10", "1.", ".5", "1e3", "2.5E-2", "007"]),
    ).map(lambda s: " " + s),
    "TRUE": _word("true", "⊤"),
    "FALSE": _word("false", "⊥"),
    "NOT": _word("!", "¬", "not"),
    "AND": _word("&", "∧", "and"),
    "OR": _word("|", "∨", "or"),
    "IMPLIES": _word("->", "⇒", "→", "implies"),
    "IFF": _word("<->", "⇔", "↔", "iff"),
    "NEXT": _word("X", "○", "next"),
    "EVENTUALLY": _word("F", "◇", "eventually"),
    "ALWAYS": _word("G", "□", "always"),
    "UNTIL": _word("U", "until"),
    "THEN": _word("T", "then"),
    "CMP": _symbol("<=", ">=", "≤", "≥"),
    "PLUS": _symbol("+"),
    "MINUS": _symbol("-"),
    "STAR": _symbol("*"),
    "LPAR": _symbol("("),
    "RPAR": _symbol(")"),
    "COMMA": _symbol(","),
    "WS": st.sampled_from([" ", "\t", "\n", "  "]),
    "COMMENT": st.just(" # a comment\n"),
}

grammar_strings = from_lark(_grammar(), start="formula_only", explicit=EXPLICIT)


def _check_round_trip(text: str) -> None:
    try:
        f = parse_formula(text)
    except SpecError:
        # grammatical but not well-kinded: a number or arithmetic term used as a
        # formula, a formula inside a term, ...
        assume(False)
        return
    for unicode in (False, True):
        printed = to_text(f, unicode=unicode)
        again = parse_formula(printed)
        assert again == f, (text, printed, again)
        assert to_text(again, unicode=unicode) == printed, (text, printed)
    # the two spellings denote the same formula
    assert parse_formula(to_text(f, unicode=True)) == parse_formula(to_text(f))


@SETTINGS
@given(grammar_strings)
@example("x <= 1e999")  # a literal that overflows to inf must not print as the name `inf`
@example("X a U !b -> F c <-> G(d) T e")
@example(" ○ Xpos ∧ ¬ □ ( Fuel ≤ 2 * -x ) ⇒ ◇ go ( r1 , s3 )")
@example("a - -b >= --c * (d - e)")
@example("f() | g(1, 2.5, x) U h(k(m))")
def test_grammar_strings_round_trip(text: str) -> None:
    _check_round_trip(text)


@SETTINGS
@given(grammar_strings)
def test_grammar_strings_fail_only_kind_checks(text: str) -> None:
    """Every string of the grammar lexes and parses; only the post-parse kind checks may
    reject one."""
    try:
        parse_formula(text)
    except SpecError as exc:
        # only the post-parse kind checks may reject a grammatical string
        assert any(m in exc.message for m in (
            "is not a formula", "cannot be used inside an arithmetic term",
            "predicate argument must be")), (text, exc.message)


def test_huge_integer_literal() -> None:
    """A literal with more digits than int() accepts is a SpecError or round-trips."""
    text = "x <= " + "1" * 5000
    try:
        f = parse_formula(text)
    except SpecError:
        return
    assert parse_formula(to_text(f)) == f


# ------------------------------------------------------------- (b) ASTs built directly

numbers = st.one_of(
    st.integers(min_value=0, max_value=10**30),
    st.floats(min_value=0, allow_nan=False, allow_infinity=False),
).map(S.Num)


def _terms(children: st.SearchStrategy) -> st.SearchStrategy:
    return st.one_of(
        st.builds(S.Call, names, st.lists(children, max_size=3).map(tuple)),
        st.builds(S.Arith, st.sampled_from(["+", "-", "*"]), children, children),
        st.builds(S.Neg, children),
    )


terms = st.recursive(st.one_of(numbers, names.map(S.Name)), _terms, max_leaves=6)
calls = st.builds(S.Call, names, st.lists(terms, max_size=3).map(tuple))

predicates_ = st.one_of(
    names.map(lambda n: S.Atom(S.Name(n))),
    calls.map(S.Atom),
    st.builds(S.Compare, st.sampled_from(["<=", ">="]), terms, terms),
)


def _formulas(children: st.SearchStrategy) -> st.SearchStrategy:
    unary = st.sampled_from([S.Not, S.Next, S.Eventually, S.Always])
    binary = st.sampled_from([S.And, S.Or, S.Implies, S.Iff, S.Until, S.Then])
    return st.one_of(
        st.builds(lambda op, a: op(a), unary, children),
        st.builds(lambda op, a, b: op(a, b), binary, children, children),
    )


formulas = st.recursive(
    st.one_of(st.booleans().map(S.Const), predicates_), _formulas, max_leaves=12
)


@SETTINGS
@given(formulas)
def test_ast_round_trip(f: S.Formula) -> None:
    for unicode in (False, True):
        printed = to_text(f, unicode=unicode)
        again = parse_formula(printed)
        assert again == f, (printed, again)
        assert to_text(again, unicode=unicode) == printed


@SETTINGS
@given(terms, terms)
def test_comparison_round_trip(left: S.Term, right: S.Term) -> None:
    for op in ("<=", ">="):
        f = S.Compare(op, left, right)
        assert parse_formula(to_text(f)) == f, to_text(f)
