"""The finite state predicate automaton (FSPA) of a formula, and its construction.

``compile_formula`` runs: NNF -> symbolic progression DFA -> minimal DFA -> guards as
canonical DNFs -> states numbered breadth-first from the initial state (edges of a state in
the order of their guards), so the same formula always gives the same automaton.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..logic import syntax as S
from ..logic.printer import predicate_text, to_text
from .dfa import minimize
from .guards import Covers, decode, guard_text
from .nnf import NNF, empty_trace_value
from .progression import explore

if TYPE_CHECKING:
    from .tables import CubeTable

DEFAULT_MAX_STATES = 100_000


@dataclass(frozen=True)
class State:
    id: int
    final: bool
    trap: bool
    absorbing: bool


@dataclass(frozen=True)
class Edge:
    source: int
    target: int
    guard: str
    dnf: tuple[tuple[tuple[str, bool], ...], ...]  # cubes of (predicate text, polarity)

    def holds(self, valuation: Mapping[str, bool]) -> bool:
        return any(all(bool(valuation[a]) == v for a, v in cube) for cube in self.dnf)


@dataclass(frozen=True)
class Fspa:
    formula: str
    predicates: tuple[str, ...]
    initial: int
    states: tuple[State, ...]
    edges: tuple[Edge, ...]

    @property
    def num_states(self) -> int:
        return len(self.states)

    @property
    def finals(self) -> list[int]:
        return [s.id for s in self.states if s.final]

    @property
    def trap(self) -> int | None:
        for s in self.states:
            if s.trap:
                return s.id
        return None

    def outgoing(self, state: int) -> list[Edge]:
        return [e for e in self.edges if e.source == state]

    @functools.cached_property
    def table(self) -> CubeTable:
        """The automaton's one stepping table (:mod:`tltlc.automata.tables`), built on first
        use. Imported here, not at the top: it needs numpy, which `tltlc compile` of a spec
        alone never loads (about 60 ms of its start-up)."""
        from .tables import CubeTable

        return CubeTable(self)

    @functools.cached_property
    def predicate_nodes(self) -> tuple[S.Predicate, ...]:
        """The predicates as typed AST nodes (``predicates`` holds their canonical text)."""
        from ..logic.parse import parse_predicate

        return tuple(parse_predicate(p) for p in self.predicates)

    def step(self, state: int, valuation: Mapping[str, bool]) -> int:
        """The successor of ``state`` on one letter (every predicate -> truth value)."""
        x = sum(1 << j for j, p in enumerate(self.predicates) if valuation[p])
        t = int(self.table.step([state], [x])[0])
        if t < 0:
            raise AssertionError(f"guards of state {state} do not cover {dict(valuation)}")
        return t

    def run(self, trace: Iterable[Mapping[str, bool]]) -> list[int]:
        """The states after each letter, starting from the initial state (not included)."""
        q = self.initial
        out = []
        for letter in trace:
            q = self.step(q, letter)
            out.append(q)
        return out

    def accepts(self, trace: Sequence[Mapping[str, bool]]) -> bool:
        """Acceptance of a non-empty trace: the state after the last letter is final."""
        if not trace:
            raise ValueError("tltlc reads at least one letter; the empty trace is not a run")
        return self.states[self.run(trace)[-1]].final


def compile_formula(formula: S.Formula, max_states: int = DEFAULT_MAX_STATES) -> Fspa:
    """The minimal complete DFA of ``formula`` over its predicates, as an FSPA."""
    preds = S.predicates(formula)
    names = [predicate_text(p) for p in preds]
    is_cmp = [isinstance(p, S.Compare) for p in preds]
    nnf = NNF({p: i for i, p in enumerate(preds)})
    root = nnf.of(formula)
    raw = explore(nnf, root, len(preds), max_states, empty_trace_value(formula))
    dfa = minimize(raw)
    b = raw.bdd

    cover = Covers(b).of
    keys: dict[int, tuple] = {}

    def guard_key(g: int) -> tuple:
        k = keys.get(g)
        if k is None:
            k = keys[g] = tuple((len(x), x) for x in cover(g))
        return k

    # number states breadth-first; each state's edges ordered by their guard's DNF
    ordered_edges: dict[int, list[tuple[int, int]]] = {}
    for c, targets in enumerate(dfa.edges):
        items = [(t, g) for t, g in targets.items()]
        items.sort(key=lambda tg: guard_key(tg[1]))
        ordered_edges[c] = items
    number = {dfa.initial: 0}
    queue = [dfa.initial]
    i = 0
    while i < len(queue):
        c = queue[i]
        i += 1
        for t, _ in ordered_edges[c]:
            if t not in number:
                number[t] = len(queue)
                queue.append(t)

    # the trap: the one state from which no final state is reachable
    reach_final = {c for c in queue if dfa.accepting[c]}
    changed = True
    while changed:
        changed = False
        for c in queue:
            if c not in reach_final and any(t in reach_final for t in dfa.edges[c]):
                reach_final.add(c)
                changed = True
    states = []
    edges = []
    for c in queue:
        sid = number[c]
        final = dfa.accepting[c]
        absorbing = final and dfa.edges[c].get(c) == 1
        states.append(State(sid, final, c not in reach_final, absorbing))
        for t, g in ordered_edges[c]:
            cv = cover(g)
            dnf = tuple(tuple((names[v], p) for v, p in decode(cube)) for cube in cv)
            edges.append(Edge(sid, number[t], guard_text(cv, names, is_cmp), dnf))
    return Fspa(
        formula=to_text(formula),
        predicates=tuple(names),
        initial=0,
        states=tuple(states),
        edges=tuple(edges),
    )
