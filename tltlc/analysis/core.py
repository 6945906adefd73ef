"""Why a task is unrealizable: the smallest set of its conjuncts that is already
unrealizable in the world (docs/check.md, "Why a task is not realizable").

The task's top-level conjuncts are the operands of its outermost ``&`` (definitions
expanded, nested ``&`` flattened, numbered left to right from 1). A *core* is a set of them
whose conjunction the planner (:func:`tltlc.product.plan.plan`) proves unrealizable: no
team plan reaches a final state of its automaton within the horizon. As removing a conjunct
only weakens the task, every set that holds a core is unrealizable, and every subset of a
realizable set is realizable.

:func:`unrealizable_core` searches the subsets by increasing size (singletons, then pairs,
...; each size in lexicographic order of the conjuncts' numbers), so the first unrealizable
one is a *minimum* core. Each subset costs one planner call (its conjunction compiled, then
planned on one world graph shared by all calls, the search stopped at the horizon:
:func:`tltlc.product.plan.plan_within_horizon`), except those a realizable subset's plan
already settles: its trajectory is checked against every other conjunct, and all subsets of
the conjuncts it satisfies are realizable without a search. Past ``max_calls`` planner
calls in all, it stops; the calls it kept in reserve then shrink the whole set by deletion
(drop each conjunct in turn while what remains is still unrealizable), which gives a
*minimal* core: removing any one of its conjuncts makes it realizable, but a smaller core
may exist. A search past ``max_states`` states (or an automaton past its bound) leaves its
subset undecided; the result says how many were, and claims neither minimum nor minimality
it has not shown.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..automata.decomposed import refuse_product
from ..automata.fspa import DEFAULT_MAX_STATES as DEFAULT_FSPA_MAX_STATES
from ..automata.fspa import Fspa, compile_formula
from ..automata.tables import CubeTable
from ..errors import CompileLimitError, PlanError
from ..logic import syntax as S
from ..product.plan import Plan, plan, plan_within_horizon
from ..product.search import DEFAULT_MAX_STATES, WorldGraph, world_graph
from ..resources import ResourceError
from ..task import Task
from ..world.model import World
from .check import _text_of

MAX_CALLS = 64   # planner calls one core search makes at most
TEXT_LIMIT = 48  # characters of a conjunct's text in a message


# ------------------------------------------------------------------------ conjuncts


@dataclass(frozen=True)
class Conjunct:
    """A top-level conjunct of a spec: its number (1-based, left to right), the formula
    (its source span kept), its text as written (clipped), where it is (``spec.tltl:3:5``,
    or the spec's path alone for a formula without a position) and the world's requests
    and agents its atoms name, in order of first appearance."""

    index: int
    formula: S.Formula
    text: str
    where: str
    requests: tuple[str, ...] = ()
    agents: tuple[str, ...] = ()

    def to_json(self) -> dict:
        sp = self.formula.span
        out: dict = {"index": self.index, "text": self.text, "where": self.where}
        if sp is not None:
            out.update(line=sp.line, column=sp.column, end_line=sp.end_line,
                       end_column=sp.end_column)
        out["requests"] = list(self.requests)
        out["agents"] = list(self.agents)
        return out

    def mentions(self) -> str:
        """``requests a, b and agent r1`` (empty when it names none)."""
        parts = []
        for word, names in (("request", self.requests), ("agent", self.agents)):
            if names:
                parts.append(f"{word}{'s' if len(names) > 1 else ''} {_and(names)}")
        return " and ".join(parts)


def _and(items: list[str] | tuple[str, ...]) -> str:
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _clip(text: str, limit: int = TEXT_LIMIT) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def top_conjuncts(formula: S.Formula) -> list[S.Formula]:
    """The operands of the outermost ``&`` of ``formula``, nested ``&`` flattened, left to
    right (``[formula]`` when it is no conjunction)."""
    out: list[S.Formula] = []
    stack = [formula]
    while stack:
        f = stack.pop()
        if isinstance(f, S.And):
            stack.extend((f.right, f.left))
        else:
            out.append(f)
    return out


def _names(f: S.Formula) -> list[str]:
    """The names its atoms pass to calls (``do(a)``: ``a``; ``at(r1, 12)``: ``r1``)."""
    out: list[str] = []
    stack: list[object] = list(reversed(S.predicates(f)))
    while stack:
        t = stack.pop()
        if isinstance(t, S.Atom):
            stack.append(t.term)
        elif isinstance(t, S.Compare):
            stack.extend((t.right, t.left))
        elif isinstance(t, S.Call):
            stack.extend(reversed(t.args))
        elif isinstance(t, S.Arith):
            stack.extend((t.right, t.left))
        elif isinstance(t, S.Neg):
            stack.append(t.operand)
        elif isinstance(t, S.Name) and t.id not in out:
            out.append(t.id)
    return out


def conjuncts(spec: S.Spec, world: World | None = None) -> list[Conjunct]:
    """The spec's top-level conjuncts (:func:`top_conjuncts`) as :class:`Conjunct`, naming
    the requests and agents of ``world`` their atoms mention."""
    requests = {r.name for r in world.requests} if world is not None else set()
    agents = {a.name for a in world.agents} if world is not None else set()
    out = []
    for i, f in enumerate(top_conjuncts(spec.formula), 1):
        sp = f.span
        where = spec.path if sp is None else f"{spec.path}:{sp.line}:{sp.column}"
        names = _names(f)
        out.append(Conjunct(i, f, _clip(_text_of(spec, f)), where,
                            tuple(n for n in names if n in requests),
                            tuple(n for n in names if n in agents)))
    return out


def conjunction(formulas: Iterable[S.Formula]) -> S.Formula:
    """``f1 & f2 & ...`` (left-associated; ``true`` for none)."""
    out: S.Formula | None = None
    for f in formulas:
        out = f if out is None else S.And(out, f)
    return S.Const(True) if out is None else out


# ----------------------------------------------------------------------------- core


@dataclass(frozen=True)
class Core:
    """The result of :func:`unrealizable_core`.

    ``conjuncts``: the core, in the spec's order, out of ``total`` top-level conjuncts;
    ``reason``: the planner's reason for the core alone. ``minimum``: no smaller set of
    conjuncts is unrealizable (every smaller one was shown realizable); ``minimal``:
    removing any one of its conjuncts makes it realizable (shown). ``calls``: planner
    calls made (at most ``max_calls``, each within ``max_states`` states); ``capped``: the
    call cap stopped the search by increasing size (the core then comes from deletion);
    ``undecided``: the subsets whose automaton or search exceeded its bound."""

    conjuncts: tuple[Conjunct, ...]
    total: int
    reason: str
    minimum: bool
    minimal: bool
    calls: int
    capped: bool
    undecided: int
    max_calls: int
    max_states: int

    def to_json(self) -> dict:
        return {"conjuncts": [c.to_json() for c in self.conjuncts], "total": self.total,
                "reason": self.reason, "minimum": self.minimum, "minimal": self.minimal,
                "calls": self.calls, "max_calls": self.max_calls,
                "max_states": self.max_states, "capped": self.capped,
                "undecided": self.undecided}

    @property
    def adds(self) -> bool:
        """Whether it says more than the planner's reason: False only for a spec of one
        conjunct that names no request or agent (``spec false``)."""
        return self.total > 1 or bool(self.conjuncts[0].mentions())

    def which(self) -> str:
        """``conjuncts 2 and 4 of 5 together``, ``conjunct 3 of 5 alone``, ..."""
        if self.total == 1:
            return "the spec, which is one conjunct"
        nums = [str(c.index) for c in self.conjuncts]
        if len(nums) == 1:
            return f"conjunct {nums[0]} of {self.total} alone"
        if len(nums) == self.total:
            return f"{'only ' if self.minimum else ''}all {self.total} conjuncts together"
        return f"conjuncts {_and(nums)} of {self.total} together"

    def quality(self) -> str:
        """What is known of its size, in words ('' for a minimum core)."""
        if self.minimum:
            if len(self.conjuncts) == self.total and self.total > 1:
                return "every smaller set of them is realizable"
            return ""
        why = []
        if self.capped:
            why.append(f"the search stopped at its cap of {self.max_calls} planner calls")
        if self.undecided:
            why.append(f"{self.undecided} searches were undecided (more than "
                       f"{self.max_states} states, or an automaton past its bound)")
        if self.minimal:
            return (f"minimal, not minimum: removing any one of them makes it realizable, but "
                    f"{' and '.join(why)}, so a smaller set may be unrealizable")
        return f"not shown minimal: {' and '.join(why)}"

    def line(self, limit: int = 4) -> str:
        """One line: ``already unrealizable: conjuncts 2 and 4 together (spec.tltl:3:5
        `F do(a)`, spec.tltl:4:5 `G !at(r1, 12)`)``, at most ``limit`` conjuncts shown; a
        single conjunct also says which requests and agents it mentions."""
        shown = [f"{c.where} `{c.text}`" for c in self.conjuncts[:limit]]
        if len(self.conjuncts) > limit:
            shown.append(f"{len(self.conjuncts) - limit} more")
        if len(self.conjuncts) == 1 and self.conjuncts[0].mentions():
            shown[0] += f", which mentions {self.conjuncts[0].mentions()}"
        if self.total == 1:
            return f"the spec is one conjunct ({shown[0]})"
        q = self.quality()
        return (f"already unrealizable: {self.which()} ({', '.join(shown)})"
                + (f"; {q}" if q else ""))

    def text(self) -> str:
        """Several lines for ``tltlc plan``: the summary (with the core's own planner
        reason where the core is a proper subset), then one line per conjunct."""
        if self.total == 1:
            head = "the spec is one conjunct:"
        else:
            q = self.quality()
            own = (f" ({self.reason})" if len(self.conjuncts) < self.total and self.reason
                   else "")
            head = f"already unrealizable: {self.which()}{own}" + (f"; {q}" if q else "") + ":"
        lines = [head]
        width = max(len(c.where) for c in self.conjuncts)
        for c in self.conjuncts:
            m = c.mentions()
            lines.append(f"  {c.where.ljust(width)}  {c.text}"
                         + (f"  (mentions {m})" if m else ""))
        if self.total > 1:
            lines.append(f"  ({self.calls} planner call{'' if self.calls == 1 else 's'} of at "
                         f"most {self.max_calls}, each within {self.max_states} states)")
        return "\n".join(lines)


class _Search:
    """The planner calls of one core search, and what they settle."""

    def __init__(self, world: World, graph: WorldGraph, formulas: list[S.Formula],
                 reps: list[int], *, max_states: int, fspa_max_states: int):
        self.world, self.graph, self.formulas, self.reps = world, graph, formulas, reps
        self.max_states, self.fspa_max_states = max_states, fspa_max_states
        self.calls = 0
        self.result: dict[frozenset[int], bool | None] = {}   # realizable, or None
        self.reasons: dict[frozenset[int], str] = {}
        self.witnessed: list[frozenset[int]] = []   # sets one plan's trajectory satisfies
        self.unrealizable: list[frozenset[int]] = []
        self._tables: dict[int, CubeTable | None] = {}
        self.undecided: set[frozenset[int]] = set()

    def known(self, s: frozenset[int]) -> bool | None | str:
        """True / False where settled, None where undecided, ``"unknown"`` where untried."""
        if not s or any(s <= w for w in self.witnessed):
            return True
        if any(u <= s for u in self.unrealizable):
            return False
        return self.result.get(s, "unknown")

    def _compile(self, s: frozenset[int]) -> Fspa | None:
        try:
            return compile_formula(conjunction(self.formulas[i] for i in sorted(s)),
                                   self.fspa_max_states)
        except (CompileLimitError, ResourceError):
            return None

    def test(self, s: frozenset[int]) -> bool | None:
        """One planner call on the conjunction of ``s``, its search stopped at the horizon
        (:func:`~tltlc.product.plan.plan_within_horizon`); None: undecided."""
        self.calls += 1
        fspa = self._compile(s)
        p: Plan | None = None
        if fspa is not None:
            try:
                p = plan_within_horizon(self.world, fspa, max_states=self.max_states,
                                        graph=self.graph)
            except (PlanError, ResourceError):
                p = None
        if p is None:
            self.result[s] = None
            self.undecided.add(s)
            return None
        self.result[s] = p.realizable
        if p.realizable:
            self.witnessed.append(s | self._satisfied(p, s))
        else:
            self.unrealizable.append(s)
            self.reasons[s] = p.reason or ""
        return p.realizable

    def _table(self, i: int) -> CubeTable | None:
        if i not in self._tables:
            try:
                f = compile_formula(self.formulas[i], self.fspa_max_states)
                self._tables[i] = CubeTable(f, self.graph.predicates)
            except (CompileLimitError, ResourceError):
                self._tables[i] = None
        return self._tables[i]

    def _satisfied(self, p: Plan, s: frozenset[int]) -> frozenset[int]:
        """The conjuncts outside ``s`` that the plan's trajectory x_0 .. x_T satisfies too:
        their automaton is in a final state after it, so every subset of them and ``s``
        together is realizable (by this very plan)."""
        index = {r.name: j for j, r in enumerate(self.world.requests)}
        finished = np.zeros((len(p.finished), len(self.world.requests)), dtype=bool)
        for t, names in enumerate(p.finished):
            for name in names:
                finished[t, index[name]] = True
        truth = self.graph.bound.truth(p.positions(), finished)
        out = set()
        for i in self.reps:
            if i in s:
                continue
            table = self._table(i)
            if table is None:
                continue
            delta = table.delta(table.codes(truth))   # [Q, T+1]
            q = table.initial
            for t in range(delta.shape[1]):
                q = int(delta[q, t])
            if table.final[q]:
                out.add(i)
        return frozenset(out)


def unrealizable_core(task: Task, *, whole: Plan | None = None,
                      max_states: int = DEFAULT_MAX_STATES, max_calls: int = MAX_CALLS,
                      fspa_max_states: int = DEFAULT_FSPA_MAX_STATES) -> Core | None:
    """The smallest set of ``task``'s top-level conjuncts that is already unrealizable in
    its world (module docstring), or None when the task is realizable. ``whole``: the
    task's own plan where the caller has it (else planned here, within ``max_states``; a
    :class:`~tltlc.errors.PlanError` past it). Every planner call is bounded by
    ``max_states`` states, and there are at most ``max_calls`` of them."""
    world = task.need_world()
    fspa = refuse_product(task.fspa, "the unrealizable core searches the monolithic "
                          "automaton", task.spec_path)
    if whole is None:
        whole = plan(world, fspa, max_states=max_states, predicates=task.predicates)
    if whole.realizable:
        return None
    parts = conjuncts(task.spec, world)
    formulas = [c.formula for c in parts]
    n = len(parts)
    # equal conjuncts (a definition used twice): each set is tried with the first only
    first: dict[S.Formula, int] = {}
    for i, f in enumerate(formulas):
        first.setdefault(f, i)
    reps = sorted(first.values())
    full = frozenset(reps)
    reason = whole.reason or ""

    def core(members: frozenset[int], why: str, minimum: bool, minimal: bool, calls: int,
             capped: bool, undecided: int) -> Core:
        return Core(tuple(parts[i] for i in sorted(members)), n, why, minimum, minimal,
                    calls, capped, undecided, max_calls, max_states)

    if len(reps) == 1:
        return core(full, reason, True, True, 0, False, 0)
    graph = world_graph(world, fspa, task.predicates, max_states=max_states)
    s = _Search(world, graph, formulas, reps, max_states=max_states,
                fspa_max_states=fspa_max_states)
    s.unrealizable.append(full)
    s.reasons[full] = reason
    reserve = min(len(reps), max_calls // 2)   # for the deletion, should the cap stop it
    found: frozenset[int] | None = None
    capped = False
    complete = 0   # every set of at most this many conjuncts is shown realizable
    for k in range(1, len(reps)):
        settled = True
        for combo in itertools.combinations(reps, k):
            sub = frozenset(combo)
            r = s.known(sub)
            if r == "unknown":
                if s.calls >= max_calls - reserve:
                    capped = True
                    break
                r = s.test(sub)
            if r is False:
                found = sub
                break
            settled = settled and r is True
        if found is not None or capped:
            break
        if settled and complete == k - 1:
            complete = k
    if found is None and not capped:
        found = full          # every proper subset is realizable (or undecided)
    if found is None:         # the cap: shrink the whole set by deletion
        current = full
        for i in reps:
            if len(current) == 1:
                break
            rest = current - {i}
            r = s.known(rest)
            if r == "unknown":
                if s.calls >= max_calls:
                    break
                r = s.test(rest)
            if r is False:
                current = rest
        found = current
    minimal = all(s.known(found - {i}) is True for i in found)
    return core(found, s.reasons.get(found, reason), len(found) - 1 <= complete, minimal,
                s.calls, capped, len(s.undecided))
