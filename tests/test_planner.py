"""The exact team planner (tltlc.product.plan): the paper's optimum, replay through the
dynamics, a naive pure-Python search on tiny worlds, world edges and energy.world.json."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import random
from pathlib import Path

import numpy as np
import pytest

from tltlc.analysis.plan import format_plan
from tltlc.automata.energy import energy
from tltlc.automata.fspa import Fspa, compile_formula
from tltlc.errors import PlanError
from tltlc.logic.parse import parse_formula, parse_spec
from tltlc.product.dynamics import Dynamics
from tltlc.product.plan import Plan, plan
from tltlc.product.reach import energy_world_json, world_edges, world_energy, world_reach
from tltlc.world.load import load_world_text
from tltlc.world.model import World
from tltlc.world.predicates import bind_predicates

ROOT = Path(__file__).resolve().parent.parent
WORLD = ROOT / "specs" / "paper" / "world.yaml"
SPEC = ROOT / "specs" / "paper" / "spec.tltl"
LITERAL = ROOT / "specs" / "paper" / "literal.tltl"


def fspa_of(path: Path) -> Fspa:
    return compile_formula(parse_spec(path.read_text(encoding="utf-8"), str(path)).formula)


def fspa_text(text: str) -> Fspa:
    return compile_formula(parse_spec(text).formula)


# ----------------------------------------------------------------- replay helpers


def plan_actions(world: World, p: Plan) -> np.ndarray:
    """The env's integer actions ``[T, n]`` that the plan's steps imply."""
    dyn = Dynamics.of(world)
    T = p.makespan
    out = np.zeros((T, len(world.agents)), dtype=np.int64)
    for i, (ag, ap) in enumerate(zip(world.agents, p.agents, strict=True)):
        for t in range(T):
            v, nxt = ap.steps[t], ap.steps[t + 1]
            if nxt.service is not None:
                s = world.request_index(nxt.service)
                out[t, i] = dyn.base + 1 + ag.services.index(s)
                assert nxt.vertex == v.vertex, "an agent serves where it stands"
            elif nxt.vertex != v.vertex and world.actions == "vertices":
                out[t, i] = nxt.vertex
            elif nxt.vertex != v.vertex:
                out[t, i] = world.graph.neighbors[v.vertex].index(nxt.vertex)
            else:
                out[t, i] = dyn.base
    return out


def replay(world: World, fspa: Fspa, p: Plan) -> list[int]:
    """Drive the env's dynamics with the plan's actions; return q_0 .. q_T."""
    dyn = Dynamics.of(world)
    bound = bind_predicates(list(fspa.predicates), world)
    acts = plan_actions(world, p)
    pos = dyn.starts[None, :].copy()
    fin = np.zeros((1, len(world.requests)), dtype=bool)
    truth = bound.truth(pos, fin)[0]
    q = fspa.step(fspa.initial, dict(zip(fspa.predicates, map(bool, truth), strict=True)))
    qs = [q]
    for t in range(p.makespan):
        pos, bits = dyn.step(pos, acts[t:t + 1])
        assert [int(x) for x in pos[0]] == [a.steps[t + 1].vertex for a in p.agents]
        done = {world.requests[s].name for s in range(len(world.requests)) if bits[0] >> s & 1}
        assert done == set(p.finished[t + 1])
        fin = dyn.finished_bool(bits)
        truth = bound.truth(pos, fin)[0]
        q = fspa.step(q, dict(zip(fspa.predicates, map(bool, truth), strict=True)))
        qs.append(q)
    return qs


def assert_accepted_exactly_at_makespan(world: World, fspa: Fspa, p: Plan) -> None:
    qs = replay(world, fspa, p)
    assert qs == list(p.fspa_states)
    assert fspa.states[qs[-1]].final
    assert not any(fspa.states[q].final for q in qs[:-1])
    assert not any(fspa.states[q].trap for q in qs)


# ------------------------------------------------------------------------ the paper


def test_paper_optimum_is_ten_steps(world):
    fspa = fspa_of(SPEC)
    p = plan(world, fspa)
    assert p.realizable and p.makespan == 10
    r1, r2 = p.agents
    assert (r1.agent, r2.agent) == ("r1", "r2")
    served = {(a.agent, t, s.service) for a in p.agents for t, s in enumerate(a.steps)
              if s.service}
    assert served == {("r2", 6, "s2"), ("r1", 10, "s3"), ("r2", 10, "s3")}
    assert r2.steps[6].label == "5" and r1.steps[10].label == r2.steps[10].label == "12"
    assert r1.steps[0].label == "4" and r2.steps[0].label == "18"
    assert len(r1.steps) == len(r2.steps) == 11
    assert p.finished[6] == ("s2",) and p.finished[10] == ("s3",)
    assert_accepted_exactly_at_makespan(world, fspa, p)
    text = format_plan(p)
    assert "makespan 10" in text and "serve s3" in text


def test_paper_best_plan_through_s1_is_twelve_steps(world):
    # the spec restricted to the s1 branch
    only_s1 = fspa_text("via1 := go(s1) T (do(s1) & (go(s3) T do(s3)))\n"
                        "spec via1 & (!do(s3) U do(s1))\n")
    p = plan(world, only_s1)
    assert p.makespan == 12
    assert_accepted_exactly_at_makespan(world, only_s1, p)
    served = {(a.agent, t, s.service) for a in p.agents for t, s in enumerate(a.steps)
              if s.service}
    assert served == {("r1", 8, "s1"), ("r1", 12, "s3"), ("r2", 12, "s3")}
    # the same from a world where r2 can never reach s2's vertex: the full spec needs 12
    r2 = world.agents[1]
    blocked = dataclasses.replace(world, agents=(
        world.agents[0], dataclasses.replace(r2, reach=tuple(v for v in r2.reach if v != 5))))
    fspa = fspa_of(SPEC)
    q = plan(blocked, fspa)
    assert q.makespan == 12
    assert_accepted_exactly_at_makespan(blocked, fspa, q)


def test_literal_spec_allows_s3_first(world):
    fspa = fspa_of(LITERAL)
    p = plan(world, fspa)
    assert p.realizable and p.makespan == 9  # the printed formula lets s3 go first
    assert_accepted_exactly_at_makespan(world, fspa, p)


def test_plan_json_and_unrealizable(world):
    fspa = fspa_of(SPEC)
    short = dataclasses.replace(world, horizon=9)
    p = plan(short, fspa)
    assert not p.realizable and p.makespan is None and p.needed == 10
    assert "10 steps" in p.reason and "horizon (9)" in p.reason
    obj = p.to_json()
    assert obj["realizable"] is False and obj["needed"] == 10
    json.dumps(obj)
    assert "not realizable" in format_plan(p)
    ok = plan(world, fspa).to_json()
    assert ok["makespan"] == 10 and ok["agents"][1]["steps"][6] == {
        "t": 6, "vertex": "5", "service": "s2"}
    # a task the world can never do: r1 cannot serve s2
    never = plan(world, fspa_text("spec F do(s2) & G !at(r2, 5)"))
    assert not never.realizable and never.needed is None
    assert "any horizon" in never.reason
    # the first state already violates the task
    first = plan(world, fspa_text("spec at(r1, 0)"))
    assert not first.realizable and "x_0" in first.reason


def test_trivial_task_has_makespan_zero(world):
    p = plan(world, fspa_text("spec at(r1, 4)"))
    assert p.realizable and p.makespan == 0
    assert [a.steps[0].label for a in p.agents] == ["4", "18"]


def test_max_states_is_a_clear_error(world):
    with pytest.raises(PlanError) as info:
        plan(world, fspa_of(SPEC), max_states=50)
    assert "more than 50" in info.value.message and "--max-states" in info.value.hint


# ------------------------------------------------------------------ naive search


def naive_successors(world: World, pos: tuple[int, ...]):
    """Every joint action, straight from the contract: move to a neighbour in reach, stay,
    or serve one of the agent's requests."""
    per_agent = []
    for i, ag in enumerate(world.agents):
        opts = [("stay", None)]
        for w in world.graph.neighbors[pos[i]]:
            if w is not None and w in ag.reach:
                opts.append(("move", w))
        for s in ag.services:
            opts.append(("serve", s))
        per_agent.append(opts)
    for joint in itertools.product(*per_agent):
        nxt = tuple(w if kind == "move" else pos[i] for i, (kind, w) in enumerate(joint))
        done = []
        for s, req in enumerate(world.requests):
            ok = all(joint[i] == ("serve", s) and pos[i] in req.at for i in req.owners)
            ok = ok and len({pos[i] for i in req.owners}) == 1
            if ok:
                done.append(s)
        yield nxt, frozenset(done)


