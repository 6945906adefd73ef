"""Minimization of the explored DFA: Moore partition refinement on the shared diagram.

A round gives every diagram node a *signature*: the node with its leaves replaced by the
current classes of their states, hash-consed (so two nodes get one signature iff they are
the same function of the atoms up to the partition). Nodes are numbered children first, so
one pass in node order computes them all. Two states stay in one class iff they are in one
class now and their roots have one signature. No guard is ever built.
"""

from __future__ import annotations

from dataclasses import dataclass

from .diagram import Builder
from .progression import RawDFA


@dataclass
class MinimalDFA:
    """The classes of the raw states: ``roots[c]`` is class ``c``'s successor function in
    ``nodes`` (leaves = class ids)."""

    initial: int
    accepting: list[bool]
    nodes: Builder
    roots: list[int]


def _signatures(raw: RawDFA, cls: list[int], out: Builder) -> list[int]:
    """Per node of ``raw``, its reference in ``out`` with leaves mapped to ``cls``."""
    var, lo, hi = raw.nodes.var, raw.nodes.lo, raw.nodes.hi
    sig = [0] * len(var)
    unique, ovar, olo, ohi = out._unique, out.var, out.lo, out.hi
    leaf = [-c - 1 for c in cls]
    for r in range(len(var)):
        a, b = lo[r], hi[r]
        a = leaf[-a - 1] if a < 0 else sig[a]
        b = leaf[-b - 1] if b < 0 else sig[b]
        if a == b:
            sig[r] = a
            continue
        key = (var[r], a, b)
        x = unique.get(key)
        if x is None:
            x = unique[key] = len(ovar)
            ovar.append(var[r])
            olo.append(a)
            ohi.append(b)
        sig[r] = x
    return sig


def _root(sig: list[int], cls: list[int], r: int) -> int:
    return -cls[-r - 1] - 1 if r < 0 else sig[r]


def minimize(raw: RawDFA) -> MinimalDFA:
    n = len(raw.roots)
    cls = [1 if a else 0 for a in raw.accepting]
    if len(set(cls)) == 1:
        cls = [0] * n
    count = len(set(cls))
    while True:
        out = Builder()
        sig = _signatures(raw, cls, out)
        sigs: dict[tuple[int, int], int] = {}
        new = [sigs.setdefault((cls[s], _root(sig, cls, raw.roots[s])), len(sigs))
               for s in range(n)]
        cls = new
        if len(sigs) == count:
            break
        count = len(sigs)
    # the partition is stable; one more pass gives the diagram over the final class ids
    out = Builder()
    sig = _signatures(raw, cls, out)
    rep: dict[int, int] = {}
    for s in range(n):
        rep.setdefault(cls[s], s)
    roots = [_root(sig, cls, raw.roots[rep[c]]) for c in range(count)]
    accepting = [raw.accepting[rep[c]] for c in range(count)]
    return MinimalDFA(cls[raw.initial], accepting, out, roots)
