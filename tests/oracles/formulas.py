"""Random TLTL/LTLf formulas in two syntaxes, a reference evaluator, and DFA comparison.

* :func:`random_formula` draws a seeded random formula and renders it both in
  tltlc syntax and in ltlf2dfa syntax (fully parenthesised in both).
* :func:`holds` is a direct, recursive implementation of LTLf semantics on a
  non-empty finite trace, used to check the oracle itself.
* :func:`find_difference` compares two deterministic automata given as step
  functions, by breadth-first search over their product.

Operators and their spelling:

=========  ==================  ========================
operator   tltlc               ltlf2dfa
=========  ==================  ========================
true       ``true``            ``true``
false      ``false``           ``false``
atom       ``a``               ``a``
not        ``(! f)``           ``!(f)``
and        ``(f & g)``         ``(f & g)``
or         ``(f | g)``         ``(f | g)``
implies    ``(f -> g)``        ``(f -> g)``
iff        ``(f <-> g)``       ``(f <-> g)``
next       ``(X f)``           ``X(f)``  (strong next)
eventually ``(F f)``           ``F(f)``
always     ``(G f)``           ``G(f)``
until      ``(f U g)``         ``(f U g)``
then       ``(f T g)``         ``F((f) & X(F(g)))``
weak next  ``(WX f)``          ``WX(f)``
release    ``(f R g)``         ``(f R g)``
weak until ``(f W g)``         ``((f U g) | G(f))``  (ltlf2dfa has no W)
xor        ``(f xor g)``       ``!((f <-> g))``  (ltlf2dfa has no xor)
=========  ==================  ========================
"""

from __future__ import annotations

import itertools
import random
import re
from collections import deque
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import TypeVar

__all__ = [
    "BINARY_OPS",
    "LEAVES",
    "UNARY_OPS",
    "Formula",
    "find_difference",
    "holds",
    "random_formula",
    "random_formula_tree",
    "to_ltlf2dfa",
    "to_tltlc",
    "valuations",
]

UNARY_OPS: tuple[str, ...] = ("!", "X", "WX", "F", "G")
BINARY_OPS: tuple[str, ...] = ("&", "|", "->", "<->", "xor", "U", "T", "R", "W")
LEAVES: tuple[str, ...] = ("true", "false", "atom")

# Words that are keywords in tltlc's or ltlf2dfa's grammar and so cannot be atoms.
_RESERVED = frozenset(
    {
        "true",
        "false",
        "last",
        "end",
        "spec",
        "not",
        "and",
        "or",
        "implies",
        "iff",
        "next",
        "eventually",
        "always",
        "until",
        "then",
        "xor",
        "release",
        "wuntil",
        "wnext",
    }
)
_ATOM_RE = re.compile(r"[a-z][a-z0-9_]*")


@dataclass(frozen=True)
class Formula:
    """A formula tree node.

    ``op`` is ``"true"``, ``"false"``, ``"atom"`` (then ``name`` is set), one of
    :data:`UNARY_OPS` (one argument) or one of :data:`BINARY_OPS` (two).
    """

    op: str
    args: tuple[Formula, ...] = ()
    name: str = ""

    def __post_init__(self) -> None:
        arity = 1 if self.op in UNARY_OPS else 2 if self.op in BINARY_OPS else 0
        if self.op not in UNARY_OPS + BINARY_OPS + LEAVES or len(self.args) != arity:
            raise ValueError(
                f"bad formula node {self.op!r} with {len(self.args)} arguments"
            )
        if (self.op == "atom") != bool(self.name):
            raise ValueError("exactly the atom nodes carry a name")


def _check_atoms(atoms: Sequence[str]) -> None:
    if not atoms:
        raise ValueError("need at least one atom")
    for a in atoms:
        if not _ATOM_RE.fullmatch(a) or a in _RESERVED:
            raise ValueError(
                f"{a!r} is not usable as an atom in both tltlc and ltlf2dfa"
            )


def random_formula_tree(
    rng: random.Random, atoms: Sequence[str], depth: int
) -> Formula:
    """A random formula of nesting depth at most ``depth`` over ``atoms``.

    At depth > 0 each of the 14 operators and "leaf" is equally likely; a leaf
    is an atom with probability 0.7, else ``true`` or ``false`` (0.15 each).
    """
    _check_atoms(atoms)
    choice = "leaf" if depth <= 0 else rng.choice(("leaf", *UNARY_OPS, *BINARY_OPS))
    if choice == "leaf":
        r = rng.random()
        if r < 0.15:
            return Formula("true")
        if r < 0.30:
            return Formula("false")
        return Formula("atom", name=rng.choice(list(atoms)))
    arity = 1 if choice in UNARY_OPS else 2
    return Formula(
        choice, tuple(random_formula_tree(rng, atoms, depth - 1) for _ in range(arity))
    )


def to_tltlc(f: Formula) -> str:
    """Render in tltlc syntax, every operator application in its own parentheses."""
    if f.op == "atom":
        return f.name
    if f.op in LEAVES:
        return f.op
    if f.op in UNARY_OPS:
        return f"({f.op} {to_tltlc(f.args[0])})"
    return f"({to_tltlc(f.args[0])} {f.op} {to_tltlc(f.args[1])})"


