"""The minimum-makespan team plan (docs/check.md): breadth-first product search until the
automaton reaches a final state, then the trajectory read back level by level.

Its memory is checked before each level's arrays (:mod:`tltlc.product.search`) against the
command's budget or, without one, the process's hard limits
(:func:`~tltlc.resources.search_memory`); a refusal is a
:class:`~tltlc.resources.SearchMemoryError`. There is no up-front estimate: the search stops
at the first final state, so how much of the joint product it visits is not known before
(docs/performance.md, "Memory: every world search behind the preflight")."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..automata.fspa import Fspa, satisfiable
from ..automata.tables import CubeTable
from ..errors import PlanError
from ..resources import ResourceError, search_memory
from ..world.model import World
from ..world.predicates import BoundPredicates
from .search import (
    DEFAULT_MAX_STATES,
    DeltaTable,
    ProductSearch,
    WorldGraph,
    bound_predicates,
    world_graph,
)

# ------------------------------------------------------------- tasks decided at x_0

UNSATISFIABLE = ("the task is unsatisfiable: no trace reaches a final state of its automaton, "
                 "in any world")
TRAPPED_AT_START = ("the first state x_0 (every agent at its start, nothing served) already "
                    "drives the automaton into the trap")
SATISFIED_AT_START = ("the task is already satisfied: the first state x_0 (every agent at its "
                      "start, nothing served) drives the automaton into a final state")


@dataclass(frozen=True)
class StartVerdict:
    """A task decided before any step: ``kind`` is ``unsatisfiable`` (in logic),
    ``trap`` or ``satisfied`` (q_0 = δ(q_init, x_0) is the trap, or final, in this world);
    ``reason`` says so in words."""

    kind: str
    reason: str


def initial_state(world: World, fspa: Fspa, *, predicates: BoundPredicates | None = None
                  ) -> int:
    """q_0 = δ(q_init, x_0): the automaton's state after the world's first state.
    ``predicates``: ``fspa``'s predicates bound to ``world`` (a Task's), else bound here."""
    bound = bound_predicates(world, fspa, predicates)
    names = list(bound.names)
    starts = np.array([[a.start for a in world.agents]], dtype=np.int64)
    truth = np.asarray(bound.truth(starts, np.zeros((1, len(world.requests)), dtype=bool)),
                       dtype=bool).reshape(1, len(names))
    table = CubeTable(fspa, names)
    return int(table.delta(table.codes(truth))[table.initial, 0])


def start_verdict(world: World, fspa: Fspa, *, predicates: BoundPredicates | None = None
                  ) -> StartVerdict | None:
    """The verdict on a task that is decided before the team takes a step (unsatisfiable,
    trapped or satisfied at x_0), or None for a task worth playing: what ``tltlc train``
    refuses and ``tltlc plan`` and ``tltlc check`` say plainly. ``predicates`` as for
    :func:`initial_state`."""
    if not satisfiable(fspa):
        return StartVerdict("unsatisfiable", UNSATISFIABLE)
    q0 = fspa.states[initial_state(world, fspa, predicates=predicates)]
    if q0.trap:
        return StartVerdict("trap", TRAPPED_AT_START)
    if q0.final:
        return StartVerdict("satisfied", SATISFIED_AT_START)
    return None

# ------------------------------------------------------------------------------ plan


@dataclass(frozen=True)
class PlanStep:
    vertex: int           # vertex index
    label: str            # vertex name as users write it
    service: str | None   # the request this agent served at this step (finished at t)


@dataclass(frozen=True)
class AgentPlan:
    agent: str
    steps: tuple[PlanStep, ...]  # z_0 .. z_T (paper, Def. 3.1): z_0 = (start, None)


@dataclass(frozen=True)
class Plan:
    """The result of :func:`plan`. ``realizable`` is False when no team plan reaches a final
    state within the horizon; then ``reason`` says why and ``needed`` is the minimum makespan
    without the horizon, when the search could find it."""

    world: str
    formula: str
    horizon: int
    realizable: bool
    makespan: int | None
    agents: tuple[AgentPlan, ...]
    fspa_states: tuple[int, ...]          # q_0 .. q_T
    finished: tuple[tuple[str, ...], ...]  # requests finished at each step t = 0 .. T
    explored: int                          # (positions, q) states the search visited
    seconds: float
    reason: str | None = None
    needed: int | None = None

    def positions(self) -> np.ndarray:
        """``int64 [T+1, n_agents]`` vertex indices of the plan's team trajectory."""
        return np.array([[a.steps[t].vertex for a in self.agents]
                         for t in range(len(self.fspa_states))], dtype=np.int64)

    def to_json(self) -> dict:
        out = {
            "format": "tltlc.plan",
            "version": 1,
            "world": self.world,
            "formula": self.formula,
            "horizon": self.horizon,
            "realizable": self.realizable,
            "makespan": self.makespan,
            "agents": [{"agent": a.agent,
                        "steps": [{"t": t, "vertex": s.label, "service": s.service}
                                  for t, s in enumerate(a.steps)]} for a in self.agents],
            "fspa_states": list(self.fspa_states),
            "finished": [list(f) for f in self.finished],
            "explored": self.explored,
            "seconds": round(self.seconds, 6),
        }
        if not self.realizable:
            out["reason"] = self.reason
            out["needed"] = self.needed
        return out



