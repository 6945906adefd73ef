"""Symbolic DFA construction by formula progression (derivatives) with BDD guards.

A *state* is a BDD over obligation variables. An obligation variable stands for an NNF
formula that must hold at the next position, tagged strong (the trace must go on: from
``X``, ``F``, ``U``) or weak (it may end: from weak next, ``G``, ``R``). Reading a letter
replaces every obligation by its progression, a BDD over the atoms (on top of the order)
and new obligations (below); the paths through the atom part of the result are the guards
and its sub-BDDs at the obligation level are the successor states. Equal BDDs are equal
states, so propositionally equivalent obligations never make two states. A state accepts
at the end of the trace iff it is true with every strong obligation false and every weak
one true. Atom valuations are never enumerated.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import CompileLimitError
from . import nnf as K
from .bdd import BDD, FALSE, TRUE


@dataclass
class RawDFA:
    """The explored (not yet minimal) automaton; guards are BDD nodes of ``bdd``."""

    bdd: BDD
    num_atoms: int
    initial: int
    accepting: list[bool]
    edges: list[list[tuple[int, int]]]  # per state: (target, guard)


class _Progression:
    def __init__(self, nnf: K.NNF, num_atoms: int, bdd: BDD):
        self.nnf = nnf
        self.k = num_atoms
        self.bdd = bdd
        self.obligation: dict[tuple[int, bool], int] = {}  # (nnf id, strong) -> variable
        self.var_strong: dict[int, bool] = {}
        self.var_node: dict[int, int] = {}
        self._prog: dict[int, int] = {}
        self._prog_var: dict[int, int] = {}
        self._compose: dict[int, int] = {}
        self._split: dict[int, dict[int, int]] = {}

    def var(self, node: int, strong: bool) -> int:
        key = (node, strong)
        v = self.obligation.get(key)
        if v is None:
            v = self.bdd.new_var()
            self.obligation[key] = v
            self.var_strong[v] = strong
            self.var_node[v] = node
        return v

    def prog(self, i: int) -> int:
        """BDD of ``i`` evaluated at the current position."""
        r = self._prog.get(i)
        if r is not None:
            return r
        n, b = self.nnf, self.bdd
        kind, args = n.kind[i], n.args[i]
        if kind == K.TRUE:
            r = TRUE
        elif kind == K.FALSE:
            r = FALSE
        elif kind == K.LIT:
            r = b.literal(args[0], args[1])
        elif kind == K.AND:
            r = TRUE
            for j in args:
                r = b.and_(r, self.prog(j))
        elif kind == K.OR:
            r = FALSE
            for j in args:
                r = b.or_(r, self.prog(j))
        elif kind in (K.X, K.N):
            r = b.literal(self.var(args[0], kind == K.X))
        elif kind == K.F:
            r = b.or_(self.prog(args[0]), b.literal(self.var(i, True)))
        elif kind == K.G:
            r = b.and_(self.prog(args[0]), b.literal(self.var(i, False)))
        elif kind == K.U:
            r = b.or_(self.prog(args[1]),
                      b.and_(self.prog(args[0]), b.literal(self.var(i, True))))
        elif kind == K.R:
            r = b.and_(self.prog(args[1]),
                       b.or_(self.prog(args[0]), b.literal(self.var(i, False))))
        else:  # pragma: no cover
            raise AssertionError(kind)
        self._prog[i] = r
        return r

    def compose(self, s: int) -> int:
        """Replace every obligation variable of state ``s`` by its progression."""
        if s <= 1:
            return s
        r = self._compose.get(s)
        if r is not None:
            return r
        b = self.bdd
        v = b.var[s]
        g = self._prog_var.get(v)
        if g is None:
            g = self.prog(self.var_node[v])
            self._prog_var[v] = g
        r = b.ite(g, self.compose(b.hi[s]), self.compose(b.lo[s]))
        self._compose[s] = r
        return r

    def split(self, f: int) -> dict[int, int]:
        """Successor state -> guard, for a BDD with atom variables on top."""
        b = self.bdd
        if f <= 1 or b.var[f] >= self.k:
            return {f: TRUE}
        r = self._split.get(f)
        if r is not None:
            return r
        v = b.var[f]
        low, high = self.split(b.lo[f]), self.split(b.hi[f])
        r = {}
        for t in low.keys() | high.keys():
            r[t] = b.mk(v, low.get(t, FALSE), high.get(t, FALSE))
        self._split[f] = r
        return r

    def accepts_at_end(self, s: int) -> bool:
        b = self.bdd
        while s > 1:
            s = b.lo[s] if self.var_strong[b.var[s]] else b.hi[s]
        return s == TRUE


def explore(nnf: K.NNF, root: int, num_atoms: int, max_states: int) -> RawDFA:
    """Build the reachable part of the progression DFA of NNF node ``root``."""
    bdd = BDD()
    for _ in range(num_atoms):
        bdd.new_var()
    p = _Progression(nnf, num_atoms, bdd)
    start = bdd.literal(p.var(root, strong=not nnf.empty_value(root)))
    index = {start: 0}
    order = [start]
    edges: list[list[tuple[int, int]]] = []
    i = 0
    while i < len(order):
        s = order[i]
        out = []
        succ = p.split(p.compose(s))
        for t in sorted(succ, key=lambda t: (t not in index, index.get(t, 0), t)):
            j = index.get(t)
            if j is None:
                j = len(order)
                if j >= max_states:
                    raise CompileLimitError(
                        f"the automaton has more than {max_states} states (--max-states)",
                        hint="raise --max-states, or split the task into smaller formulas")
                index[t] = j
                order.append(t)
            out.append((j, succ[t]))
        edges.append(out)
        i += 1
    accepting = [p.accepts_at_end(s) for s in order]
    return RawDFA(bdd, num_atoms, 0, accepting, edges)
