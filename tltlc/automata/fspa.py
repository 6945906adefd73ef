"""The finite state predicate automaton (FSPA) of a formula, and its construction.

``compile_formula`` runs: NNF -> symbolic progression DFA on one shared decision diagram
-> minimal DFA (on the diagram's nodes) -> states numbered breadth-first from the initial
state, so the same formula always gives the same automaton. Guards (canonical DNFs) are
computed from the diagram only when something reads them.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from ..logic import syntax as S
from ..logic.printer import predicate_text, to_text
from .dfa import minimize
from .diagram import Diagram, canonical, paused_gc
from .guards import Cube, GuardCache
from .nnf import NNF, empty_trace_value
from .progression import explore

DEFAULT_MAX_STATES = 100_000


@dataclass(frozen=True)
class State:
    id: int
    final: bool
    trap: bool
    absorbing: bool


class Edge:
    """One edge ``source -> target``. Its guard is computed from the automaton's diagram
    the first time it is read (:class:`tltlc.automata.guards.GuardCache`): ``cover`` (ISOP
    cubes of literal codes), ``dnf`` (cubes of (predicate text, polarity)) and ``guard``
    (ASCII text)."""

    __slots__ = ("source", "target", "_guards")

    def __init__(self, source: int, target: int, guards: GuardCache):
        self.source, self.target, self._guards = source, target, guards

    @property
    def cover(self) -> list[Cube]:
        return self._guards.cover(self.source, self.target)

    @property
    def guard(self) -> str:
        return self._guards.text(self.cover)

    @property
    def dnf(self) -> tuple[tuple[tuple[str, bool], ...], ...]:
        return self._guards.dnf(self.cover)

    def holds(self, valuation: Mapping[str, bool]) -> bool:
        return any(all(bool(valuation[a]) == v for a, v in cube) for cube in self.dnf)

    def _key(self) -> tuple:
        return (self.source, self.target, tuple(self.cover))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Edge) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        return f"Edge({self.source}, {self.target}, {self.guard!r})"


@dataclass(frozen=True)
class Fspa:
    """A compiled automaton. ``diagram`` is its transition function (one root per state,
    leaves = state ids); ``edges`` and their guards are derived from it on first use.

    Predicate ``j`` (diagram variable ``j``, bit ``j`` of a letter) is the parsed node
    ``predicate_nodes[j]``; ``predicates[j]`` is its canonical text, the name that
    valuations, traces and the artifacts use. :func:`compile_formula` keeps the formula's
    own nodes (``atoms``); an automaton read from ``fspa.json`` has only the texts, parsed
    once when ``predicate_nodes`` is first read."""

    formula: str
    predicates: tuple[str, ...]
    initial: int
    states: tuple[State, ...]
    diagram: Diagram
    atoms: tuple[S.Predicate, ...] | None = field(default=None, compare=False, repr=False)

    @functools.cached_property
    def guards(self) -> GuardCache:
        if self.atoms is not None:
            is_cmp = [isinstance(p, S.Compare) for p in self.atoms]
        # a comparison prints with one of < > = (docs/predicates.md); only then parse
        elif any(c in p for p in self.predicates for c in "<>="):
            is_cmp = [isinstance(p, S.Compare) for p in self.predicate_nodes]
        else:
            is_cmp = [False] * len(self.predicates)
        return GuardCache(self.diagram, self.predicates, is_cmp)

    @functools.cached_property
    def edges(self) -> tuple[Edge, ...]:
        """Every edge, states in order, each state's successors in diagram order (the least
        letter leading to each first)."""
        g = self.guards
        return tuple(Edge(q, t, g) for q, t in self.edge_pairs())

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

    def guard_texts(self) -> list[str]:
        """Every edge's ASCII guard, in ``edges`` order, without building the edges."""
        g = self.guards
        with paused_gc():
            return [text for q in range(len(self.states)) for text in g.texts(q)]

    def edge_pairs(self) -> tuple[tuple[int, int], ...]:
        """``(source, target)`` of every edge, in ``edges`` order, without any guard
        (computed once: energy, fspa.json, fspa.dot and the summary all read it)."""
        return self._pairs

    @functools.cached_property
    def _pairs(self) -> tuple[tuple[int, int], ...]:
        succ = self.diagram.successors
        return tuple((q, t) for q in range(len(self.states)) for t in succ(q))

    def outgoing(self, state: int) -> list[Edge]:
        g = self.guards
        return [Edge(state, t, g) for t in self.diagram.successors(state)]

    @functools.cached_property
    def predicate_nodes(self) -> tuple[S.Predicate, ...]:
        """The predicates as typed AST nodes (``predicates`` holds their canonical text):
        ``atoms`` where the automaton was compiled, else its texts parsed (once)."""
        if self.atoms is not None:
            return self.atoms
        from ..logic.parse import parse_predicate

        return tuple(parse_predicate(p) for p in self.predicates)

    def step(self, state: int, valuation: Mapping[str, bool]) -> int:
        """The successor of ``state`` on one letter (every predicate -> truth value)."""
        x = sum(1 << j for j, p in enumerate(self.predicates) if valuation[p])
        return self.diagram.step(state, x)

    def run(self, trace: Iterable[Mapping[str, bool]]) -> list[int]:
        """The states after each letter, starting from the initial state (not included)."""
        return run_states(self.step, self.initial, trace)

    def accepts(self, trace: Sequence[Mapping[str, bool]]) -> bool:
        """Acceptance of a non-empty trace: the state after the last letter is final."""
        return self.states[last_state(self.run, trace)].final