@functools.cache
def parsed_call(name: str) -> tuple[str, tuple]:
    f = parse_formula(name).term
    return f.name, tuple(a.id if hasattr(a, "id") else a.value for a in f.args)


def naive_valuation(world: World, names, pos, done) -> dict[str, bool]:
    out = {}
    for name in names:
        fname, arg = parsed_call(name)
        if fname == "go":
            req = world.requests[world.request_index(arg[0])]
            out[name] = any(all(pos[i] == v for i in req.owners) for v in req.at)
        elif fname == "do":
            out[name] = world.request_index(arg[0]) in done
        elif fname == "at":
            out[name] = pos[world.agent_index(arg[0])] == world.graph.index(arg[1])
        else:  # pragma: no cover
            raise AssertionError(name)
    return out


def naive_search(world: World, fspa: Fspa):
    """Pure-Python BFS over (positions, q): (makespan or None, edges, states) with episodes
    ending in a final state, the trap or at the horizon."""
    start = tuple(a.start for a in world.agents)
    q0 = fspa.step(fspa.initial, naive_valuation(world, fspa.predicates, start, frozenset()))
    seen = {(start, q0)}
    frontier = [(start, q0)]
    edges = {(fspa.initial, q0)} if q0 != fspa.initial else set()
    states = {fspa.initial, q0}
    best = 0 if fspa.states[q0].final else None
    for t in range(1, world.horizon + 1):
        nxt = []
        for pos, q in frontier:
            if fspa.states[q].final or fspa.states[q].trap:
                continue
            for npos, done in naive_successors(world, pos):
                nq = fspa.step(q, naive_valuation(world, fspa.predicates, npos, done))
                states.add(nq)
                if nq != q:
                    edges.add((q, nq))
                if best is None and fspa.states[nq].final:
                    best = t
                if (npos, nq) not in seen:
                    seen.add((npos, nq))
                    nxt.append((npos, nq))
        frontier = nxt
    return best, edges, states


