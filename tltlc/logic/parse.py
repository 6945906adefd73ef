"""Parse TLTL spec files and formulas into the frozen AST of :mod:`tltlc.logic.syntax`.

The grammar lives in ``grammar.lark``. Parsing is two passes: Lark (LALR) builds a parse
tree, then :class:`_Builder` turns it into AST nodes, separating formulas from arithmetic
terms and expanding named definitions. Every mistake becomes a :class:`SpecError` with the
file, line, column, the source line and a hint.
"""

from __future__ import annotations

import functools
import math
import re
import sys
from dataclasses import dataclass

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from ..errors import Location, SpecError
from ..limits import MAX_FORMULA_NODES
from . import parser_tables
from . import syntax as S

KEYWORDS = frozenset(
    "spec true false not and or implies iff xor next wnext eventually always until then "
    "release wuntil X WX F G U T R W".split()
)

_OPERAND_START = {
    "NUMBER",
    "NAME",
    "LPAR",
    "TRUE",
    "FALSE",
    "NOT",
    "NEXT",
    "WNEXT",
    "EVENTUALLY",
    "ALWAYS",
    "MINUS",
}
_BINARY_OPS = {"AND", "OR", "IMPLIES", "IFF", "XOR", "UNTIL", "THEN", "RELEASE", "WUNTIL",
               "CMP", "PLUS", "STAR"}
_TOKEN_WORDS = {
    "AND": "'&'",
    "OR": "'|'",
    "IMPLIES": "'->'",
    "IFF": "'<->'",
    "UNTIL": "'U'",
    "THEN": "'T'",
    "RELEASE": "'R'",
    "WUNTIL": "'W'",
    "XOR": "'xor'",
    "WNEXT": "'WX'",
    "CMP": "a comparison",
    "PLUS": "'+'",
    "MINUS": "'-'",
    "STAR": "'*'",
    "RPAR": "')'",
    "LPAR": "'('",
    "COMMA": "','",
    "DEFINE": "':='",
    "SPEC": "'spec'",
    "NAME": "a name",
    "NUMBER": "a number",
    "NOT": "'!'",
    "NEXT": "'X'",
    "EVENTUALLY": "'F'",
    "ALWAYS": "'G'",
    "TRUE": "'true'",
    "FALSE": "'false'",
    "$END": "the end of the file",
}


@functools.lru_cache(maxsize=1)
def _lark() -> Lark:
    """The LALR parser, loaded on first use (never at import time) from the tables shipped
    in the package, never from a cache file anyone else could write (:mod:`.parser_tables`)."""
    return parser_tables.parser()


# ------------------------------------------------------------------------------ API


MAX_DEPTH = 1000


def deep_recursion() -> None:
    """Allow the recursive passes (builder, printer, compiler) formulas MAX_DEPTH deep."""

    need = 8 * MAX_DEPTH + 2000
    if sys.getrecursionlimit() < need:
        sys.setrecursionlimit(need)


def _check_depth(tree: Tree, text: str, path: str) -> None:
    """Reject formulas nested deeper than MAX_DEPTH with a clear error (iteratively)."""
    stack: list[tuple[Tree | Token, int]] = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, Tree):
            if depth > MAX_DEPTH:
                sp = _Builder.span(node)
                raise _error_at(
                    text,
                    path,
                    sp,
                    f"the formula is nested more than {MAX_DEPTH} levels deep",
                    "split it with definitions, or flatten long "
                    "chains of one operator into smaller groups",
                )
            stack.extend((c, depth + 1) for c in node.children)


def parse_spec(text: str, path: str = "<string>") -> S.Spec:
    """Parse a whole spec file: definitions ``name := formula`` and one ``spec`` line."""
    deep_recursion()
    _check_parentheses(text, path)
    _check_keyword_definitions(text, path)
    tree = _run_lark(text, path, "start")
    _check_depth(tree, text, path)
    return _Builder(text, path).spec(tree)


def parse_formula(text: str, path: str = "<formula>") -> S.Formula:
    """Parse one formula (no definitions, no ``spec`` keyword)."""
    deep_recursion()
    _check_parentheses(text, path)
    tree = _run_lark(text, path, "formula_only")
    _check_depth(tree, text, path)
    return _Builder(text, path).formula(tree.children[0])