def run_states(step: Callable[[int, Mapping[str, bool]], int], initial: int,
               trace: Iterable[Mapping[str, bool]]) -> list[int]:
    """The states ``step`` goes through from ``initial`` on each letter of ``trace``
    (the initial one not included): an automaton's ``run``."""
    q = initial
    out = []
    for letter in trace:
        q = step(q, letter)
        out.append(q)
    return out


def last_state(run: Callable[[Sequence[Mapping[str, bool]]], list[int]],
               trace: Sequence[Mapping[str, bool]]) -> int:
    """The state after the last letter of a non-empty trace (``accepts`` reads it)."""
    if not trace:
        raise ValueError("tltlc reads at least one letter; the empty trace is not a run")
    return run(trace)[-1]


def compile_formula(formula: S.Formula, max_states: int = DEFAULT_MAX_STATES) -> Fspa:
    """The minimal complete DFA of ``formula`` over its predicates, as an FSPA.

    States are numbered as :func:`_number` says (docs/formats.md)."""
    with paused_gc():
        return _compile(formula, max_states)


def _compile(formula: S.Formula, max_states: int) -> Fspa:
    preds = S.predicates(formula)
    names = [predicate_text(p) for p in preds]
    nnf = NNF({p: i for i, p in enumerate(preds)})
    root = nnf.of(formula)
    raw = explore(nnf, root, len(preds), max_states, empty_trace_value(formula))
    dfa = minimize(raw)
    nodes = dfa.nodes

    var, lo, hi = nodes.var, nodes.lo, nodes.hi
    number = _number(dfa.initial, dfa.roots, lo, hi)
    order = sorted(number, key=number.__getitem__)
    diagram = canonical(var, lo, hi, [dfa.roots[c] for c in order], len(preds),
                        leaves=number)
    # the trap is the one state from which no final state is reachable: in a minimal DFA,
    # the one non-final state whose every letter leads back to itself
    states = tuple(
        State(number[c], dfa.accepting[c], not dfa.accepting[c] and dfa.roots[c] == -c - 1,
              dfa.accepting[c] and dfa.roots[c] == -c - 1)
        for c in order)
    return Fspa(
        formula=to_text(formula),
        predicates=tuple(names),
        initial=0,
        states=states,
        diagram=diagram,
        atoms=tuple(preds),
    )


def _number(initial: int, roots: Sequence[int], lo: Sequence[int], hi: Sequence[int]
            ) -> dict[int, int]:
    """The canonical state numbers: a breadth-first walk over states from ``initial`` (0);
    each state's successor function is walked depth-first, false branch first, and a
    diagram node already walked (for this state or an earlier one) is not walked again;
    states get the next number when first met. The diagram is canonical (one node per
    sub-function), so this depends only on the automaton; it costs one visit per node."""
    number = {initial: 0}
    queue = [initial]
    walked: set[int] = set()
    i = 0
    while i < len(queue):
        stack = [roots[queue[i]]]
        i += 1
        while stack:
            r = stack.pop()
            if r < 0:
                t = -r - 1
                if t not in number:
                    number[t] = len(queue)
                    queue.append(t)
            elif r not in walked:
                walked.add(r)
                stack.append(hi[r])
                stack.append(lo[r])
    return number


def satisfiable(fspa: Fspa) -> bool:
    """Does some non-empty trace reach a final state (a final state after one letter)?
    (No world: the automaton's language is not empty.)"""
    # every state but the initial one is entered by a letter (the automaton is explored
    # from its initial state), so only a lone final initial state needs its edges read
    if any(s.final for s in fspa.states if s.id != fspa.initial):
        return True
    if not fspa.states[fspa.initial].final:
        return False
    seen = {e.target for e in fspa.outgoing(fspa.initial)}
    todo = list(seen)
    while todo:
        for e in fspa.outgoing(todo.pop()):
            if e.target not in seen:
                seen.add(e.target)
                todo.append(e.target)
    return any(fspa.states[q].final for q in seen)