TINY = """\
format: tltlc.world
version: 1
name: tiny
graph:
  grid: {{rows: 3, cols: 3}}
  walls: {walls}
requests:
  a: {{at: [{a}]}}
  b: {{at: [{b}]}}
  c: {{at: {c}}}
agents:
  u: {{start: {su}, services: [a, c]}}
  v: {{start: {sv}, services: [b, c]}}
horizon: {h}
actions: {actions}
"""

TINY_SPECS = [
    "spec F do(a) & F do(b)",
    "spec go(a) T (do(a) & (go(c) T do(c)))",
    "spec (F do(a) | F do(b)) & (!do(c) U (do(a) | do(b))) & F do(c)",
    "spec F (do(a) & do(b))",
    "spec G !go(c) & F do(b)",
    "spec F do(c) & G (do(c) -> X do(a))",
    "spec !do(b) U do(a) & F (go(a) & go(b))",
    "spec F (go(b) & X do(b)) & F do(a)",
]


@pytest.mark.parametrize("seed", range(8))
def test_planner_matches_naive_search_on_tiny_worlds(seed):
    rng = random.Random(seed)
    cells = list(range(9))
    walls = rng.choice(["[]", "[[4, 5]]", "[[1, 4], [3, 4]]"])
    c = sorted(rng.sample(cells, rng.choice([1, 2])))
    world = load_world_text(TINY.format(walls=walls, a=rng.choice(cells), b=rng.choice(cells),
                                        c=c, su=rng.choice(cells), sv=rng.choice(cells),
                                        h=rng.choice([3, 5, 7]),
                                        actions=rng.choice(["neighbors", "vertices"])))
    check_against_naive(world, TINY_SPECS)


