"""Minimization of symbolic DFAs (Moore partition refinement over BDD guards)."""

from __future__ import annotations

from dataclasses import dataclass

from .bdd import FALSE
from .progression import RawDFA


@dataclass
class MinimalDFA:
    """Classes of the raw states; ``edges[c]`` maps target class -> merged guard BDD."""

    initial: int
    accepting: list[bool]
    edges: list[dict[int, int]]


def minimize(raw: RawDFA) -> MinimalDFA:
    b = raw.bdd
    n = len(raw.edges)
    cls = [1 if a else 0 for a in raw.accepting]
    if len(set(cls)) == 1:
        cls = [0] * n
    count = len(set(cls))
    while True:
        sigs: dict[tuple, int] = {}
        new = [0] * n
        for s in range(n):
            merged: dict[int, int] = {}
            for t, g in raw.edges[s]:
                c = cls[t]
                merged[c] = b.or_(merged.get(c, FALSE), g)
            sig = (cls[s], tuple(sorted(merged.items())))
            new[s] = sigs.setdefault(sig, len(sigs))
        cls = new
        if len(sigs) == count:
            break
        count = len(sigs)
    rep: dict[int, int] = {}
    for s in range(n):
        rep.setdefault(cls[s], s)
    edges: list[dict[int, int]] = []
    accepting: list[bool] = []
    for c in range(count):
        s = rep[c]
        merged = {}
        for t, g in raw.edges[s]:
            merged[cls[t]] = b.or_(merged.get(cls[t], FALSE), g)
        edges.append(merged)
        accepting.append(raw.accepting[s])
    return MinimalDFA(cls[raw.initial], accepting, edges)