def to_ltlf2dfa(f: Formula) -> str:
    """Render in ltlf2dfa syntax; ``a T b`` becomes ``F((a) & X(F(b)))``, and the two
    operators ltlf2dfa lacks are spelled by their definitions: ``a W b`` as
    ``((a U b) | G(a))``, ``a xor b`` as ``!((a <-> b))``."""
    if f.op == "atom":
        return f.name
    if f.op in LEAVES:
        return f.op
    if f.op in UNARY_OPS:
        return f"{f.op}({to_ltlf2dfa(f.args[0])})"
    left, right = (to_ltlf2dfa(a) for a in f.args)
    if f.op == "T":
        return f"F(({left}) & X(F({right})))"
    if f.op == "W":
        return f"(({left} U {right}) | G({left}))"
    if f.op == "xor":
        return f"!(({left} <-> {right}))"
    return f"({left} {f.op} {right})"


def random_formula(rng: random.Random, atoms: list[str], depth: int) -> tuple[str, str]:
    """A random formula as ``(tltlc_text, ltlf2dfa_text)``; see :func:`random_formula_tree`."""
    tree = random_formula_tree(rng, atoms, depth)
    return to_tltlc(tree), to_ltlf2dfa(tree)


Trace = Sequence[Mapping[str, bool]]


def holds(f: Formula, trace: Trace, i: int = 0) -> bool:
    """LTLf semantics: whether ``f`` holds at position ``i`` of the non-empty ``trace``."""
    n = len(trace)
    if not 0 <= i < n:
        raise ValueError(f"position {i} outside a trace of length {n}")
    op = f.op
    if op == "true":
        return True
    if op == "false":
        return False
    if op == "atom":
        return bool(trace[i][f.name])
    if op == "!":
        return not holds(f.args[0], trace, i)
    if op == "X":
        return i + 1 < n and holds(f.args[0], trace, i + 1)
    if op == "WX":
        return i + 1 >= n or holds(f.args[0], trace, i + 1)
    if op == "F":
        return any(holds(f.args[0], trace, j) for j in range(i, n))
    if op == "G":
        return all(holds(f.args[0], trace, j) for j in range(i, n))
    left, right = f.args
    if op == "&":
        return holds(left, trace, i) and holds(right, trace, i)
    if op == "|":
        return holds(left, trace, i) or holds(right, trace, i)
    if op == "->":
        return not holds(left, trace, i) or holds(right, trace, i)
    if op == "<->":
        return holds(left, trace, i) == holds(right, trace, i)
    if op == "xor":
        return holds(left, trace, i) != holds(right, trace, i)
    if op == "R":   # b up to and including the first a, or to the end
        for j in range(i, n):
            if not holds(right, trace, j):
                return False
            if holds(left, trace, j):
                return True
        return True
    if op == "W":   # a until b, or a to the end
        for j in range(i, n):
            if holds(right, trace, j):
                return True
            if not holds(left, trace, j):
                return False
        return True
    if op == "U":
        for j in range(i, n):
            if holds(right, trace, j):
                return True
            if not holds(left, trace, j):
                return False
        return False
    if op == "T":
        return any(
            holds(left, trace, j)
            and any(holds(right, trace, k) for k in range(j + 1, n))
            for j in range(i, n)
        )
    raise AssertionError(op)


def valuations(atoms: Sequence[str]) -> list[dict[str, bool]]:
    """All ``2^len(atoms)`` valuations of ``atoms``, in binary counting order."""
    return [
        dict(zip(atoms, bits, strict=True))
        for bits in itertools.product((False, True), repeat=len(atoms))
    ]


SA = TypeVar("SA", bound=Hashable)
SB = TypeVar("SB", bound=Hashable)


def find_difference(
    step_a: Callable[[SA, dict[str, bool]], SA],
    init_a: SA,
    acc_a: Callable[[SA], bool],
    step_b: Callable[[SB, dict[str, bool]], SB],
    init_b: SB,
    acc_b: Callable[[SB], bool],
    atoms: Sequence[str],
) -> list[dict[str, bool]] | None:
    """A shortest non-empty trace accepted by exactly one of two DFAs, or ``None``.

    Each automaton is a step function ``(state, valuation) -> state`` (states must
    be hashable), an initial state and an acceptance predicate.  The search is a
    breadth-first search over the reachable product states, trying all
    ``2^len(atoms)`` valuations in each; ``None`` means the two languages agree on
    every non-empty trace over ``atoms`` (the empty trace is not compared).
    Valuations handed to the step functions are fresh dicts over exactly ``atoms``.
    """
    letters = valuations(atoms)
    start = (init_a, init_b)
    parent: dict[tuple[SA, SB], tuple[tuple[SA, SB], int] | None] = {start: None}
    queue: deque[tuple[SA, SB]] = deque([start])
    while queue:
        pair = queue.popleft()
        qa, qb = pair
        for index, letter in enumerate(letters):
            succ = (step_a(qa, dict(letter)), step_b(qb, dict(letter)))
            if acc_a(succ[0]) != acc_b(succ[1]):
                trace = [letter]
                node = pair
                while (link := parent[node]) is not None:
                    node, via = link
                    trace.append(letters[via])
                return [dict(v) for v in reversed(trace)]
            if succ not in parent:
                parent[succ] = (pair, index)
                queue.append(succ)
    return None