def plan(world: World, fspa: Fspa, *, max_states: int = DEFAULT_MAX_STATES,
         horizon: int | None = None, graph: WorldGraph | None = None,
         predicates: BoundPredicates | None = None) -> Plan:
    """The minimum-makespan team plan whose trajectory drives ``fspa`` into a final state
    within the horizon (``world.horizon`` unless given). Raises :class:`PlanError` when the
    search needs more than ``max_states`` states, and its subclass
    :class:`~tltlc.resources.SearchMemoryError` when its next level would not fit the
    memory limit (module docstring). ``predicates``: ``fspa``'s predicates
    bound to ``world`` (a :class:`~tltlc.task.Task`'s), else bound here (unless ``graph``
    is given)."""
    if not isinstance(fspa, Fspa):   # a decomposed automaton (tltlc.automata.product)
        raise PlanError("the planner searches one automaton; this spec's automaton is "
                        f"decomposed into {len(fspa.components)} components",
                        hint="compile with --decompose never to search the monolithic one")
    return _plan(world, fspa, max_states=max_states, horizon=horizon, graph=graph,
                 predicates=predicates, past_horizon=True)


def plan_within_horizon(world: World, fspa: Fspa, *, max_states: int = DEFAULT_MAX_STATES,
                        graph: WorldGraph | None = None,
                        predicates: BoundPredicates | None = None) -> Plan:
    """:func:`plan`, but the search stops at the horizon: a task it cannot realize within
    the horizon gets the reason ``no team plan reaches a final state within the horizon``
    (``needed`` None) without the search past it that :func:`plan` makes to say how many
    steps a plan would need (the conjunct searches of
    :func:`tltlc.analysis.core.unrealizable_core` ask only whether)."""
    return _plan(world, fspa, max_states=max_states, horizon=None, graph=graph,
                 predicates=predicates, past_horizon=False)


def _plan(world: World, fspa: Fspa, *, max_states: int, horizon: int | None,
          graph: WorldGraph | None, predicates: BoundPredicates | None,
          past_horizon: bool) -> Plan:
    with search_memory():
        return _search(world, fspa, max_states=max_states, horizon=horizon, graph=graph,
                       predicates=predicates, past_horizon=past_horizon)