def parse_predicate(text: str, path: str = "<predicate>") -> S.Predicate:
    """Parse the canonical text of one predicate (an automaton's ``predicates`` entry)."""
    f = parse_formula(text, path)
    if not isinstance(f, (S.Atom, S.Compare)):
        raise SpecError(f"{text!r} is not a predicate", location=Location(path),
                        hint="a predicate is an atom such as go(s1) or a comparison")
    return f


# --------------------------------------------------------------------------- errors


def _loc(text: str, path: str, line: int, column: int, end_column: int | None = None) -> Location:
    lines = text.split("\n")
    src = lines[line - 1] if 0 < line <= len(lines) else ""
    return Location(path, line, column, src, end_column)


def _error_at(
    text: str, path: str, span: S.Span | None, message: str, hint: str | None
) -> SpecError:
    if span is None:
        return SpecError(message, location=Location(path), hint=hint)
    end = span.end_column if span.end_line == span.line else None
    return SpecError(message, location=_loc(text, path, span.line, span.column, end), hint=hint)


_KEYWORD_DEFINITION = re.compile(
    r"(?<![A-Za-z0-9_])(" + "|".join(sorted(KEYWORDS, key=len, reverse=True)) + r")\s*:="
)


def _check_keyword_definitions(text: str, path: str) -> None:
    for lineno, line in enumerate(text.split("\n"), start=1):
        m = _KEYWORD_DEFINITION.search(line.split("#", 1)[0])
        if m:
            raise SpecError(
                f"{m.group(1)!r} is a keyword and cannot be defined",
                location=_loc(text, path, lineno, m.start(1) + 1, m.end(1) + 1),
                hint="choose another name, e.g. phi1",
            )


def _check_parentheses(text: str, path: str) -> None:
    """Unbalanced parentheses get their own message, pointing at the culprit."""
    stack: list[tuple[int, int]] = []
    for lineno, line in enumerate(text.split("\n"), start=1):
        for col, ch in enumerate(line, start=1):
            if ch == "#":
                break
            if ch == "(":
                stack.append((lineno, col))
            elif ch == ")":
                if not stack:
                    raise SpecError(
                        "unbalanced parenthesis: this ')' has no matching '('",
                        location=_loc(text, path, lineno, col),
                        hint="remove the ')' or add the missing '(' before it",
                    )
                stack.pop()
    if stack:
        lineno, col = stack[-1]
        raise SpecError(
            "unbalanced parenthesis: this '(' is never closed",
            location=_loc(text, path, lineno, col),
            hint="add the missing ')'",
        )


def _run_lark(text: str, path: str, start: str) -> Tree:
    try:
        return _lark().parse(text, start=start)
    except UnexpectedInput as exc:
        raise _syntax_error(text, path, exc) from None


def _tokens(text: str) -> list[Token]:
    """The tokens of ``text`` (comments and whitespace skipped), as far as they lex."""
    out: list[Token] = []
    try:
        for tok in _lark().lex(text):
            out.append(tok)
    except UnexpectedInput:
        pass
    return out


def _token_loc(text: str, path: str, tok: Token) -> Location:
    return _loc(
        text,
        path,
        tok.line or 1,
        tok.column or 1,
        tok.end_column if tok.end_line == tok.line else None,
    )


def _syntax_error(text: str, path: str, exc: UnexpectedInput) -> SpecError:
    """Lark's error as one of the messages of tests/assets/malformed (by kind)."""
    if isinstance(exc, UnexpectedCharacters):
        return _character_error(text, path, exc)
    tokens = _tokens(text)
    expected = set(getattr(exc, "expected", ()) or ())
    at_end = isinstance(exc, UnexpectedEOF) or (
        isinstance(exc, UnexpectedToken) and exc.token.type == "$END"
    )
    if at_end:
        return _end_error(text, path, tokens, expected)
    assert isinstance(exc, UnexpectedToken)
    return _token_error(text, path, exc.token, tokens, expected)


def _character_error(text: str, path: str, exc: UnexpectedCharacters) -> SpecError:
    pos = exc.pos_in_stream or 0
    ch = text[pos] if pos < len(text) else "?"
    hint = (
        "operators are ! & | -> <-> X F G U T (or ¬ ∧ ∨ ⇒ ⇔ ○ ◇ □, or not and or implies "
        "iff next eventually always until then); comparisons are <= and >="
    )
    if ch in "=<>":
        hint = "comparisons are written <= or >= (a predicate f >= 0); there is no == < >"
    elif ch in "~":
        hint = "negation is written ! or not"
    return SpecError(
        f"unknown operator or character {ch!r}",
        location=_loc(text, path, exc.line, exc.column),
        hint=hint,
    )


