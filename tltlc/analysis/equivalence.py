"""Language equality of automata: over all traces (minimal DFAs, a product search) and
over the trajectories a world produces within its horizon."""

from __future__ import annotations

import numpy as np

from ..automata.fspa import Fspa
from ..automata.tables import CubeTable
from ..product.search import DeltaTable, ProductSearch, WorldGraph

ENUMERATE_LETTERS_UP_TO = 12  # language equality: all 2^k letters up to here, else symbolic


def reach_after_one(fspa: Fspa) -> set[int]:
    out = {e.target for e in fspa.outgoing(fspa.initial)}
    todo = list(out)
    while todo:
        q = todo.pop()
        for e in fspa.outgoing(q):
            if e.target not in out:
                out.add(e.target)
                todo.append(e.target)
    return out


def equivalent(a: Fspa, b: Fspa) -> bool:
    """Do two FSPAs accept the same non-empty traces? A product search from the initial
    pair; by all letters when there are at most 12 predicates, else symbolically by
    compatible guard cubes."""
    names = list(a.predicates) + [p for p in b.predicates if p not in a.predicates]
    if len(names) <= ENUMERATE_LETTERS_UP_TO:
        return _equivalent_letters(a, b, names)
    return _equivalent_cubes(a, b, names)


def _equivalent_letters(a: Fspa, b: Fspa, names: list[str]) -> bool:
    k = len(names)
    letters = ((np.arange(1 << k)[:, None] >> np.arange(k)) & 1).astype(bool)
    ta, tb = DeltaTable(a, names), DeltaTable(b, names)
    ta.extend(letters)
    tb.extend(letters)
    Qb = tb.Q
    q1 = np.array([a.initial])
    q2 = np.array([b.initial])
    seen = np.zeros(ta.Q * Qb, dtype=bool)
    while len(q1):
        n1 = ta.table[q1].reshape(-1)
        n2 = tb.table[q2].reshape(-1)
        if np.any(ta.final[n1] != tb.final[n2]):
            return False
        code = np.unique(n1 * Qb + n2)
        code = code[~seen[code]]
        seen[code] = True
        q1, q2 = np.divmod(code, Qb)
    return True


def _equivalent_cubes(a: Fspa, b: Fspa, names: list[str]) -> bool:
    ea, eb = CubeTable(a, names).by_state(), CubeTable(b, names).by_state()
    fa = [s.final for s in a.states]
    fb = [s.final for s in b.states]
    seen = {(a.initial, b.initial)}
    todo = [(a.initial, b.initial)]
    while todo:
        q1, q2 = todo.pop()
        for t1, c1 in ea[q1]:
            for t2, c2 in eb[q2]:
                if (t1, t2) in seen:
                    continue
                if any(((v1 ^ v2) & k1 & k2) == 0 for k1, v1 in c1 for k2, v2 in c2):
                    if fa[t1] != fb[t2]:
                        return False
                    seen.add((t1, t2))
                    todo.append((t1, t2))
    return True


def world_equivalent(graph: WorldGraph, ta: DeltaTable, tb: DeltaTable, horizon: int,
                     max_states: int) -> bool:
    """Do two FSPAs judge every world trajectory ``x_0 .. x_t`` (t <= horizon) alike?"""
    ps = ProductSearch(graph, [ta, tb], max_states)
    pid, (q1, q2) = ps.initial()
    if ta.final[q1[0]] != tb.final[q2[0]]:
        return False
    for t in range(horizon):
        # pairs that can never disagree again: both in the trap, both absorbing-final
        live = ~((ta.trap[q1] & tb.trap[q2]) | (ta.absorbing[q1] & tb.absorbing[q2]))
        pid, q1, q2 = pid[live], q1[live], q2[live]
        if len(pid) == 0:
            return True
        _, _, nid, (n1, n2) = ps.successors(t, pid, [q1, q2])
        if np.any(ta.final[n1] != tb.final[n2]):
            return False
        first, _ = ps.new_states(ps.encode(nid, [n1, n2]))
        pid, q1, q2 = nid[first], n1[first], n2[first]
    return True