def _search(world: World, fspa: Fspa, *, max_states: int, horizon: int | None,
            graph: WorldGraph | None, predicates: BoundPredicates | None,
            past_horizon: bool) -> Plan:
    t0 = time.perf_counter()
    H = world.horizon if horizon is None else int(horizon)
    g = graph if graph is not None else world_graph(world, fspa, predicates,
                                                    max_states=max_states)
    d = DeltaTable(fspa, g.predicates)
    ps = ProductSearch(g, [d], max_states)
    pid, (q,) = ps.initial()
    levels = [(pid, q, np.full(1, -1, dtype=np.int64), np.full(1, -1, dtype=np.int64))]

    def result(**kw) -> Plan:
        return Plan(world=world.name, formula=fspa.formula, horizon=H, explored=ps.count,
                    seconds=time.perf_counter() - t0, **kw)

    def unrealizable(reason: str, needed: int | None = None) -> Plan:
        return result(realizable=False, makespan=None, agents=(), fspa_states=(),
                      finished=(), reason=reason, needed=needed)

    if not satisfiable(fspa):
        return unrealizable(UNSATISFIABLE)
    if d.final[q[0]]:
        return _reconstruct(world, g, levels, 0, result)
    if d.trap[q[0]]:
        return unrealizable(TRAPPED_AT_START)
    t = 0
    beyond = False
    while True:
        if t >= H and not past_horizon:
            return unrealizable(f"no team plan reaches a final state within the horizon ({H} "
                                "steps)")
        pid, q, _, _ = levels[-1]
        keep = ~d.trap[q]  # finals end the search before they are expanded
        fi = np.flatnonzero(keep)
        if len(fi) == 0:
            break
        try:
            rep, eidx, nid, (nq,) = ps.successors(t, pid[fi], [q[fi]])
            first, _ = ps.new_states(ps.encode(nid, [nq]))
        except (PlanError, ResourceError):   # past --max-states, or over the memory limit
            if not beyond:
                raise
            return unrealizable(f"no team plan reaches a final state within the horizon ({H} "
                                "steps)")
        t += 1
        levels.append((nid[first], nq[first], fi[rep[first]], eidx[first]))
        hit = np.flatnonzero(d.final[nq[first]])
        if len(hit):
            if t <= H:
                return _reconstruct(world, g, levels, int(hit[0]), result)
            return unrealizable(f"the shortest team plan needs {t} steps, more than the "
                                f"horizon ({H})", needed=t)
        if t >= H and not beyond:
            beyond = True  # look further only to say how many steps a plan would need
    return unrealizable("no team plan reaches a final state, at any horizon (every "
                        "reachable state was explored)")


def _reconstruct(world: World, g: WorldGraph, levels, idx: int, result) -> Plan:
    T = len(levels) - 1
    path = []
    for t in range(T, -1, -1):
        pid, q, parent, edge = levels[t]
        path.append((int(pid[idx]), int(q[idx]), int(edge[idx])))
        idx = int(parent[idx])
    path.reverse()
    names = [r.name for r in world.requests]
    steps: list[list[PlanStep]] = [[] for _ in world.agents]
    finished = []
    before: list[int] | None = None
    for pid, _q, edge in path:
        bits = int(g.e_bits[edge]) if edge >= 0 else 0
        done = [s for s in range(len(names)) if bits >> s & 1]
        finished.append(tuple(names[s] for s in done))
        now = [int(g.pos[pid, i]) for i in range(len(world.agents))]
        served = step_servers(world, done, before, now)
        for i, v in enumerate(now):
            steps[i].append(PlanStep(v, world.graph.labels[v], served.get(i)))
        before = now
    return result(realizable=True, makespan=T,
                  agents=tuple(AgentPlan(a.name, tuple(steps[i]))
                               for i, a in enumerate(world.agents)),
                  fspa_states=tuple(q for _, q, _ in path), finished=tuple(finished))


def step_servers(world: World, done: list[int], before: list[int] | None, now: list[int]
             ) -> dict[int, str]:
    """agent -> the request it served in a step that finished ``done``: an independent
    request's owner, every owner of a shared one; a ``serve: any`` request's first owner
    that stood still on a vertex of ``l(s)`` and served nothing else (an edge records the
    finished set, not the actions: any such owner is a witness of the same outcome)."""
    out: dict[int, str] = {}
    for s in done:
        req = world.requests[s]
        if not req.any_of:
            out.update((i, req.name) for i in req.owners)
    for s in done:
        req = world.requests[s]
        if req.any_of:
            i = next((i for i in req.owners if i not in out and now[i] in req.at
                      and (before is None or before[i] == now[i])), None)
            if i is not None:
                out[i] = req.name
    return out