def test_planner_matches_naive_search_with_three_agents():
    world = load_world_text("""\
format: tltlc.world
version: 1
name: three
graph:
  grid: {rows: 2, cols: 3}
requests:
  a: {at: [0]}
  b: {at: [5, 2]}
  c: {at: [1, 4]}
agents:
  u: {start: 3, services: [a, c]}
  v: {start: 5, services: [b, c]}
  w: {start: 2, services: [c], reach: [1, 2, 4, 5]}
horizon: 5
""")
    check_against_naive(world, ["spec F do(c) & F do(a)", "spec !do(c) U do(b) & F do(c)",
                                "spec F (do(a) & X do(c))"])


def check_against_naive(world: World, specs: list[str]) -> None:
    for text in specs:
        fspa = fspa_text(text)
        best, edges, states = naive_search(world, fspa)
        p = plan(world, fspa)
        assert p.makespan == best, (text, world)
        if best is not None:
            assert_accepted_exactly_at_makespan(world, fspa, p)
        reach = world_reach(world, fspa)
        assert set(reach.edges) == edges, text
        assert set(reach.states) == states, text
        assert world_edges(world, fspa) == edges


# ----------------------------------------------------------------- world energy


def test_world_energy_over_world_edges(world):
    fspa = fspa_of(SPEC)
    edges = world_edges(world, fspa)
    assert edges and all(a != b for a, b in edges)
    full = energy(fspa)
    en = world_energy(world, fspa)
    for q, j in en.J.items():
        if j is not None:  # fewer edges can only lengthen paths
            assert full.J[q] is not None and j >= full.J[q]
    assert en.J[fspa.initial] == 4  # q_init -> ... -> final through the world's edges
    finite = [j for j in en.J.values() if j is not None]
    assert en.trap_value == 1 + max(finite)
    assert en.J[fspa.trap] is None
    # only states that world edges lead to the final state have a finite J
    for s in fspa.states:
        if s.final:
            assert en.J[s.id] == 0


def test_world_energy_literal_spec_drops_unreachable_states(world):
    fspa = fspa_of(LITERAL)
    en = world_energy(world, fspa)
    full = energy(fspa)
    assert all(v is not None for v in full.J.values())  # no trap: every state can finish
    assert any(en.J[q] is None for q in en.J)  # but not through the world's edges


def test_energy_world_json(world, tmp_path):
    from tltlc.artifacts import json_bytes, read_json, write_atomic

    fspa = fspa_of(SPEC)
    en = world_energy(world, fspa)
    obj = energy_world_json(en, "0" * 64, "specs/paper/world.yaml", "1" * 64)
    assert obj["format"] == "tltlc.energy" and obj["version"] == 1
    assert obj["world"] == {"path": "specs/paper/world.yaml", "sha256": "1" * 64}
    assert obj["J"][str(fspa.trap)] is None
    assert list(obj)[:6] == ["format", "version", "fspa_sha256", "weights", "J", "trap_value"]
    path = tmp_path / "energy.world.json"
    write_atomic(path, json_bytes(obj))
    assert read_json(path, "tltlc.energy") == obj
