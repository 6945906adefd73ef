"""A naive reference implementation of TLTL robustness, written from the equations alone.

It shares no code with tltlc: formulas are plain nested tuples built by the random
generator below (or by hand), and rendered to tltlc text only so that tltlc can parse them.

Formula nodes::

    ("true",) ("false",)
    ("atom", key)                       # value of trace[key] at t, clipped
    ("cmp", "<=" | ">=", term, term)    # a <= b -> b - a ; a >= b -> a - b, clipped
    ("!", f) ("X", f) ("WX", f) ("F", f) ("G", f)
    ("&", f, g) ("|", f, g) ("->", f, g) ("<->", f, g) ("xor", f, g)
    ("U", f, g) ("T", f, g) ("R", f, g) ("W", f, g)

Term nodes::

    ("num", value) ("var", key) ("+", a, b) ("-", a, b) ("*", a, b) ("neg", a)

Clipping: a predicate's value (an atom's trace value, or a comparison's ``b - a`` /
``a - b`` computed from the raw trace values of its terms) is clipped to
``[-rho_max, rho_max]``. When a comparison's arithmetic gives NaN (inf - inf, 0 * inf) the
equations give no number and the oracle raises :class:`Undefined`; such cases are only
checked for a finite result.

A comparison may also be given a value directly in the trace, under its whole predicate
text; ``direct`` maps a comparison node to that trace key.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping, Sequence

UNARY = ("!", "X", "WX", "F", "G")
BINARY = ("&", "|", "->", "<->", "xor", "U", "T", "R", "W")
ALL_OPS = ("true", "false", "atom", "cmp") + UNARY + BINARY


class Undefined(Exception):
    """The equations give no number (a term evaluates to NaN, e.g. inf - inf)."""


# --------------------------------------------------------------------------- oracle


def _clip(v: float, rho_max: float) -> float:
    if math.isnan(v):
        raise Undefined("a predicate value is NaN")
    if v > rho_max:
        return rho_max
    if v < -rho_max:
        return -rho_max
    return v


def term_value(term: tuple, trace: Mapping[str, Sequence[float]], t: int,
               rho_max: float) -> float:
    """Values read from the trace are clipped to [-rho_max, rho_max] (docs/semantics.md)."""
    kind = term[0]
    if kind == "num":
        return float(term[1])
    if kind == "var":
        return _clip(float(trace[term[1]][t]), rho_max)
    if kind == "neg":
        return -term_value(term[1], trace, t, rho_max)
    a = term_value(term[1], trace, t, rho_max)
    b = term_value(term[2], trace, t, rho_max)
    if kind == "+":
        return a + b
    if kind == "-":
        return a - b
    if kind == "*":
        return a * b
    raise ValueError(term)


def predicate_value(node: tuple, trace: Mapping[str, Sequence[float]], t: int,
                    rho_max: float, direct: Mapping[tuple, str] | None = None) -> float:
    """The clipped value of an atom or a comparison at position t."""
    if node[0] == "atom":
        return _clip(float(trace[node[1]][t]), rho_max)
    assert node[0] == "cmp"
    if direct and node in direct:
        return _clip(float(trace[direct[node]][t]), rho_max)
    a = term_value(node[2], trace, t, rho_max)
    b = term_value(node[3], trace, t, rho_max)
    v = b - a if node[1] == "<=" else a - b
    return _clip(v, rho_max)


def naive_rho(f: tuple, trace: Mapping[str, Sequence[float]], t: int = 0,
              rho_max: float = 1.0e6, direct: Mapping[tuple, str] | None = None) -> float:
    """rho(f, t) straight from the equations (memoised on (node, t) only for speed)."""
    lengths = {len(v) for v in trace.values()}
    assert len(lengths) == 1
    n = lengths.pop() - 1
    memo: dict[tuple[tuple, int], float] = {}

    def rho(g: tuple, s: int) -> float:
        key = (g, s)
        if key in memo:
            return memo[key]
        op = g[0]
        if op == "true":
            v = rho_max
        elif op == "false":
            v = -rho_max
        elif op in ("atom", "cmp"):
            v = predicate_value(g, trace, s, rho_max, direct)
        elif op == "!":
            v = -rho(g[1], s)
        elif op == "&":
            v = min(rho(g[1], s), rho(g[2], s))
        elif op == "|":
            v = max(rho(g[1], s), rho(g[2], s))
        elif op == "->":
            v = max(-rho(g[1], s), rho(g[2], s))
        elif op == "<->":
            a, b = rho(g[1], s), rho(g[2], s)
            v = min(max(-a, b), max(-b, a))
        elif op == "xor":   # !(a <-> b)
            a, b = rho(g[1], s), rho(g[2], s)
            v = -min(max(-a, b), max(-b, a))
        elif op == "X":
            v = rho(g[1], s + 1) if s < n else -rho_max
        elif op == "WX":
            v = rho(g[1], s + 1) if s < n else rho_max
        elif op == "R":     # min over t' of max(b(t'), max over t'' in [t, t') of a(t''))
            v = rho_max  # empty min over t'
            for s1 in range(s, n + 1):
                inner = -rho_max  # empty max over t''
                for s2 in range(s, s1):
                    inner = max(inner, rho(g[1], s2))
                v = min(v, max(rho(g[2], s1), inner))
        elif op == "W":     # (a U b) | G a
            v = max(rho(("U", g[1], g[2]), s), rho(("G", g[1]), s))
        elif op == "F":
            v = -rho_max  # empty max
            for s1 in range(s, n + 1):
                v = max(v, rho(g[1], s1))
        elif op == "G":
            v = rho_max  # empty min
            for s1 in range(s, n + 1):
                v = min(v, rho(g[1], s1))
        elif op in ("U", "T"):
            v = -rho_max  # empty max over t'
            for s1 in range(s, n + 1):
                if op == "U":
                    inner = rho_max  # empty min over t''
                    for s2 in range(s, s1):
                        inner = min(inner, rho(g[1], s2))
                else:
                    inner = -rho_max  # empty max over t''
                    for s2 in range(s, s1):
                        inner = max(inner, rho(g[1], s2))
                v = max(v, min(rho(g[2], s1), inner))
        else:
            raise ValueError(g)
        memo[key] = v
        return v

    return rho(f, t)


# ------------------------------------------------------------------------ rendering


def _num_text(v: int | float) -> str:
    return str(v)


def term_text(term: tuple) -> str:
    kind = term[0]
    if kind == "num":
        return _num_text(term[1])
    if kind == "var":
        return term[1]
    if kind == "neg":
        return f"-({term_text(term[1])})" if term[1][0] not in ("num", "var") else \
            "-" + term_text(term[1])
    return f"({term_text(term[1])} {kind} {term_text(term[2])})"


def text(f: tuple) -> str:
    """Fully parenthesised tltlc text of a formula node."""
    op = f[0]
    if op in ("true", "false"):
        return op
    if op == "atom":
        return f[1]
    if op == "cmp":
        return f"({term_text(f[2])} {f[1]} {term_text(f[3])})"
    if op in UNARY:
        return f"({op} {text(f[1])})"
    return f"({text(f[1])} {op} {text(f[2])})"


def leaves(f: tuple) -> list[tuple]:
    """Distinct atom/comparison nodes, in order of first appearance (left to right)."""
    out: list[tuple] = []

    def walk(g: tuple) -> None:
        if g[0] in ("atom", "cmp"):
            if g not in out:
                out.append(g)
        elif g[0] in UNARY:
            walk(g[1])
        elif g[0] in BINARY:
            walk(g[1])
            walk(g[2])

    walk(f)
    return out


def term_vars(term: tuple) -> set[str]:
    if term[0] == "num":
        return set()
    if term[0] == "var":
        return {term[1]}
    return set().union(*(term_vars(x) for x in term[1:]))


def ops_used(f: tuple) -> set[str]:
    out = {f[0]}
    if f[0] in UNARY:
        out |= ops_used(f[1])
    elif f[0] in BINARY:
        out |= ops_used(f[1]) | ops_used(f[2])
    return out


# ------------------------------------------------------------------------ generator

PLAIN_ATOMS = ("p", "q", "r", "go(s1)")
TERM_VARS = ("x", "y", "z", "d(r1, s3)", "p")
# one spelling per number value (2 and 2.0 are the same constant to tltlc)
NUMBERS = (0.5, 1, 2, 3, 1.5, 0, 10)


def random_term(rng: random.Random, depth: int) -> tuple:
    if depth <= 0 or rng.random() < 0.35:
        if rng.random() < 0.3:
            return ("num", rng.choice(NUMBERS))
        return ("var", rng.choice(TERM_VARS))
    k = rng.random()
    if k < 0.15:
        return ("neg", random_term(rng, depth - 1))
    op = rng.choice(("+", "-", "*"))
    return (op, random_term(rng, depth - 1), random_term(rng, depth - 1))


def random_comparison(rng: random.Random) -> tuple:
    left = random_term(rng, 2)
    right = random_term(rng, 2)
    if not term_vars(left) | term_vars(right):
        left = ("var", rng.choice(TERM_VARS))
    return ("cmp", rng.choice(("<=", ">=")), left, right)


def random_leaf_pool(rng: random.Random) -> list[tuple]:
    k = rng.randint(1, 4)
    pool: list[tuple] = []
    while len(pool) < k:
        leaf = (("atom", rng.choice(PLAIN_ATOMS)) if rng.random() < 0.55
                else random_comparison(rng))
        if leaf not in pool:
            pool.append(leaf)
    return pool


def random_formula(rng: random.Random, pool: Sequence[tuple], depth: int) -> tuple:
    if depth <= 0 or rng.random() < 0.2:
        x = rng.random()
        if x < 0.08:
            return ("true",)
        if x < 0.16:
            return ("false",)
        return rng.choice(pool)
    if rng.random() < 0.4:
        return (rng.choice(UNARY), random_formula(rng, pool, depth - 1))
    return (rng.choice(BINARY), random_formula(rng, pool, depth - 1),
            random_formula(rng, pool, depth - 1))


HUGE = (1e12, -1e12, math.inf, -math.inf)


def random_value(rng: random.Random) -> float:
    x = rng.random()
    if x < 0.45:
        return float(rng.randint(-3, 3))  # ties and exact zeros
    if x < 0.92:
        return rng.uniform(-5.0, 5.0)
    return rng.choice(HUGE)


def random_trace(rng: random.Random, keys: Sequence[str], length: int) -> dict[str, list[float]]:
    return {k: [random_value(rng) for _ in range(length)] for k in keys}
