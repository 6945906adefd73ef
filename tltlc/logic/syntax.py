"""The typed, frozen abstract syntax of TLTL.

Every node carries an optional source :class:`Span`; spans never take part in equality or
hashing, so two formulas are equal exactly when they have the same structure.

Formulas are built from *atoms*: a plain name (``p``), a predicate call (``go(s1)``) or a
comparison of arithmetic terms (``dist(r1, s3) <= 2``). Terms are :class:`Num`, :class:`Name`,
:class:`Call`, :class:`Arith` and :class:`Neg`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union


@dataclass(frozen=True, slots=True)
class Span:
    """1-based source position: start line/column, end line/column (end exclusive)."""

    line: int
    column: int
    end_line: int
    end_column: int


def _span() -> Span | None:
    return field(default=None, compare=False, hash=False, repr=False)  # type: ignore[return-value]


# ----------------------------------------------------------------------------- terms


@dataclass(frozen=True, slots=True)
class Num:
    value: int | float
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Name:
    id: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Call:
    name: str
    args: tuple[Term, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Arith:
    op: str  # one of "+", "-", "*"
    left: Term
    right: Term
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Neg:
    operand: Term
    span: Span | None = _span()


Term = Union[Num, Name, Call, Arith, Neg]

# -------------------------------------------------------------------------- formulas


@dataclass(frozen=True, slots=True)
class Const:
    value: bool
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Atom:
    """A Boolean-valued predicate used directly: ``p`` or ``go(s1)``."""

    term: Name | Call
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Compare:
    """The predicate ``left op right`` with ``op`` in ``<=``/``>=``."""

    op: str
    left: Term
    right: Term
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Not:
    operand: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class And:
    left: Formula
    right: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Or:
    left: Formula
    right: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Implies:
    left: Formula
    right: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Iff:
    left: Formula
    right: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Next:
    """Strong next: false at the last position of the trace."""

    operand: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Eventually:
    operand: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Always:
    operand: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Until:
    left: Formula
    right: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Then:
    """``a T b``: ``b`` holds at some later-or-equal position, ``a`` strictly before it."""

    left: Formula
    right: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Xor:
    """``a xor b``: exactly one of ``a`` and ``b`` holds, ``!(a <-> b)``."""

    left: Formula
    right: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class WeakNext:
    """Weak next ``WX a``: ``a`` holds at the next position, or there is none (true at the
    last position); ``WX a = !X !a``."""

    operand: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Release:
    """``a R b``: ``b`` holds up to and including the first ``a``, or to the end of the
    trace; the dual of until, ``a R b = !(!a U !b)``."""

    left: Formula
    right: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class WeakUntil:
    """``a W b``: ``a`` holds until ``b``, or to the end of the trace;
    ``a W b = (a U b) | G a``."""

    left: Formula
    right: Formula
    span: Span | None = _span()


Formula = Union[
    Const, Atom, Compare, Not, And, Or, Implies, Iff, Xor, Next, WeakNext, Eventually,
    Always, Until, Then, Release, WeakUntil,
]
Predicate = Union[Atom, Compare]

UNARY = (Not, Next, WeakNext, Eventually, Always)
BINARY = (And, Or, Implies, Iff, Xor, Until, Then, Release, WeakUntil)


@dataclass(frozen=True, slots=True)
class Definition:
    name: str
    formula: Formula
    span: Span | None = _span()


@dataclass(frozen=True)
class Spec:
    """A parsed spec file: its definitions (expanded) and the task formula."""

    formula: Formula
    definitions: tuple[Definition, ...] = ()
    path: str = "<string>"
    source: str = ""


def children(f: Formula) -> tuple[Formula, ...]:
    """The direct sub-formulas of ``f`` (atoms and constants have none)."""
    if isinstance(f, UNARY):
        return (f.operand,)
    if isinstance(f, BINARY):
        return (f.left, f.right)
    return ()


def predicates(f: Formula) -> list[Predicate]:
    """The distinct atoms of ``f`` in order of first appearance (left to right)."""
    seen: dict[Predicate, None] = {}
    stack = [f]
    out: list[Predicate] = []
    # iterative pre-order, left before right
    while stack:
        g = stack.pop()
        if isinstance(g, (Atom, Compare)):
            if g not in seen:
                seen[g] = None
                out.append(g)
            continue
        stack.extend(reversed(children(g)))
    return out


def go_request(p: Predicate) -> str | None:
    """The request ``s`` of the atom ``go(s)``, else None (a comparison, another call)."""
    if (isinstance(p, Atom) and isinstance(p.term, Call) and p.term.name == "go"
            and len(p.term.args) == 1 and isinstance(p.term.args[0], Name)):
        return p.term.args[0].id
    return None
