"""Edge guards: BDDs over the atoms, printed as irredundant DNFs of prime implicants.

``Covers.of`` runs Minato's ISOP algorithm (Minato, "Fast generation of prime-irredundant
covers from binary decision diagrams", 1993; after Morreale), which yields a cover whose
cubes are prime implicants and none of which is redundant. Cubes are tuples of
``(variable, polarity)`` in variable order, and a cover is sorted by (size, literals), so
the same BDD always prints the same text. The tests check primality and irredundancy
independently on random formulas.
"""

from __future__ import annotations

from .bdd import BDD, FALSE, TRUE

# A cube is a tuple of literal codes in variable order: 2*v for v, 2*v + 1 for !v.
Cube = tuple[int, ...]


def cube_key(c: Cube) -> tuple[int, Cube]:
    return (len(c), c)


def decode(c: Cube) -> tuple[tuple[int, bool], ...]:
    """The cube as (variable, polarity) pairs."""
    return tuple((code >> 1, not code & 1) for code in c)


class Covers:
    """Prime-irredundant covers of guards, memoized for one compilation."""

    def __init__(self, bdd: BDD):
        self.b = bdd
        self._isop: dict[tuple[int, int], tuple[tuple[Cube, ...], int]] = {}
        self._covers: dict[int, list[Cube]] = {}

    def of(self, f: int) -> list[Cube]:
        r = self._covers.get(f)
        if r is None:
            if f == FALSE:
                r = []
            elif f == TRUE:
                r = [()]
            else:
                single = self._as_cube(f)
                r = [single] if single is not None else sorted(self._run(f, f)[0], key=cube_key)
            self._covers[f] = r
        return r

    def _as_cube(self, f: int) -> Cube | None:
        """The cube ``f`` is, if it is one (each node has a false child): its own cover."""
        b = self.b
        out = []
        while f > 1:
            if b.lo[f] == FALSE:
                out.append(2 * b.var[f])
                f = b.hi[f]
            elif b.hi[f] == FALSE:
                out.append(2 * b.var[f] + 1)
                f = b.lo[f]
            else:
                return None
        return tuple(out) if f == TRUE else None

    def _run(self, lower: int, upper: int) -> tuple[tuple[Cube, ...], int]:
        if lower == FALSE:
            return (), FALSE
        if upper == TRUE:
            return ((),), TRUE
        key = (lower, upper)
        hit = self._isop.get(key)
        if hit is not None:
            return hit
        b = self.b
        v = min(b.var[lower], b.var[upper])
        l0, l1 = b._cof(lower, v)
        u0, u1 = b._cof(upper, v)
        c0, f0 = self._run(b.and_(l0, b.neg(u1)), u0)
        c1, f1 = self._run(b.and_(l1, b.neg(u0)), u1)
        rest = b.or_(b.and_(l0, b.neg(f0)), b.and_(l1, b.neg(f1)))
        cs, fs = self._run(rest, b.and_(u0, u1))
        neg, pos = 2 * v + 1, 2 * v
        cover = tuple((neg,) + c for c in c0) + tuple((pos,) + c for c in c1) + cs
        func = b.or_(b.mk(v, f0, f1), fs)
        self._isop[key] = (cover, func)
        return cover, func


# The one guard printer, in two styles: ASCII, parseable by the formula parser (the
# ``guard`` of fspa.json), and Unicode lines for drawings (fspa.dot, ``tltlc render fspa``).
_STYLES = {"ascii": ("!", " & ", " | "), "unicode": ("¬", " ∧ ", "∨ ")}


def literal_text(name: str, positive: bool, is_comparison: bool, style: str = "ascii") -> str:
    if positive:
        return name
    neg = _STYLES[style][0]
    return f"{neg}({name})" if is_comparison and style == "ascii" else f"{neg}{name}"


def guard_text(cover: list[Cube], names: list[str], comparison: list[bool]) -> str:
    """ASCII text of a DNF (cubes of ``(column, polarity)``); parseable by the parser."""
    if not cover:
        return "false"
    if cover == [()]:
        return "true"
    _, conj, disj = _STYLES["ascii"]
    return disj.join(
        conj.join(literal_text(names[v], p, comparison[v]) for v, p in decode(c)) for c in cover
    )


def guard_lines(dnf: tuple[tuple[tuple[str, bool], ...], ...], predicates: tuple[str, ...],
                per_line: int = 3) -> list[str]:
    """A guard as lines of Unicode: each cube starts a line, ``∨`` in front of all but the
    first; literals in the order of ``predicates``, joined by ``∧``, at most ``per_line``
    of them on a line (a longer cube goes on, indented, on the next). ``true`` for the
    empty cube."""
    _, conj, disj = _STYLES["unicode"]
    order = {a: k for k, a in enumerate(predicates)}
    lines = []
    for k, cube in enumerate(dnf):
        lits = [literal_text(a, v, False, "unicode")
                for a, v in sorted(cube, key=lambda av: order.get(av[0], 0))]
        chunks = [lits[i:i + per_line] for i in range(0, len(lits), per_line)] or [["true"]]
        for j, chunk in enumerate(chunks):
            text = conj.join(chunk)
            if j == 0:
                lines.append(text if k == 0 else disj + text)
            else:
                lines.append("  " + conj + text)
    return lines or ["false"]
