"""Print formulas and terms as canonical text (ASCII by default, or Unicode).

The printer puts parentheses exactly where precedence and associativity need them, so
``parse_formula(to_text(f)) == f`` for every formula ``f``.
"""

from __future__ import annotations

import functools

from . import syntax as S

# binding strength, loosest first
_LEVEL = {S.Iff: 0, S.Xor: 0, S.Implies: 1, S.Or: 2, S.And: 3, S.Until: 4, S.Then: 4,
          S.Release: 4, S.WeakUntil: 4}
_UNARY_LEVEL = 5
_ATOM_LEVEL = 6

ASCII = {
    S.Iff: "<->",
    S.Xor: "xor",
    S.Implies: "->",
    S.Or: "|",
    S.And: "&",
    S.Until: "U",
    S.Then: "T",
    S.Release: "R",
    S.WeakUntil: "W",
    S.Not: "!",
    S.Next: "X ",
    S.WeakNext: "WX ",
    S.Eventually: "F ",
    S.Always: "G ",
    True: "true",
    False: "false",
}
UNICODE = {
    S.Iff: "⇔",
    S.Xor: "⊕",
    S.Implies: "⇒",
    S.Or: "∨",
    S.And: "∧",
    S.Until: "U",
    S.Then: "T",
    S.Release: "R",
    S.WeakUntil: "W",
    S.Not: "¬",
    S.Next: "○",
    S.WeakNext: "WX ",
    S.Eventually: "◇",
    S.Always: "□",
    True: "⊤",
    False: "⊥",
}


def _level(f: S.Formula) -> int:
    if isinstance(f, S.BINARY):
        return _LEVEL[type(f)]
    if isinstance(f, S.UNARY):
        return _UNARY_LEVEL
    return _ATOM_LEVEL


def to_text(f: S.Formula, unicode: bool = False) -> str:
    """Canonical text of a formula."""
    return _fmt(f, UNICODE if unicode else ASCII)


def _fmt(f: S.Formula, sym: dict) -> str:
    if isinstance(f, S.Const):
        return sym[f.value]
    if isinstance(f, (S.Atom, S.Compare)):
        return predicate_text(f)
    if isinstance(f, S.UNARY):
        inner = _fmt(f.operand, sym)
        if _level(f.operand) < _UNARY_LEVEL:
            inner = f"({inner})"
        op = sym[type(f)]
        if op.endswith(" ") and inner.startswith("("):
            op = op.rstrip()
        return op + inner
    lvl = _LEVEL[type(f)]
    right_assoc = isinstance(f, (S.Implies, S.Until, S.Then, S.Release, S.WeakUntil))
    left_min = lvl + 1 if right_assoc else lvl
    right_min = lvl if right_assoc else lvl + 1
    left = _fmt(f.left, sym)
    right = _fmt(f.right, sym)
    if _level(f.left) < left_min:
        left = f"({left})"
    if _level(f.right) < right_min:
        right = f"({right})"
    return f"{left} {sym[type(f)]} {right}"


@functools.singledispatch
def term_text(t: object) -> str:
    raise TypeError(f"not a term: {t!r}")


@term_text.register
def _(t: S.Num) -> str:
    return repr(t.value)


@term_text.register
def _(t: S.Name) -> str:
    return t.id


@term_text.register
def _(t: S.Call) -> str:
    return f"{t.name}({', '.join(term_text(a) for a in t.args)})"


_TERM_LEVEL = {"+": 1, "-": 1, "*": 2}


def _term_level(t: S.Term) -> int:
    if isinstance(t, S.Arith):
        return _TERM_LEVEL[t.op]
    if isinstance(t, S.Neg):
        return 3
    return 4


@term_text.register
def _(t: S.Arith) -> str:
    lvl = _TERM_LEVEL[t.op]
    left, right = term_text(t.left), term_text(t.right)
    if _term_level(t.left) < lvl:
        left = f"({left})"
    if _term_level(t.right) <= lvl:
        right = f"({right})"
    return f"{left} {t.op} {right}"


@term_text.register
def _(t: S.Neg) -> str:
    inner = term_text(t.operand)
    if _term_level(t.operand) < 3:
        inner = f"({inner})"
    return "-" + inner


def predicate_text(p: S.Predicate) -> str:
    """The canonical text of an atom; it names the atom in automata and traces."""
    if isinstance(p, S.Atom):
        return term_text(p.term)
    return f"{term_text(p.left)} {p.op} {term_text(p.right)}"
