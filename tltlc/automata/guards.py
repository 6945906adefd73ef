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
from heapq import heappop, heappush

from .bdd import BDD, FALSE, TRUE
from .diagram import Diagram, paused_gc

#: guards (text and DNF) are written to fspa.json and fspa.dot for automata with at most this
#: many edges; past it the edges carry only source and target, and readers step the
#: automaton by the diagram (docs/formats.md)
GUARDS_UP_TO_EDGES = 10_000

#: ... and whose diagram has at most this many paths from the states' roots to their
#: successors' leaves (:func:`diagram_paths`): an estimate of the guards' total DNF size
#: (cubes), which a chain of 20 xors makes 2^20 on three states (docs/formats.md)
GUARDS_UP_TO_PATHS = 100_000

def diagram_paths(d: Diagram) -> int:
    """The number of paths in ``d`` from every state's root to a leaf, summed over the
    states: the size of the disjoint cover the diagram spells out, which the guards' prime
    irredundant covers stay close to. Linear in the nodes (children come before parents)."""
    paths: list[int] = []
    for _v, lo, hi in d.nodes:
        paths.append((1 if lo < 0 else paths[lo]) + (1 if hi < 0 else paths[hi]))
    return sum(1 if r < 0 else paths[r] for r in d.roots)


def guards_fit(num_edges: int, d: Diagram) -> bool:
    """Whether fspa.json and fspa.dot write the guards of an automaton of ``num_edges``
    edges and diagram ``d``: at most :data:`GUARDS_UP_TO_EDGES` edges and at most
    :data:`GUARDS_UP_TO_PATHS` diagram paths."""
    return num_edges <= GUARDS_UP_TO_EDGES and diagram_paths(d) <= GUARDS_UP_TO_PATHS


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

    def of(self, f: int, split: bool = True) -> list[Cube]:
        """The cover of ``f``, sorted by (size, literals). ``split=False`` skips the search
        for a cut (for the upper factor of a split, which has none below its top)."""
        r = self._covers.get(f)
        if r is not None:
            return r
        if f == FALSE:
            r = []
        elif f == TRUE:
            r = [()]
        elif (single := self._as_cube(f)) is not None:
            r = [single]
        elif split and (parts := self._split(f)) is not None:
            g, h = parts
            r = sorted([x + y for x in self.of(g, split=False) for y in self.of(h)],
                       key=cube_key)
        else:
            r = sorted(self._run(f, f)[0], key=cube_key)
        self._covers[f] = r
        return r

    def _split(self, f: int) -> tuple[int, int] | None:
        """``(g, h)`` with ``f = g & h``, ``g`` over the variables above a cut of the order
        and ``h`` over those below it (the highest such cut), or None.

        ``f`` splits at a cut when every edge that crosses it, apart from edges to false,
        ends in one node ``h``; then ``g`` is ``f`` with ``h`` replaced by true. Minato's
        recursion on ``f`` runs as on ``g`` with ``h`` in place of true (conjunction with
        ``h`` distributes over its ``and``, ``or`` and ``a & !b``), so ISOP(f) is ISOP(g) x
        ISOP(h), cube by cube: product-shaped guards (one factor per independent part of a
        task) are covered factor by factor. The walk visits the nodes in variable order and
        stops at the first cut."""
        b = self.b
        var, lo, hi = b.var, b.lo, b.hi
        pending = {f}
        heap = [(var[f], f)]
        while heap:
            _, u = heappop(heap)
            if u != f and len(pending) == 1:
                return self._replaced(f, u), u
            pending.discard(u)
            for c in (lo[u], hi[u]):
                if c not in pending and c != FALSE:
                    pending.add(c)
                    if c != TRUE:
                        heappush(heap, (var[c], c))
        return None

    def _replaced(self, f: int, h: int) -> int:
        """``f`` with the node ``h`` replaced by true."""
        b = self.b
        var, lo, hi = b.var, b.lo, b.hi
        keep = {h: TRUE}

        def above(x: int) -> int:
            if x <= 1:
                return x
            got = keep.get(x)
            if got is None:
                got = keep[x] = b.mk(var[x], above(lo[x]), above(hi[x]))
            return got

        return above(f)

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

    The guard of ``(q, t)`` is the function "the root of ``q`` leads to leaf ``t``". It is
    built bottom-up over the diagram's nodes, memoized per node (nodes are shared between
    states, so is their work): at a node ``(v, lo, hi)`` a target below one child only has
    that child's cover with the literal ``!v`` (or ``v``) in front, which is exactly what
    ISOP returns for it (``c0 = ISOP(f0)``, ``c1 = cs = 0`` in Minato's recursion); a
    target below both children has its BDD built (memoized per node and target) and covered
    by :class:`Covers`. A single-cube guard carries its text too, extended by one literal
    per node. Either way the cover is the one ISOP gives, sorted by (size, literals)."""

    def __init__(self, diagram: Diagram, names: Sequence[str], comparison: Sequence[bool]):
        self.d = diagram
        self.names = list(names)
        self.bdd = BDD()
        for _ in range(diagram.num_vars):
            self.bdd.new_var()
        self._covers = Covers(self.bdd)
        # node -> {target: (cube, text)} for single-cube guards, ([cubes], None) otherwise
        self._node: dict[int, dict[int, tuple]] = {}
        self._ind: dict[tuple[int, int], int] = {}
        self._state: dict[int, dict[int, list[Cube]]] = {}
        self._lit = [literal_text(names[c >> 1], not c & 1, comparison[c >> 1])
                     for c in range(2 * len(self.names))]

    def entries(self, r: int) -> dict[int, tuple]:
        """Target -> ``(cube, text)`` (a single-cube guard; text ``""`` for the empty cube)
        or ``(cover, None)``, for every leaf below ``r``, in lo-first first-leaf order."""
        if r < 0:
            return {-r - 1: ((), "")}
        got = self._node.get(r)
        if got is not None:
            return got
        v, lo, hi = self.d.nodes[r]
        a, b = self.entries(lo), self.entries(hi)
        out = self._prefixed(a, 2 * v + 1)
        if a.keys().isdisjoint(b):
            out.update(self._prefixed(b, 2 * v))
        else:
            for t, e in self._prefixed({t: e for t, e in b.items() if t not in a},
                                       2 * v).items():
                out[t] = e
            for t in a.keys() & b.keys():
                cover = self._covers.of(self.indicator(r, t))
                out[t] = (cover[0], self.text(cover)) if len(cover) == 1 else (cover, None)
        self._node[r] = out
        return out

    def _prefixed(self, entries: dict[int, tuple], code: int) -> dict[int, tuple]:
        """``entries`` with the literal ``code`` in front of every cube."""
        lit, word = (code,), self._lit[code]
        both = word + " & "
        return {t: (lit + c, both + s if s else word) if s is not None
                else ([lit + x for x in c], None) for t, (c, s) in entries.items()}

    def indicator(self, r: int, t: int) -> int:
        """The BDD of "``r`` leads to leaf ``t``", ``t`` a leaf below ``r``."""
        if r < 0:
            return TRUE
        key = (r, t)
        got = self._ind.get(key)
        if got is None:
            v, lo, hi = self.d.nodes[r]
            a, b = self.entries(lo), self.entries(hi)
            got = self.bdd.mk(v, self.indicator(lo, t) if t in a else FALSE,
                              self.indicator(hi, t) if t in b else FALSE)
            self._ind[key] = got
        return got

    # -- covers
    def _root(self, q: int) -> dict[int, tuple]:
        with paused_gc():
            return self.entries(self.d.roots[q])

    def state(self, q: int) -> dict[int, list[Cube]]:
        """Successor -> cover, for every successor of ``q``."""
        got = self._state.get(q)
        if got is None:
            got = self._state[q] = {t: [c] if s is not None else c
                                    for t, (c, s) in self._root(q).items()}
        return got

    def cover(self, q: int, t: int) -> list[Cube]:
        return self.state(q)[t]

    def texts(self, q: int) -> list[str]:
        """The ASCII guards of ``q``'s edges, successors in diagram order."""
        text = self.text
        return [(s or "true") if s is not None else text(c) for c, s in self._root(q).values()]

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
