"""The automaton's transition function as one shared, multi-terminal decision diagram.

Every state's successor function (letter -> successor) is one *root* of a hash-consed,
reduced, ordered decision diagram over the atoms, whose leaves are state ids: the shape of
MONA's and Spot's MTBDD-based automata. Two sub-functions that are equal are one node, in
one state or across states, so exploration, minimization and stepping work on nodes, not
on edges, and guards (DNFs) are computed only when a consumer asks for them
(:mod:`tltlc.automata.guards`).

References: an int ``r``. ``r >= 0`` is internal node ``r`` (``nodes[r] = (var, lo, hi)``:
atom ``var`` false -> ``lo``, true -> ``hi``, ``var`` smaller than the variables below
it, ``lo != hi``); ``r < 0`` is the leaf of state ``-r - 1`` (:func:`leaf`, :func:`state_of`).
Children are always created before their parents, so node numbers are a topological order.
This is also the node table of ``fspa.json`` version 2 (docs/formats.md).
"""

from __future__ import annotations

import gc
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field


@contextmanager
def paused_gc() -> Iterator[None]:
    """The cycle collector off for a compilation's burst of allocations (it finds no cycles
    there: diagram and BDD tables are flat lists and dicts of ints; with it on, a large
    compilation spends a third of its time in collections). Restores the previous state."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            # what the burst allocated is long-lived (the automaton and its tables): move
            # it to the oldest generation in O(1) instead of letting the next young
            # collection scan it all (freeze/unfreeze merges the generation lists)
            gc.freeze()
            gc.unfreeze()
            gc.enable()


def leaf(state: int) -> int:
    """The reference of the leaf of ``state``."""
    return -state - 1


def state_of(ref: int) -> int:
    """The state of a leaf reference (``ref < 0``)."""
    return -ref - 1


class Builder:
    """A hash-consing node store: ``mk`` returns the one node of ``(var, lo, hi)``."""

    def __init__(self) -> None:
        self.var: list[int] = []
        self.lo: list[int] = []
        self.hi: list[int] = []
        self._unique: dict[tuple[int, int, int], int] = {}

    def __len__(self) -> int:
        return len(self.var)

    def mk(self, v: int, lo: int, hi: int) -> int:
        if lo == hi:
            return lo
        key = (v, lo, hi)
        r = self._unique.get(key)
        if r is None:
            r = self._unique[key] = len(self.var)
            self.var.append(v)
            self.lo.append(lo)
            self.hi.append(hi)
        return r


@dataclass(frozen=True)
class Diagram:
    """A compiled automaton's transition diagram: ``roots[q]`` is state ``q``'s successor
    function over ``num_vars`` atoms (the FSPA's predicates, in order)."""

    num_vars: int
    nodes: tuple[tuple[int, int, int], ...]
    roots: tuple[int, ...]
    _succ: dict[int, tuple[int, ...]] = field(default_factory=dict, compare=False,
                                              repr=False, hash=False)

    @property
    def num_states(self) -> int:
        return len(self.roots)

    def step(self, q: int, letter: int) -> int:
        """δ(q, letter); ``letter`` is a bitmask, bit ``j`` = atom ``j`` true."""
        r = self.roots[q]
        nodes = self.nodes
        while r >= 0:
            v, lo, hi = nodes[r]
            r = hi if (letter >> v) & 1 else lo
        return -r - 1

    def successors(self, q: int) -> tuple[int, ...]:
        """The distinct successors of ``q``, ordered by the least letter that leads to each
        (letters compared as atom tuples, atom 0 first, false before true): the order of a
        depth-first walk that takes ``lo`` before ``hi``."""
        got = self._succ.get(q)
        if got is None:
            got = tuple(first_leaves(self.nodes, self.roots[q]))
            self._succ[q] = got
        return got

    def to_json(self) -> dict:
        return {"vars": self.num_vars, "nodes": [list(n) for n in self.nodes],
                "roots": list(self.roots)}


def first_leaves(nodes: Sequence[tuple[int, int, int]], root: int) -> Iterator[int]:
    """States of the leaves under ``root`` in lo-first depth-first order, each once."""
    seen_nodes: set[int] = set()
    seen: set[int] = set()
    stack = [root]
    while stack:
        r = stack.pop()
        if r < 0:
            t = -r - 1
            if t not in seen:
                seen.add(t)
                yield t
            continue
        if r in seen_nodes:
            continue
        seen_nodes.add(r)
        _, lo, hi = nodes[r]
        stack.append(hi)
        stack.append(lo)


def canonical(var: Sequence[int], lo: Sequence[int], hi: Sequence[int],
              roots: Sequence[int], num_vars: int,
              leaves: dict[int, int] | None = None) -> Diagram:
    """The part of a node store reachable from ``roots``, renumbered canonically: nodes in
    the order a lo-first depth-first post-order walk from the roots (in state order) first
    finishes them. Leaves are renamed by ``leaves`` (state -> new state), or kept."""
    number: dict[int, int] = {}
    out: list[tuple[int, int, int]] = []
    rename = (lambda r: r) if leaves is None else (lambda r: -leaves[-r - 1] - 1)

    def visit(r: int) -> int:     # depth <= num_vars + 1
        if r < 0:
            return rename(r)
        n = number.get(r)
        if n is None:
            a = visit(lo[r])
            b = visit(hi[r])
            n = number[r] = len(out)
            out.append((var[r], a, b))
        return n

    new_roots = tuple(visit(r) for r in roots)
    return Diagram(num_vars, tuple(out), new_roots)


def from_cubes(num_vars: int, edges: Sequence[Sequence[tuple[int, Sequence[tuple[int, int]]]]],
               where: str = "fspa.json") -> Diagram:
    """The diagram of an automaton given by guards: ``edges[q]`` lists ``(target, cubes)``
    with cubes as ``(care, val)`` bitmasks. The guards of a state must partition the
    letters; a letter with no successor or with two raises ``ValueError``."""
    b = Builder()

    def build(rows: list[tuple[int, int, int]], v: int, q: int) -> int:
        # rows: (care, val, target) of the cubes still consistent with the letters so far
        targets = {t for _, _, t in rows}
        if not rows:
            raise ValueError(f"{where}: the guards of state {q} do not cover every letter")
        if len(targets) == 1 and any(care >> v == 0 for care, _, _ in rows):
            return leaf(rows[0][2])
        if v >= num_vars:
            raise ValueError(f"{where}: the guards of state {q} overlap (a letter has "
                             f"successors {sorted(targets)})")
        bit = 1 << v
        if not any(c & bit for c, _, _ in rows):   # no guard reads atom v here
            return build(rows, v + 1, q)
        lo = [(c, x, t) for c, x, t in rows if not c & bit or not x & bit]
        hi = [(c, x, t) for c, x, t in rows if not c & bit or x & bit]
        return b.mk(v, build(lo, v + 1, q), build(hi, v + 1, q))

    roots = []
    for q, row in enumerate(edges):
        cubes = [(care, val, t) for t, cs in row for care, val in cs]
        roots.append(build(cubes, 0, q))
    return canonical(b.var, b.lo, b.hi, roots, num_vars)