def _end_error(text: str, path: str, tokens: list[Token], expected: set[str]) -> SpecError:
    """The file ends where the grammar wants more."""
    operand_expected = "LPAR" in expected
    if not tokens:
        return SpecError(
            "the file is empty",
            location=Location(path, 1, 1, ""),
            hint="write a line `spec <formula>`",
        )
    last = tokens[-1]
    loc = _token_loc(text, path, last)
    if last.type == "SPEC":
        return SpecError(
            "missing formula after `spec`",
            location=loc,
            hint="write the task after the keyword, e.g. `spec F go(s1)`",
        )
    if last.type == "DEFINE":
        return SpecError(
            "missing formula after ':='",
            location=loc,
            hint="a definition looks like `phi1 := go(s1) T do(s1)`",
        )
    if "DEFINE" in expected and last.type == "NAME":
        return SpecError(
            f"missing operator before {str(last)!r}",
            location=loc,
            hint="two formulas cannot stand side by side; join them with an "
            "operator such as & or |",
        )
    if operand_expected:
        return SpecError(
            f"missing operand after {_TOKEN_WORDS.get(last.type, repr(str(last)))}"
            if last.type
            in _BINARY_OPS | {"NOT", "NEXT", "EVENTUALLY", "ALWAYS", "MINUS", "LPAR"}
            else "missing operand at the end of the formula",
            location=loc,
            hint="an operator needs a formula after it",
        )
    return SpecError("unexpected end of file", location=loc, hint="finish the formula")


def _token_error(text: str, path: str, tok: Token, tokens: list[Token], expected: set[str]
                 ) -> SpecError:
    """A token where the grammar wants another."""
    operand_expected = "LPAR" in expected
    idx = next((i for i, t in enumerate(tokens) if t.start_pos == tok.start_pos), None)
    prev = tokens[idx - 1] if idx else None
    loc = _token_loc(text, path, tok)
    what = _TOKEN_WORDS.get(tok.type, repr(str(tok)))
    if "DEFINE" in expected and prev is not None and prev.type == "NAME":
        # a name followed by something that can only start a statement
        return SpecError(
            f"missing operator before {str(prev)!r}",
            location=_token_loc(text, path, prev),
            hint="two formulas cannot stand side by side; join them with an "
            "operator such as & or |",
        )
    if tok.type == "DEFINE":
        if prev is not None and prev.type == "NAME":
            return SpecError(
                f"a definition of {str(prev)!r} inside a formula",
                location=_token_loc(text, path, prev),
                hint="the formula before it is incomplete; finish it first",
            )
        return SpecError(
            "':=' must follow a name",
            location=loc,
            hint="definitions look like `phi1 := go(s1) T do(s1)`",
        )
    if tok.type == "SPEC" and operand_expected:
        return SpecError(
            f"missing operand before {what}",
            location=loc,
            hint="the formula before `spec` is incomplete",
        )
    if tok.type in _BINARY_OPS | {"RPAR", "COMMA"} and operand_expected:
        hint = "an operator needs a formula on each side"
        if prev is not None and prev.type == tok.type and tok.type in {"AND", "OR"}:
            hint = f"write a single {str(tok)!r}: TLTL has no {str(prev) + str(tok)!r}"
        return SpecError(f"missing operand before {what}", location=loc, hint=hint)
    if tok.type == "CMP":
        return SpecError("comparisons do not chain", location=loc, hint="write `a <= b & b <= c`")
    if (
        tok.type in {"NOT", "NEXT", "EVENTUALLY", "ALWAYS", "TRUE", "FALSE"}
        and prev is not None
        and prev.type in {"PLUS", "MINUS", "STAR", "CMP"}
    ):
        return SpecError(
            "a formula cannot be used inside an arithmetic term",
            location=loc,
            hint="only numbers, names and predicate calls may appear in + - * and comparisons",
        )
    if tok.type in _OPERAND_START or tok.type == "SPEC":
        return SpecError(
            f"unexpected {what}: missing operator before it",
            location=loc,
            hint="join formulas with an operator such as & or |, "
            "or start a new statement with `name :=` or `spec`",
        )
    return SpecError(f"unexpected {what}", location=loc, hint="check the formula's syntax")


