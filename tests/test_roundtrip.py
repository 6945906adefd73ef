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

from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.lark import LarkStrategy, from_lark
from lark import Lark
from lark.grammar import NonTerminal, Terminal

from tltlc import parse_formula, to_text
from tltlc.errors import SpecError
from tltlc.logic import parser_tables
from tltlc.logic import syntax as S
from tltlc.logic.parse import KEYWORDS

SETTINGS = settings(max_examples=300, deadline=None, derandomize=True, database=None)

# The parser raises the interpreter's recursion limit on first use; do that now, not inside
# a Hypothesis test (which warns when the limit changes under it).
parse_formula("a")


def _grammar() -> Lark:
    """A Lark object with its ``.grammar`` (``from_lark`` needs it), built from the same
    grammar text and options as the parser; the shipped tables carry no grammar."""
    return parser_tables.build()


# ------------------------------------------------------------------ shared strategies

_NAME_CHARS = string.ascii_letters + string.digits + "_"
# names that look like operators or keywords but are not
TRICKY_NAMES = ["Fuel", "Goal", "Xpos", "Until_x", "notify", "specs", "Tx", "aUb", "Ga", "F1",
                "X_", "truex", "false_", "nota", "andy", "oracle", "iffy", "nextt", "then_",
                "alwaysG", "inf", "nan", "e5", "E", "_", "go", "dist", "Rx", "WXa", "Wa",
                "xora", "WXX", "releases"]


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
    "RELEASE": _word("R", "release"),
    "WUNTIL": _word("W", "wuntil"),
    "WNEXT": _word("WX", "wnext"),
    "XOR": _word("xor", "⊕"),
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

_FORMULA_RULES = {"iff", "implies", "or_", "and_", "temporal", "unary", "cmp"}
_TERM_RULES = {"sum", "product", "neg"}


class _TamedLark(LarkStrategy):
    """``from_lark``'s generator, with the choice between a rule's alternatives steered.

    Plain ``from_lark`` picks a rule's alternatives uniformly. In this grammar that is a
    supercritical branching process (``or_: and_ | or_ "|" and_`` at each of seven levels):
    most draws exceed Hypothesis's nesting limit (300 examples took over 7 minutes, with
    82% of the draws given up). Here a rule's *chain* alternative (a single nonterminal,
    e.g. ``iff: implies``) is taken with probability ``chain`` and the other alternatives
    share the rest; past ``max_nesting`` nested rules only chain alternatives or a bare
    ``NAME`` are taken, so every draw ends. Terminals and the ignored WS/COMMENT tokens are
    drawn exactly as ``from_lark`` draws them.

    With ``kinds=True`` the generator also follows the parser's kind rule (formulas vs.
    arithmetic terms; the grammar itself does not separate them): in a term position (the
    sides of a comparison, predicate arguments) the formula-level rules take their chain
    alternative and ``true``/``false`` are not drawn; in a formula position ``+ - *`` and
    bare numbers are not drawn. Otherwise most strings would be grammatical but ill-kinded
    (``X a + 1``, a bare number) and be thrown away.
    """

    def __init__(self, grammar: Lark, start: str, explicit: dict, *, kinds: bool,
                 chain: float = 0.8, max_nesting: int = 45):
        super().__init__(grammar, start, explicit, st.characters(codec="utf-8"))
        self.kinds = kinds
        self.chain = chain
        self.max_nesting = max_nesting
        self.nesting = 0
        self.context = ["formula"]
        self.options = {}
        for name, strategy in self.nonterminal_strategies.items():
            expansions = list(strategy.elements)
            chains = [x for x in expansions if len(x) == 1 and isinstance(x[0], NonTerminal)]
            others = [x for x in expansions if x not in chains]
            self.options[name] = (chains, others)

    def do_draw(self, data):
        self.nesting = 0
        self.context = ["formula"]
        return super().do_draw(data)

    def _allowed(self, name: str, expansion: tuple) -> bool:
        if not self.kinds:
            return True
        term = self.context[-1] == "term"
        if name in _FORMULA_RULES and term or name in _TERM_RULES and not term:
            return False  # only the chain alternative
        if name == "primary" and len(expansion) == 1:
            return expansion[0].name not in (("TRUE", "FALSE") if term else ("NUMBER",))
        return True

    def _choose(self, data, name: str) -> tuple:
        chains, others = self.options[name]
        if self.nesting > self.max_nesting:
            if chains:
                return chains[0]
            names_ = [x for x in others if [y.name for y in x] == ["NAME"]]
            return (names_ or others)[0]  # others are sorted by length
        others = [x for x in others if self._allowed(name, x)]
        if chains and (not others or data.draw(st.integers(0, 99)) < 100 * self.chain):
            return chains[0] if len(chains) == 1 else data.draw(st.sampled_from(chains))
        return data.draw(st.sampled_from(others))

    def draw_symbol(self, data, symbol, draw_state) -> None:
        if isinstance(symbol, Terminal):
            super().draw_symbol(data, symbol, draw_state)
            return
        data.start_span(self.rule_label(symbol.name))
        self.nesting += 1
        try:
            expansion = self._choose(data, symbol.name)
            # the sides of a comparison and the arguments of a call are terms
            term = (symbol.name == "cmp" and len(expansion) == 3) or (
                symbol.name == "primary" and expansion[0].name == "NAME" and len(expansion) > 1
            ) or symbol.name == "__primary_star_1"
            self.context.append("term" if term else self.context[-1])
            try:
                for e in expansion:
                    self.draw_symbol(data, e, draw_state)
                    self.gen_ignore(data, draw_state)
            finally:
                self.context.pop()
        finally:
            self.nesting -= 1
            data.stop_span()


GRAMMAR = _grammar()
# the grammar's rules exactly as from_lark sees them (checks the explicit terminals too)
from_lark(GRAMMAR, start="formula_only", explicit=EXPLICIT).validate()
grammar_strings = _TamedLark(GRAMMAR, "formula_only", EXPLICIT, kinds=True)
any_grammar_strings = _TamedLark(GRAMMAR, "formula_only", EXPLICIT, kinds=False, chain=0.85,
                                 max_nesting=30)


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
@given(any_grammar_strings)
def test_grammar_strings_fail_only_kind_checks(text: str) -> None:
    """Every string of the grammar lexes and parses; only the post-parse kind checks may
    reject one."""
    try:
        parse_formula(text)
    except SpecError as exc:
        # only the post-parse kind checks may reject a grammatical string
        assert any(m in exc.message for m in (
            "is not a formula", "cannot be used inside an arithmetic term",
            "predicate argument must be", "number out of range")), (text, exc.message)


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
    unary = st.sampled_from([S.Not, S.Next, S.WeakNext, S.Eventually, S.Always])
    binary = st.sampled_from([S.And, S.Or, S.Implies, S.Iff, S.Xor, S.Until, S.Then,
                              S.Release, S.WeakUntil])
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
