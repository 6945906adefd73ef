"""Edge guards: BDDs over the atoms, printed as irredundant DNFs of prime implicants.

``Covers.of`` runs Minato's ISOP algorithm (Minato, "Fast generation of prime-irredundant
covers from binary decision diagrams", 1993; after Morreale), which yields a cover whose
cubes are prime implicants and none of which is redundant. Cubes are tuples of
``(variable, polarity)`` in variable order, and a cover is sorted by (size, literals), so
the same BDD always prints the same text. The tests check primality and irredundancy
independently on random formulas.
"""

from __future__ import annotations

from collections.abc import Sequence

from .bdd import BDD, FALSE, TRUE
from .diagram import Diagram, paused_gc

#: guards (text and DNF) are written to fspa.json and fspa.dot for automata with at most this
#: many edges; past it the edges carry only source and target, and readers step the
#: automaton by the diagram (docs/formats.md)
GUARDS_UP_TO_EDGES = 10_000

# A cube is a tuple of literal codes in variable order: 2*v for v, 2*v + 1 for !v.
Cube = tuple[int, ...]


def cube_key(c: Cube) -> tuple[int, Cube]:
    return (len(c), c)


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
        var, blo, bhi, diff, run = b.var, b.lo, b.hi, b.diff, self._run
        vl, vu = var[lower], var[upper]
        v = vl if vl < vu else vu
        l0, l1 = (blo[lower], bhi[lower]) if vl == v else (lower, lower)
        u0, u1 = (blo[upper], bhi[upper]) if vu == v else (upper, upper)
        c0, f0 = run(diff(l0, u1), u0)
        c1, f1 = run(diff(l1, u0), u1)
        cs, fs = run(b.or_(diff(l0, f0), diff(l1, f1)), b.and_(u0, u1))
        neg, pos = (2 * v + 1,), (2 * v,)
        cover = tuple([neg + c for c in c0] + [pos + c for c in c1]) + cs
        # the cover's function lies between lower and upper: it is lower when they are equal
        func = lower if lower == upper else b.or_(b.mk(v, f0, f1), fs)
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


# ---------------------------------------------------------------- guards on demand

class GuardCache:
    """The guards of a compiled automaton, computed from its transition diagram
    (:mod:`tltlc.automata.diagram`) only when asked, one state at a time, and cached.

    The guard of ``(q, t)`` is the function "the root of ``q`` leads to leaf ``t``". Where
    exactly one path of the diagram leads there, that function is the path's cube, which is
    its own (unique) prime-irredundant cover; otherwise its BDD is built (memoized per
    diagram node and target) and covered by :class:`Covers`. Either way the cover is the one
    ISOP gives, sorted by (size, literals)."""

    def __init__(self, diagram: Diagram, names: Sequence[str], comparison: Sequence[bool]):
        self.d = diagram
        self.names = list(names)
        self.bdd = BDD()
        for _ in range(diagram.num_vars):
            self.bdd.new_var()
        self._covers = Covers(self.bdd)
        self._below: dict[int, frozenset[int]] = {}
        self._ind: dict[tuple[int, int], int] = {}
        self._state: dict[int, dict[int, list[Cube]]] = {}
        self._lit = [literal_text(names[c >> 1], not c & 1, comparison[c >> 1])
                     for c in range(2 * len(self.names))]

    # -- the diagram's paths below a state's root, while they are few
    def paths(self, q: int) -> dict[int, list[Cube]] | None:
        """Successor -> the cubes of the paths from ``q``'s root to it, successors in the
        order of :meth:`Diagram.successors`; None as soon as the paths outnumber the
        successors by more than a small margin (then ISOP is the cheaper way)."""
        nodes = self.d.nodes
        out: dict[int, list[Cube]] = {}
        extra = 0
        stack: list[tuple[int, Cube]] = [(self.d.roots[q], ())]
        pop, push = stack.pop, stack.append
        while stack:
            r, c = pop()
            if r < 0:
                got = out.get(-r - 1)
                if got is None:
                    out[-r - 1] = [c]
                else:
                    got.append(c)
                    extra += 1
                    if extra > 16 + len(out) // 4:
                        return None
                continue
            v, lo, hi = nodes[r]
            push((hi, c + (2 * v,)))
            push((lo, c + (2 * v + 1,)))
        return out

    def below(self, r: int) -> frozenset[int]:
        """The states of the leaves below ``r``."""
        if r < 0:
            return frozenset((-r - 1,))
        got = self._below.get(r)
        if got is None:
            _, lo, hi = self.d.nodes[r]
            got = self._below[r] = self.below(lo) | self.below(hi)
        return got

    def indicator(self, r: int, t: int) -> int:
        """The BDD of "``r`` leads to leaf ``t``"."""
        if r < 0:
            return TRUE if -r - 1 == t else FALSE
        key = (r, t)
        got = self._ind.get(key)
        if got is None:
            if t not in self.below(r):
                got = FALSE
            else:
                v, lo, hi = self.d.nodes[r]
                got = self.bdd.mk(v, self.indicator(lo, t), self.indicator(hi, t))
            self._ind[key] = got
        return got

    # -- covers
    def state(self, q: int) -> dict[int, list[Cube]]:
        """Successor -> cover, for every successor of ``q``."""
        got = self._state.get(q)
        if got is None:
            with paused_gc():
                got = self._compute(q)
        return got

    def _compute(self, q: int) -> dict[int, list[Cube]]:
        root = self.d.roots[q]
        got = self.paths(q)
        if got is None:
            got = {t: self._covers.of(self.indicator(root, t)) for t in self.d.successors(q)}
        else:
            for t, cv in got.items():
                if len(cv) > 1:
                    got[t] = self._covers.of(self.indicator(root, t))
        self._state[q] = got
        return got

    def cover(self, q: int, t: int) -> list[Cube]:
        return self.state(q)[t]

    def texts(self, q: int) -> list[str]:
        """The ASCII guards of ``q``'s edges, successors in diagram order."""
        text = self.text
        return [text(cv) for cv in self.state(q).values()]

    def text(self, cover: list[Cube]) -> str:
        """The ASCII guard of a cover, parseable by the formula parser (literal texts
        cached per code)."""
        if not cover:
            return "false"
        if cover == [()]:
            return "true"
        _, conj, disj = _STYLES["ascii"]
        get = self._lit.__getitem__
        if len(cover) == 1:
            return conj.join(map(get, cover[0]))
        return disj.join([conj.join(map(get, cube)) for cube in cover])

    def dnf(self, cover: list[Cube]) -> tuple[tuple[tuple[str, bool], ...], ...]:
        names = self.names
        return tuple(tuple((names[c >> 1], not c & 1) for c in cube) for cube in cover)