# -------------------------------------------------------------------------- builder


@dataclass
class _DefInfo:
    name: str
    line: int
    formula: S.Formula | None = None


class _Builder:
    """Turns Lark's tree into AST nodes, resolves definitions and checks kinds."""

    def __init__(self, text: str, path: str):
        self.text = text
        self.path = path
        self.env: dict[str, S.Formula] = {}
        self.all_defs: dict[str, int] = {}
        self.current: str | None = None
        self._sizes: dict[int, int] = {}   # id of a built formula -> its expanded size

    def expanded_size(self, f: S.Formula) -> int:
        """Operators and atoms of ``f`` with every definition copied at its uses, counted
        on the shared nodes (linear in the distinct nodes, not in the expansion)."""
        sizes = self._sizes
        stack = [f]
        while stack:
            g = stack[-1]
            if id(g) in sizes:
                stack.pop()
                continue
            kids = S.children(g)
            todo = [k for k in kids if id(k) not in sizes]
            if todo:
                stack.extend(todo)
                continue
            stack.pop()
            sizes[id(g)] = 1 + sum(sizes[id(k)] for k in kids)
        return sizes[id(f)]

    def check_size(self, f: S.Formula, node: Tree | Token, what: str) -> None:
        n = self.expanded_size(f)
        if n > MAX_FORMULA_NODES:
            raise self.fail(
                node,
                f"{what} expands to {n} operators and atoms, more than {MAX_FORMULA_NODES} "
                "(each use of a definition copies it)",
                "a definition used twice in the next one doubles the formula at each line; "
                "use each definition once, or write the shared part out once",
            )

    def fail(self, node: Tree | Token | S.Span | None, message: str, hint: str | None) -> SpecError:
        span = node if isinstance(node, S.Span) or node is None else self.span(node)
        return _error_at(self.text, self.path, span, message, hint)

    @staticmethod
    def span(node: Tree | Token) -> S.Span | None:
        if isinstance(node, Token):
            if node.line is None:
                return None
            return S.Span(
                node.line,
                node.column or 1,
                node.end_line or node.line,
                node.end_column or node.column or 1,
            )
        meta = node.meta
        if getattr(meta, "empty", True):
            return None
        return S.Span(meta.line, meta.column, meta.end_line, meta.end_column)

    # -- statements
    def spec(self, tree: Tree) -> S.Spec:
        statements = tree.children
        specs: list[Tree] = []
        for st in statements:
            if st.data == "definition":
                name_tok = st.children[0]
                name = str(name_tok)
                if name in KEYWORDS:
                    raise self.fail(
                        name_tok,
                        f"{name!r} is a keyword and cannot be defined",
                        "choose another name, e.g. phi1",
                    )
                if name in self.all_defs:
                    raise self.fail(
                        name_tok,
                        f"{name!r} is defined twice",
                        f"the first definition is on line {self.all_defs[name]}; "
                        "rename one of them",
                    )
                self.all_defs[name] = getattr(name_tok, "line", 0) or 0
        definitions: list[S.Definition] = []
        formula: S.Formula | None = None
        for st in statements:
            if st.data == "definition":
                name_tok, _, body = st.children
                self.current = str(name_tok)
                f = self.formula(body)
                self.check_size(f, name_tok, f"the definition of {self.current!r}")
                self.env[self.current] = f
                definitions.append(S.Definition(self.current, f, self.span(st)))
                self.current = None
            else:
                specs.append(st)
                if len(specs) == 1:
                    formula = self.formula(st.children[1])
                    self.check_size(formula, st.children[0], "the spec formula")
        if not specs:
            raise SpecError(
                "no `spec` line: the file does not say which formula is the task",
                location=_loc(self.text, self.path, 1, 1),
                hint="add a line `spec <formula>`, e.g. `spec F phi1`",
            )
        if len(specs) > 1:
            first = specs[0].children[0]
            raise self.fail(
                specs[1].children[0],
                "a second `spec` line",
                "a file has exactly one task; the first `spec` is on line "
                f"{getattr(first, 'line', '?')}",
            )
        assert formula is not None
        return S.Spec(
            formula=formula, definitions=tuple(definitions), path=self.path, source=self.text
        )

    # -- expressions
    def formula(self, node: Tree | Token) -> S.Formula:
        kind, value = self.expr(node)
        if kind == "formula":
            return value  # type: ignore[return-value]
        if isinstance(value, (S.Name, S.Call)):
            return S.Atom(value, value.span)
        if isinstance(value, S.Num):
            raise self.fail(
                node,
                "a number is not a formula",
                "compare it with a term, e.g. `dist(r1, s1) <= 2`",
            )
        raise self.fail(
            node,
            "an arithmetic term is not a formula",
            "compare it to make a predicate, e.g. `0.5 - dist(r2, s3) >= 0`",
        )

    def term(self, node: Tree | Token) -> S.Term:
        kind, value = self.expr(node)
        if kind == "term":
            return value  # type: ignore[return-value]
        raise self.fail(
            node,
            "a formula cannot be used inside an arithmetic term",
            "only numbers, names and predicate calls may appear in + - * and comparisons",
        )

    def expr(self, node: Tree | Token) -> tuple[str, S.Formula | S.Term]:
        if isinstance(node, Token):  # pragma: no cover - every leaf is wrapped by a rule
            raise self.fail(node, f"unexpected {node!s}", None)
        data = node.data
        sp = self.span(node)
        ch = node.children
        if data == "number":
            txt = str(ch[0])
            try:
                val: int | float = int(txt) if txt.isdigit() else float(txt)
            except ValueError:
                val = math.inf
            if not math.isfinite(val) or (isinstance(val, int) and val.bit_length() > 1000):
                raise self.fail(
                    node,
                    "number out of range",
                    "write numbers smaller than 1e300 in absolute value",
                )
            return "term", S.Num(val, sp)
        if data == "name":
            name = str(ch[0])
            if name in self.env:
                return "formula", self.env[name]
            if name == self.current:
                raise self.fail(
                    node,
                    f"the definition of {name!r} refers to itself",
                    "a definition cannot be recursive; write the formula out",
                )
            if name in self.all_defs:
                raise self.fail(
                    node,
                    f"{name!r} is used before its definition (line {self.all_defs[name]})",
                    "move the definition above its first use",
                )
            return "term", S.Name(name, sp)
        if data == "call":
            name = str(ch[0])
            args = tuple(
                self._arg(a) for a in ch[2:-1] if not (isinstance(a, Token) and a.type == "COMMA")
            )
            return "term", S.Call(name, args, sp)
        if data == "group":
            return self.expr(ch[1])
        if data == "true":
            return "formula", S.Const(True, sp)
        if data == "false":
            return "formula", S.Const(False, sp)
        if data in ("add", "sub", "mul"):
            op = {"add": "+", "sub": "-", "mul": "*"}[data]
            return "term", S.Arith(op, self.term(ch[0]), self.term(ch[2]), sp)
        if data == "neg":
            return "term", S.Neg(self.term(ch[1]), sp)
        if data == "compare":
            op = {"≤": "<=", "≥": ">="}.get(str(ch[1]), str(ch[1]))
            return "formula", S.Compare(op, self.term(ch[0]), self.term(ch[2]), sp)
        unary: dict[str, type[S.Not | S.Next | S.WeakNext | S.Eventually | S.Always]] = {
            "not_": S.Not,
            "next": S.Next,
            "weak_next": S.WeakNext,
            "eventually": S.Eventually,
            "always": S.Always,
        }
        if data in unary:
            return "formula", unary[data](self.formula(ch[1]), sp)
        binary: dict[str, type[S.And | S.Or | S.Implies | S.Iff | S.Xor | S.Until | S.Then
                               | S.Release | S.WeakUntil]] = {
            "and_": S.And,
            "or_": S.Or,
            "implies": S.Implies,
            "iff": S.Iff,
            "xor": S.Xor,
            "until": S.Until,
            "then": S.Then,
            "release": S.Release,
            "weak_until": S.WeakUntil,
        }
        if data in binary:
            return "formula", binary[data](self.formula(ch[0]), self.formula(ch[2]), sp)
        raise AssertionError(f"unknown parse node {data}")  # pragma: no cover

    def _arg(self, node: Tree | Token) -> S.Term:
        if isinstance(node, Tree) and node.data == "name":
            return S.Name(str(node.children[0]), self.span(node))
        kind, value = self.expr(node)
        if kind == "term":
            return value  # type: ignore[return-value]
        raise self.fail(
            node,
            "a predicate argument must be a name, a number or a term",
            "write e.g. `dist(r1, s3)` or `at(r1, 12)`",
        )
